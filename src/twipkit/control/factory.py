"""Build a controller or an estimator from a plain configuration dict.

The one place where a scenario file, the ``twip design`` command and the studies turn a
controller *kind* and its options into an object. Unknown kinds and unknown option keys are
:class:`~twipkit.errors.ConfigError` naming them.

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

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from twipkit.control.base import Controller
from twipkit.errors import ConfigError
from twipkit.model.linear import LinearModel
from twipkit.model.plant import Plant
from twipkit.names import STATE_NAMES

__all__ = ["CONTROLLER_KINDS", "ESTIMATOR_KINDS", "build_controller", "build_estimator",
           "design_linear_model", "parse_pole"]

CONTROLLER_KINDS = ("pole-placement", "lqr", "state-feedback", "scheduled", "conventional",
                    "qparam", "pid")
ESTIMATOR_KINDS = ("none", "complementary", "kalman", "direct", "observer")

_OPTIONS: dict[str, tuple[str, ...]] = {
    "pole-placement": ("method", "at", "poles", "overshoot", "settling", "structure",
                       "reference_scaling"),
    "lqr": ("q", "r", "discrete", "integral", "method", "at", "reference_scaling"),
    "state-feedback": ("K", "N", "reference_scaling", "method", "at"),
    "scheduled": ("interpolation", "mirror"),
    "conventional": (),
    "qparam": ("outputs", "q", "overshoot", "settling", "observer_poles", "h21_limit"),
    "pid": ("gains", "units", "battery_voltage", "output_limit", "speed_loop", "yaw_loop",
            "derivative", "indexing", "loop_period", "signal"),
}


def _check_keys(config: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    unknown = sorted(set(config) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown option {unknown[0]!r}; expected "
                          f"{', '.join(allowed) if allowed else 'no options'}")


def parse_pole(value: Any) -> complex:
    """A pole from a number, a string such as ``"-0.4+0.5458j"`` or a ``[re, im]`` pair."""
    try:
        if isinstance(value, complex):
            return value
        if isinstance(value, str):
            return complex(value.strip().replace("i", "j"))
        if isinstance(value, (list, tuple)) and len(value) == 2:
            return complex(float(value[0]), float(value[1]))
        return complex(float(value))
    except (TypeError, ValueError):
        raise ConfigError(f"a pole must be a number, 'a+bj' or [re, im]; got {value!r}") from None


def _poles(values: Any, where: str) -> list[complex]:
    if not isinstance(values, (list, tuple)):
        raise ConfigError(f"{where}: poles must be a list; got {values!r}")
    return [parse_pole(v) for v in values]


def _point(config: Mapping[str, Any], where: str) -> dict[str, float]:
    at = config.get("at", {})
    if not isinstance(at, Mapping):
        raise ConfigError(f"{where}: 'at' must be a table of state names; got {at!r}")
    unknown = sorted(set(at) - set(STATE_NAMES))
    if unknown:
        raise ConfigError(f"{where}: unknown state {unknown[0]!r} in 'at'; expected "
                          f"{', '.join(STATE_NAMES)}")
    return {k: float(v) for k, v in at.items()}


def design_linear_model(model: Plant, config: Mapping[str, Any], where: str = "controller"
                        ) -> LinearModel:
    """The linear model a state-feedback design uses: Jacobian or sector, at ``at``."""
    method = config.get("method", "jacobian")
    point = _point(config, where)
    if method == "sector":
        extra = sorted(set(point) - {"phi", "phi_dot", "v", "psi_dot"})
        if extra:
            raise ConfigError(f"{where}: a sector model is scheduled on phi and phi_dot; got "
                              f"{', '.join(extra)} in 'at'")
        return model.sector_model(point.get("phi", 0.0), point.get("phi_dot", 0.0),
                                  v=point.get("v", 0.0), psi_dot=point.get("psi_dot", 0.0))
    if method != "jacobian":
        raise ConfigError(f"{where}: method: expected 'jacobian' or 'sector'; got {method!r}")
    return model.linearize(point)


def _spec_poles(config: Mapping[str, Any], *, extra: Sequence[float], where: str,
                zeta_decimals: int | None = None) -> list[complex]:
    from twipkit.control.specs import design_spec

    if "overshoot" not in config or "settling" not in config:
        raise ConfigError(f"{where}: give either poles or both overshoot (%) and settling (s)")
    spec = design_spec(overshoot=float(config["overshoot"]),
                       settling_time=float(config["settling"]), zeta_decimals=zeta_decimals)
    return list(spec.poles(extra))


def build_controller(model: Plant, config: Mapping[str, Any], dt: float) -> Controller:
    """A controller of ``config["kind"]`` designed on ``model``, running every ``dt`` s.

    Parameters
    ----------
    model : TwipModel or LinearPlant
        From :func:`twipkit.model.load_model`.
    config : mapping
        ``kind`` plus the options listed in the module docstring.
    dt : float
        Controller sample period, s.
    """
    if not isinstance(config, Mapping) or "kind" not in config:
        raise ConfigError(f"controller: missing key 'kind'; expected one of "
                          f"{', '.join(CONTROLLER_KINDS)}")
    kind = config["kind"]
    if kind not in CONTROLLER_KINDS:
        raise ConfigError(f"controller: unknown kind {kind!r}; expected one of "
                          f"{', '.join(CONTROLLER_KINDS)}")
    options = {k: v for k, v in config.items() if k != "kind"}
    where = f"controller {kind}"
    _check_keys(options, _OPTIONS[kind], where)
    return _BUILDERS[kind](model, options, dt, where)


def design_state_feedback(model: Plant, kind: str, options: Mapping[str, Any], dt: float):
    """The :class:`StateFeedbackDesign` for a pole-placement or LQR configuration."""
    from twipkit.control import state_feedback as sf
    from twipkit.control.specs import MUHAMMAD2013_EXTRA_FACTORS

    where = f"controller {kind}"
    if kind == "state-feedback":
        lin = design_linear_model(model, options, where)
        if "K" not in options:
            raise ConfigError(f"{where}: missing option 'K', the (2, 6) gain: two rows (left, "
                              f"right) of six numbers ({', '.join(STATE_NAMES)})")
        if "N" in options and "reference_scaling" in options:
            raise ConfigError(f"{where}: give N or reference_scaling (how N is computed), "
                              f"not both; got reference_scaling = "
                              f"{options['reference_scaling']!r} with N")
        return sf.design_from_gains(lin, options["K"], N=options.get("N"),
                                    reference_scaling=options.get("reference_scaling", "eq21"))
    if kind == "lqr":
        lin = design_linear_model(model, options, where)
        q = options.get("q")
        if not isinstance(q, Mapping) or not q:
            raise ConfigError(f"{where}: 'q' must be a table of state weights, e.g. "
                              "{phi = 100, x = 1}")
        return sf.lqr(lin, q=dict(q), r=options.get("r", 1.0),
                      dt=dt if options.get("discrete", False) else None,
                      integral=tuple(options.get("integral", ())),
                      reference_scaling=options.get("reference_scaling", "eq21"))
    lin = design_linear_model(model, options, where)
    if "poles" in options:
        poles = _poles(options["poles"], where)
    else:
        poles = _spec_poles(options, extra=MUHAMMAD2013_EXTRA_FACTORS, where=where)
    return sf.pole_placement(lin, poles=poles, structure=options.get("structure", "decoupled"),
                             reference_scaling=options.get("reference_scaling", "eq21"))


def _state_feedback(model: Plant, options: Mapping[str, Any], dt: float, where: str):
    from twipkit.control.state_feedback import StateFeedbackController

    kind = where.removeprefix("controller ")
    return StateFeedbackController(design_state_feedback(model, kind, options, dt), dt=dt)


def _scheduled(model: Plant, options: Mapping[str, Any], dt: float, where: str):
    from twipkit.control.scheduled import muhammad2013_scheduled_controller

    return muhammad2013_scheduled_controller(model, dt=dt,
                                             interpolation=options.get("interpolation", "nearest"),
                                             mirror=options.get("mirror", "full"))


def _conventional(model: Plant, options: Mapping[str, Any], dt: float, where: str):
    from twipkit.control.scheduled import conventional_controller

    return conventional_controller(model, dt=dt)


def design_qparam(model: Plant, options: Mapping[str, Any], dt: float, where: str):
    """The :class:`QParamDesign` for a qparam configuration (discrete, at ``dt``)."""
    from twipkit.control import youla
    from twipkit.control.specs import QPARAM2016_EXTRA_FACTORS

    lin = model.linearize()
    outputs = tuple(options.get("outputs", ("x",)))
    kwargs: dict[str, Any] = {}
    if "overshoot" in options or "settling" in options:
        kwargs["drive_poles"] = _spec_poles(options, extra=QPARAM2016_EXTRA_FACTORS, where=where,
                                            zeta_decimals=1)
    if "observer_poles" in options:
        kwargs["observer_poles"] = _poles(options["observer_poles"], where)
    q = options.get("q", "scalar")
    if q == "optimized":
        if "h21_limit" not in options:
            raise ConfigError(f"{where}: q = 'optimized' needs h21_limit (N m per m)")
        return youla.optimize_q(lin, dt=dt, h21_limit=float(options["h21_limit"]),
                                outputs=outputs, **kwargs)
    if not (q == "scalar" or isinstance(q, (int, float))):
        raise ConfigError(f"{where}: q must be 'scalar', 'optimized' or a number; got {q!r}")
    return youla.qparam_design(lin, dt=dt, outputs=outputs, q=q, **kwargs)


def _qparam(model: Plant, options: Mapping[str, Any], dt: float, where: str):
    from twipkit.control.youla import QParamController

    return QParamController(design_qparam(model, options, dt, where), dt=dt)


def _pid(model: Plant, options: Mapping[str, Any], dt: float, where: str):
    from twipkit.control import pid

    def loop(name: str, cls: type, allowed: tuple[str, ...]):
        table = options.get(name)
        if table is None:
            return None
        if not isinstance(table, Mapping):
            raise ConfigError(f"{where}: {name} must be a table; got {table!r}")
        _check_keys(table, allowed, f"{where} {name}")
        return cls(**{k: float(v) for k, v in table.items()})

    speed = loop("speed_loop", pid.SpeedLoop, ("kp", "ki", "error_limit", "tilt_limit"))
    yaw = loop("yaw_loop", pid.YawLoop, ("kp", "kd"))
    gains = options.get("gains", "P")
    named = isinstance(gains, str)
    units_name = options.get("units", "pwm" if named else "si")
    if named:
        loop_period = options.get("loop_period")
        balance = pid.adaptive_pd_gains(gains, signal=options.get("signal", "error"),
                                        loop_period=None if loop_period is None
                                        else float(loop_period))
    elif isinstance(gains, Mapping):
        _check_keys(gains, ("kp", "ki", "kd"), f"{where} gains")
        balance = pid.PIDGains(**{k: float(v) for k, v in gains.items()},
                               note="given in the configuration")
    else:
        raise ConfigError(f"{where}: gains must be an Arduino adaptive-PD set name "
                          f"({', '.join(pid.ADAPTIVE_PD_KINDS)}) or a table {{kp, ki, kd}}")
    if units_name == "pwm":
        battery = options.get("battery_voltage")
        if battery is None:
            motor = getattr(getattr(model, "params", None), "motor", None)
            if motor is None:
                raise ConfigError(f"{where}: PWM units need battery_voltage (V); the robot "
                                  "has no motor to take it from")
            battery = motor.voltage_limit
        units = pid.ControllerUnits.arduino_pwm(battery_voltage=float(battery))
    elif units_name == "si":
        limit = options.get("output_limit")
        units = pid.ControllerUnits.si(output_limit=None if limit is None else float(limit),
                                       output_unit=model.input_unit)
    else:
        raise ConfigError(f"{where}: units must be 'pwm' or 'si'; got {units_name!r}")
    return pid.PIDBalanceController(dt=dt, balance=balance, units=units, speed_loop=speed,
                                    yaw_loop=yaw,
                                    derivative=options.get("derivative", "difference"),
                                    indexing=options.get("indexing", "paper"))


_BUILDERS = {
    "pole-placement": _state_feedback,
    "lqr": _state_feedback,
    "state-feedback": _state_feedback,
    "scheduled": _scheduled,
    "conventional": _conventional,
    "qparam": _qparam,
    "pid": _pid,
}

_GEOMETRY = ("wheel_radius", "half_track")
_ESTIMATOR_OPTIONS: dict[str, tuple[str, ...]] = {
    "complementary": ("a", "tau", "tilt_source", "encoders", "yaw_rate", "rate_tau",
                      *_GEOMETRY),
    "kalman": ("gyro_variance", "bias_walk", "angle_variance", "tilt_source", "encoders",
               "rate_tau", *_GEOMETRY),
    "direct": ("tilt_source", "encoders", "yaw_rate", "rate_tau", *_GEOMETRY),
    "observer": ("process", "measurement", *_GEOMETRY),
}


def _estimator_geometry(model: Plant, options: dict[str, Any], where: str) -> dict[str, float]:
    """Wheel radius and half track (m) for an estimator's odometry, popped from ``options``.

    A physical robot's own; for a model without physical parameters (a published linear
    model), ``wheel_radius`` and ``half_track`` from the options (both or neither).
    """
    given = {k: options.pop(k) for k in _GEOMETRY if k in options}
    params = getattr(model, "params", None)
    if params is not None:
        if given:
            raise ConfigError(f"{where}: robot {model.name!r} has its own wheel radius and "
                              f"half track; {', '.join(given)} are only for a published "
                              f"linear model. Remove them")
        return {"wheel_radius": params.wheel_radius, "half_track": params.half_track}
    if len(given) == 1:
        missing = next(k for k in _GEOMETRY if k not in given)
        raise ConfigError(f"{where}: give wheel_radius and half_track (m) together; got "
                          f"{', '.join(given)} without {missing}")
    out = {}
    for key, value in given.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ConfigError(f"{where}: {key} must be a positive number of metres; got "
                              f"{value!r}")
        out[key] = float(value)
    return out


def build_estimator(model: Plant, config: Mapping[str, Any] | None, dt: float,
                    sensors: Sequence[str]):
    """An estimator of ``config["kind"]`` (None for kind ``none``/no config).

    Parameters
    ----------
    model : TwipModel or LinearPlant
        The design robot: its wheel radius and half track feed the odometry; a model
        without physical parameters takes them from the options ``wheel_radius`` and
        ``half_track`` (m).
    config : mapping or None
        ``kind`` plus the options listed in the module docstring.
    dt : float
        Estimator sample period (the controller's), s.
    sensors : sequence of str
        Measurement keys the simulated robot provides (``accel_forward``, ``gyro_pitch``,
        ``tilt``, ``wheel_left`` ...).

    Raises
    ------
    ConfigError
        Unknown kind or option; wheel geometry missing for a published linear model whose
        estimator reads encoders, or given for a physical robot.
    """
    if not config or config.get("kind", "none") == "none":
        return None
    kind = config.get("kind")
    if kind not in ESTIMATOR_KINDS:
        raise ConfigError(f"estimator: unknown kind {kind!r}; expected one of "
                          f"{', '.join(ESTIMATOR_KINDS)}")
    options = {k: v for k, v in config.items() if k != "kind"}
    where = f"estimator {kind}"
    _check_keys(options, _ESTIMATOR_OPTIONS[kind], where)
    geometry = _estimator_geometry(model, options, where)
    if (not geometry and kind != "observer" and options.get("encoders", True)):
        raise ConfigError(f"{where}: robot {model.name!r} is a published linear model without "
                          f"wheel geometry; its wheel odometry needs wheel_radius and "
                          f"half_track (m) in the estimator options (or encoders = false)")
    if kind == "direct":
        from twipkit.estimation.direct import DirectEstimator

        return DirectEstimator(dt=dt, **geometry, **options)
    if kind == "complementary":
        from twipkit.estimation.complementary import ComplementaryEstimator

        if "a" not in options and "tau" not in options:
            options["a"] = 0.80  # the Arduino adaptive-PD robot's choice (section 4.2)
        return ComplementaryEstimator(dt=dt, **geometry, **options)
    if kind == "kalman":
        from twipkit.estimation.kalman import KalmanTiltEstimator

        missing = [k for k in ("gyro_variance", "bias_walk", "angle_variance")
                   if k not in options]
        if missing:
            raise ConfigError(f"estimator kalman: missing option {missing[0]!r} (noise "
                              "variances are physics, never defaulted)")
        return KalmanTiltEstimator(dt=dt, **geometry, **options)
    from twipkit.estimation.kalman import LinearKalmanObserver

    for key in ("process", "measurement"):
        if not isinstance(options.get(key), Mapping):
            raise ConfigError(f"estimator observer: missing table {key!r} of variances by "
                              "state name")
    return LinearKalmanObserver(model=model.linearize(), dt=dt, sensors=tuple(sensors),
                                process_covariance=dict(options["process"]),
                                measurement_variance=dict(options["measurement"]),
                                **geometry)


def closed_loop_poles(model: Plant, controller: Controller) -> np.ndarray | None:
    """Continuous closed-loop poles of a state-feedback controller on the upright model."""
    design = getattr(controller, "design", None)
    if design is None or not hasattr(design, "closed_loop_poles"):
        return None
    return np.asarray(design.closed_loop_poles)
