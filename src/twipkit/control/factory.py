"""Build a controller or an estimator from a plain configuration dict.

The one place where a scenario file, the ``twip design`` command and the studies turn a
controller *kind* and its options into an object. Unknown kinds and unknown option keys are
:class:`~twipkit.errors.ConfigError` naming them.

Controller and estimator kinds and what their options mean:
:data:`twipkit.config.scenario.KINDS_REFERENCE` (the key reference, docs/reference/scenario.md,
prints it); the option keys each kind accepts: ``CONTROLLER_OPTIONS`` and
``ESTIMATOR_OPTIONS`` there.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from twipkit.config.scenario import (
    CONTROLLER_KINDS,
    CONTROLLER_OPTIONS,
    ESTIMATOR_KINDS,
    ESTIMATOR_OPTIONS,
)
from twipkit.control.base import Controller
from twipkit.errors import ConfigError
from twipkit.model.linear import LinearModel
from twipkit.model.plant import Plant
from twipkit.names import STATE_NAMES

__all__ = ["CONTROLLER_KINDS", "ESTIMATOR_KINDS", "build_controller", "build_estimator",
           "design_linear_model", "parse_pole"]

_OPTIONS = CONTROLLER_OPTIONS   # one declaration: the scenario schema's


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


MAX_POLE_DT = 50.0
"""Largest |pole| * dt a continuous design may have at its controller rate: a mode that
decays by exp(-50) = 2e-22 within one tick is beyond what the sampled loop represents (its
gain is absurd, not fast)."""


def check_design(design: Any, dt: float, where: str) -> None:
    """Refuse a design whose gains or poles are not finite, or (continuous) whose fastest
    pole the controller rate cannot represent (:data:`MAX_POLE_DT`).

    Raises
    ------
    DesignError
        Naming the gain or pole, |pole| dt and the rate, and what to change.
    """
    from twipkit.errors import DesignError

    for name in ("K", "N", "K_integral", "Ak", "Bk", "Ck", "Dk"):
        value = getattr(design, name, None)
        if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
            raise DesignError(f"{where}: the designed {name} is not finite (the design "
                              "overflowed; check the poles or weights)")
    poles = np.asarray(getattr(design, "closed_loop_poles", np.zeros(0)), dtype=complex)
    if not np.all(np.isfinite(poles)):
        raise DesignError(f"{where}: the closed-loop poles are not finite (the design "
                          "overflowed; check the poles or weights)")
    if getattr(design, "dt", None) is None and poles.size:
        worst = poles[np.argmax(np.abs(poles))]
        if abs(worst) * dt > MAX_POLE_DT:
            raise DesignError(f"{where}: closed-loop pole {worst:.4g} 1/s has |pole| dt = "
                              f"{abs(worst) * dt:.3g} at {1 / dt:g} Hz; the rate can represent "
                              f"|pole| dt <= {MAX_POLE_DT:g} (slow the pole to |pole| <= "
                              f"{MAX_POLE_DT / dt:.4g} 1/s or raise the rate)")
    if getattr(design, "dt", None) is not None and poles.size and np.any(
            np.abs(poles) > 1e6):
        worst = poles[np.argmax(np.abs(poles))]
        raise DesignError(f"{where}: discrete closed-loop pole z = {worst:.4g} is absurd "
                          "(|z| > 1e6); check the design")


def _state_feedback(model: Plant, options: Mapping[str, Any], dt: float, where: str):
    from twipkit.control.state_feedback import StateFeedbackController

    kind = where.removeprefix("controller ")
    design = design_state_feedback(model, kind, options, dt)
    check_design(design, dt, where)
    return StateFeedbackController(design, dt=dt)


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

    design = design_qparam(model, options, dt, where)
    check_design(design, dt, where)
    return QParamController(design, dt=dt)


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
                                    indexing=options.get("indexing", "paper"),
                                    anti_windup=options.get("anti_windup", "conditional"))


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
_ESTIMATOR_OPTIONS = ESTIMATOR_OPTIONS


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
