"""The sweep file: a base scenario run many times, declared once.

Tables: [sweep] and [[controller]] required; [parameters], [sensors.*], [actuator], [timing],
[initial], [[disturbance]], [grid], [roa] optional. What each draw means and how runs are
seeded: :mod:`twipkit.analysis.sweeps`. Distributions are checked here for their form
(``dist`` and its keys); their values against the key they vary (units, positivity) when
the sweep is resolved, with the same one-line errors.

A distribution is a table ``{dist = ..., ...}`` or a bare value (a constant)::

    {dist = "uniform", low, high}
    {dist = "normal", mean, std}           optional low, high: truncated (inverse CDF)
    {dist = "lognormal", median, sigma}    value = median exp(sigma z), z ~ N(0, 1)
    {dist = "integers", low, high}         inclusive (delay_ticks)
    {dist = "constant", value}
    {same_as = "body_mass"}                the same factor as another scale draw

Numbers are in the key's SI unit, or, with ``scale = true``, factors on the design robot's
(or base scenario's) value.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from pydantic import Field, PlainValidator, WithJsonSchema, model_validator

from twipkit.config.base import Table
from twipkit.config.fields import NonEmptyStr, count, fail, given, integer, number, one_of
from twipkit.config.options import controller_union
from twipkit.config.scenario import (
    VARIABLE_KEYS,
    ControllerBase,
    Disturbance,
)

__all__ = ["METRIC_NAMES", "SweepFile", "worst_metric_names"]

METRIC_NAMES: tuple[str, ...] = ("overshoot", "undershoot", "rise_time", "settling_time_2",
                                 "settling_time_5", "steady_state_error", "final_value",
                                 "iae", "ise")
"""Step metrics kept per signal (twipkit.analysis.metrics), NaN where they do not exist."""


def worst_metric_names() -> list[str]:
    """Metric columns a sweep can rank its worst cases by."""
    return ["end_time", "command_peak", "command_rms"] + [
        f"{s}.{m}" for s in ("phi", "v", "psi") for m in METRIC_NAMES]


_VALUE = {"anyOf": [{"type": "number"}, {"type": "string"}]}
_DIST_KEYS = {"constant": ("value",), "uniform": ("low", "high"), "integers": ("low", "high"),
              "normal": ("mean", "std"), "lognormal": ("median", "sigma")}


def _check_distribution(value: Any) -> Any:
    """The form of a distribution: a bare number or unit string, ``{same_as}``, or a table
    with a known ``dist`` and exactly its keys (values are checked against the key later)."""
    if isinstance(value, bool):
        raise fail(f"expected a number or a distribution table; got {given(value)}")
    if isinstance(value, (int, float, str)):
        return value
    if not isinstance(value, dict):
        raise fail('expected a number or a distribution table like {dist = "uniform", '
                   f"low = 1.0, high = 2.0}}; got {given(value)}")
    if "same_as" in value:
        if set(value) != {"same_as"}:
            raise fail(f"same_as takes no other keys; got {', '.join(sorted(value))}")
        if not isinstance(value["same_as"], str):
            raise fail(f"same_as: expected a key name; got {given(value['same_as'])}")
        return value
    kind = value.get("dist")
    if not isinstance(kind, str) or kind not in _DIST_KEYS:
        raise fail(f"dist: expected one of {', '.join(repr(k) for k in _DIST_KEYS)}; got "
                   f"{given(kind) if 'dist' in value else 'nothing (dist is required)'}")
    allowed = ("dist", *_DIST_KEYS[kind], "scale") + (("low", "high") if kind == "normal"
                                                        else ())
    for key in value:
        if key not in allowed:
            raise fail(f"{key}: unknown key for dist = {kind!r}; expected "
                       f"{', '.join(allowed)}")
    for key in _DIST_KEYS[kind]:
        if key not in value:
            raise fail(f"dist = {kind!r} needs {key}")
    if "scale" in value and not isinstance(value["scale"], bool):
        raise fail(f"scale: expected true or false; got {given(value['scale'])}")
    return value


_DIST_SCHEMA = {
    "anyOf": [
        {"type": "number"}, {"type": "string"},
        {"type": "object", "properties": {"same_as": {"type": "string"}},
         "required": ["same_as"], "additionalProperties": False},
        *[{"type": "object",
           "properties": {"dist": {"const": k}, "scale": {"type": "boolean"},
                          **{p: _VALUE for p in (*v, *(("low", "high") if k == "normal"
                                                       else ()))}},
           "required": ["dist", *v], "additionalProperties": False}
          for k, v in _DIST_KEYS.items()]],
    "description": "A constant, or a distribution {dist = ..., ...}.",
    "x-def": "Distribution"}       # one copy in the JSON Schema's $defs (config.export)

Distribution = Annotated[Any, PlainValidator(_check_distribution),
                         WithJsonSchema(_DIST_SCHEMA)]
"""A distribution (module docstring) or a constant."""


def _name(value: Any) -> str:
    if not isinstance(value, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", value):
        raise fail(f"expected letters, digits, '_', '-' or '.'; got {given(value)}")
    return value


class SweepTable(Table):
    """[sweep]: what the sweep is."""

    name: NonEmptyStr
    """Short name."""
    scenario: NonEmptyStr
    """The base scenario file, relative to this file."""
    seed: integer()  # type: ignore[valid-type]
    """Root of every run's draws and noise, an integer >= 0."""
    runs: count() | None = None  # type: ignore[valid-type]
    """Number of runs (with [grid]: default one per grid point, else a multiple of them)."""
    description: str = ""
    """Free text."""
    chunk_size: count() = 256  # type: ignore[valid-type]
    """Runs per chunk file (and per engine batch)."""
    duration: number("s", gt=0) | None = None  # type: ignore[valid-type]
    """Overrides the base scenario's duration, s."""
    record_every: count("ticks") | None = None  # type: ignore[valid-type]
    """Overrides the base scenario's record_every."""
    worst_cases: integer() = 5  # type: ignore[valid-type]
    """Worst runs written as scenario files, per controller."""
    worst_metric: one_of(*worst_metric_names()) = "phi.iae"  # type: ignore[valid-type]
    """Metric ranking the runs that did not fall (falls rank first, earliest first)."""
    disturbances: one_of("add", "replace") | None = None  # type: ignore[valid-type]
    """What the sweep's [[disturbance]] tables do to the base scenario's: "add" to them or
    "replace" them (required when the sweep has [[disturbance]])."""


