"""A pydantic validation error as the one line a user reads.

``FILE: [body] mass: expected a number > 0 (kg); got -15.0``: the file, the key path as the
user wrote it in TOML (``[section.sub] key``, ``[[disturbance]] 2 start`` for the second
``[[disturbance]]`` table, counted from 1), what was expected and what was given. The path is
found by walking the error's location through the schema's models, so a table is shown as a
table and a key as a key, whatever the nesting.
"""

from __future__ import annotations

import types
import typing
from typing import Any, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError

from twipkit.config.fields import given

__all__ = ["key_path", "one_line", "validate"]


def _unwrap(annotation: Any) -> Any:
    """Strip Annotated and Optional."""
    while get_origin(annotation) is typing.Annotated:
        annotation = get_args(annotation)[0]
    if get_origin(annotation) in (Union, types.UnionType):
        args = [a for a in get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return _unwrap(args[0])
    return annotation


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    annotation = _unwrap(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    if get_origin(annotation) in (Union, types.UnionType):
        out = []
        for arg in get_args(annotation):
            out += _models_in(arg)
        return out
    return []


def _field(model: type[BaseModel], name: Any) -> Any:
    for key, info in model.model_fields.items():
        if (info.alias or key) == name:
            return info
    return None


def key_path(model: type[BaseModel], loc: tuple[Any, ...]) -> tuple[str, str, Any]:
    """``(table, key, model)`` for a location: ``("[body]", "mass", Body)``,
    ``("[[disturbance]] 2", "start", ...)``, ``("", "wheels", RobotFile)`` (a top-level name);
    the model is the one the last table segment belongs to (None below a plain value)."""
    tables: list[str] = []
    array_index: int | None = None
    keys: list[str] = []
    current: Any = model
    parent: Any = model
    i = 0
    while i < len(loc):
        part = loc[i]
        if current is None:
            if isinstance(part, int) and keys:
                keys[-1] += f" (item {part + 1})"
            else:
                keys.append(str(part))
            i += 1
            continue
        parent = current
        info = _field(current, part)
        if info is None:           # an unknown key of this table
            keys.append(str(part))
            current = None
            i += 1
            continue
        annotation = _unwrap(info.annotation)
        models = _models_in(annotation)
        if get_origin(annotation) in (list, tuple) and _models_in(get_args(annotation)[0]):
            inner = _models_in(get_args(annotation)[0])
            tables.append(str(part))
            if i + 1 < len(loc) and isinstance(loc[i + 1], int):
                array_index = loc[i + 1] + 1
                i += 1
            current = inner[0]
            if len(inner) > 1 and i + 1 < len(loc):   # discriminated: the tag is in loc
                current = next((m for m in inner if _tag_of(m) == loc[i + 1]), inner[0])
                if any(_tag_of(m) == loc[i + 1] for m in inner):
                    i += 1
            i += 1
            continue
        if models:
            if array_index is not None:      # a sub-table of an array-of-tables item
                keys.append(str(part))
            else:
                tables.append(str(part))
            current = models[0]
            if len(models) > 1 and i + 1 < len(loc):
                tagged = [m for m in models if _tag_of(m) == loc[i + 1]]
                if tagged:
                    current = tagged[0]
                    i += 1
            i += 1
            continue
        keys.append(str(part))
        current = None
        i += 1
    if array_index is not None:
        head = f"[[{'.'.join(tables)}]] {array_index}"
    elif tables:
        head = f"[{'.'.join(tables)}]"
    else:
        head = ""
    return head, ".".join(keys), parent


def _tag_of(model: type[BaseModel]) -> Any:
    info = model.model_fields.get("kind")
    if info is None:
        return None
    args = get_args(_unwrap(info.annotation))
    return args[0] if len(args) == 1 else None


def _allowed(model: Any) -> list[str]:
    if model is None or not (isinstance(model, type) and issubclass(model, BaseModel)):
        return []
    return [info.alias or key for key, info in model.model_fields.items()]


def _message(error: dict[str, Any], table: str, key: str, parent: Any) -> tuple[str, str]:
    """(key, what went wrong) for one pydantic error."""
    kind = error["type"]
    value = error.get("input")
    ctx = error.get("ctx") or {}
    if kind == "twip":
        text = ctx.get("message", error["msg"])
        sub, _, rest = text.partition(": ")
        if isinstance(value, dict) and sub in value and rest:
            return f"{key}.{sub}" if key else sub, rest   # a key inside a table value
        return key, text
    if kind == "missing":
        return key, "required, missing" if key else "required table, missing"
    if kind == "extra_forbidden":
        allowed = _allowed(parent)
        what = "section" if isinstance(value, dict) and not table else "key"
        what = getattr(parent, "__twip_key_label__", what)
        listing = ", ".join(f"[{a}]" if what == "section" else a for a in allowed)
        return key, f"unknown {what}; expected one of {listing}" if allowed else \
            f"unknown {what}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return key, f"expected a table; got {given(value)}"
    if kind == "string_type":
        return key, f"expected a string; got {given(value)}"
    if kind == "list_type":
        return key, f"expected a list; got {given(value)}"
    if kind == "bool_type":
        return key, f"expected true or false; got {given(value)}"
    if kind == "literal_error":
        return key, f"expected one of {ctx.get('expected', '')}; got {given(value)}"
    if kind == "union_tag_invalid":
        name = str(ctx.get("discriminator", "'kind'")).strip("'")
        tag = value.get(name, ctx.get("tag")) if isinstance(value, dict) else ctx.get("tag")
        return (f"{key}.{name}" if key else name,
                f"expected one of {ctx.get('expected_tags', '')}; got {given(tag)}")
    if kind == "union_tag_not_found":
        name = str(ctx.get("discriminator", "'kind'")).strip("'")
        return f"{key}.{name}" if key else name, "required, missing"
    if kind in ("value_error", "assertion_error"):
        text = str(ctx.get("error", error["msg"]))
        return key, text.removeprefix("Value error, ")
    text = error["msg"]
    if text.startswith("Input should be "):
        text = "expected " + text.removeprefix("Input should be ")
    return key, f"{text}; got {given(value)}"


def one_line(exc: ValidationError, model: type[BaseModel], file: str) -> str:
    """The first error of ``exc`` as ``FILE: [table] key: message`` (one line)."""
    errors = exc.errors(include_url=False)
    # an unknown key is usually a typo of a key reported missing as well: name it first
    # (a table given as a value comes first: it explains the rest)
    order = {"model_type": 0, "model_attributes_type": 0, "extra_forbidden": 1}
    error = min(errors, key=lambda e: order.get(e["type"], 2))
    table, key, parent = key_path(model, tuple(error["loc"]))
    key, text = _message(error, table, key, parent)
    info = _field(parent, key) if isinstance(parent, type) and key else None
    if (info is not None and get_origin(_unwrap(info.annotation)) is dict and table
            and not table.startswith("[[") and ": " in text):
        sub, rest = text.split(": ", 1)       # a key inside a sub-table ([controller.options])
        if sub.isidentifier():
            table, key, text = f"[{table.strip('[]')}.{key}]", sub, rest
    if not table and key and error["type"] in ("extra_forbidden", "missing", "model_type",
                                                "model_attributes_type", "dict_type"):
        where = f"[{key}]"                      # a top-level section
        if error["type"] == "missing":
            text = "required section, missing"
        elif error["type"] == "extra_forbidden" and not isinstance(error.get("input"), dict):
            where = key
    elif table and key:
        where = f"{table} {key}"
    else:
        where = table or key
    text = text.replace("\n", " ")
    return f"{file}: {where}: {text}" if where else f"{file}: {text}"


def validate(model: type[BaseModel], data: Any, file: str, error: type[Exception]) -> Any:
    """``model.model_validate(data)``, or ``error`` with :func:`one_line`'s message."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise error(one_line(exc, model, file)) from None
