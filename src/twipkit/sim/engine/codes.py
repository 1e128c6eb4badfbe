"""The law-code table: which law class, with which options, the compiled engine runs, and how.

One place says, for every built-in law class, the integer law code the tick kernel
(:mod:`twipkit.sim.engine.kernel`) dispatches on, and which of the class's constructor
parameters reach the kernel's arrays (``mapped``) or are deliberately left out of the tick
law (``inert``, each with its reason). :func:`why_not` reads nothing else: a configuration
is either run compiled or refused with the reason, never quietly run differently.

tests/test_engine_conformance.py introspects every law class's constructor (and the option
types it takes: gains, loops, designs) and fails if a parameter is in neither list, so a new
option cannot be silently ignored by the engine.

The array builders (:mod:`twipkit.sim.engine.run`, :mod:`twipkit.sim.engine.compiled`) turn
the ``mapped`` parameters into the kernel's arrays (layout: :mod:`twipkit.sim.engine.layout`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from twipkit.sim.engine import layout as L

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

__all__ = ["LAWS", "Law", "actuator_code", "controller_code", "estimator_code", "law_of",
           "reference_code", "sensor_code", "why_not"]


@dataclass(frozen=True)
class Law:
    """One law class in the kernel.

    Attributes
    ----------
    cls : str
        ``module:Class`` of the law (imported lazily: no import cycle with control/).
    part : str
        ``"controller"``, ``"estimator"``, ``"sensor"``, ``"actuator"`` or
        ``"disturbance"`` (or ``"option"`` for a value type a law takes: gains, loops).
    code : callable ``obj -> (int, str)``
        The law code for an instance (with its options), and the filter code (estimators)
        or 0; the kernel's integer constants are in :mod:`twipkit.sim.engine.layout`.
    mapped : tuple of str
        Constructor parameters (or dataclass fields) that reach the kernel's arrays.
    inert : dict of str to str
        Parameters that do not change the tick law, each with the reason.
    """

    cls: str
    part: str
    code: Callable[[Any], tuple[int, int]] | None
    mapped: tuple[str, ...]
    inert: dict[str, str] = field(default_factory=dict)

    def resolve(self) -> type:
        """The class itself."""
        import importlib

        module, name = self.cls.split(":")
        return getattr(importlib.import_module(module), name)


def _fixed(code: int, sub: int = 0) -> Callable[[Any], tuple[int, int]]:
    return lambda obj: (code, sub)


def _scheduled(ctrl: Any) -> tuple[int, int]:
    return (L.CTRL_SCHED_LINEAR if ctrl.interpolation == "linear" else L.CTRL_SCHED_NEAREST,
            0)


_DT = "the tick period, shared by the whole loop (the kernel's dt)"
_DESCRIBE = "description only (a note or a name for reports)"

LAWS: tuple[Law, ...] = (
    # ------------------------------------------------------------------ controllers
    Law("twipkit.control.state_feedback:StateFeedbackController", "controller",
        _fixed(L.CTRL_SF), ("design",), {"dt": _DT}),
    Law("twipkit.control.state_feedback:StateFeedbackDesign", "option", None,
        ("K", "N", "model", "integral_states", "K_integral"),
        {"closed_loop_poles": "a design result, not used by the law",
         "method": _DESCRIBE, "dt": "the design's period; the controller's dt is the tick",
         "reference_scaling": "already folded into N by the design",
         "tracked": "already folded into N by the design",
         "requested_poles": "a design input, not used by the law"}),
    Law("twipkit.control.scheduled:ScheduledController", "controller", _scheduled,
        ("schedule", "interpolation"), {"dt": _DT}),
    Law("twipkit.control.scheduled:GainSchedule", "option", None,
        ("premises", "designs", "scales"), {"labels": _DESCRIBE}),
    Law("twipkit.control.pid:PIDBalanceController", "controller", _fixed(L.CTRL_PID),
        ("balance", "units", "speed_loop", "yaw_loop", "derivative", "indexing",
         "anti_windup"), {"dt": _DT}),
    Law("twipkit.control.pid:PIDGains", "option", None, ("kp", "ki", "kd"),
        {"note": _DESCRIBE}),
    Law("twipkit.control.pid:TwoLevelSchedule", "option", None,
        ("near", "far", "enter_far", "exit_far", "signal"), {"note": _DESCRIBE}),
    Law("twipkit.control.pid:SpeedLoop", "option", None,
        ("kp", "ki", "error_limit", "tilt_limit")),
    Law("twipkit.control.pid:YawLoop", "option", None, ("kp", "kd")),
    Law("twipkit.control.pid:ControllerUnits", "option", None,
        ("angle_per_rad", "command_per_output", "output_limit"),
        {"name": _DESCRIBE, "angle_unit": _DESCRIBE, "output_unit": _DESCRIBE}),
    Law("twipkit.control.youla:QParamController", "controller", _fixed(L.CTRL_LTI),
        ("design", "initial_estimate"), {"dt": _DT}),
    Law("twipkit.control.youla:QParamDesign", "option", None,
        ("Ak", "Bk", "Ck", "Dk", "outputs", "model", "yaw_gain"),
        {"factorization": "a design step; the law is (Ak, Bk, Ck, Dk)",
         "Q": "a design step; the law is (Ak, Bk, Ck, Dk)",
         "dt": "the design's period; the controller's dt is the tick",
         "closed_loop_poles": "a design result, not used by the law",
         "optimization": "a design result, not used by the law"}),
    Law("twipkit.control.playback:CommandPlayback", "controller", _fixed(L.CTRL_PLAYBACK),
        ("commands",), {"dt": _DT}),
    # ------------------------------------------------------------------ estimators
    Law("twipkit.estimation.complementary:ComplementaryEstimator", "estimator",
        _fixed(L.EST_TILT, L.FILTER_COMPLEMENTARY),
        ("dt", "a", "tau", "options"), {}),
    Law("twipkit.estimation.complementary:TiltOdometryEstimator", "option", None,
        ("dt", "tilt_source", "wheel_radius", "half_track", "encoders", "yaw_rate",
         "rate_tau")),
    Law("twipkit.estimation.direct:DirectEstimator", "estimator",
        _fixed(L.EST_TILT, L.FILTER_DIRECT),
        ("dt", "tilt_source", "wheel_radius", "half_track", "options")),
    Law("twipkit.estimation.kalman:KalmanTiltEstimator", "estimator",
        _fixed(L.EST_TILT, L.FILTER_KALMAN),
        ("dt", "gyro_variance", "bias_walk", "angle_variance", "options")),
    Law("twipkit.estimation.kalman:TiltBiasKalman", "option", None,
        ("dt", "gyro_variance", "bias_walk", "angle_variance", "initial_angle_variance",
         "initial_bias_variance")),
    Law("twipkit.estimation.kalman:LinearKalmanObserver", "estimator",
        _fixed(L.EST_OBSERVER),
        ("model", "dt", "sensors", "process_covariance", "measurement_variance",
         "wheel_radius", "half_track", "initial_state")),
    # ------------------------------------------------------------------ sensors
    Law("twipkit.sim.sensors:Accelerometer", "sensor", _fixed(L.S_ACC),
        ("rate_hz", "mount_height", "noise_std", "noise_density", "bias", "range",
         "readout", "seed")),
    Law("twipkit.sim.sensors:Gyro", "sensor", _fixed(L.S_GYRO),
        ("rate_hz", "noise_std", "noise_density", "bias", "bias_random_walk", "range",
         "bandwidth_hz", "resolution", "readout", "seed")),
    Law("twipkit.sim.sensors:TiltSensor", "sensor", _fixed(L.S_TILT),
        ("rate_hz", "resolution", "bandwidth_hz", "range", "readout", "seed")),
    Law("twipkit.sim.sensors:WheelEncoders", "sensor", _fixed(L.S_ENC),
        ("rate_hz", "counts_per_rev", "wheel_radius", "half_track", "readout")),
    # ------------------------------------------------------------------ actuators
    Law("twipkit.sim.actuators:Actuator", "actuator", _fixed(L.ACT_IDEAL), ()),
    Law("twipkit.sim.actuators:IdealActuator", "actuator", _fixed(L.ACT_IDEAL), ()),
    Law("twipkit.sim.actuators:TorqueActuator", "actuator", _fixed(L.ACT_TORQUE),
        ("torque_limit", "time_constant")),
    Law("twipkit.sim.actuators:PWMMotorDriver", "actuator", _fixed(L.ACT_PWM),
        ("nominal_voltage", "battery_voltage", "internal_resistance", "pwm_bits",
         "deadzone", "decay")),
    # ------------------------------------------------------------------ references
    Law("twipkit.sim.course:CourseFollower", "reference", _fixed(L.REF_COURSE),
        ("course", "window")),
    Law("twipkit.sim.course:Course", "option", None,
        ("waypoints", "speed", "loop", "lookahead"),
        {"reach_radius": "a metric's setting (twipkit.analysis.course), not the law's",
         "where": "the key's name for error messages"}),
    # ------------------------------------------------------------------ disturbances
    Law("twipkit.sim.disturbances:ForceDisturbance", "disturbance", None,
        ("start", "duration", "magnitude", "vector"),
        {"kind": _DESCRIBE, "on": "already folded into vector (application_vector)",
         "height": "already folded into vector (application_vector)"}),
)
"""Every built-in law class and option type the engine knows (module docstring)."""


def law_of(obj: Any, part: str) -> Law | None:
    """The table's entry for ``obj``'s exact class (a subclass is a different law: it may
    override what the kernel would compute), or None."""
    for law in LAWS:
        if law.part == part and type(obj) is law.resolve():
            return law
    return None


def _code(obj: Any, part: str, what: str) -> tuple[int | None, int, str]:
    law = law_of(obj, part)
    if law is None:
        return None, 0, f"{what} {type(obj).__name__} is not compiled"
    code, sub = law.code(obj)
    return code, sub, ""


def controller_code(controller: Any) -> tuple[int | None, str]:
    """(law code, "") of a built-in controller; (None, why) for any other."""
    code, _, reason = _code(controller, "controller", "controller")
    return code, reason


def actuator_code(actuator: Any) -> tuple[int | None, str]:
    """(law code, "") of a built-in actuator (None: ideal); (None, why) for any other."""
    if actuator is None:
        return L.ACT_IDEAL, ""
    code, _, reason = _code(actuator, "actuator", "actuator")
    return code, reason


def sensor_code(sensor: Any) -> tuple[int | None, str]:
    """(sensor kind, "") of a built-in sensor; (None, why) for any other."""
    code, _, reason = _code(sensor, "sensor", "sensor")
    return code, reason


def reference_code(reference: Any) -> tuple[int | None, str]:
    """(reference kind, "") of a built-in reference law; (None, why) for any other."""
    code, _, reason = _code(reference, "reference", "reference law")
    return code, reason


def estimator_code(estimator: Any) -> tuple[int | None, int, str]:
    """(estimator code, filter code, "") of a built-in estimator (None: ideal sensing);
    (None, 0, why) for any other."""
    if estimator is None:
        return L.EST_NONE, 0, ""
    return _code(estimator, "estimator", "estimator")


def why_not(model: Plant, controller: Any, *, actuator: Any = None, sensors: Any = None,
            estimator: Any = None) -> str | None:
    """Why the compiled engine cannot run a configuration; None when it can.

    Parameters
    ----------
    model, controller, actuator, sensors, estimator
        As given to :func:`~twipkit.sim.engine.simulate`; controller None: every law but
        the controller (which the engine may call in Python, once per tick).

    Returns
    -------
    str or None
        A short reason naming the law (``"controller MyController is not compiled"``, ...).
    """
    from twipkit.model.dynamics import LinearPlant, TwipModel
    from twipkit.sim.engine import setup

    if not isinstance(model, (TwipModel, LinearPlant)):
        return f"plant {type(model).__name__} is not compiled"
    if controller is not None:      # None: the laws other than the controller only
        code, reason = controller_code(controller)
        if code is None:
            return reason
    code, reason = actuator_code(actuator)
    if code is None:
        return reason
    if isinstance(model, LinearPlant) and code == L.ACT_PWM:
        return "a PWM driver on a published linear plant (no motor model)"
    suite = setup.suite(sensors)
    if suite is not None:
        for sensor in suite.sensors:
            kind, reason = sensor_code(sensor)
            if kind is None:
                return reason
    code, _, reason = estimator_code(estimator)
    if code is None:
        return reason
    return None