class SweepControllerBase(ControllerBase):
    """[[controller]]: a scenario's [controller] table plus an optional unique name."""

    name: Annotated[str, PlainValidator(_name),
                    WithJsonSchema({"type": "string", "pattern": "^[A-Za-z0-9_.-]+$"})
                    ] | None = None
    """Label (default: the kind)."""


SweepController = controller_union(SweepControllerBase, "SweepController")
"""[[controller]]: one table per kind, each with its own options (as a scenario's)."""


def _draw_table(section: str) -> type[Table]:
    from pydantic import create_model

    keys = [full.split(".")[1] for full in VARIABLE_KEYS if full.startswith(section + ".")]
    fields = {k: (Distribution | None, Field(default=None,
                                             description=f"Draw of the plant's {section} {k}"
                                                         " (robot-file key)."))
              for k in keys}
    return create_model(f"Draw{section.title()}", __base__=Table,
                        __doc__=f"[parameters.{section}]: draws of robot-file keys.",
                        **fields)


_LEGACY = {"body_mass": "body.mass", "inertia": None, "inertia_pitch": "body.inertia_pitch",
           "inertia_yaw": "body.inertia_yaw", "inertia_roll": "body.inertia_roll",
           "com_height": "body.com_height", "wheel_mass": "wheel.mass",
           "friction_body_wheel": "friction.body_wheel",
           "friction_wheel_ground": "friction.wheel_ground", "gear_ratio": "motor.gear_ratio",
           "rotor_inertia": "motor.rotor_inertia", "torque_constant": "motor.torque_constant",
           "back_emf_constant": "motor.back_emf_constant", "resistance": "motor.resistance",
           "slope": "ground.slope"}
