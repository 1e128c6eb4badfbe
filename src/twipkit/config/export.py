"""JSON Schema and the key reference, generated from the schemas.

:func:`json_schema` gives the JSON Schema of a robot, scenario or sweep file (``twip schema
robot|scenario|sweep``; the same files ship in ``twipkit/config/schemas/``), so an editor
with a TOML language server (taplo, Even Better TOML) completes and checks a file that
starts with a ``#:schema`` line. :func:`reference_markdown` writes the user's key reference
(docs/reference/*.md) from the same schema: every key's type, unit, default, bounds and
meaning.
"""

from __future__ import annotations

import copy
import json
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["SCHEMA_NAMES", "json_schema", "reference_markdown", "schema_path",
           "schema_text"]

SCHEMA_NAMES = ("robot", "scenario", "sweep")

_TITLES = {"robot": "twipkit robot file", "scenario": "twipkit scenario file",
           "sweep": "twipkit sweep file"}


def _models(name: str) -> list[Any]:
    if name == "robot":
        from twipkit.config.robot import LinearRobotFile, PhysicalRobotFile

        return [PhysicalRobotFile, LinearRobotFile]
    if name == "scenario":
        from twipkit.config.scenario import ScenarioFile

        return [ScenarioFile]
    if name == "sweep":
        from twipkit.config.sweep import SweepFile

        return [SweepFile]
    from twipkit.errors import ConfigError

    raise ConfigError(f"unknown schema {name!r}; expected one of {', '.join(SCHEMA_NAMES)}")


def _clean(node: Any) -> Any:
    """TOML has no null: drop ``null`` alternatives and ``default: null``; drop titles
    pydantic derives from names (they repeat the key)."""
    if isinstance(node, dict):
        out = {}
        for key, value in node.items():
            if key == "title" and isinstance(value, str) and "twipkit" not in value:
                continue
            if key == "default" and value is None:
                continue
            out[key] = _clean(value)
        for key in ("anyOf", "oneOf"):
            if key in out:
                alts = [a for a in out[key] if a != {"type": "null"}]
                if len(alts) == 1:
                    rest = {k: v for k, v in out.items() if k != key}
                    merged = {**alts[0], **rest}
                    out = merged
                else:
                    out[key] = alts
        return out
    if isinstance(node, list):
        return [_clean(v) for v in node]
    return node


_OWN = ("description", "default", "title", "examples")
"""Keys a use site keeps beside a ``$ref`` (what the key means there)."""


def _hoist(node: Any, defs: dict[str, Any]) -> Any:
    """Replace every schema marked ``"x-def": NAME`` (a value type used in many places, such
    as a sweep's distribution) by a ``$ref`` to one copy in ``$defs``; the use site keeps its
    own description and default beside the reference."""
    if isinstance(node, list):
        return [_hoist(v, defs) for v in node]
    if not isinstance(node, dict):
        return node
    if "x-def" in node:
        name = node["x-def"]
        shared = {k: v for k, v in node.items() if k != "x-def" and k not in _OWN}
        defs.setdefault(name, _hoist(shared, defs))
        return {"$ref": f"#/$defs/{name}", **{k: node[k] for k in _OWN if k in node}}
    return {k: _hoist(v, defs) for k, v in node.items()}


