"""The options of every controller and estimator kind, declared once.

``[controller.options]`` and ``[estimator.options]`` depend on the table's ``kind``: each kind
has its own options table here (a pydantic model: unknown keys refused, values type- and
bound-checked and converted as in the rest of the file, angles as ``"30deg"``), and
:func:`controller_union` / :data:`Estimator` make the ``[controller]`` and ``[estimator]``
tables tagged unions on ``kind``, so a file's options are checked when it is loaded, before
any design, with the file and key named (``[controller.options] q.phi``), and the JSON Schema
completes them per kind. What the options mean: :data:`twipkit.config.scenario.KINDS_REFERENCE`.

What needs the robot or a design (an LQR without a stabilising solution, a pole the rate
cannot represent) is checked by the design (:mod:`twipkit.control.factory`), still before the
run. The factory accepts Python values too (numpy arrays, complex poles), so it keeps its own
checks of what a Python caller may pass.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, PlainValidator, WithJsonSchema, create_model, model_validator

from twipkit.config.base import Table
from twipkit.config.fields import angle, fail, finite, given, number, one_of
from twipkit.names import ADAPTIVE_PD_SETS, INPUT_NAMES, STATE_NAMES

__all__ = ["CONTROLLER_OPTION_MODELS", "ESTIMATOR_OPTION_MODELS", "controller_union",
           "estimator_union", "option_keys"]

_REF_SCALING = one_of("eq21", "steady-state")
_METHOD = one_of("jacobian", "sector")
_S = number("s", gt=0)


# --------------------------------------------------------------------------- value types
def _pole(value: Any) -> Any:
    """A pole as written (a number, "a+bj" or [re, im]), finite; returned as given so the
    scenario stays TOML and JSON (the factory turns it into a complex number)."""
    what = 'a pole: a number, a string like "-0.4+0.55j" or [re, im]'
    if isinstance(value, str):
        try:
            z = complex(value.strip().replace("i", "j"))
        except ValueError:
            raise fail(f"expected {what}; got {given(value)}") from None
        if not (math.isfinite(z.real) and math.isfinite(z.imag)):
            raise fail(f"expected a finite pole; got {given(value)}")
        return value
    if isinstance(value, list):
        if len(value) != 2:
            raise fail(f"expected {what}; got {given(value)}")
        return [finite(v, "a finite [re, im] pair") for v in value]
    return finite(value, what)


_POLE_SCHEMA = {"anyOf": [{"type": "number"}, {"type": "string"},
                          {"type": "array", "items": {"type": "number"}, "minItems": 2,
                           "maxItems": 2}]}


def _poles(count: int) -> Any:
    def check(value: Any) -> list[Any]:
        if not isinstance(value, list) or len(value) != count:
            raise fail(f"expected a list of {count} poles (numbers, \"a+bj\" strings or "
                       f"[re, im]); got {given(value)}")
        out = []
        for i, item in enumerate(value):
            try:
                out.append(_pole(item))
            except Exception as exc:
                raise fail(f"pole {i + 1}: {_text(exc)}") from None
        return out

    return Annotated[list, PlainValidator(check), WithJsonSchema(
        {"type": "array", "items": _POLE_SCHEMA, "minItems": count, "maxItems": count,
         "x-type": f'list of {count} poles (numbers, "a+bj" strings or [re, im])'})]


def _text(exc: Exception) -> str:
    ctx = getattr(exc, "context", None) or {}
    return str(ctx.get("message", exc))


def _names_table(names: tuple[str, ...], *, what: str, unit: str, ge: float = 0.0,
                 non_empty: bool = False, any_identifier: bool = False) -> Any:
    """A table of numbers >= ``ge`` keyed by name (LQR weights, variances)."""
    def check(value: Any) -> dict[str, float]:
        if not isinstance(value, dict):
            raise fail(f"expected a table of {what} by name, like {{{names[0]} = 1.0}}; got "
                       f"{given(value)}")
        if non_empty and not value:
            raise fail(f"expected at least one of the {what}; got an empty table")
        out = {}
        for key, item in value.items():
            if not any_identifier and key not in names:
                raise fail(f"{key}: unknown name; expected {', '.join(names)}")
            expected = f"a number >= {ge:g}{f' ({unit})' if unit else ''}"
            if (isinstance(item, bool) or not isinstance(item, (int, float))
                    or not math.isfinite(item) or not item >= ge):
                raise fail(f"{key}: expected {expected}; got {given(item)}")
            out[key] = float(item)
        return out

    schema: dict[str, Any] = {"type": "object",
                              "additionalProperties": {"type": "number", "minimum": ge}}
    if not any_identifier:
        schema = {"type": "object", "additionalProperties": False,
                  "properties": {n: {"type": "number", "minimum": ge} for n in names}}
    if non_empty:
        schema["minProperties"] = 1
    if unit:
        schema["x-unit"] = unit
    return Annotated[dict, PlainValidator(check), WithJsonSchema(schema)]


def _state_list(*, non_empty: bool) -> Any:
    def check(value: Any) -> list[str]:
        if not isinstance(value, list) or (non_empty and not value):
            raise fail(f"expected a {'non-empty ' if non_empty else ''}list of state names "
                       f"({', '.join(STATE_NAMES)}); got {given(value)}")
        for item in value:
            if item not in STATE_NAMES:
                raise fail(f"expected state names ({', '.join(STATE_NAMES)}); got "
                           f"{given(item)}")
        if len(set(value)) != len(value):
            raise fail(f"expected each state once; got {given(value)}")
        return list(value)

    return Annotated[list, PlainValidator(check), WithJsonSchema(
        {"type": "array", "items": {"enum": list(STATE_NAMES)}, "uniqueItems": True,
         **({"minItems": 1} if non_empty else {})})]


def _gain_matrix(value: Any) -> list[list[float]]:
    """A (2, 6) gain: two rows (left, right) of six numbers."""
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(row, list) and len(row) == 6 for row in value)):
        raise fail(f"expected two rows (left, right) of six numbers ({', '.join(STATE_NAMES)});"
                   f" got {given(value)}")
    return [[finite(v) for v in row] for row in value]


_GAIN = Annotated[list, PlainValidator(_gain_matrix), WithJsonSchema(
    {"type": "array", "minItems": 2, "maxItems": 2,
     "items": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6},
     "x-type": "2 rows (left, right) of 6 numbers"})]

_Q_NAMES = (*STATE_NAMES, *(f"integral_{s}" for s in STATE_NAMES))


def _input_weight(value: Any) -> Any:
    """r: one number > 0 for both wheels, or a table by input name."""
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            if key not in INPUT_NAMES:
                raise fail(f"{key}: unknown input; expected {', '.join(INPUT_NAMES)}")
            try:
                w = finite(item, "a number > 0")
            except Exception as exc:
                raise fail(f"{key}: {_text(exc)}") from None
            if not w > 0:
                raise fail(f"{key}: expected a number > 0; got {given(item)}")
            out[key] = w
        return out
    w = finite(value, "a number > 0, or a table {left, right} of them")
    if not w > 0:
        raise fail(f"expected a number > 0, or a table {{left, right}} of them; got "
                   f"{given(value)}")
    return w


_R = Annotated[Any, PlainValidator(_input_weight), WithJsonSchema(
    {"anyOf": [{"type": "number", "exclusiveMinimum": 0},
               {"type": "object", "additionalProperties": False,
                "properties": {n: {"type": "number", "exclusiveMinimum": 0}
                               for n in INPUT_NAMES}}]})]


class StatePoint(Table):
    """A state by name (others 0): the operating point a design linearises at."""

    x: number("m") | None = None  # type: ignore[valid-type]
    """Distance travelled, m."""
    v: number("m/s") | None = None  # type: ignore[valid-type]
    """Forward speed, m/s."""
    psi: angle() | None = None  # type: ignore[valid-type]
    """Yaw, rad."""
    psi_dot: angle(rate=True) | None = None  # type: ignore[valid-type]
    """Yaw rate, rad/s."""
    phi: angle(gt=-math.pi / 2, lt=math.pi / 2) | None = None  # type: ignore[valid-type]
    """Tilt, rad (the body above the axle: within +/-90 deg)."""
    phi_dot: angle(rate=True) | None = None  # type: ignore[valid-type]
    """Tilt rate, rad/s."""


class _Linearised(Table):
    method: _METHOD | None = None  # type: ignore[valid-type]
    """The model designed on: "jacobian" (default) or "sector" (Muhammad et al. 2013)."""
    at: StatePoint | None = None
    """The operating point (sector: phi, phi_dot, v, psi_dot only)."""
    reference_scaling: _REF_SCALING | None = None  # type: ignore[valid-type]
    """How the reference gain N is computed: "eq21" (default) or "steady-state"."""

    @model_validator(mode="after")
    def _sector_point(self) -> Any:
        if self.method == "sector" and self.at is not None:
            extra = [k for k in ("x", "psi") if getattr(self.at, k) is not None]
            if extra:
                raise ValueError(f"at: a sector model is scheduled on phi, phi_dot, v and "
                                 f"psi_dot; got {', '.join(extra)}")
        return self


class PolePlacementOptions(_Linearised):
    """[controller.options] of kind = "pole-placement"."""

    poles: _poles(6) | None = None  # type: ignore[valid-type]
    """Six closed-loop poles, 1/s (or give overshoot and settling)."""
    overshoot: number("%", gt=0, lt=100) | None = None  # type: ignore[valid-type]
    """Step overshoot, %: with settling, the poles of Muhammad et al. 2013, eq. 24-26."""
    settling: _S | None = None  # type: ignore[valid-type]
    """Settling time, s."""
    structure: one_of("decoupled", "mimo") | None = None  # type: ignore[valid-type]
    """"decoupled" (drive and yaw apart, default) or "mimo"."""

    @model_validator(mode="after")
    def _poles_or_spec(self) -> Any:
        spec = [k for k in ("overshoot", "settling") if getattr(self, k) is not None]
        if self.poles is not None and spec:
            raise ValueError(f"give poles, or overshoot and settling; got poles with "
                             f"{' and '.join(spec)}")
        if self.poles is None and len(spec) != 2:
            missing = [k for k in ("overshoot", "settling") if getattr(self, k) is None]
            raise ValueError("give poles (six), or overshoot (%) and settling (s); missing "
                             + (" and ".join(missing) if spec else "poles"))
        return self


class LqrOptions(_Linearised):
    """[controller.options] of kind = "lqr"."""

    q: _names_table(_Q_NAMES, what="state weights", unit="", non_empty=True)  # type: ignore[valid-type]
    """State weights by name, >= 0 (``integral_<state>`` for an integral state)."""
    r: _R | None = None  # type: ignore[valid-type]
    """Input weight, > 0: one number, or {left, right} (default 1)."""
    discrete: bool | None = None
    """Design on the zero-order-hold model at the controller rate (default false)."""
    integral: _state_list(non_empty=False) | None = None  # type: ignore[valid-type]
    """States given integral action."""

    @model_validator(mode="after")
    def _integral_weights(self) -> Any:
        states = set(self.integral or ())
        for key in self.q:
            if key.startswith("integral_") and key.removeprefix("integral_") not in states:
                raise ValueError(f"q: {key} weights an integral state; add "
                                 f"{key.removeprefix('integral_')!r} to integral")
        return self


class StateFeedbackOptions(_Linearised):
    """[controller.options] of kind = "state-feedback"."""

    K: _GAIN  # type: ignore[valid-type]
    """The (2, 6) gain: rows left, right; columns x, v, psi, psi_dot, phi, phi_dot."""
    N: _GAIN | None = None  # type: ignore[valid-type]
    """The (2, 6) reference gain (default from K by reference_scaling)."""

    @model_validator(mode="after")
    def _n_or_scaling(self) -> Any:
        if self.N is not None and self.reference_scaling is not None:
            raise ValueError(f"give N or reference_scaling (how N is computed), not both; got "
                             f"reference_scaling = {given(self.reference_scaling)} with N")
        return self


class ScheduledOptions(Table):
    """[controller.options] of kind = "scheduled"."""

    interpolation: one_of("nearest", "linear") | None = None  # type: ignore[valid-type]
    """Between the scheduled gains: "nearest" (default) or "linear"."""
    mirror: one_of("full", "point", "none") | None = None  # type: ignore[valid-type]
    """How negative tilts use the table: "full" (default), "point" or "none"."""


class ConventionalOptions(Table):
    """[controller.options] of kind = "conventional": none."""


def _qparam_q(value: Any) -> Any:
    if value in ("scalar", "optimized") and isinstance(value, str):
        return value
    if isinstance(value, str):
        raise fail(f'expected "scalar", "optimized" or a number; got {given(value)}')
    return finite(value, '"scalar", "optimized" or a finite number')


class QparamOptions(Table):
    """[controller.options] of kind = "qparam"."""

    outputs: _state_list(non_empty=True) | None = None  # type: ignore[valid-type]
    """Measured outputs (default ["x"])."""
    q: Annotated[Any, PlainValidator(_qparam_q), WithJsonSchema(
        {"anyOf": [{"enum": ["scalar", "optimized"]}, {"type": "number"}]})] = None
    """The Youla parameter: "scalar" (default), a number, or "optimized"."""
    overshoot: number("%", gt=0, lt=100) | None = None  # type: ignore[valid-type]
    """Drive-pole overshoot, % (default the Q-parameterisation paper's 10 %)."""
    settling: _S | None = None  # type: ignore[valid-type]
    """Drive-pole settling time, s (default 0.1 s)."""
    observer_poles: _poles(4) | None = None  # type: ignore[valid-type]
    """Four observer poles."""
    h21_limit: number("N m per m", gt=0) | None = None  # type: ignore[valid-type]
    """Bound on the disturbance-to-input gain (q = "optimized")."""

    @model_validator(mode="after")
    def _rules(self) -> Any:
        spec = [k for k in ("overshoot", "settling") if getattr(self, k) is not None]
        if len(spec) == 1:
            other = "settling" if spec[0] == "overshoot" else "overshoot"
            raise ValueError(f"give overshoot and settling together; got {spec[0]} without "
                             f"{other}")
        if self.q == "optimized" and self.h21_limit is None:
            raise ValueError('q = "optimized" needs h21_limit (N m per m)')
        return self


def _pid_gains(value: Any) -> Any:
    if isinstance(value, str):
        if value not in ADAPTIVE_PD_SETS:
            raise fail(f"expected a gain set of the Arduino adaptive-PD robot "
                       f"({', '.join(ADAPTIVE_PD_SETS)}) or a table {{kp, ki, kd}}; got "
                       f"{given(value)}")
        return value
    if not isinstance(value, dict):
        raise fail(f"expected a gain set name ({', '.join(ADAPTIVE_PD_SETS)}) or a table "
                   f"{{kp, ki, kd}}; got {given(value)}")
    out = {}
    for key, item in value.items():
        if key not in ("kp", "ki", "kd"):
            raise fail(f"{key}: unknown gain; expected kp, ki, kd")
        try:
            out[key] = finite(item)
        except Exception as exc:
            raise fail(f"{key}: {_text(exc)}") from None
    return out


class SpeedLoop(Table):
    """The outer speed loop: phi_ref from the speed error (PI, clipped)."""

    kp: number("rad per m/s")  # type: ignore[valid-type]
    """Proportional gain."""
    error_limit: number("m/s", gt=0)  # type: ignore[valid-type]
    """Speed error clip, m/s."""
    ki: number("rad per m") | None = None  # type: ignore[valid-type]
    """Integral gain (default 0)."""
    tilt_limit: angle(gt=0) | None = None  # type: ignore[valid-type]
    """Clip of the tilt reference it makes, rad (default none)."""


class YawLoop(Table):
    """The yaw loop: a differential command from the heading error (PD)."""

    kp: number()  # type: ignore[valid-type]
    """Proportional gain."""
    kd: number() | None = None  # type: ignore[valid-type]
    """Derivative gain (default 0)."""


class PidOptions(Table):
    """[controller.options] of kind = "pid"."""

    gains: Annotated[Any, PlainValidator(_pid_gains), WithJsonSchema(
        {"anyOf": [{"enum": list(ADAPTIVE_PD_SETS)},
                   {"type": "object", "additionalProperties": False,
                    "properties": {k: {"type": "number"} for k in ("kp", "ki", "kd")}}]})
    ] = None
    """A gain set of the Arduino adaptive-PD robot (PWM units) or {kp, ki, kd} (default
    "P")."""
    units: one_of("pwm", "si") | None = None  # type: ignore[valid-type]
    """"pwm" (default for a named set) or "si"."""
    battery_voltage: number("V", gt=0) | None = None  # type: ignore[valid-type]
    """PWM units: the battery voltage, V (default the motor's voltage limit)."""
    output_limit: number(gt=0) | None = None  # type: ignore[valid-type]
    """SI units: the command limit in the robot's input unit."""
    speed_loop: SpeedLoop | None = None
    yaw_loop: YawLoop | None = None
    derivative: one_of("difference", "rate") | None = None  # type: ignore[valid-type]
    """The D term from the tilt difference (default) or the measured rate."""
    indexing: one_of("paper", "immediate") | None = None  # type: ignore[valid-type]
    """"paper" (default) or "immediate"."""
    loop_period: _S | None = None  # type: ignore[valid-type]
    """A named set's kd read per loop of this period, s (not per second)."""
    signal: one_of("error", "reference") | None = None  # type: ignore[valid-type]
    """What switches the two-level gains: the tilt "error" (default) or the "reference"."""
    anti_windup: one_of("conditional", "none") | None = None  # type: ignore[valid-type]
    """The integrators' anti-windup: "conditional" (default: an integrator holds while its
    output saturates and the error would drive it further) or "none"."""

    @model_validator(mode="after")
    def _units(self) -> Any:
        units = self.units or ("pwm" if self.gains is None or isinstance(self.gains, str)
                               else "si")
        if units == "pwm" and self.output_limit is not None:
            raise ValueError('output_limit applies to units = "si"; PWM commands are limited '
                             "by the PWM range")
        if units == "si" and self.battery_voltage is not None:
            raise ValueError('battery_voltage applies to units = "pwm"')
        named = [k for k in ("loop_period", "signal") if getattr(self, k) is not None]
        if named and isinstance(self.gains, dict):
            raise ValueError(f"{named[0]} applies to a named gain set of the Arduino "
                             "adaptive-PD robot; gains is a table")
        return self


CONTROLLER_OPTION_MODELS: dict[str, type[Table]] = {
    "pole-placement": PolePlacementOptions, "lqr": LqrOptions,
    "state-feedback": StateFeedbackOptions, "scheduled": ScheduledOptions,
    "conventional": ConventionalOptions, "qparam": QparamOptions, "pid": PidOptions}
"""The options table of each controller kind."""


# --------------------------------------------------------------------------- estimators
_TILT_SOURCE = one_of("accelerometer", "tilt")
_M = number("m", gt=0)


class _Odometry(Table):
    tilt_source: _TILT_SOURCE | None = None  # type: ignore[valid-type]
    """Where the tilt comes from: the "accelerometer" (default) or an inclinometer "tilt"."""
    encoders: bool | None = None
    """Read the wheel encoders for x, v, psi (default true)."""
    rate_tau: number("s", ge=0) | None = None  # type: ignore[valid-type]
    """Low-pass time constant of the encoder rates, s (0: none)."""
    wheel_radius: _M | None = None  # type: ignore[valid-type]
    """Wheel radius, m: only for a published linear model."""
    half_track: _M | None = None  # type: ignore[valid-type]
    """Half the wheel track, m: only for a published linear model."""

    @model_validator(mode="after")
    def _geometry_together(self) -> Any:
        if (self.wheel_radius is None) != (self.half_track is None):
            have, lack = (("wheel_radius", "half_track") if self.half_track is None
                          else ("half_track", "wheel_radius"))
            raise ValueError(f"give wheel_radius and half_track (m) together; got {have} "
                             f"without {lack}")
        return self


_YAW_RATE = one_of("encoders", "gyro")


class ComplementaryOptions(_Odometry):
    """[estimator.options] of kind = "complementary"."""

    a: number(gt=0, lt=1) | None = None  # type: ignore[valid-type]
    """Filter coefficient in (0, 1) (default 0.80, the Arduino adaptive-PD robot's)."""
    tau: _S | None = None  # type: ignore[valid-type]
    """Or the filter's time constant, s."""
    yaw_rate: _YAW_RATE | None = None  # type: ignore[valid-type]
    """Yaw rate from the "encoders" (default) or the "gyro"."""

    @model_validator(mode="after")
    def _a_or_tau(self) -> Any:
        if self.a is not None and self.tau is not None:
            raise ValueError("give a (coefficient) or tau (time constant, s), not both")
        return self


class KalmanOptions(_Odometry):
    """[estimator.options] of kind = "kalman" (noise variances are physics: required)."""

    gyro_variance: number("(rad/s)^2", ge=0)  # type: ignore[valid-type]
    """Gyro rate noise variance per sample, (rad/s)^2."""
    bias_walk: number("(rad/s)^2/s", gt=0)  # type: ignore[valid-type]
    """Gyro bias random-walk intensity, (rad/s)^2/s."""
    angle_variance: number("rad^2", gt=0)  # type: ignore[valid-type]
    """Tilt measurement noise variance, rad^2."""


class DirectOptions(_Odometry):
    """[estimator.options] of kind = "direct": phi and phi_dot as read."""

    yaw_rate: _YAW_RATE | None = None  # type: ignore[valid-type]
    """Yaw rate from the "encoders" (default) or the "gyro"."""


class ObserverOptions(Table):
    """[estimator.options] of kind = "observer": a Kalman observer on the linear model."""

    process: _names_table(STATE_NAMES, what="process noise variances", unit="")  # type: ignore[valid-type]
    """Process noise variance by state name, >= 0."""
    measurement: _names_table(("accel_forward",), what="measurement noise variances", unit="",  # type: ignore[valid-type]
                              any_identifier=True)
    """Measurement noise variance by reading name (accel_forward, gyro_pitch, tilt, ...),
    >= 0."""
    wheel_radius: _M | None = None  # type: ignore[valid-type]
    """Wheel radius, m: only for a published linear model."""
    half_track: _M | None = None  # type: ignore[valid-type]
    """Half the wheel track, m: only for a published linear model."""


class NoOptions(Table):
    """[estimator.options] of kind = "none": none."""


ESTIMATOR_OPTION_MODELS: dict[str, type[Table]] = {
    "none": NoOptions, "complementary": ComplementaryOptions, "kalman": KalmanOptions,
    "direct": DirectOptions, "observer": ObserverOptions}
"""The options table of each estimator kind."""


for _kind, _model in CONTROLLER_OPTION_MODELS.items():
    _model.__twip_key_label__ = f"option of controller kind {_kind!r}"  # messages: unknown keys
for _kind, _model in ESTIMATOR_OPTION_MODELS.items():
    _model.__twip_key_label__ = f"option of estimator kind {_kind!r}"


def option_keys(models: dict[str, type[Table]]) -> dict[str, tuple[str, ...]]:
    """The option keys of each kind (for listings)."""
    return {kind: tuple(model.model_fields) for kind, model in models.items()}


# --------------------------------------------------------------------------- the unions
def _title(kind: str) -> str:
    return "".join(part.title() for part in kind.split("-"))


KIND_TEXT: dict[str, str] = {
    "pole-placement": "state feedback by pole placement (Muhammad et al. 2013)",
    "lqr": "state feedback by a linear-quadratic regulator",
    "state-feedback": "state feedback with a given gain K",
    "scheduled": "state feedback scheduled over the tilt (Muhammad et al. 2013)",
    "conventional": "the single-point controller of Muhammad et al. 2013, model 1",
    "qparam": "the Q-parameterisation paper's (2016) controller",
    "pid": "a PID balance loop with optional speed and yaw loops (the Arduino adaptive-PD "
           "robot)",
    "none": "none: the controller sees the true state",
    "complementary": "a complementary filter of accelerometer (or inclinometer) and gyro, "
                     "with wheel odometry",
    "kalman": "a tilt and gyro-bias Kalman filter, with wheel odometry",
    "direct": "phi and phi_dot as read (Lee, Kim and Kwak (KAIST)), with wheel odometry",
    "observer": "a Kalman observer on the linear model",
}
"""What each controller and estimator kind is (the reference's table headings)."""


def _union(base: type[Table], models: dict[str, type[Table]], suffix: str, table: str
           ) -> Any:
    variants = []
    what = "controller" if table == "[controller]" else "estimator"
    for kind, options in models.items():
        variant = create_model(
            f"{_title(kind)}{suffix}", __base__=base,
            __doc__=f"{table} kind = \"{kind}\": {KIND_TEXT[kind]}.",
            kind=(Literal[kind], Field(description=f"The {what} kind.")),
            # the default ({}) is validated, so a kind with a required option reports it
            # at [controller.options] KEY when the table is missing
            options=(options, Field(default_factory=dict, validate_default=True, description=(
                f"[{table.strip('[]')}.options]: the {kind} options."))))
        variants.append(variant)
    return Annotated[_Union(variants), Field(discriminator="kind")]


def _Union(variants: list[type]) -> Any:
    from typing import Union

    return Union[tuple(variants)]  # noqa: UP007 - built from a list


def controller_union(base: type[Table], suffix: str = "Controller") -> Any:
    """``[controller]`` (or a sweep's ``[[controller]]``) as a union tagged by ``kind``: the
    ``base`` table's keys (``rate_hz``, ...) plus ``kind`` and that kind's options."""
    return _union(base, CONTROLLER_OPTION_MODELS, suffix, "[controller]")


def estimator_union(base: type[Table]) -> Any:
    """``[estimator]`` as a union tagged by ``kind``, with that kind's options."""
    return _union(base, ESTIMATOR_OPTION_MODELS, "Estimator", "[estimator]")