"""[parameters] flat names (the first sweep format) and the robot-file key each is;
``inertia`` scales the three body inertias together."""


def _parameters_model() -> type[Table]:
    from pydantic import create_model

    fields: dict[str, Any] = {
        name: (Distribution | None, Field(default=None, description=(
            f"Same as [parameters.{key.split('.')[0]}] {key.split('.')[1]}." if key else
            "Factor on the three body inertias together (scale = true or same_as).")))
        for name, key in _LEGACY.items()}
    for section in ("robot", "body", "wheel", "motor", "friction", "ground"):
        fields[section] = (_draw_table(section) | None, None)
    return create_model("Parameters", __base__=Table, __doc__=(
        "[parameters]: plant parameters, each a distribution; the controller is always "
        "designed on the base scenario's robot. Robot-file keys in sub-tables "
        "([parameters.body] com_height) or the flat names."), **fields)


Parameters = _parameters_model()


class AccelerometerDraws(Table):
    """[sensors.accelerometer] draws."""

    noise_std: Distribution | None = None
    """m/s^2 rms."""
    noise_density: Distribution | None = None
    """m/s^2/sqrt(Hz)."""


class GyroDraws(Table):
    """[sensors.gyro] draws."""

    noise_std: Distribution | None = None
    """rad/s rms."""
    noise_density: Distribution | None = None
    """rad/s/sqrt(Hz)."""


class TiltDraws(Table):
    """[sensors.tilt] draws."""

    resolution: Distribution | None = None
    """rad rms."""


class SensorDraws(Table):
    """[sensors.*]: sampled settings of sensors the base scenario fits."""

    accelerometer: AccelerometerDraws | None = None
    gyro: GyroDraws | None = None
    tilt: TiltDraws | None = None


class ActuatorDraws(Table):
    """[actuator]: sampled settings of the base scenario's [actuator] (its kind's keys: a
    torque drive's torque_limit and time_constant; a PWM driver's voltages, resistance,
    dead zone and bits). Each drawn value replaces the base scenario's (or, with
    ``scale = true``, multiplies it)."""

    torque_limit: Distribution | None = None
    """N m per wheel (kind = "torque"), > 0."""
    time_constant: Distribution | None = None
    """First-order lag of the torque, s (kind = "torque"), >= 0."""
    nominal_voltage: Distribution | None = None
    """V a full-scale command means (kind = "pwm"), > 0."""
    battery_voltage: Distribution | None = None
    """Battery open-circuit voltage, V (kind = "pwm"), > 0."""
    internal_resistance: Distribution | None = None
    """Battery internal resistance, ohm (kind = "pwm"), >= 0."""
    deadzone: Distribution | None = None
    """Voltage below which the motor does not turn, V (kind = "pwm"), >= 0."""
    pwm_bits: Distribution | None = None
    """PWM resolution, bits (kind = "pwm"): dist = "integers" or a constant, 1 to 32."""


class Timing(Table):
    """[timing]: computation delay."""

    delay_ticks: Distribution | None = None
    """Whole ticks: dist = "integers" or a constant."""


class InitialDraws(Table):
    """[initial]: state name -> distribution (replaces the base scenario's value)."""

    x: Distribution | None = None
    v: Distribution | None = None
    psi: Distribution | None = None
    psi_dot: Distribution | None = None
    phi: Distribution | None = None
    phi_dot: Distribution | None = None


def _check_sweep_disturbance(value: Any) -> Any:
    """A [[disturbance]] of the sweep: a scenario's, whose force or impulse may be a
    distribution (checked when the sweep is resolved)."""
    if not isinstance(value, dict):
        raise fail(f"expected a table; got {given(value)}")
    return value


SweepDisturbance = Annotated[dict, PlainValidator(_check_sweep_disturbance),
                             WithJsonSchema({"type": "object", "description":
                                             "A scenario [[disturbance]] table whose force or "
                                             "impulse may be a distribution."})]


