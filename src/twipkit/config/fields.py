"""Value types of the robot, scenario and sweep files: the one number check of every file.

Each type is a pydantic ``Annotated`` type built by :func:`number`, :func:`angle`,
:func:`count` ...: it checks the TOML value (numbers, never booleans; finite; within its
bounds; angles as numbers in rad or strings such as ``"30deg"``, rates as rad/s or
``"5deg/s"``), converts it to SI (float, rad, rad/s) and describes itself to JSON Schema
(type, bounds, the unit as ``x-unit``), so the schema files and the key reference say what
the check does. A failed check raises a pydantic error whose message is the one line the
user sees after the file and key ("expected a number > 0 (kg); got -15.0").
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import PlainValidator, WithJsonSchema
from pydantic_core import PydanticCustomError

__all__ = [
    "ANGLE_PATTERN",
    "RATE_PATTERN",
    "NonEmptyStr",
    "angle",
    "count",
    "finite",
    "given",
    "integer",
    "number",
    "parse_angle",
    "seeds",
]

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
ANGLE_PATTERN = rf"^\s*{_NUM}\s*(deg|rad)\s*$"
"""An angle written with its unit: ``"30deg"``, ``"-0.2rad"``."""
RATE_PATTERN = rf"^\s*{_NUM}\s*(deg/s|rad/s)\s*$"
"""An angular rate written with its unit: ``"5deg/s"``, ``"0.1rad/s"``."""
_ANGLE_RE = re.compile(rf"^\s*({_NUM})\s*(deg|rad|deg/s|rad/s)\s*$")


def fail(message: str) -> PydanticCustomError:
    """The error a field check raises: ``message`` is shown after the file and key."""
    return PydanticCustomError("twip", "{message}", {"message": message})


def given(value: Any) -> str:
    """A TOML value as the user wrote it, for "got ..." (strings quoted, tables named)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, (list, tuple)):
        if len(value) > 8:
            return "[" + ", ".join(given(v) for v in value[:8]) + f", ... ({len(value)} values)]"
        return "[" + ", ".join(given(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def finite(value: Any, expected: str = "a finite number") -> float:
    """A TOML number inside a structured value (a matrix entry, a pole, a gain) as a float:
    never a boolean or a string, always finite; else the check's error, "expected
    ``expected``; got ..."."""
    if not _is_number(value) or not math.isfinite(value):
        raise fail(f"expected {expected}; got {given(value)}")
    return float(value)


@dataclass(frozen=True)
class _Spec:
    """What a scalar field accepts: its kind, unit and bounds."""

    unit: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    kind: str = "number"          # number | angle | rate | integer

    def bounds_text(self) -> str:
        def fmt(v: float) -> str:
            if self.kind in ("angle", "rate") and v != 0:
                return f"{math.degrees(v):.6g}deg" + ("/s" if self.kind == "rate" else "")
            return f"{v:.6g}"

        lo = (f"> {fmt(self.gt)}" if self.gt is not None else
              f">= {fmt(self.ge)}" if self.ge is not None else None)
        hi = (f"< {fmt(self.lt)}" if self.lt is not None else
              f"<= {fmt(self.le)}" if self.le is not None else None)
        if lo and hi:
            left = "(" if self.gt is not None else "["
            right = ")" if self.lt is not None else "]"
            a = self.gt if self.gt is not None else self.ge
            b = self.lt if self.lt is not None else self.le
            return f"in {left}{fmt(a)}, {fmt(b)}{right}"
        return lo or hi or ""

    def expected(self) -> str:
        bounds = self.bounds_text()
        bounds = f" {bounds}" if bounds else ""
        if self.kind == "integer":
            return f"an integer{bounds}" + (f" ({self.unit})" if self.unit else "")
        if self.kind == "angle":
            return f'an angle{bounds} (rad, or a string like "30deg")'
        if self.kind == "rate":
            return f'an angular rate{bounds} (rad/s, or a string like "5deg/s")'
        return f"a number{bounds}" + (f" ({self.unit})" if self.unit else "")

    def check(self, value: Any) -> float | int:
        if self.kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                raise fail(f"expected {self.expected()}; got {given(value)}")
            number: float = value
        elif isinstance(value, str) and self.kind in ("angle", "rate"):
            parsed = parse_angle(value, rate=self.kind == "rate")
            if parsed is None:
                raise fail(f"expected {self.expected()}; got {given(value)}")
            number = parsed
        elif _is_number(value):
            number = float(value)
        else:
            raise fail(f"expected {self.expected()}; got {given(value)}")
        if not math.isfinite(number):
            raise fail(f"expected a finite value, {self.expected()}; got {given(value)}")
        if ((self.gt is not None and not number > self.gt)
                or (self.ge is not None and not number >= self.ge)
                or (self.lt is not None and not number < self.lt)
                or (self.le is not None and not number <= self.le)):
            raise fail(f"expected {self.expected()}; got {given(value)}")
        return number

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "integer" if self.kind == "integer" else "number"}
        for key, name in (("gt", "exclusiveMinimum"), ("ge", "minimum"),
                          ("lt", "exclusiveMaximum"), ("le", "maximum")):
            if getattr(self, key) is not None:
                out[name] = getattr(self, key)
        if self.kind in ("angle", "rate"):
            pattern = ANGLE_PATTERN if self.kind == "angle" else RATE_PATTERN
            out = {"anyOf": [out, {"type": "string", "pattern": pattern}]}
        unit = {"angle": "rad", "rate": "rad/s"}.get(self.kind, self.unit)
        if unit:
            out["x-unit"] = unit
        return out


def parse_angle(text: str, *, rate: bool | None = None) -> float | None:
    """``"30deg"`` -> 0.5236 (rad); ``"5deg/s"`` -> rad/s; None if not such a string.

    Parameters
    ----------
    rate : bool or None
        True: only rates (``deg/s``, ``rad/s``); False: only angles (``deg``, ``rad``);
        None: either.
    """
    match = _ANGLE_RE.match(text)
    if not match:
        return None
    unit = match.group(2)
    if rate is not None and unit.endswith("/s") != rate:
        return None
    value = float(match.group(1))
    return math.radians(value) if unit.startswith("deg") else value


def _field(spec: _Spec, *, per_robot: bool = False, pair: bool = False,
           per_leg: bool = False) -> Any:
    """An Annotated type checking one value (or a per-robot list, a per-leg list of a course,
    or a pair) with ``spec``."""
    if per_robot or pair or per_leg:
        what = ("one per robot" if per_robot else "one per leg" if per_leg
                else "[first, second]")
        many = per_robot or per_leg

        def check(value: Any) -> Any:
            if isinstance(value, list):
                if (many and not value) or (pair and len(value) != 2):
                    raise fail(f"expected {spec.expected()}, or a list of them ({what}); "
                               f"got {given(value)}")
                out = []
                for i, item in enumerate(value):
                    try:
                        out.append(spec.check(item))
                    except PydanticCustomError as exc:
                        raise fail(f"item {i + 1}: {exc.context['message']}") from None
                return out
            return spec.check(value)

        item = spec.json()
        unit = item.pop("x-unit", None) if "anyOf" not in item else item.get("x-unit")
        schema: dict[str, Any] = {"anyOf": [item, {"type": "array", "items": item,
                                                   **({"minItems": 1} if many else
                                                      {"minItems": 2, "maxItems": 2})}]}
        if unit:
            schema["x-unit"] = unit
        if per_robot:
            schema["x-per-robot"] = True
        if per_leg:
            schema["x-per-leg"] = True
        return Annotated[Any, PlainValidator(check), WithJsonSchema(schema)]
    return Annotated[float if spec.kind != "integer" else int, PlainValidator(spec.check),
                     WithJsonSchema(spec.json())]


def number(unit: str = "", *, gt: float | None = None, ge: float | None = None,
           lt: float | None = None, le: float | None = None, per_robot: bool = False,
           pair: bool = False, per_leg: bool = False) -> Any:
    """A finite number in ``unit`` (SI), with optional bounds; with ``per_robot`` (or
    ``per_leg``) also a non-empty list of them, one per robot of a batch (one per leg of a
    course); with ``pair`` a list of two."""
    return _field(_Spec(unit, gt, ge, lt, le, "number"), per_robot=per_robot, pair=pair,
                  per_leg=per_leg)


def angle(*, gt: float | None = None, ge: float | None = None, lt: float | None = None,
          le: float | None = None, rate: bool = False, per_robot: bool = False,
          pair: bool = False) -> Any:
    """An angle (rad or ``"30deg"``) or, with ``rate``, an angular rate (rad/s or
    ``"5deg/s"``); bounds in rad (rad/s)."""
    return _field(_Spec("", gt, ge, lt, le, "rate" if rate else "angle"), per_robot=per_robot,
                  pair=pair)


def integer(unit: str = "", *, ge: int | None = 0, le: int | None = None,
            per_robot: bool = False) -> Any:
    """An integer (never a float or a boolean), by default >= 0."""
    return _field(_Spec(unit, None, ge, None, le, "integer"), per_robot=per_robot)


def count(unit: str = "") -> Any:
    """A positive integer (>= 1)."""
    return integer(unit, ge=1)


def seeds() -> Any:
    """A random seed: an integer >= 0, or a non-empty list of them (one per robot)."""
    return integer(per_robot=True)


def _non_empty(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise fail(f"expected a non-empty string; got {given(value)}")
    return value


NonEmptyStr = Annotated[str, PlainValidator(_non_empty),
                        WithJsonSchema({"type": "string", "minLength": 1})]
"""A string with something in it."""


def one_of(*choices: str) -> Any:
    """One of a fixed set of strings (a JSON Schema ``enum``)."""
    def check(value: Any) -> str:
        if value not in choices or not isinstance(value, str):
            raise fail(f"expected one of {', '.join(repr(c) for c in choices)}; got "
                       f"{given(value)}")
        return value

    return Annotated[str, PlainValidator(check), WithJsonSchema({"enum": list(choices)})]


Check = Callable[[Any], Any]