def json_schema(name: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a ``robot``, ``scenario`` or ``sweep`` file."""
    from pydantic.json_schema import models_json_schema

    models = _models(name)
    if len(models) == 1:
        schema = models[0].model_json_schema()
    else:
        refs, defs = models_json_schema([(m, "validation") for m in models],
                                        ref_template="#/$defs/{model}")
        schema = {"anyOf": [refs[(m, "validation")] for m in models], **defs}
    schema = _clean(schema)
    defs: dict[str, Any] = {}
    schema = _hoist(schema, defs)
    if defs:
        schema["$defs"] = {**schema.get("$defs", {}), **defs}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": f"https://twipkit.invalid/schemas/{name}.schema.json",
            "title": _TITLES[name], **{k: v for k, v in schema.items() if k != "title"}}


def schema_text(name: str) -> str:
    """:func:`json_schema` as the text of the shipped file."""
    return json.dumps(json_schema(name), indent=2, sort_keys=False) + "\n"


def schema_path(name: str) -> Path:
    """The shipped schema file (``twipkit/config/schemas/NAME.schema.json``)."""
    return Path(str(resources.files("twipkit") / "config" / "schemas" / f"{name}.schema.json"))


# --------------------------------------------------------------------------- reference
def _resolve(node: dict[str, Any], defs: dict[str, Any]) -> dict[str, Any]:
    if "$ref" in node:
        target = defs[node["$ref"].split("/")[-1]]
        return {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    if "allOf" in node and len(node["allOf"]) == 1:
        return {**_resolve(node["allOf"][0], defs),
                **{k: v for k, v in node.items() if k != "allOf"}}
    return node


def _is_table(node: dict[str, Any], defs: dict[str, Any]) -> bool:
    node = _resolve(node, defs)
    return node.get("type") == "object" and "properties" in node


def _type_text(node: dict[str, Any], defs: dict[str, Any]) -> str:
    node = _resolve(node, defs)
    if "x-type" in node:              # a value type that says itself what it is
        return str(node["x-type"])
    if "enum" in node:
        return "one of " + ", ".join(f'`"{v}"`' for v in node["enum"])
    if "const" in node:
        return f'`"{node["const"]}"`'
    if "anyOf" in node:
        parts = node["anyOf"]
        strings = [p for p in parts if p.get("type") == "string" and "pattern" in p]
        arrays = [p for p in parts if p.get("type") == "array"]
        scalar = [p for p in parts if p not in strings and p not in arrays]
        if strings and scalar:
            unit = node.get("x-unit", "rad")
            text = ("angular rate (rad/s, or a string like `\"5deg/s\"`)" if unit == "rad/s"
                    else "angle (rad, or a string like `\"30deg\"`)")
        elif scalar:
            text = " or ".join(_type_text(p, defs) for p in scalar)
        else:
            text = ""
        if arrays:
            arr = arrays[0]
            if arr.get("maxItems") == 2 and arr.get("minItems") == 2:
                text += ", or a pair `[a, b]`"
            elif node.get("x-per-robot"):
                text += ", or a list: one per robot"
            elif node.get("x-per-leg"):
                text += ", or a list: one per leg"
            else:
                text += (", or a list" if text else "list of " + _type_text(
                    arr.get("items", {}), defs))
        return text or "value"
    kind = node.get("type")
    if kind == "number":
        return "number"
    if kind == "integer":
        return "integer"
    if kind == "string":
        return "string"
    if kind == "boolean":
        return "true or false"
    if kind == "array":
        items = node.get("items", {})
        if items.get("type") == "array":
            return f"{node.get('minItems', '')} rows of {items.get('minItems', '')} numbers"
        return "list of " + (_type_text(items, defs) + "s" if items else "values")
    if kind == "object":
        return "table"
    return "value"


def _bounds_text(node: dict[str, Any], defs: dict[str, Any]) -> str:
    node = _resolve(node, defs)
    for part in node.get("anyOf", []):
        if part.get("type") in ("number", "integer"):
            node = {**part, **node}
            break
    parts = []
    for key, sym in (("exclusiveMinimum", ">"), ("minimum", ">="),
                     ("exclusiveMaximum", "<"), ("maximum", "<=")):
        if key in node:
            parts.append(f"{sym} {node[key]:.6g}")
    return ", ".join(parts)


def _default_text(node: dict[str, Any]) -> str:
    if "default" not in node:
        return ""
    value = node["default"]
    if isinstance(value, dict) or (isinstance(value, list) and not value):
        return "" if isinstance(value, dict) else "`[]`"
    if isinstance(value, bool):
        return "`true`" if value else "`false`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, float):
        return f"`{value:.6g}`"
    return f"`{value}`"


def _rows(table: dict[str, Any], defs: dict[str, Any], heading: str,
          out: list[str], seen: set[str], path: str | None = None) -> None:
    """Markdown for one table and, after it, its sub-tables. ``heading`` is what the section
    is called (``[controller.options] (kind = "lqr")``), ``path`` its dotted table name
    (``controller.options``; default the heading without brackets)."""
    table = _resolve(table, defs)
    path = heading.strip("[]") if path is None else path
    tag = ""                    # a variant's sub-tables say whose they are
    if " (kind = " in heading:
        tag = " (" + heading.split(" (", 1)[1]
    elif " kind = " in heading:
        tag = " (kind = " + heading.split(" kind = ", 1)[1] + ")"
    required = set(table.get("required", []))
    props = table.get("properties", {})
    subtables: list[tuple[str, dict[str, Any], bool]] = []
    lines = []
    for key, node in props.items():
        resolved = _resolve(node, defs)
        variants = _table_variants(resolved, defs)
        if variants is not None:
            subtables.append((key, node, False))
            continue
        if resolved.get("type") == "array" and (
                _is_table(resolved.get("items", {}), defs)
                or _table_variants(_resolve(resolved.get("items", {}), defs), defs)):
            subtables.append((key, resolved["items"], True))
            continue
        if _is_table(resolved, defs):
            subtables.append((key, node, False))
            continue
        unit = resolved.get("x-unit", "")
        desc = " ".join(str(resolved.get("description", node.get("description", ""))).split())
        lines.append(f"| `{key}` | {'**yes**' if key in required else ''} | "
                     f"{_type_text(resolved, defs)} | {unit} | {_default_text(resolved)} | "
                     f"{_bounds_text(resolved, defs)} | {desc} |")
    if lines or heading:
        desc = " ".join(str(table.get("description", "")).split())
        out.append(f"\n## `{heading}`\n" if heading else "")
        if desc:
            out.append(desc + "\n")
        if lines:
            out.append("| key | required | type | unit | default | bounds | meaning |")
            out.append("|---|---|---|---|---|---|---|")
            out.extend(lines)
    for key, node, array in subtables:
        inner = f"{path}.{key}" if path else key
        resolved = _resolve(node, defs)
        variants = _table_variants(resolved, defs)
        if variants is not None:
            for variant in variants:
                vres = _resolve(variant, defs)
                kind = vres.get("properties", {}).get("kind", {}).get("const")
                label = (f"[[{inner}]]" if array else f"[{inner}]") + (
                    f' kind = "{kind}"' if kind else "")
                _rows(vres, defs, label, out, seen, path=inner)
            continue
        if array:
            _rows(resolved, defs, f"[[{inner}]]", out, seen, path=inner)
        else:
            _rows(resolved, defs, f"[{inner}]{tag}", out, seen, path=inner)


def _table_variants(node: dict[str, Any], defs: dict[str, Any]) -> list[Any] | None:
    """The alternatives of a tagged union of tables (``oneOf`` with a discriminator)."""
    alts = node.get("oneOf") or node.get("anyOf")
    if alts and all(_is_table(a, defs) for a in alts):
        return alts
    return None


_INTRO = {
    "robot": ("A robot file describes one robot: a physical robot ([robot], [body], [wheel], "
              "optional [motor], [friction], [ground]) or a published linear model ([robot] "
              "and [linear_model]). Load it with `twip robot show FILE`; start one with "
              "`twip robot new FILE`."),
    "scenario": ("A scenario file says everything one simulation needs. Run it with `twip "
                 "simulate FILE --out DIR`; start one with `twip scenario new FILE`."),
    "sweep": ("A sweep file runs a base scenario many times under one or more controllers, "
              "with random draws and/or a grid over what is uncertain. Run it with `twip "
              "sweep FILE --out DIR`."),
}


def reference_markdown(name: str) -> str:
    """The key reference of a file kind, Markdown, generated from :func:`json_schema`."""
    schema = json_schema(name)
    defs = copy.deepcopy(schema.get("$defs", {}))
    out = [f"# The {_TITLES[name]}: every key\n",
           "<!-- generated by `python -m twipkit.config.export docs` from the schemas; "
           "do not edit -->\n",
           _INTRO[name] + "\n",
           "Units are SI. Angles are numbers in rad or strings with a unit (`\"30deg\"`, "
           "`\"0.2rad\"`); angular rates rad/s or `\"5deg/s\"`. Unknown keys are errors. "
           f"The JSON Schema is `twip schema {name}` (editors: put `#:schema "
           f"{name}.schema.json` on the file's first line).\n"]
    if name == "sweep":
        _sweep_controller_row(schema, defs)
    seen: set[str] = set()
    roots = schema.get("anyOf") or [schema]
    for root in roots:
        root = _resolve(root, defs)
        if len(roots) > 1:
            out.append(f"\n# {root.get('description', '').split('.')[0]}\n")
        _rows(root, defs, "", out, seen)
    if name == "scenario":
        out.append(_kinds_section())
    return "\n".join(out).rstrip() + "\n"


def _sweep_controller_row(schema: dict[str, Any], defs: dict[str, Any]) -> None:
    """A sweep's [[controller]] is a scenario's [controller] plus a name: its reference shows
    the common keys once and points to the scenario reference for each kind's options."""
    node = schema["properties"]["controller"]
    variants = _table_variants(_resolve(node["items"], defs), defs) or []
    first = _resolve(variants[0], defs)
    props = {k: v for k, v in first.get("properties", {}).items() if k not in ("kind",
                                                                                "options")}
    kinds = [_resolve(v, defs)["properties"]["kind"]["const"] for v in variants]
    node["items"] = {
        "type": "object", "required": ["kind", "rate_hz"],
        "description": "[[controller]]: a scenario's [controller] table (kind, rate_hz, "
                       "[controller.options]) plus an optional unique name.",
        "properties": {"kind": {"enum": kinds, "description": "The controller kind."},
                       **props,
                       "options": {"type": "object", "description": (
                           "[controller.options]: the kind's options, as in a scenario file "
                           "(docs/reference/scenario.md, [controller.options] (kind = "
                           "...)).")}}}


def _kinds_section() -> str:
    """The option keys of every controller and estimator kind, with the factory's notes."""
    from twipkit.config.scenario import CONTROLLER_OPTIONS, ESTIMATOR_OPTIONS

    lines = ["\n## Controller and estimator kinds\n",
             "`[controller.options]` and `[estimator.options]` take the keys of their kind, "
             "each table above (others are refused when the file is loaded, with their types "
             "and bounds):\n",
             "| table | kind | option keys |", "|---|---|---|"]
    for kind, keys in CONTROLLER_OPTIONS.items():
        lines.append(f"| `[controller.options]` | `{kind}` | "
                     f"{', '.join(f'`{k}`' for k in keys) or 'none'} |")
    for kind, keys in ESTIMATOR_OPTIONS.items():
        lines.append(f"| `[estimator.options]` | `{kind}` | "
                     f"{', '.join(f'`{k}`' for k in keys) or 'none'} |")
    from twipkit.config.scenario import KINDS_REFERENCE

    lines += ["\nWhat the options mean (units as in the rest of the file):\n", "```",
              KINDS_REFERENCE.rstrip(), "```"]
    return "\n".join(lines)


def _main(argv: list[str]) -> int:
    """``python -m twipkit.config.export docs|schemas [FOLDER]``: regenerate the files."""
    what = argv[0] if argv else "all"
    root = Path(__file__).resolve().parents[3]
    if what in ("schemas", "all"):
        for name in SCHEMA_NAMES:
            schema_path(name).parent.mkdir(exist_ok=True)
            schema_path(name).write_text(schema_text(name), encoding="utf-8")
    if what in ("docs", "all"):
        folder = Path(argv[1]) if len(argv) > 1 else root / "docs" / "reference"
        folder.mkdir(parents=True, exist_ok=True)
        for name in SCHEMA_NAMES:
            (folder / f"{name}.md").write_text(reference_markdown(name), encoding="utf-8")
    return 0


if __name__ == "__main__":  # pragma: no cover
    import sys

    raise SystemExit(_main(sys.argv[1:]))