class GridAxis(Table):
    """A grid axis: ``{low, high, points}`` (evenly spaced) or ``{values = [...]}``."""

    low: Any = None
    """First value (key's unit; angles may be "30deg")."""
    high: Any = None
    """Last value."""
    points: count() | None = None  # type: ignore[valid-type]
    """Number of values, >= 1."""
    values: list[Any] | None = None
    """The values themselves (instead of low, high, points)."""

    @model_validator(mode="after")
    def _form(self) -> GridAxis:
        spaced = [k for k in ("low", "high", "points") if getattr(self, k) is not None]
        if self.values is not None:
            if spaced:
                raise ValueError(f"give values or low, high, points; got values with "
                                 f"{', '.join(spaced)}")
            if not self.values:
                raise ValueError("values: expected a non-empty list")
        elif len(spaced) != 3:
            missing = [k for k in ("low", "high", "points") if getattr(self, k) is None]
            raise ValueError(f"give low, high and points (or values); missing "
                             f"{', '.join(missing)}")
        return self


def _grid_table(section: str) -> type[Table]:
    from pydantic import create_model

    keys = [full.split(".")[1] for full in VARIABLE_KEYS if full.startswith(section + ".")]
    fields = {k: (GridAxis | None, Field(default=None, description=f"Grid over the plant's "
                                                                   f"{section} {k}."))
              for k in keys}
    return create_model(f"Grid{section.title()}", __base__=Table,
                        __doc__=f"[grid.{section}]: grid axes over robot-file keys.", **fields)


def _grid_model() -> type[Table]:
    from pydantic import create_model

    fields: dict[str, Any] = {section: (_grid_table(section) | None, None)
                              for section in ("robot", "body", "wheel", "motor", "friction",
                                              "ground")}
    fields["initial"] = (_initial_grid() | None, None)
    return create_model("Grid", __base__=Table, __doc__=(
        "[grid]: one or two keys stepped over a grid (beside any random draws): robot-file "
        "keys ([grid.body] com_height = {low, high, points}) or initial states "
        "([grid.initial] phi). Run i takes grid point i mod (number of points)."), **fields)


def _initial_grid() -> type[Table]:
    from pydantic import create_model

    return create_model("GridInitial", __base__=Table,
                        __doc__="[grid.initial]: grid axes over initial states.",
                        **{k: (GridAxis | None, None) for k in ("x", "v", "psi", "psi_dot",
                                                                 "phi", "phi_dot")})


Grid = _grid_model()


class RoaAxis(Table):
    """A region-of-attraction axis."""

    low: Any
    """First value (angle or rate; "30deg", "3rad/s")."""
    high: Any
    """Last value."""
    points: count()  # type: ignore[valid-type]
    """Number of values."""


class Roa(Table):
    """[roa]: region of attraction over (phi_0, phi_dot_0)."""

    phi: RoaAxis
    phi_dot: RoaAxis
    plants: one_of("nominal", "sampled") = "nominal"  # type: ignore[valid-type]
    """nominal: the base scenario as it is; sampled: sample j uses run j's draws."""
    samples: count() = 1  # type: ignore[valid-type]
    """Runs per grid point."""
    duration: number("s", gt=0) | None = None  # type: ignore[valid-type]
    """s (default the sweep's)."""


class SweepFile(Table):
    """A sweep file."""

    sweep: SweepTable
    controller: list[SweepController] = Field(min_length=1)  # type: ignore[valid-type]
    """[[controller]]: one or more controllers, each run on every plant."""
    parameters: Parameters | None = None  # type: ignore[valid-type]
    sensors: SensorDraws | None = None
    actuator: ActuatorDraws | None = None
    timing: Timing | None = None
    initial: InitialDraws | None = None
    disturbance: list[SweepDisturbance] = Field(default_factory=list)
    """[[disturbance]]: forces added to or replacing the base scenario's ([sweep]
    disturbances)."""
    grid: Grid | None = None  # type: ignore[valid-type]
    roa: Roa | None = None

    @model_validator(mode="after")
    def _disturbance_mode(self) -> SweepFile:
        if self.disturbance and self.sweep.disturbances is None:
            raise ValueError('[sweep] disturbances: required with [[disturbance]]: "add" (to '
                             'the base scenario\'s) or "replace" (them)')
        return self


# the scenario's disturbance union is re-validated per table by the resolver
_ = (Disturbance, Literal)
