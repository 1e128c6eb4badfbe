"""The scenario file: everything one simulation needs, declared once.

Tables: [scenario], [robot], [controller] required; [estimator], [sensors.*],
[actuator], [initial], [reference] or [course], [[disturbance]], [variation] optional.
Angles are numbers in rad or strings such as ``"30deg"``; angular rates rad/s or
``"5deg/s"``. Unknown keys are refused.
Cross-references that need the robot (encoder geometry, the actuator against the robot's
input) are checked by :func:`twipkit.sim.scenario.scenario_from_dict` when the file is
loaded, before any work.

[variation] makes the simulated plant differ from the design robot (the one the controller
is designed for), one value for every robot or one per robot of a batch. It can set any
robot-file key that the plant's parameter vector holds (:data:`VARIABLE_KEYS`:
``[variation.body] com_height = [0.20, 0.25]``), and the legacy factors ``mass_scale``,
``inertia_scale`` and ``slope``. What follows a change (:data:`FOLLOW_RULES`):

* ``body.mass``: the three body inertias scale with it (the same body, denser), unless the
  table sets an inertia itself or gives ``inertia_scale``;
* ``wheel.mass``: both wheel inertias scale with it; ``wheel.radius``: they scale with its
  square (a disc of the same mass), unless the table sets them;
* ``mass_scale`` multiplies the body mass only, ``inertia_scale`` the three body inertias
  (Muhammad et al. 2013 double both);
* everything else (``body.com_height``, ``motor.resistance``, friction, ...) changes that
  key alone: the inertias about the centre of mass stay as they are.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    Field,
    PlainValidator,
    WithJsonSchema,
    create_model,
    model_validator,
)

from twipkit.config.base import Table
from twipkit.config.fields import (
    NonEmptyStr,
    angle,
    count,
    fail,
    given,
    integer,
    number,
    one_of,
    seeds,
)
from twipkit.config.options import (
    CONTROLLER_OPTION_MODELS,
    ESTIMATOR_OPTION_MODELS,
    controller_union,
    estimator_union,
    option_keys,
)
from twipkit.config.robot import Body, Friction, Ground, Motor, RobotInfo, Wheel

__all__ = ["CONTROLLER_KINDS", "CONTROLLER_OPTIONS", "ESTIMATOR_KINDS", "ESTIMATOR_OPTIONS",
           "FOLLOW_RULES", "VARIABLE_KEYS", "ScenarioFile"]

CONTROLLER_KINDS = tuple(CONTROLLER_OPTION_MODELS)
ESTIMATOR_KINDS = tuple(ESTIMATOR_OPTION_MODELS)

CONTROLLER_OPTIONS: dict[str, tuple[str, ...]] = option_keys(CONTROLLER_OPTION_MODELS)
"""Option keys of each controller kind ([controller.options]; the tables themselves, with
their types and bounds: twipkit.config.options)."""

ESTIMATOR_OPTIONS: dict[str, tuple[str, ...]] = option_keys(ESTIMATOR_OPTION_MODELS)
"""Option keys of each estimator kind ([estimator.options])."""

KINDS_REFERENCE = """\
Controller kinds and their options (all optional unless marked)::

    pole-placement  method = "jacobian" | "sector"    model to design on (default jacobian)
                    at = {state: value}               operating point (sector: phi, phi_dot)
                    poles = [six poles]               complex numbers, "a+bj" strings or [re, im]
                    overshoot = %, settling = s       instead of poles: Muhammad et al. 2013,
                                                      eq. 24-26
                    structure = "decoupled" | "mimo"
                    reference_scaling = "eq21" | "steady-state"
    lqr             q = {state: weight} (required), r = number or {input: weight}
                    discrete = bool (design on the ZOH model at the controller rate)
                    integral = [state, ...], at = {state: value}
    state-feedback  K = [[six], [six]] (required): a given gain, rows left, right, columns
                    x, v, psi, psi_dot, phi, phi_dot, input unit per state unit; u = -K x + N r
                    N = [[six], [six]]: reference gain (default: from K by
                    reference_scaling, as the designs above -- eq21 unless told)
                    reference_scaling = "eq21" | "steady-state" (without N)
                    method, at: the linearisation K acts on (closed-loop poles; its method
                    sets the form: deviation for jacobian, absolute for sector)
    scheduled       interpolation = "nearest" | "linear", mirror = "full" | "point" | "none"
    conventional    (the single-point controller of Muhammad et al. 2013, model 1)
    qparam          outputs = [state, ...], q = "scalar" | number | "optimized"
                    overshoot = %, settling = s (drive poles, the Q-parameterisation paper's
                    rule; default the paper's 10 %, 0.1 s), observer_poles = [four poles]
                    h21_limit = N m per m (for q = "optimized")
    pid             gains = "P" | "PD_7_20" | ... (the Arduino adaptive-PD robot's sets,
                    PWM units) or {kp, ki, kd}
                    units = "pwm" | "si" (default pwm for a named Arduino adaptive-PD set,
                    else si)
                    battery_voltage = V (pwm units; default the motor's voltage limit)
                    output_limit = command limit in the robot's input unit (si units)
                    speed_loop = {kp, ki, error_limit, tilt_limit}, yaw_loop = {kp, kd}
                    derivative = "difference" | "rate", indexing = "paper" | "immediate"
                    loop_period = s (an Arduino adaptive-PD set's kd read per loop,
                    not per second)
                    signal = "error" | "reference" (what switches the two-level gains)

Estimator kinds (:func:`build_estimator`) and their options::

    complementary   a | tau (default a = 0.80, the Arduino adaptive-PD robot's), tilt_source,
                    encoders, yaw_rate, rate_tau
    kalman          gyro_variance, bias_walk, angle_variance (required), tilt_source,
                    encoders, rate_tau
    direct          tilt_source, encoders, yaw_rate, rate_tau: phi and phi_dot as read
                    (Lee, Kim and Kwak (KAIST); twipkit.estimation.direct)
    observer        process, measurement (tables of variances by state / output name)

Every kind that reads wheel encoders also takes ``wheel_radius`` and ``half_track`` (m) for a
robot without physical parameters (a published linear model); a physical robot's own are
used, and giving them for one is an error.
"""
"""What each controller and estimator kind's options mean (twipkit.control.factory builds
them)."""

_HZ = number("Hz", gt=0)
_S = number("s", gt=0)


class ScenarioTable(Table):
    """[scenario]: what the run is."""

    name: NonEmptyStr
    """Short name, shown in results and plots."""
    duration: number("s", gt=0)  # type: ignore[valid-type]
    """Simulated time, s."""
    seed: integer()  # type: ignore[valid-type]
    """Root of every random stream (sensor noise), an integer >= 0."""
    description: str = ""
    """Free text."""
    substeps: count() | None = None  # type: ignore[valid-type]
    """RK4 integration substeps per controller tick (default: enough for a substep of at most
    1 ms)."""
    delay_ticks: integer("ticks") = 0  # type: ignore[valid-type]
    """Computation delay: a command computed at tick k is applied at tick k + delay_ticks."""
    fall_limit: angle(gt=0, le=math.pi) = math.radians(80.0)  # type: ignore[valid-type]
    """Tilt beyond which the robot counts as fallen and its run stops (default 80 deg)."""
    record_every: count("ticks") = 1  # type: ignore[valid-type]
    """Record every n-th tick."""
    noise_seed: seeds() | None = None  # type: ignore[valid-type]
    """Each robot's noise seed: an integer, or a list of one per robot of the [variation]
    batch (default: derived from seed)."""


class RobotRef(Table):
    """[robot]: the robot the controller is designed for."""

    preset: NonEmptyStr | None = None
    """A preset name (twip robots), or give file."""
    file: NonEmptyStr | None = None
    """A robot TOML file, relative to the scenario file."""
    mass_scale: number("factor", gt=0) | None = None  # type: ignore[valid-type]
    """Factor on the body mass of the design robot."""
    inertia_scale: number("factor", gt=0) | None = None  # type: ignore[valid-type]
    """Factor on the three body inertias of the design robot."""
    slope: angle(gt=-math.pi / 2, lt=math.pi / 2) | None = None  # type: ignore[valid-type]
    """Ground slope of the design robot, rad (uphill along world +X)."""

    @model_validator(mode="after")
    def _one_source(self) -> RobotRef:
        if (self.preset is None) == (self.file is None):
            got = [k for k in ("preset", "file") if getattr(self, k) is not None]
            raise ValueError("give exactly one of preset or file; got "
                             + (" and ".join(got) if got else "neither"))
        return self


class ControllerBase(Table):
    """[controller]: the control law and its rate (kind and options: one table per kind)."""

    rate_hz: _HZ  # type: ignore[valid-type]
    """Controller (and estimator) rate, Hz."""

    def config(self) -> dict[str, Any]:
        """``{"kind", "rate_hz", "options"}`` with the options as given (converted to SI)."""
        return {"kind": self.kind,  # type: ignore[attr-defined]
                **self.model_dump(exclude={"kind", "options"}),
                "options": self.options.model_dump(exclude_unset=True)}  # type: ignore[attr-defined]


class EstimatorBase(Table):
    """[estimator]: what turns the sensor readings into the state the controller uses
    (kind none: the controller sees the true state)."""

    def config(self) -> dict[str, Any]:
        """``{"kind", "options"}`` with the options as given."""
        return {"kind": self.kind,  # type: ignore[attr-defined]
                "options": self.options.model_dump(exclude_unset=True)}  # type: ignore[attr-defined]


ControllerTable = controller_union(ControllerBase)
"""[controller]: one table per kind, each with its own [controller.options]."""
EstimatorTable = estimator_union(EstimatorBase)
"""[estimator]: one table per kind, each with its own [estimator.options]."""
_NO_ESTIMATOR = get_args(get_args(EstimatorTable)[0])[0]   # the kind = "none" table


def _one_noise(table: Any) -> Any:
    if getattr(table, "noise_std", None) is not None and getattr(
            table, "noise_density", None) is not None:
        raise ValueError("give noise_std or noise_density, not both")
    return table


class Accelerometer(Table):
    """[sensors.accelerometer]: a two-axis accelerometer on the body."""

    mount_height: number("m", ge=0)  # type: ignore[valid-type]
    """Height above the axle, m."""
    rate_hz: _HZ | None = None  # type: ignore[valid-type]
    """Sample rate, Hz (default: every controller tick)."""
    readout: one_of("latest", "mean") = "latest"  # type: ignore[valid-type]
    """A sensor faster than the controller: the controller reads its "latest" sample
    (decimation, default) or the "mean" of its samples since the previous tick."""
    noise_std: number("m/s^2", ge=0, per_robot=True) | None = None  # type: ignore[valid-type]
    """White noise per sample, m/s^2 rms (or give noise_density)."""
    noise_density: number("m/s^2/sqrt(Hz)", ge=0, per_robot=True) | None = None  # type: ignore[valid-type]
    """White noise density, m/s^2/sqrt(Hz)."""
    bias: number("m/s^2", pair=True) = 0.0  # type: ignore[valid-type]
    """Constant bias, m/s^2: one value or [forward, up]."""
    range: number("m/s^2", gt=0) | None = None  # type: ignore[valid-type]
    """Full scale, m/s^2 (readings saturate)."""
    seed: seeds() | None = None  # type: ignore[valid-type]
    """This sensor's own noise stream (an int shared by a batch, or one per robot)."""

    _noise = model_validator(mode="after")(_one_noise)


class Gyro(Table):
    """[sensors.gyro]: a pitch and yaw rate gyro."""

    rate_hz: _HZ | None = None  # type: ignore[valid-type]
    """Sample rate, Hz (default: every controller tick)."""
    readout: one_of("latest", "mean") = "latest"  # type: ignore[valid-type]
    """A sensor faster than the controller: the controller reads its "latest" sample
    (decimation, default) or the "mean" of its samples since the previous tick."""
    noise_std: angle(ge=0, rate=True, per_robot=True) | None = None  # type: ignore[valid-type]
    """White noise per sample, rad/s rms (or give noise_density)."""
    noise_density: number("rad/s/sqrt(Hz)", ge=0, per_robot=True) | None = None  # type: ignore[valid-type]
    """White noise density, rad/s/sqrt(Hz)."""
    bias: angle(rate=True, pair=True) = 0.0  # type: ignore[valid-type]
    """Constant bias, rad/s: one value or [pitch, yaw]."""
    bias_random_walk: number("rad/s/sqrt(s)", ge=0) = 0.0  # type: ignore[valid-type]
    """Bias random walk, rad/s/sqrt(s)."""
    range: angle(gt=0, rate=True) | None = None  # type: ignore[valid-type]
    """Full scale, rad/s (readings saturate)."""
    bandwidth_hz: _HZ | None = None  # type: ignore[valid-type]
    """First-order bandwidth, Hz."""
    resolution: angle(ge=0, rate=True, per_robot=True) = 0.0  # type: ignore[valid-type]
    """Resolution as rms white noise per sample (added in quadrature), rad/s."""
    seed: seeds() | None = None  # type: ignore[valid-type]
    """This sensor's own noise stream (an int shared by a batch, or one per robot)."""

    _noise = model_validator(mode="after")(_one_noise)


class Tilt(Table):
    """[sensors.tilt]: an inclinometer reading the body's tilt."""

    resolution: angle(ge=0, per_robot=True)  # type: ignore[valid-type]
    """Resolution as rms white noise per sample, rad."""
    rate_hz: _HZ | None = None  # type: ignore[valid-type]
    """Sample rate, Hz (default: every controller tick)."""
    readout: one_of("latest", "mean") = "latest"  # type: ignore[valid-type]
    """A sensor faster than the controller: the controller reads its "latest" sample
    (decimation, default) or the "mean" of its samples since the previous tick."""
    bandwidth_hz: _HZ | None = None  # type: ignore[valid-type]
    """First-order bandwidth, Hz."""
    range: angle(gt=0) | None = None  # type: ignore[valid-type]
    """Linear range, rad (readings saturate)."""
    seed: seeds() | None = None  # type: ignore[valid-type]
    """This sensor's own noise stream (an int shared by a batch, or one per robot)."""


class Encoders(Table):
    """[sensors.encoders]: quadrature encoders on both wheels."""

    counts_per_rev: count("counts")  # type: ignore[valid-type]
    """Counts per wheel revolution (relative to the body), after the gearbox: a 12-count motor
    encoder behind a 30:1 gear head is 360."""
    rate_hz: _HZ | None = None  # type: ignore[valid-type]
    """Sample rate, Hz (default: every controller tick)."""
    readout: one_of("latest", "mean") = "latest"  # type: ignore[valid-type]
    """A sensor faster than the controller: the controller reads its "latest" sample
    (decimation, default) or the "mean" of its samples since the previous tick."""
    wheel_radius: number("m", gt=0) | None = None  # type: ignore[valid-type]
    """Wheel radius, m: only for a published linear model (a physical robot has its own)."""
    half_track: number("m", gt=0) | None = None  # type: ignore[valid-type]
    """Half the wheel track, m: only for a published linear model."""


class Sensors(Table):
    """[sensors.*]: the sensors fitted (none: the controller sees the true state)."""

    accelerometer: Accelerometer | None = None
    gyro: Gyro | None = None
    tilt: Tilt | None = None
    encoders: Encoders | None = None


class IdealActuator(Table):
    """[actuator] kind = "ideal": the command is applied as asked."""

    kind: Literal["ideal"]
    """The actuator kind."""


class TorqueActuator(Table):
    """[actuator] kind = "torque": a torque drive (robots without a motor model)."""

    kind: Literal["torque"]
    """The actuator kind."""
    torque_limit: number("N m", gt=0) | None = None  # type: ignore[valid-type]
    """Largest torque per wheel, N m (default: none)."""
    time_constant: number("s", ge=0) = 0.0  # type: ignore[valid-type]
    """First-order lag of the torque, s."""


class PwmActuator(Table):
    """[actuator] kind = "pwm": an H-bridge PWM driver (robots with a motor model)."""

    kind: Literal["pwm"]
    """The actuator kind."""
    nominal_voltage: number("V", gt=0)  # type: ignore[valid-type]
    """Voltage a full-scale command means, V."""
    battery_voltage: number("V", gt=0) | None = None  # type: ignore[valid-type]
    """Battery open-circuit voltage, V (default: nominal_voltage)."""
    internal_resistance: number("ohm", ge=0) = 0.0  # type: ignore[valid-type]
    """Battery internal resistance, ohm (the voltage sags under load)."""
    pwm_bits: integer("bits", ge=1, le=32) = 8  # type: ignore[valid-type]
    """PWM resolution, bits."""
    deadzone: number("V", ge=0) = 0.0  # type: ignore[valid-type]
    """Voltage below which the motor does not turn, V."""
    decay: one_of("brake", "coast") = "brake"  # type: ignore[valid-type]
    """What the bridge does between pulses: brake (motor shorted) or coast."""


Actuator = Annotated[IdealActuator | TorqueActuator | PwmActuator, Field(discriminator="kind")]


class Initial(Table):
    """[initial]: the initial state (others 0)."""

    x: number("m") = 0.0  # type: ignore[valid-type]
    """Distance travelled, m."""
    v: number("m/s") = 0.0  # type: ignore[valid-type]
    """Forward speed, m/s."""
    psi: angle() = 0.0  # type: ignore[valid-type]
    """Yaw, rad (positive turning left)."""
    psi_dot: angle(rate=True) = 0.0  # type: ignore[valid-type]
    """Yaw rate, rad/s."""
    phi: angle() = 0.0  # type: ignore[valid-type]
    """Tilt from vertical, rad (positive leaning forward)."""
    phi_dot: angle(rate=True) = 0.0  # type: ignore[valid-type]
    """Tilt rate, rad/s."""


class Reference(Initial):
    """[reference]: a constant reference by state name, plus ramps ``<state>_rate``
    (``x_rate = 5.0``: x_ref(t) = x + 5 t)."""

    x_rate: number("m/s") = 0.0  # type: ignore[valid-type]
    """Ramp of x, m/s."""
    v_rate: number("m/s^2") = 0.0  # type: ignore[valid-type]
    """Ramp of v, m/s^2."""
    psi_rate: angle(rate=True) = 0.0  # type: ignore[valid-type]
    """Ramp of psi, rad/s."""
    psi_dot_rate: number("rad/s^2") = 0.0  # type: ignore[valid-type]
    """Ramp of psi_dot, rad/s^2."""
    phi_rate: angle(rate=True) = 0.0  # type: ignore[valid-type]
    """Ramp of phi, rad/s."""
    phi_dot_rate: number("rad/s^2") = 0.0  # type: ignore[valid-type]
    """Ramp of phi_dot, rad/s^2."""


_ON = one_of("body", "left", "right", "wheels")


class _Disturbance(Table):
    start: number("s", ge=0)  # type: ignore[valid-type]
    """When it begins, s."""
    on: _ON = "body"  # type: ignore[valid-type]
    """Where the force acts: the body, the left or right wheel centre, or both wheels."""
    height: number("m") | None = None  # type: ignore[valid-type]
    """Height above the axle, m (on = "body" only; default the centre of mass)."""

    @model_validator(mode="after")
    def _height_on_body(self) -> Any:
        if self.height is not None and self.on != "body":
            raise ValueError(f'height applies to on = "body" only; got on = {given(self.on)}')
        return self


class StepDisturbance(_Disturbance):
    """[[disturbance]] kind = "step": a force switched on at start and held."""

    kind: Literal["step"]
    """The disturbance kind."""
    force: number("N", per_robot=True)  # type: ignore[valid-type]
    """Horizontal force along the heading, N (one, or one per robot)."""


class PulseDisturbance(_Disturbance):
    """[[disturbance]] kind = "pulse": a rectangular force pulse."""

    kind: Literal["pulse"]
    """The disturbance kind."""
    force: number("N", per_robot=True)  # type: ignore[valid-type]
    """Horizontal force along the heading, N (one, or one per robot)."""
    duration: _S  # type: ignore[valid-type]
    """Pulse length, s."""


class ImpulseDisturbance(_Disturbance):
    """[[disturbance]] kind = "impulse": an impulse delivered as a short pulse."""

    kind: Literal["impulse"]
    """The disturbance kind."""
    impulse: number("N s", per_robot=True)  # type: ignore[valid-type]
    """Impulse, N s (one, or one per robot)."""
    duration: _S  # type: ignore[valid-type]
    """Length of the pulse that delivers it, s."""


Disturbance = Annotated[StepDisturbance | PulseDisturbance | ImpulseDisturbance,
                        Field(discriminator="kind")]


# ---------------------------------------------------------------- [variation]
# robot-file key -> parameter-vector name (twipkit.params.PARAM_NAMES)
VARIABLE_KEYS: dict[str, str] = {
    "robot.gravity": "gravity",
    "body.mass": "body_mass", "body.com_height": "com_height",
    "body.inertia_pitch": "inertia_pitch", "body.inertia_yaw": "inertia_yaw",
    "body.inertia_roll": "inertia_roll",
    "wheel.mass": "wheel_mass", "wheel.radius": "wheel_radius",
    "wheel.half_track": "half_track", "wheel.inertia_spin": "wheel_inertia_spin",
    "wheel.inertia_diameter": "wheel_inertia_diameter",
    "motor.gear_ratio": "gear_ratio", "motor.rotor_inertia": "rotor_inertia",
    "motor.torque_constant": "torque_constant",
    "motor.back_emf_constant": "back_emf_constant", "motor.resistance": "resistance",
    "friction.body_wheel": "friction_body_wheel",
    "friction.wheel_ground": "friction_wheel_ground",
    "ground.slope": "slope",
}
"""Robot-file keys a [variation] (or a sweep) can set, and the plant parameter each is."""

FOLLOW_RULES: dict[str, dict[str, str]] = {
    "body.mass": {"body.inertia_pitch": "mass", "body.inertia_yaw": "mass",
                  "body.inertia_roll": "mass"},
    "wheel.mass": {"wheel.inertia_spin": "mass", "wheel.inertia_diameter": "mass"},
    "wheel.radius": {"wheel.inertia_spin": "square", "wheel.inertia_diameter": "square"},
}
"""What follows a changed key unless set too: inertias in proportion to a mass ("mass") or
to the square of a radius ("square"), relative to the design robot."""

_SECTIONS = {"robot": RobotInfo, "body": Body, "wheel": Wheel, "motor": Motor,
             "friction": Friction, "ground": Ground}


def _per_robot_table(section: str) -> type[Table]:
    """A [variation.<section>] table: the section's variable keys, each one value or one
    per robot, with the robot file's bounds and unit."""
    from twipkit.config.fields import _field, _Spec

    source = _SECTIONS[section]
    fields: dict[str, Any] = {}
    for full in VARIABLE_KEYS:
        sec, key = full.split(".")
        if sec != section:
            continue
        schema = source.model_fields[key]
        spec = _spec_of(schema)
        annotation = _field(_Spec(**spec), per_robot=True) if spec else Any
        fields[key] = (annotation | None, Field(default=None,
                                                 description=schema.description))
    model = create_model(f"Variation{section.title()}", __base__=Table,
                         __doc__=f"[variation.{section}]: the plant's {section} keys, one "
                                 "value or one per robot.", **fields)
    return model


def _spec_of(info: Any) -> dict[str, Any] | None:
    """The bounds and unit of a robot-file field (its check's _Spec)."""
    for meta in info.metadata:
        func = getattr(meta, "func", None)
        owner = getattr(func, "__self__", None)
        if owner is not None and type(owner).__name__ == "_Spec":
            return {k: getattr(owner, k) for k in ("unit", "gt", "ge", "lt", "le", "kind")}
    return None


VariationRobot = _per_robot_table("robot")
VariationBody = _per_robot_table("body")
VariationWheel = _per_robot_table("wheel")
VariationMotor = _per_robot_table("motor")
VariationFriction = _per_robot_table("friction")
VariationGround = _per_robot_table("ground")


class Variation(Table):
    """[variation]: the simulated plant differs from the design robot; one value for every
    robot, or one per robot of a batch (module docstring: what follows a change)."""

    robots: count() | None = None  # type: ignore[valid-type]
    """Batch size (default: the per-robot lists' length; without either, one robot)."""
    mass_scale: number("factor", gt=0, per_robot=True) | None = None  # type: ignore[valid-type]
    """Factor on the body mass (only the mass)."""
    inertia_scale: number("factor", gt=0, per_robot=True) | None = None  # type: ignore[valid-type]
    """Factor on the three body inertias."""
    slope: angle(gt=-math.pi / 2, lt=math.pi / 2, per_robot=True) | None = None  # type: ignore[valid-type]
    """Ground slope, rad (same as [variation.ground] slope)."""
    robot: VariationRobot | None = None  # type: ignore[valid-type]
    body: VariationBody | None = None  # type: ignore[valid-type]
    wheel: VariationWheel | None = None  # type: ignore[valid-type]
    motor: VariationMotor | None = None  # type: ignore[valid-type]
    friction: VariationFriction | None = None  # type: ignore[valid-type]
    ground: VariationGround | None = None  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _consistent(self) -> Variation:
        given_keys = self.flat()
        for legacy, key in (("slope", "ground.slope"), ("mass_scale", "body.mass")):
            if legacy in given_keys and key in given_keys:
                raise ValueError(f"give {legacy} or [variation.{key.split('.')[0]}] "
                                 f"{key.split('.')[1]}, not both")
        lengths = {k: len(v) for k, v in self.flat().items() if isinstance(v, list)}
        if len(set(lengths.values())) > 1:
            raise ValueError("per-robot lists must have one value per robot, all the same "
                             f"length; got {', '.join(f'{k}: {n}' for k, n in lengths.items())}")
        if self.robots is not None and lengths and set(lengths.values()) != {self.robots}:
            key, n = next(iter(lengths.items()))
            raise ValueError(f"{key} gives {n} values; robots = {self.robots}")
        return self

    def flat(self) -> dict[str, Any]:
        """The values given, by key (``mass_scale``, ``body.com_height``, ...)."""
        out: dict[str, Any] = {}
        for key in ("mass_scale", "inertia_scale", "slope"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        for section in _SECTIONS:
            table = getattr(self, section)
            if table is None:
                continue
            for key, value in table.model_dump(exclude_none=True).items():
                out[f"{section}.{key}"] = value
        return out


def _waypoints(value: Any) -> list[list[float]]:
    import math as _m

    if not isinstance(value, list) or len(value) < 2 or not all(
            isinstance(p, list) and len(p) == 2 for p in value):
        raise fail(f"expected at least two [X, Y] pairs (m); got {given(value)}")
    for i, point in enumerate(value):
        for v in point:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not _m.isfinite(v):
                raise fail(f"point {i + 1}: expected finite numbers (m); got {given(point)}")
    return [[float(x), float(y)] for x, y in value]


class Course(Table):
    """[course]: a course to drive instead of [reference]: a pure-pursuit follower makes the
    v, psi and psi_dot references each tick (twipkit.sim.course)."""

    waypoints: Annotated[list, PlainValidator(_waypoints), WithJsonSchema(
        {"type": "array", "minItems": 2, "items": {"type": "array", "minItems": 2,
                                                   "maxItems": 2,
                                                   "items": {"type": "number"}},
         "x-unit": "m"})]
    """Points (X, Y) in the plane, m: at least two, consecutive points distinct."""
    speed: number("m/s", gt=0, per_leg=True)  # type: ignore[valid-type]
    """Speed along the course, m/s: one for every leg, or a list of one per leg (leg i runs
    from waypoint i to waypoint i + 1; with loop, the last leg closes the course)."""
    loop: bool = False
    """Close the course back to the first waypoint (driven lap after lap)."""
    lookahead: number("m", gt=0) = 0.5  # type: ignore[valid-type]
    """Pure-pursuit lookahead distance, m."""
    reach_radius: number("m", gt=0) = 0.25  # type: ignore[valid-type]
    """A waypoint counts as reached within this distance, m."""


class ScenarioFile(Table):
    """A scenario file."""

    scenario: ScenarioTable
    robot: RobotRef
    controller: ControllerTable  # type: ignore[valid-type]
    estimator: EstimatorTable = Field(  # type: ignore[valid-type]
        default_factory=lambda: _NO_ESTIMATOR(kind="none"))
    sensors: Sensors = Field(default_factory=Sensors)
    actuator: Actuator | None = None
    initial: Initial = Field(default_factory=Initial)
    reference: Reference = Field(default_factory=Reference)
    disturbance: list[Disturbance] = Field(default_factory=list)
    """[[disturbance]]: forces on the robot, one table each."""
    variation: Variation = Field(default_factory=Variation)
    course: Course | None = None

    @model_validator(mode="after")
    def _course_or_reference(self) -> ScenarioFile:
        if self.course is not None and "reference" in self.model_fields_set:
            raise ValueError("[course] makes the references (a path follower); remove "
                             "[reference] or [course]")
        return self

    @model_validator(mode="after")
    def _estimator_needs_sensors(self) -> ScenarioFile:
        if self.estimator.kind != "none" and not self.sensors.model_dump(exclude_none=True):
            raise ValueError(f"[estimator] kind: {self.estimator.kind!r} reads sensors and "
                             'the file fits none: add [sensors.*] tables or set kind = "none"')
        return self
