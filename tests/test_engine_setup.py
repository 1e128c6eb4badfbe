"""The engine's set-up, as its docstrings state it: references (constant, callable, ramp)
as the run sees them, the run's description, the stepping session's clock and end times,
the controller's command with a reference, and the documented refusals. Short runs on
small batches (the compiled kernels are cached), each against a value computed here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.control.base import Controller
from twipkit.errors import ConfigError, SimulationError
from twipkit.estimation.complementary import ComplementaryEstimator
from twipkit.model import LinearPlant
from twipkit.sim.disturbances import force_impulse, force_pulse, force_step
from twipkit.sim.engine import (
    ControllerSteps,
    RampReference,
    SensorSteps,
    Stepper,
    estimate_offline,
    simulate,
)
from twipkit.sim.reference import ReferenceLaw
from twipkit.sim.sensors import Accelerometer, Gyro, SensorSuite, WheelEncoders

DT = 0.005
X0 = np.array([0.0, 0.0, 0.0, 0.0, 0.05, 0.0])


@pytest.fixture(scope="module")
def lqr(model):
    from twipkit.control.factory import build_controller

    return build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}},
                            DT)


def _law(controller, x, r):
    """The state-feedback law written out (StateFeedbackController's docstring, deviation
    form): ``u = u_op - K (x - x_op) + N (r - x_op)``, per robot."""
    d = controller.design
    from twipkit.names import STATE_NAMES

    x_op = np.array([d.model.operating_point[name] for name in STATE_NAMES], dtype=float)
    u_op = np.asarray(d.model.operating_input, dtype=float)
    return u_op - (np.atleast_2d(x) - x_op) @ d.K.T + (np.atleast_2d(r) - x_op) @ d.N.T


# --------------------------------------------------------------------------- references

def test_a_callable_reference_is_evaluated_at_every_tick(model, lqr):
    # a step of x_ref from 0 to 0.2 m at t = 0.05 s: the run's recorded reference is the
    # callable at each tick's time, and each tick's request is the law (written out here)
    # on that tick's state and reference (ideal sensing, no delay)
    def ref(t):
        return np.array([0.2 if t >= 0.05 - 1e-12 else 0.0, 0, 0, 0, 0, 0])

    res = simulate(model, lqr, duration=0.2, x0=np.zeros(6), reference=ref)
    expected = np.array([ref(t) for t in res.t])
    np.testing.assert_array_equal(res.references[0], expected)
    # float rounding of the 12-term sums only (commands of order 1 N m)
    np.testing.assert_allclose(res.requested[0], _law(lqr, res.states[0], expected),
                               rtol=0, atol=1e-9)
    assert np.any(res.requested[0, 12:] != 0.0)      # the step moved the command


def test_a_ramp_reference_is_start_plus_rate_times_t(model, lqr):
    # RampReference's docstring: r(t) = start + rate t, shape (6,) or (N, 6); per robot
    start = np.array([[0.1, 0, 0, 0, 0, 0], [-0.1, 0, 0, 0, 0, 0]])
    rate = np.array([0.5, 0, 0.2, 0, 0, 0])
    res = simulate(model, lqr, duration=0.2, x0=np.zeros((2, 6)),
                   reference=RampReference(start, rate))
    t = res.t
    for i in range(2):
        expected = start[i][None, :] + rate[None, :] * t[:, None]
        # the kernel evaluates start + rate (k dt) in floating point: rounding only
        np.testing.assert_allclose(res.references[i], expected, rtol=0, atol=1e-12)


def test_a_ramp_reference_of_the_wrong_batch_is_refused(model, lqr):
    bad = RampReference(np.zeros((3, 6)), np.zeros(6))
    with pytest.raises(SimulationError, match=r"reference must have shape \(6,\) or \(2, 6\)"):
        simulate(model, lqr, duration=0.05, x0=np.zeros((2, 6)), reference=bad)


def test_a_constant_reference_per_robot_is_held(model, lqr):
    ref = np.array([[0.1, 0, 0, 0, 0, 0], [0.3, 0, 0, 0, 0, 0]])
    res = simulate(model, lqr, duration=0.05, x0=np.zeros((2, 6)), reference=ref)
    for i in range(2):
        np.testing.assert_array_equal(res.references[i], np.broadcast_to(ref[i],
                                                                          (len(res.t), 6)))


def test_stepper_command_uses_the_reference(model, lqr):
    # Stepper.command(): the controller's request at t from the state and the reference
    # there, the state-feedback law written out in this file
    r = np.array([0.3, 0.0, 0.1, 0.0, 0.0, 0.0])
    s = Stepper(model, lqr, x0=X0, reference=r)
    np.testing.assert_allclose(s.command(), _law(lqr, X0, r), rtol=1e-12, atol=1e-12)
    s0 = Stepper(model, lqr, x0=X0)
    np.testing.assert_allclose(s0.command(), _law(lqr, X0, np.zeros(6)), rtol=1e-12,
                               atol=1e-12)


def test_stepper_follows_a_callable_reference_and_a_ramp(model, lqr):
    # Stepper: the controller's request at t from the state and the reference there; a
    # callable reference is evaluated at each tick's time, a RampReference is start +
    # rate t (its docstring): after 4 ticks the request is the law written out here on
    # the state and r(4 dt), not r(0)
    start = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    rate = np.array([2.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    for reference in (lambda t: start + rate * t, RampReference(start, rate)):
        s = Stepper(model, lqr, x0=X0, reference=reference)
        s.advance(ticks=4)
        assert s.t == pytest.approx(4 * DT, abs=1e-15)
        r = start + rate * s.t
        np.testing.assert_allclose(s.command(), _law(lqr, s.state, r), rtol=1e-12,
                                   atol=1e-12)


class _Ahead(ReferenceLaw):
    """A reference law of one's own: half a metre ahead of each robot, at a heading."""

    def __init__(self, heading: float = 0.0) -> None:
        self.heading = heading

    def reset(self, batch):
        pass

    def __call__(self, t, x, XY):
        r = np.zeros_like(x)
        r[:, 0], r[:, 2] = x[:, 0] + 0.5, self.heading
        return r


def test_stepper_command_asks_a_reference_law_of_ones_own(model, lqr):
    # a ReferenceLaw (sim/reference.py) is called each tick with the time and the robots'
    # state; Stepper.command() decides on what it returns
    s = Stepper(model, lqr, x0=X0, reference=_Ahead(heading=0.1))
    s.advance(ticks=2)
    r = s.state.copy()
    r[:, 0] += 0.5
    r[:, 1:] = 0.0
    r[:, 2] = 0.1
    np.testing.assert_allclose(s.command(), _law(lqr, s.state, r), rtol=1e-12, atol=1e-12)


def test_controller_steps_broadcast_one_reference_row_to_every_robot(lqr):
    # ControllerSteps.step: the reference (N, 6) or (6,) (one row for every robot)
    steps = ControllerSteps(lqr, batch=2)
    x = np.array([[0, 0, 0, 0, 0.1, 0], [0.2, 0, 0, 0, -0.05, 0]], dtype=float)
    r = np.array([0.5, 0, 0, 0, 0, 0])
    u = steps.step(0.0, x, r)
    np.testing.assert_allclose(u, _law(lqr, x, np.vstack([r, r])), rtol=1e-12, atol=1e-12)
    # one observation row and one reference row: both robots get the same command
    steps.reset()
    u = steps.step(0.0, x[1], r)
    np.testing.assert_allclose(u, _law(lqr, np.vstack([x[1], x[1]]), np.vstack([r, r])),
                               rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- description

def test_the_description_names_every_part_that_ran(model, lqr):
    # describe_run: the caller's entries first, then robot, controller, estimator, sensors,
    # actuator, disturbances and delay, each part's own describe()
    sensors = [Accelerometer(rate_hz=None, mount_height=0.1), Gyro(rate_hz=None),
               WheelEncoders(rate_hz=None, counts_per_rev=1024)]
    est = ComplementaryEstimator.from_params(model.params, dt=DT, a=0.98)
    pushes = (force_pulse(start=0.01, duration=0.01, force=2.0),
              force_step(start=0.02, force=1.0, on="wheels"))
    res = simulate(model, lqr, duration=0.03, x0=X0, sensors=sensors, estimator=est,
                   disturbances=pushes, delay_ticks=1, description={"robot": "mine", "n": 3})
    d = res.description
    assert d["robot"] == "mine" and d["n"] == 3               # the caller's entries win
    assert d["controller"] == lqr.describe()
    assert d["estimator"] == est.describe()
    assert d["sensors"] == SensorSuite(sensors).describe()
    assert d["disturbances"] == [p.describe() for p in pushes]
    assert d["delay_ticks"] == 1
    bare = simulate(model, lqr, duration=0.01, x0=X0).description
    assert bare["robot"] == model.name and bare["disturbances"] == []
    assert "estimator" not in bare and "sensors" not in bare


# --------------------------------------------------------------------------- the Stepper

def test_stepper_end_time_is_inf_while_robots_run(model, lqr):
    # Stepper.end_time: "(N,) s: when each finished robot stopped (inf while it runs)"
    s = Stepper(model, lqr, batch=2, x0=np.array([[0, 0, 0, 0, 0.05, 0],
                                                   [0, 0, 0, 0, 1.5, 0]]))
    assert s.end_time[0] == math.inf          # running
    assert s.end_time[1] == 0.0               # beyond 80 degrees at t = 0: fallen there
    assert s.status.tolist() == ["ok", "fallen"] and s.active.tolist() == [True, False]
    s.advance(ticks=3)
    assert s.end_time[0] == math.inf and s.status[0] == "ok"


# --------------------------------------------------------------------------- refusals

def test_a_disturbance_starting_before_t0_is_refused():
    for make in (lambda: force_pulse(start=-0.1, duration=0.05, force=1.0),
                 lambda: force_step(start=-0.1, force=1.0),
                 lambda: force_impulse(start=-0.1, impulse=1.0, duration=0.01)):
        with pytest.raises(ConfigError, match=r"start \(s\)"):
            make()


def test_an_estimator_without_sensors_is_refused(model, lqr):
    est = ComplementaryEstimator.from_params(model.params, dt=DT, a=0.98)
    with pytest.raises(SimulationError, match="an estimator needs sensors; give sensors="):
        simulate(model, lqr, duration=0.01, x0=X0, estimator=est)


def test_x0_of_the_wrong_shape_is_refused_naming_the_shape_given(model, lqr):
    with pytest.raises(SimulationError, match=r"x0 must have shape \(6,\) or \(N, 6\).*"
                                              r"got \(3,\)$"):
        simulate(model, lqr, duration=0.01, x0=[0.0, 0.0, 0.1])


def test_params_for_a_published_linear_model_are_refused(model, lqr):
    plant = LinearPlant(model.linearize())
    if getattr(plant, "params", None) is not None:
        pytest.fail("LinearPlant is expected to carry no physical parameters")
    with pytest.raises(SimulationError, match="has no physical parameters to vary"):
        simulate(plant, lqr, duration=0.01, x0=X0, params=model.param_vector())


def test_accept_of_the_wrong_shape_is_refused_naming_both_shapes(model, lqr):
    s = Stepper(model, lqr, x0=X0)
    s.hold()
    with pytest.raises(SimulationError, match=r"state must have shape \(1, 6\) and XY "
                                              r"\(1, 2\); got \(6,\) and \(2,\)"):
        s.accept(np.zeros(6), np.zeros(2))


def test_a_reference_law_of_the_wrong_shape_is_refused(model, lqr):
    class Bad(ReferenceLaw):
        def reset(self, batch):
            pass

        def __call__(self, t, x, XY):
            return np.zeros(6)            # not (N, 6)

    with pytest.raises(SimulationError, match=r"a reference law must return shape \(1, 6\); "
                                              r"got \(6,\)"):
        simulate(model, lqr, duration=0.02, x0=X0, reference=Bad())


def test_estimate_offline_refuses_non_finite_and_missing_readings():
    est = ComplementaryEstimator(dt=0.01, a=0.98, encoders=False)
    good = {"accel_forward": np.zeros(5), "accel_up": np.full(5, 9.81),
            "gyro_pitch": np.zeros(5)}
    bad = dict(good, gyro_pitch=np.array([0.0, np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(SimulationError, match=r"^readings must be finite$"):
        estimate_offline(est, bad)
    with pytest.raises(SimulationError, match=r"^estimator ComplementaryEstimator reads "
                                              r"\['gyro_pitch'\]"):
        estimate_offline(est, {k: v for k, v in good.items() if k != "gyro_pitch"})


# --------------------------------------------------------------------------- every message

def _refusals(model, lqr):
    """(what, call, the message the user reads, written out): the engine's input checks,
    each naming what was expected and what was given (the project's error standard)."""
    from twipkit.params import PARAM_NAMES
    from twipkit.sim.actuators import TorqueActuator
    from twipkit.sim.disturbances import application_vector, varied_params

    p = model.param_vector()
    n = p.shape[0]
    nan_x0 = np.array([np.nan, 0, 0, 0, 0, 0])

    def run(**kw):
        args = dict(duration=0.02, x0=X0)
        args.update(kw)
        controller = args.pop("controller", lqr)
        return lambda: simulate(model, controller, **args)

    def stepper(**kw):
        args = dict(x0=X0)
        args.update(kw)
        controller = args.pop("controller", lqr)
        return lambda: Stepper(model, controller, **args)

    def held_then(action):
        def go():
            s = Stepper(model, lqr, x0=X0)
            s.hold()
            action(s)
        return go

    bare = lambda: Stepper(model, None, dt=DT, x0=X0)      # noqa: E731
    return [
        ("x0 and params rows", run(x0=np.zeros((2, 6)), params=np.tile(p, (3, 1))),
         "x0 and params give different numbers of robots: [2, 3]; give one row each or a "
         "single shared row"),
        ("x0 finite", run(x0=nan_x0),
         "x0 must be finite; got [[nan, 0.0, 0.0, 0.0, 0.0, 0.0]]"),
        ("params shape", run(params=np.zeros(3)),
         f"params must have shape ({n},) or (N, {n}) (PARAM_NAMES order); got (3,)"),
        ("params finite", run(params=np.where(np.arange(n) == 0, np.nan, p)),
         "params must be finite"),
        ("constant reference shape", run(reference=np.zeros(5)),
         "reference must have shape (6,) or (1, 6); got (5,)"),
        ("callable reference shape", run(reference=lambda t: np.zeros(5)),
         "reference(0) must have shape (6,) or (1, 6); got (5,)"),
        ("controller type", run(controller="lqr"),
         "controller must be a twipkit Controller; got str"),
        ("delay_ticks", run(delay_ticks=-1),
         "delay_ticks must be a non-negative integer; got -1"),
        ("delay_ticks not whole", run(delay_ticks=2.5),
         "delay_ticks must be a non-negative integer; got 2.5"),
        ("fall_limit zero", run(fall_limit=0.0), "fall_limit must be in (0, pi] rad; got 0.0"),
        ("x0 of five states", run(x0=np.zeros(5)),
         "x0 must have shape (6,) or (N, 6) with N = 1 (states x, v, psi, psi_dot, phi, "
         "phi_dot); got (5,)"),
        ("a plant of one's own", lambda: simulate(_MyPlant(), lqr, duration=0.02, x0=X0),
         "the engine cannot run this configuration: plant _MyPlant is not compiled (the "
         "plant, actuator and sensors must be built-in laws; a controller, estimator or "
         "reference law of one's own runs in Python between ticks)"),
        ("fall_limit", run(fall_limit=4.0), "fall_limit must be in (0, pi] rad; got 4.0"),
        ("duration type", run(duration="long"),
         "duration must be a number of seconds; got 'long'"),
        ("duration sign", run(duration=-1.0), "duration must be positive seconds; got -1.0"),
        ("record_every", run(record_every=0),
         "record_every must be a positive integer; got 0"),
        ("record_every True", run(record_every=True),
         "record_every must be a positive integer; got True"),
        ("substeps", run(substeps=0), "substeps must be a positive integer; got 0"),
        ("substeps True", run(substeps=True), "substeps must be a positive integer; got True"),
        ("disturbance type", run(disturbances=[1.0]),
         "disturbances must be ForceDisturbance objects; got float"),
        ("actuator type", run(actuator="ideal"),
         "the engine cannot run this configuration: actuator str is not compiled (the "
         "plant, actuator and sensors must be built-in laws; a controller, estimator or "
         "reference law of one's own runs in Python between ticks)"),
        ("backend", run(backend="python"),
         "backend must be 'auto' (the compiled engine; the numpy loop 'python' was removed: "
         "to run the engine as plain Python for debugging, set NUMBA_DISABLE_JIT=1); got "
         "'python'"),
        ("per-robot magnitudes", run(x0=np.zeros((2, 6)), disturbances=[
            force_pulse(start=0.0, duration=0.01, force=[1.0, 2.0, 3.0])]),
         "a disturbance with per-robot magnitudes has 3 values; the batch has 2 robots"),
        ("Stepper dt against the controller's", stepper(dt=0.01),
         "dt = 0.01 s disagrees with the controller's period 0.005 s; give one or make them "
         "agree"),
        ("Stepper without dt or controller", stepper(controller=None),
         "give dt (s) or a controller (whose period is the tick)"),
        ("Stepper dt type", stepper(controller=None, dt="fast"),
         "dt must be a positive number of seconds; got 'fast'"),
        ("Stepper dt sign", stepper(controller=None, dt=-1),
         "dt must be a positive number of seconds; got -1.0"),
        ("Stepper batch", stepper(batch=0), "batch must be a positive integer; got 0"),
        ("Stepper batch against x0", stepper(batch=2, x0=np.zeros((3, 6))),
         "batch = 2 robots, but x0/params give 3"),
        ("Stepper estimator without sensors",
         stepper(estimator=ComplementaryEstimator.from_params(model.params, dt=DT, a=0.98)),
         "an estimator needs sensors; give sensors=..."),
        ("reset_robots mask", lambda: Stepper(model, lqr, x0=X0).reset_robots([True, False],
                                                                                np.zeros((1, 6))),
         "robots must be a boolean mask of shape (1,); got (2,)"),
        ("reset_robots x0", lambda: Stepper(model, lqr, x0=X0).reset_robots([True],
                                                                             np.zeros(6)),
         "x0 must be finite, one row of 6 per restarting robot (1, 6); got (6,)"),
        ("advance ticks", lambda: Stepper(model, lqr, x0=X0).advance(ticks=0),
         "ticks must be a positive integer; got 0"),
        ("advance while a tick is held", held_then(lambda s: s.advance()),
         "a tick begun with hold() is open: close it with accept()"),
        ("advance without controller or commands", lambda: bare().advance(),
         "this Stepper has no controller: give commands (N, 2)"),
        ("hold without controller or commands", lambda: bare().hold(),
         "this Stepper has no controller: give commands (N, 2)"),
        ("command without controller", lambda: bare().command(),
         "this Stepper has no controller to ask for a command"),
        ("accept without hold", lambda: Stepper(model, lqr, x0=X0).accept(X0[None],
                                                                          np.zeros((1, 2))),
         "accept() closes a tick that hold() began; call hold()"),
        ("commands shape", lambda: bare().advance(np.zeros(3)),
         "commands must have shape (1, 2) (left, right per robot); got (3,)"),
        ("commands finite", lambda: bare().advance([np.nan, 0.0]), "commands must be finite"),
        ("hold with a lagging actuator",
         lambda: Stepper(model, lqr, x0=X0, actuator=TorqueActuator(torque_limit=5.0,
                                                                 time_constant=0.01)
                         ).hold(),
         "an externally integrated tick needs an ideal actuator (a lag or a PWM driver "
         "changes the input within it)"),
        ("force target", lambda: application_vector("head"),
         "a force acts on one of ['body', 'left', 'right', 'wheels']; got 'head'"),
        ("force height without com_height", lambda: application_vector("body", height=0.1),
         "a force at a height needs the robot's com_height (a physical robot); got none"),
        ("force value", lambda: force_step(start=0.0, force=[[1.0]]),
         "step force must be a finite number (N) or one per robot; got [[1.0]]"),
        ("force height off the body", lambda: force_step(start=0.0, force=1.0, on="wheels",
                                                         height=0.1),
         "a force height applies to on='body' only; got on='wheels' with height=0.1"),
        ("varied base", lambda: varied_params(np.zeros(3)),
         f"base parameters must be a ({len(PARAM_NAMES)},) vector; got (3,)"),
        ("varied lengths", lambda: varied_params(p, mass_scale=[1.0, 2.0],
                                                 inertia_scale=[1.0, 2.0, 3.0]),
         "per-robot variations must all have the same length (the number of robots); got "
         "lengths {'mass_scale': 2, 'inertia_scale': 3}"),
        ("varied lengths against batch", lambda: varied_params(p, mass_scale=[1.0, 2.0],
                                                               batch=3),
         "per-robot variations must all have the same length (the number of robots, 3); got "
         "lengths {'mass_scale': 2, 'inertia_scale': 1}"),
        ("varied factors", lambda: varied_params(p, inertia_scale=[1.0, 0.0]),
         "inertia_scale must be positive factors; got [1.0, 0.0]"),
        ("varied slope", lambda: varied_params(p, slope=2.0),
         "slope must be in (-pi/2, pi/2) rad; got 2.0"),
        ("pulse duration", lambda: force_pulse(start=0.0, duration=-0.01, force=1.0),
         "pulse duration (s) must be positive; got -0.01"),
        ("impulse duration", lambda: force_impulse(start=0.0, impulse=1.0, duration=0.0),
         "impulse duration (s) must be positive; got 0.0"),
        ("force height value", lambda: application_vector("body", height="high",
                                                          com_height=0.2),
         "force height (m above the axle) must be a number; got 'high'"),
        ("force com_height value", lambda: application_vector("body", height=0.1,
                                                              com_height=-0.2),
         "com_height (m) must be positive; got -0.2"),
        ("ramp reference batch (simulate)", run(
            x0=np.zeros((2, 6)), reference=RampReference(np.zeros((3, 6)), np.zeros(6))),
         "reference must have shape (6,) or (2, 6); got (3, 6)"),
        ("ramp reference batch (Stepper)", stepper(
            x0=np.zeros((2, 6)), reference=RampReference(np.zeros(6), np.zeros((3, 6)))),
         "reference must have shape (6,) or (2, 6); got (3, 6)"),
        ("Stepper dt zero", stepper(controller=None, dt=0.0),
         "dt must be a positive number of seconds; got 0.0"),
        ("Stepper dt within 1e-9 but not 1e-12 of the controller's",
         stepper(dt=DT * (1 + 1e-10)),
         f"dt = {DT * (1 + 1e-10)!r} s disagrees with the controller's period 0.005 s; give "
         "one or make them agree"),
        ("Stepper batch True", stepper(batch=True), "batch must be a positive integer; got True"),
        ("a run with a sensor of one's own", run(sensors=[_MyGyro(rate_hz=None)]),
         "the engine cannot run this configuration: sensor _MyGyro is not compiled (the "
         "plant, actuator and sensors must be built-in laws; a controller, estimator or "
         "reference law of one's own runs in Python between ticks)"),
        ("Stepper with a sensor of one's own", stepper(sensors=[_MyGyro(rate_hz=None)]),
         "the engine cannot run this configuration: sensor _MyGyro is not compiled"),
        ("advance ticks True", lambda: Stepper(model, lqr, x0=X0).advance(ticks=True),
         "ticks must be a positive integer; got True"),
        ("accept with XY alone of the wrong shape",
         held_then(lambda s: s.accept(X0[None], np.zeros((1, 3)))),
         "state must have shape (1, 6) and XY (1, 2); got (1, 6) and (1, 3)"),
        ("varied slope at a right angle", lambda: varied_params(p, slope=math.pi / 2),
         f"slope must be in (-pi/2, pi/2) rad; got {math.pi / 2!r}"),
        *_offline_refusals(model, lqr),
    ]


class _MyPlant:
    """A plant of one's own: the engine has no compiled law of it."""

    name = "mine"
    input_unit = "N m"


class _MyGyro(Gyro):
    """A sensor of one's own (a subclass is another law: the engine has none of it)."""


def _offline_refusals(model, lqr):
    """The offline steppers' and estimate_offline's checks (sim/engine/offline.py); a
    class of one's own is refused with why_not's reason, "<what> <Class> is not compiled"."""
    from twipkit.estimation.base import Estimator
    from twipkit.model import load_model
    from twipkit.sim.actuators import IdealActuator, PWMMotorDriver
    from twipkit.sim.engine import ActuatorSteps, EstimatorSteps
    from twipkit.sim.engine.offline import disturbance_forces

    class MyController(Controller):
        def step(self, t, observation, reference):
            return np.zeros(2)                  # not (N, 2)

    class MyEstimator(Estimator):
        required_measurements = ("gyro_pitch",)

        def update(self, t, measurements, command):
            return np.zeros(6)

    class MyActuator(IdealActuator):
        pass

    est = ComplementaryEstimator(dt=0.01, a=0.98, encoders=False)
    good = {"accel_forward": np.zeros(4), "accel_up": np.full(4, 9.81),
            "gyro_pitch": np.zeros(4)}
    acc = [Accelerometer(rate_hz=None, mount_height=0.1)]
    return [
        ("ControllerSteps type", lambda: ControllerSteps("lqr"),
         "controller must be a Controller (twipkit.control); got str"),
        ("ControllerSteps of one's own", lambda: ControllerSteps(MyController(dt=DT)),
         "ControllerSteps runs built-in controllers' compiled laws; controller MyController "
         "is not compiled (call its own step)"),
        ("ControllerSteps batch", lambda: ControllerSteps(lqr, batch=0),
         "batch must be a positive integer; got 0"),
        ("ControllerSteps batch True", lambda: ControllerSteps(lqr, batch=True),
         "batch must be a positive integer; got True"),
        ("ControllerSteps batch not whole", lambda: ControllerSteps(lqr, batch=2.5),
         "batch must be a positive integer; got 2.5"),
        ("ControllerSteps reset batch", lambda: ControllerSteps(lqr).reset(True),
         "batch must be a positive integer; got True"),
        ("ControllerSteps reset batch not whole", lambda: ControllerSteps(lqr).reset(2.5),
         "batch must be a positive integer; got 2.5"),
        ("ControllerSteps shapes", lambda: ControllerSteps(lqr, batch=2).step(
            0.0, np.zeros((3, 6))),
         "observation and reference must have shape (2, 6) for the 2 robots; got (3, 6) and "
         "(3, 6)"),
        ("ControllerSteps reference shape alone", lambda: ControllerSteps(lqr, batch=2).step(
            0.0, np.zeros((2, 6)), np.zeros((3, 6))),
         "observation and reference must have shape (2, 6) for the 2 robots; got (2, 6) and "
         "(3, 6)"),
        ("EstimatorSteps type", lambda: EstimatorSteps("kalman"),
         "estimator must be an Estimator (twipkit.estimation); got str"),
        ("EstimatorSteps of one's own", lambda: EstimatorSteps(MyEstimator(dt=DT)),
         "EstimatorSteps runs built-in estimators' compiled laws; estimator MyEstimator is "
         "not compiled (call its own update)"),
        ("EstimatorSteps keys without what it reads", lambda: EstimatorSteps(
            est, keys=("gyro_pitch",)),
         "estimator needs measurements ['gyro_pitch', 'accel_forward', 'accel_up']; missing "
         "['accel_forward', 'accel_up'] (given ['gyro_pitch'])"),
        ("EstimatorSteps batch", lambda: EstimatorSteps(est, batch=0),
         "batch must be a positive integer; got 0"),
        ("ActuatorSteps of one's own", lambda: ActuatorSteps(MyActuator(), model, h=1e-3),
         "ActuatorSteps runs built-in actuators' compiled laws; actuator MyActuator is not "
         "compiled"),
        ("ActuatorSteps PWM on a published linear plant", lambda: ActuatorSteps(
            PWMMotorDriver(nominal_voltage=12.0),
            LinearPlant(load_model("arduino_pd").linearize()), h=1e-3),
         "ActuatorSteps runs built-in actuators' compiled laws; a PWM driver on a published "
         "linear plant (no motor model)"),
        ("ActuatorSteps request shape", lambda: ActuatorSteps(None, model, h=1e-3).duty(
            np.zeros((2, 2))),
         "request must have shape (1, 2); got (2, 2)"),
        ("ActuatorSteps latched request shape", lambda: ActuatorSteps(
            None, model, h=1e-3).set_request(np.zeros((2, 2))),
         "request must have shape (1, 2); got (2, 2)"),
        ("ActuatorSteps state shape", lambda: ActuatorSteps(None, model, h=1e-3).apply(
            np.zeros((2, 6))),
         "state must have shape (1, 6); got (2, 6)"),
        ("EstimatorSteps batch True", lambda: EstimatorSteps(est, batch=True),
         "batch must be a positive integer; got True"),
        ("disturbance_forces batch True", lambda: disturbance_forces([], 0.0, batch=True),
         "batch must be a positive integer; got True"),
        ("disturbance_forces batch not whole", lambda: disturbance_forces([], 0.0, batch=2.5),
         "batch must be a positive integer; got 2.5"),
        ("disturbance_forces batch zero", lambda: disturbance_forces([], 0.0, batch=0),
         "batch must be a positive integer; got 0"),
        ("SensorSteps batch", lambda: SensorSteps(acc, model, dt=DT, batch=0),
         "batch must be a positive integer; got 0"),
        ("SensorSteps batch True", lambda: SensorSteps(acc, model, dt=DT, batch=True),
         "batch must be a positive integer; got True"),
        ("SensorSteps substep derivative shape", _second_read_with_short_substep_xdot(model),
         "substep_xdot must be finite, of shape (1, 4, 6) or (4, 6) (the 4 RK4 substep "
         "boundaries between ticks, substeps = 5); got (1, 3, 6)"),
        ("SensorSteps dt", lambda: SensorSteps(acc, model, dt=0.0),
         "dt (s) must be positive; got 0.0"),
        ("SensorSteps without sensors", lambda: SensorSteps([], model, dt=DT),
         "SensorSteps needs at least one sensor; got none"),
        ("SensorSteps state shape", lambda: SensorSteps(acc, model, dt=DT).read(
            0.0, np.zeros((2, 6)), np.zeros(6)),
         "state x must be finite, of shape (1, 6) or (6,); got (2, 6)"),
        ("SensorSteps derivative shape", lambda: SensorSteps(acc, model, dt=DT).read(
            0.0, X0, np.zeros((2, 6))),
         "derivative xdot must be finite, of shape (1, 6) or (6,); got (2, 6)"),
        ("SensorSteps accelerometer without xdot", lambda: SensorSteps(acc, model, dt=DT
                                                                       ).read(0.0, X0),
         "the accelerometer needs the state derivative; give xdot (N, 6)"),
        ("SensorSteps substep states on the first read", lambda: SensorSteps(
            Gyro(rate_hz=1000.0), model, dt=DT, substeps=5).read(0.0, X0,
                                                                 substep_states=np.zeros((4, 6))),
         "substep_states on the first read: the run starts at it, with no substep boundaries "
         "before it"),
        ("SensorSteps substep states on the first read (one boundary)", lambda: SensorSteps(
            Gyro(rate_hz=1000.0), model, dt=0.002, substeps=2).read(
                0.0, X0, substep_states=np.zeros((1, 6))),
         "substep_states on the first read: the run starts at it, with no substep boundaries "
         "before it"),
        ("SensorSteps fast gyro without substep states (one boundary)",
         _second_read_without_substep_states(model),
         "the gyro (1000 Hz, readout 'latest') sample(s) faster than the ticks (dt = 0.002 "
         "s): inside simulate it samples at the 1 RK4 substep boundaries between ticks too "
         "(substeps = 2), so a read from the tick states alone would differ; give those "
         "states as substep_states (1, 1, 6)"),
        ("SensorSteps fast accelerometer without substep_xdot (one boundary)",
         _second_read_without_substep_xdot(model),
         "the accelerometer samples between ticks and needs the state derivative there; give "
         "substep_xdot (1, 1, 6)"),
        ("estimate_offline readings of three axes", lambda: estimate_offline(
            est, {key: np.zeros((2, 3, 4)) for key in good}),
         "readings must all have one shape, (T,) or (N, T) with T >= 1; got "
         "[('accel_forward', (2, 3, 4)), ('accel_up', (2, 3, 4)), ('gyro_pitch', (2, 3, 4))]"),
        ("estimate_offline empty readings", lambda: estimate_offline(
            est, {key: np.zeros(0) for key in good}),
         "readings must all have one shape, (T,) or (N, T) with T >= 1; got "
         "[('accel_forward', (0,)), ('accel_up', (0,)), ('gyro_pitch', (0,))]"),
        ("estimate_offline type", lambda: estimate_offline("kalman", good),
         "estimator must be an Estimator (twipkit.estimation); got str"),
        ("estimate_offline no readings", lambda: estimate_offline(est, {}),
         "readings must be a non-empty dict of measurement key -> array (T,) or (N, T)"),
        ("estimate_offline unknown key", lambda: estimate_offline(est, dict(good, sonar=[0.0])),
         "readings has unknown keys ['sonar']; measurement keys are "
         f"{list(_measurement_keys())}"),
        ("estimate_offline commands", lambda: estimate_offline(est, good,
                                                               commands=np.zeros((3, 2))),
         "commands must be finite, of shape (4, 2); got (3, 2)"),
        ("estimate_offline own estimator shape", lambda: estimate_offline(
            MyEstimator(dt=DT), {"gyro_pitch": np.zeros(3)}),
         "estimator.update must return shape (1, 6); got (6,)"),
        ("an estimator of one's own returning one row", lambda: simulate(
            model, lqr, duration=0.01, x0=X0, sensors=[Gyro(rate_hz=None)],
            estimator=MyEstimator(dt=DT)),
         "estimator.update must return shape (1, 6); got (6,)"),
        ("Stepper with an estimator of one's own and no sensors", lambda: Stepper(
            model, lqr, x0=X0, estimator=MyEstimator(dt=DT)),
         "an estimator needs sensors; give sensors=..."),
        ("a Python controller's command shape", lambda: simulate(
            model, MyController(dt=DT), duration=0.01, x0=X0),
         "controller.step must return shape (1, 2) (left, right per robot); got (2,)"),
    ]


def _second_read_with_short_substep_xdot(model):
    """A 1 kHz accelerometer under a 200 Hz loop with 5 substeps, given 3 derivatives
    between ticks where there are 4 boundaries."""
    from twipkit.sim.engine import SensorSteps

    def go():
        steps = SensorSteps(Accelerometer(rate_hz=1000.0, mount_height=0.1), model,
                            dt=0.005, substeps=5)
        steps.read(0.0, X0, np.zeros(6))
        steps.read(0.005, X0, np.zeros(6), substep_states=np.zeros((4, 6)),
                   substep_xdot=np.zeros((3, 6)))
    return go


def _second_read_without_substep_states(model):
    """A 1 kHz gyro under a 500 Hz loop with 2 RK4 substeps: one boundary between ticks,
    so the second read needs the state there."""
    from twipkit.sim.engine import SensorSteps

    def go():
        steps = SensorSteps(Gyro(rate_hz=1000.0), model, dt=0.002, substeps=2)
        steps.read(0.0, X0)
        steps.read(0.002, X0)
    return go


def _second_read_without_substep_xdot(model):
    """A 1 kHz accelerometer under a 500 Hz loop with 2 RK4 substeps: one boundary between
    ticks, where it samples too, so the second read needs the derivative there."""
    from twipkit.sim.engine import SensorSteps

    def go():
        steps = SensorSteps(Accelerometer(rate_hz=1000.0, mount_height=0.1), model,
                            dt=0.002, substeps=2)
        steps.read(0.0, X0, np.zeros(6))
        steps.read(0.002, X0, np.zeros(6), substep_states=np.zeros((1, 6)))
    return go


def _measurement_keys():
    """Every measurement key the sensors can give, sorted (the README's sensor table)."""
    return ("accel_forward", "accel_up", "gyro_pitch", "gyro_yaw", "tilt", "wheel_left",
            "wheel_right")


def test_every_refusal_names_what_was_expected_and_what_was_given(model, lqr):
    from twipkit.errors import TwipError

    wrong = []
    for what, call, message in _refusals(model, lqr):
        try:
            call()
        except TwipError as err:
            if str(err) != message:
                wrong.append(f"{what}: {err}")
        else:
            wrong.append(f"{what}: not refused")
    assert not wrong, "\n".join(wrong)


def test_actuator_steps_with_robot_parameters_latch_the_request_itself(model):
    # ActuatorSteps.duty: the PWM driver's duty, "else the request itself"; per-robot
    # parameters (params, PARAM_NAMES order) do not change an ideal actuator's latch
    from twipkit.sim.engine import ActuatorSteps

    request = np.array([[0.3, -1.2], [2.0, 0.0]])
    steps = ActuatorSteps(None, model, batch=2, h=1e-3,
                          params=np.tile(model.param_vector(), (2, 1)))
    np.testing.assert_array_equal(steps.duty(request), request)


# --------------------------------------------------------------------------- disturbances

def test_force_targets_map_to_body_and_wheel_forces():
    # application_vector's docstring: the body (at G), one wheel centre, or both wheel
    # centres split equally, as (f_body, f_left, f_right)
    from twipkit.sim.disturbances import application_vector

    np.testing.assert_array_equal(application_vector("body"), [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(application_vector("left"), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(application_vector("right"), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(application_vector("wheels"), [0.0, 0.5, 0.5])


def test_a_disturbance_describes_itself_as_given():
    one = force_pulse(start=0.1, duration=0.05, force=3.0, on="left").describe()
    assert one == {"kind": "pulse", "on": "left", "height": None, "start": 0.1,
                   "duration": 0.05, "force": 3.0}
    per_robot = force_step(start=0.2, force=[1.0, 2.0]).describe()
    assert per_robot["force"] == [1.0, 2.0] and per_robot["duration"] is None


def test_an_impulse_at_a_height_keeps_its_height():
    # force_impulse: impulse / duration N over duration s, at height m above the axle
    # (body only); the height moves part of the force into the wheels (application_vector)
    from twipkit.sim.disturbances import application_vector

    imp = force_impulse(start=0.0, impulse=1.0, duration=0.1, height=0.3, com_height=0.2)
    assert imp.height == 0.3
    assert imp.describe()["force"] == pytest.approx(10.0, rel=1e-15)
    np.testing.assert_array_equal(imp.vector,
                                  application_vector("body", height=0.3, com_height=0.2))
    assert not np.array_equal(imp.vector, application_vector("body"))


def test_varied_params_accept_any_slope_below_a_right_angle(model):
    # varied_params: slope in (-pi/2, pi/2) rad; 1.2 rad (69 degrees) is inside
    from twipkit.params import PARAM_NAMES
    from twipkit.sim.disturbances import varied_params

    rows = varied_params(model.param_vector(), slope=[1.2, -1.5])
    np.testing.assert_array_equal(rows[:, PARAM_NAMES.index("slope")], [1.2, -1.5])


class _ZeroCommand(Controller):
    """A controller of one's own (no compiled law): zero on both wheels."""

    def step(self, t, observation, reference):
        return np.zeros((observation.shape[0], 2))


def test_progress_of_a_run_with_a_python_controller_counts_ticks_done(model):
    """progress(ticks_done, ticks_total): every hundredth of the run, the last at the end."""
    calls = []
    simulate(model, _ZeroCommand(dt=DT), duration=200 * DT, x0=np.zeros(6),
             progress=lambda done, total: calls.append((done, total)))
    # 200 ticks, reported every 2: after ticks 2, 4, ..., 200; then once more at the end
    assert calls[:100] == [(k, 200) for k in range(2, 201, 2)]
    assert calls[100:] == [(200, 200)]


def test_a_tilt_sensor_without_a_range_does_not_saturate(model, lqr):
    """TiltSensor(range=None): the reading follows the tilt however large (no clip)."""
    from twipkit.sim.sensors import TiltSensor

    x0 = np.zeros(6)
    x0[4] = 1.2                                   # 69 deg: beyond any tilt sensor's range
    res = simulate(model, lqr, duration=DT, x0=x0, fall_limit=1.5,
                   sensors=[TiltSensor(rate_hz=None, resolution=0.0)])
    # the first reading is taken at t = 0, on the initial state (noise-free: resolution 0)
    assert res.measurements["tilt"][0, 0] == pytest.approx(1.2, abs=1e-12)


# ------------------------------------------------------------ the fresh samples' survivors

def test_varied_params_scale_mass_and_inertias_per_robot(model):
    # varied_params: the body's mass times mass_scale, its three inertias times
    # inertia_scale, per robot; RobotParams.scaled does the same to one robot (docstring)
    from twipkit.params import PARAM_NAMES
    from twipkit.sim.disturbances import varied_params

    base = model.param_vector()
    rows = varied_params(base, mass_scale=[2.0, 1.0], inertia_scale=[1.5, 0.5])
    for row, (m, i) in zip(rows, [(2.0, 1.5), (1.0, 0.5)], strict=True):
        scaled = model.params.scaled(body_mass=m, body_inertia=i)
        np.testing.assert_array_equal(row, np.array(scaled.vector(), dtype=float))
        for name in ("inertia_pitch", "inertia_yaw", "inertia_roll"):
            k = PARAM_NAMES.index(name)
            assert row[k] == base[k] * i               # and by hand: times the factor


def test_simulate_reference_splits_a_tick_at_a_force_switch(model):
    # simulate_reference: each tick integrated by solve_ivp, split at the disturbances'
    # switching times. A 4 N push on the body from 2.5 ms to 12.5 ms (both inside a 5 ms
    # tick) on the linearised robot with no command: x' = A x + E f(t) from rest, whose
    # exact solution is x(T) = e^(A (T - t1)) (int_0^(t1 - t0) e^(A s) ds) E f, from the
    # block matrix exponential expm([[A, E f], [0, 0]] tau) (Van Loan), computed here
    from scipy.linalg import expm

    from twipkit.control.playback import CommandPlayback
    from twipkit.sim.engine import simulate_reference

    lin = model.linearize()
    plant = LinearPlant(lin)
    t0, t1, T, F = 0.0025, 0.0125, 0.02, 4.0
    push = force_pulse(start=t0, duration=t1 - t0, force=F)       # on the body, at G
    res = simulate_reference(plant, CommandPlayback(np.zeros((5, 2)), dt=DT), duration=T,
                             x0=np.zeros(6), disturbances=(push,), fall_limit=math.pi)
    A, Ef = lin.A, lin.E @ push.vector * F
    M = np.zeros((7, 7))
    M[:6, :6], M[:6, 6] = A, Ef
    during = expm(M * (t1 - t0))[:6, 6]                 # the state at t1, from rest at t0
    exact = expm(A * (T - t1)) @ during
    assert res.t[-1] == pytest.approx(T, abs=1e-15)
    # solve_ivp at rtol 1e-10, atol 1e-12 on states of order 1e-4: 1e-9 of the largest
    # entry leaves room; applying the push over the whole first tick (no split) is off by
    # a quarter of it
    np.testing.assert_allclose(res.states[0, -1], exact, rtol=0,
                               atol=1e-9 * np.max(np.abs(exact)))


def test_simulate_reference_runs_a_python_controller_on_the_reference(model):
    # simulate_reference with a controller of one's own: its step gets each tick's
    # reference, the run records it, and SimResult.kernel names the Python part
    from twipkit.sim.engine import simulate_reference

    seen = []

    class Hold(Controller):
        def step(self, t, observation, reference):
            seen.append(np.array(reference))
            return np.zeros((observation.shape[0], 2))

    r = np.array([0.2, 0.0, 0.1, 0.0, 0.0, 0.0])
    res = simulate_reference(model, Hold(dt=DT), duration=3 * DT, x0=np.zeros(6), reference=r)
    assert res.kernel == "compiled laws+python controller+solve_ivp DOP853"
    np.testing.assert_array_equal(res.references[0], np.tile(r, (4, 1)))
    assert len(seen) == 4 and all(np.array_equal(s, r[None]) for s in seen)


def test_stepper_hold_asks_a_reference_law_of_ones_own(model, lqr):
    # Stepper.hold: the controller's request, on the state and the reference there, held
    # over the tick (ideal actuator, no delay): the law written out in this file on the
    # ReferenceLaw's reference
    s = Stepper(model, lqr, x0=X0, reference=_Ahead())
    r = np.zeros((1, 6))
    r[0, 0] = X0[0] + 0.5
    np.testing.assert_allclose(s.hold(), _law(lqr, X0, r), rtol=1e-12, atol=1e-12)


def test_stepper_reset_keeps_its_robots(model, lqr):
    # Stepper.reset(x0): back to t = 0 at the new state; a (6,) state is every robot's,
    # and the robots are those the Stepper was built with
    s = Stepper(model, lqr, x0=np.array([[0, 0, 0, 0, 0.05, 0], [0, 0, 0, 0, -0.05, 0]]))
    s.advance(ticks=2)
    new = np.array([0.1, 0.0, 0.0, 0.0, 0.02, 0.0])
    s.reset(new)
    assert s.batch == 2 and s.t == 0.0
    np.testing.assert_array_equal(s.state, np.vstack([new, new]))
    np.testing.assert_allclose(s.command(), _law(lqr, np.vstack([new, new]), np.zeros(6)),
                               rtol=1e-12, atol=1e-12)


def test_a_robot_restarted_at_t0_reads_as_a_fresh_one(model, lqr):
    # reset_robots: a restarted robot's sensors are sampled again at its new state with the
    # normals of each sensor's latest sample, "so its next ticks are those of a fresh robot
    # started at x0": at t = 0 (one sample taken) the readings equal a new Stepper's there
    def sensors():
        return [Gyro(rate_hz=None, noise_std=0.01, seed=7)]

    new = np.array([0.0, 0.0, 0.0, 0.0, 0.03, 0.4])
    s = Stepper(model, lqr, x0=X0, sensors=sensors())
    s.reset_robots([True], new[None])
    fresh = Stepper(model, lqr, x0=new, sensors=sensors())
    assert s.readings["gyro_pitch"][0] != new[5]           # noisy: the normals matter
    assert set(s.readings) == set(fresh.readings) == {"gyro_pitch", "gyro_yaw"}
    for key in fresh.readings:
        np.testing.assert_array_equal(s.readings[key], fresh.readings[key])
    s.advance(ticks=3)
    fresh.advance(ticks=3)
    np.testing.assert_array_equal(s.readings["gyro_pitch"], fresh.readings["gyro_pitch"])


def test_the_q_controller_starts_its_estimate_at_the_first_observation(model):
    # QParamController(initial_estimate=...): after reset Q's state is zero and the
    # observer's estimate starts at the first observation's drive states ("observation")
    # or at zero ("zero"); the first tick's drive command is u_c = Ck xk + Dk e (the
    # class docstring), written out here on each start
    from tests.test_youla import MODERATE
    from twipkit.control.state_feedback import DRIVE_INDEX
    from twipkit.control.youla import QParamController, qparam_design

    upright = model.linearize()
    dt = 1e-3
    d = qparam_design(upright, dt=dt, q=0.0, **MODERATE)
    x = np.array([[0.05, 0.1, 0.0, 0.0, 0.02, -0.1]])        # no yaw: u = (u_c, u_c)
    x_op = d.model.state_vector()
    e = x[0, [["x", "v", "psi", "psi_dot", "phi", "phi_dot"].index(o)   # y - r, r = 0
              for o in d.outputs]]
    xk = np.zeros(d.Ak.shape[0])
    xk[:4] = (x[0] - x_op)[list(DRIVE_INDEX)]
    u_op = np.asarray(d.model.operating_input, dtype=float)
    for start, state in (("observation", xk), ("zero", np.zeros_like(xk))):
        u_c = float((d.Ck @ state + d.Dk @ e)[0])
        u = ControllerSteps(QParamController(d, dt=dt, initial_estimate=start)).step(0.0, x)
        # sums of a few terms of order 1e2-1e4: rounding only
        np.testing.assert_allclose(u[0], u_op + u_c, rtol=1e-12, atol=1e-9)
    assert abs(float((d.Ck @ xk)[0])) > 1e-3              # the two starts differ


def test_varied_params_of_a_whole_number_vector_are_float_rows(model):
    # varied_params: base, the (19,) parameter vector, as numbers; the rows are float, the
    # body's mass times mass_scale (a vector typed as whole numbers is not truncated)
    from twipkit.params import PARAM_NAMES
    from twipkit.sim.disturbances import varied_params

    base = list(range(1, len(PARAM_NAMES) + 1))
    rows = varied_params(base, mass_scale=[1.5, 0.5], slope=[0.1, 0.0])
    assert rows.dtype == np.float64
    m, a = PARAM_NAMES.index("body_mass"), PARAM_NAMES.index("slope")
    assert rows[:, m].tolist() == [1.5 * (m + 1), 0.5 * (m + 1)]
    assert rows[:, a].tolist() == [0.1, 0.0]


def test_the_course_follower_runs_compiled_a_law_of_ones_own_in_python(model, lqr):
    # simulate's reference: the course follower compiled in the tick loop, a ReferenceLaw of
    # one's own in Python between kernel calls, "SimResult.kernel says which"
    from twipkit.sim.course import Course, CourseFollower
    class Still(ReferenceLaw):
        def reset(self, batch):
            pass

        def __call__(self, t, x, XY):
            return np.zeros_like(x)

    course = Course([[0, 0], [1, 0]], speed=0.5, lookahead=0.3)
    assert simulate(model, lqr, duration=0.02, x0=np.zeros(6),
                    reference=CourseFollower(course)).kernel == "compiled"
    assert simulate(model, lqr, duration=0.02, x0=np.zeros(6),
                    reference=Still()).kernel == "compiled+python reference"


def test_progress_never_passes_the_ticks_total(model):
    """progress(ticks_done, ticks_total): 50 ticks reported every tick, the last at the end;
    never more done than there are."""
    calls = []
    simulate(model, _ZeroCommand(dt=DT), duration=50 * DT, x0=np.zeros(6),
             progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 50) for k in range(1, 51)] + [(50, 50)]


def test_simulate_reference_meets_its_tolerances_over_long_ticks(model):
    # simulate_reference integrates each tick adaptively to rtol 1e-10, atol 1e-12 (its
    # defaults): over 0.5 s ticks (where one fixed step would be far off: the linearised
    # robot's unstable pole is near 5 rad/s, 2.5 per tick) the open-loop linearised robot
    # from a 1 mrad tilt follows x(t) = e^(A t) x0, computed here by matrix exponential
    from scipy.linalg import expm

    from twipkit.control.playback import CommandPlayback
    from twipkit.sim.engine import simulate_reference

    lin = model.linearize()
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 1e-3, 0.0])
    res = simulate_reference(LinearPlant(lin), CommandPlayback(np.zeros((3, 2)), dt=0.5),
                             duration=1.0, x0=x0, fall_limit=math.pi)
    for k, t in enumerate(res.t):
        exact = expm(lin.A * t) @ x0
        # the tolerances' own size on states of order 1e-3 to 0.1, with room: 1e-8 of the
        # largest entry (an atol of 1 leaves errors of a percent)
        np.testing.assert_allclose(res.states[0, k], exact, rtol=0,
                                   atol=1e-8 * np.max(np.abs(exact)))


def test_simulate_reference_integrates_with_the_method_given(model):
    # simulate_reference(method=...) is solve_ivp's method: at a loose tolerance RK23 and
    # RK45 take other steps, so their states differ (beyond rounding), each within its
    # tolerance of the exact x(t) = e^(A t) x0 of the open-loop linearised robot
    from scipy.linalg import expm

    from twipkit.control.playback import CommandPlayback
    from twipkit.sim.engine import simulate_reference

    lin = model.linearize()
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 1e-3, 0.0])
    states = {}
    for method in ("RK23", "RK45"):
        res = simulate_reference(LinearPlant(lin), CommandPlayback(np.zeros((3, 2)), dt=0.5),
                                 duration=1.0, x0=x0, fall_limit=math.pi, rtol=1e-3,
                                 atol=1e-9, method=method)
        assert res.kernel == f"compiled laws+solve_ivp {method}"
        exact = np.array([expm(lin.A * t) @ x0 for t in res.t])
        # rtol 1e-3 per adaptive step over 0.5 s ticks: within a few per cent of the
        # largest entry (the states grow about 12-fold over the run)
        np.testing.assert_allclose(res.states[0], exact, rtol=0,
                                   atol=5e-2 * np.max(np.abs(exact)))
        states[method] = res.states[0]
    gap = np.max(np.abs(states["RK23"] - states["RK45"]))
    assert gap > 1e-9 * np.max(np.abs(states["RK45"]))


def test_actuator_steps_take_one_row_for_every_robot(model):
    # ActuatorSteps.duty / apply: a (2,) request or a (6,) state is every robot's
    from twipkit.sim.engine import ActuatorSteps

    steps = ActuatorSteps(None, model, batch=2, h=1e-3)
    np.testing.assert_array_equal(steps.duty([0.3, -1.2]), [[0.3, -1.2], [0.3, -1.2]])
    steps.set_request([0.5, 0.25])
    np.testing.assert_array_equal(steps.apply(X0), [[0.5, 0.25], [0.5, 0.25]])


def test_a_fast_accelerometer_with_one_substep_needs_no_substep_derivative(model):
    # SensorSteps.read: substep_states and substep_xdot are needed when a sensor is faster
    # than the controller "and substeps > 1"; with one substep there is no boundary between
    # ticks, and an empty substep_states without substep_xdot reads as none given
    from twipkit.sim.engine import SensorSteps

    def steps():
        return SensorSteps(Accelerometer(rate_hz=1000.0, mount_height=0.1), model, dt=0.002,
                           substeps=1)

    x1 = np.array([0.0, 0.0, 0.0, 0.0, 0.05, 0.0])
    xd = np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.2])
    a, b = steps(), steps()
    for s in (a, b):
        s.read(0.0, X0, np.zeros(6))
    ra = a.read(0.002, x1, xd, substep_states=np.zeros((0, 6)))
    rb = b.read(0.002, x1, xd)
    for key in rb:
        np.testing.assert_array_equal(ra[key], rb[key])


def test_the_description_names_the_robot_and_actuator_on_the_tick_kernel(model, lqr):
    # describe_run on the tick kernel (sensors given): the robot's name and the actuator's
    # own describe() when the caller gives neither
    from twipkit.sim.actuators import TorqueActuator

    act = TorqueActuator(torque_limit=5.0, time_constant=0.01)
    res = simulate(model, lqr, duration=0.01, x0=X0, actuator=act,
                   sensors=[Gyro(rate_hz=None)])
    assert res.kernel == "compiled"
    d = res.description
    assert d["robot"] == model.name and d["actuator"] == act.describe()


def test_fast_sensor_reads_come_dt_apart_to_within_1e9_dt_inclusive(model):
    # SensorSteps.read: with a sensor faster than the controller the reads come dt apart
    # "to rounding: within 1e-9 dt, inclusive". dt = 2^-32 / 1e-9 s (0.233 s), for which
    # 1e-9 dt is exactly 2^-32 in floating point, as is (dt + 2^-32) - dt: a read exactly
    # 1e-9 dt late is accepted, one 2 x 2^-32 late refused
    from twipkit.errors import SimulationError
    from twipkit.sim.engine import SensorSteps

    e = 2.0 ** -32
    dt = 0.23283064365386963
    assert 1e-9 * dt == e and (dt + e) - dt == e            # the edge, exactly

    def second_read(t):
        steps = SensorSteps(Gyro(rate_hz=100.0), model, dt=dt)
        steps.read(0.0, X0)
        between = np.zeros((steps.substeps - 1, 6))
        return steps.read(t, X0, substep_states=between)

    assert set(second_read(dt + e)) == {"gyro_pitch", "gyro_yaw"}
    with pytest.raises(SimulationError, match=r"read every tick, dt apart"):
        second_read(dt + 2 * e)


# ------------------------------------------------------------ the seed-23 sample's survivors

def test_a_force_jumps_at_its_start_and_a_pulse_at_its_end():
    # ForceDisturbance.breakpoints: the times where the force jumps (a step: its start)
    assert force_step(start=0.1, force=1.0).breakpoints() == (0.1,)
    assert force_pulse(start=0.1, duration=0.05, force=1.0).breakpoints() == (0.1, 0.1 + 0.05)


def test_a_pulse_at_a_height_keeps_its_height():
    # force_pulse at a height on the body: application_vector's split, the height kept
    from twipkit.sim.disturbances import application_vector

    pulse = force_pulse(start=0.0, duration=0.1, force=2.0, height=0.3, com_height=0.2)
    assert pulse.height == 0.3 and pulse.describe()["height"] == 0.3
    np.testing.assert_array_equal(pulse.vector,
                                  application_vector("body", height=0.3, com_height=0.2))
    # the split written out: (h/d) at G, (1 - h/d)/2 at each wheel centre (module docstring)
    np.testing.assert_allclose(pulse.vector, [1.5, -0.25, -0.25], rtol=1e-15)


def test_ideal_and_sensed_state_feedback_run_on_the_tick_kernel(model, lqr):
    # simulate: one tick loop for every built-in law; SimResult.kernel says what ran
    assert simulate(model, lqr, duration=0.02, x0=X0).kernel == "compiled"
    with_sensor = simulate(model, lqr, duration=0.02, x0=X0, sensors=[Gyro(rate_hz=None)])
    assert with_sensor.kernel == "compiled"


def test_a_robot_restarted_in_place_reads_as_before(model, lqr):
    # reset_robots re-samples with "the normals of each sensor's latest sample": a robot
    # restarted at the state it is in (a noisy gyro: no bias walk, no filter) reads what
    # it read, after several samples too
    s = Stepper(model, lqr, x0=X0, sensors=[Gyro(rate_hz=None, noise_std=0.01, seed=3)])
    s.advance(ticks=4)
    before = s.readings
    s.reset_robots([True], s.state)
    for key in before:
        np.testing.assert_array_equal(s.readings[key], before[key])


def test_progress_on_the_tick_kernel_counts_ticks_done(model, lqr):
    # progress(ticks_done, ticks_total) on the tick kernel (sensors given): about 100
    # calls, rising, never past the total, the last at the end
    calls = []
    simulate(model, lqr, duration=200 * DT, x0=X0, sensors=[Gyro(rate_hz=None)],
             progress=lambda done, total: calls.append((done, total)))
    done = [c[0] for c in calls]
    assert {c[1] for c in calls} == {200} and done[-1] == 200
    assert done == sorted(done) and max(done) <= 200 and 90 <= len(calls) <= 110


def test_a_callable_reference_of_one_row_is_every_robots_on_the_tick_kernel(model, lqr):
    # a callable reference returning (6,) is every robot's: three robots on the tick
    # kernel record it at each tick
    def ref(t):
        return np.array([0.1 + t, 0.0, 0.05, 0.0, 0.0, 0.0])

    res = simulate(model, lqr, duration=0.02, x0=np.zeros((3, 6)), reference=ref,
                   sensors=[Gyro(rate_hz=None)])
    assert res.kernel == "compiled"
    expected = np.array([ref(t) for t in res.t])
    for i in range(3):
        np.testing.assert_array_equal(res.references[i], expected)


def test_sensors_given_as_a_dict_are_its_values(model, lqr):
    # simulate's sensors: a dict of name -> Sensor (build_sensors' form) is its values
    res = simulate(model, lqr, duration=0.01, x0=X0,
                   sensors={"imu": Gyro(rate_hz=None), "tilt": Accelerometer(
                       rate_hz=None, mount_height=0.1)})
    assert set(res.measurements) == {"gyro_pitch", "gyro_yaw", "accel_forward", "accel_up"}
    np.testing.assert_allclose(res.measurements["gyro_pitch"][0], res.states[0, :, 5],
                               rtol=0, atol=1e-15)


def test_the_observer_starts_from_its_initial_state():
    # LinearKalmanObserver(initial_state=...): the estimate before the first measurement;
    # the first tick corrects it once, xhat = x0 + K (y - C x0) (steady-state gain, no
    # prediction before the first measurement: the compiled law's first step), written out
    # here on the deviation from the operating point
    from tests.test_estimators import SENSORS, _observer

    x_init = np.array([0.02, 0.1, 0.0, 0.0, 0.03, -0.2])
    est = _observer(initial_state=x_init)
    readings = {"wheel_left": np.array([0.4]), "wheel_right": np.array([0.4]),
                "gyro_pitch": np.array([0.05]), "tilt": np.array([0.01])}
    assert set(readings) == set(SENSORS)
    xhat = estimate_offline(est, readings)[0]
    R, half = 0.05, 0.10                           # the observer's wheel radius, half track
    measured = {"x": 0.5 * R * (0.4 + 0.4), "psi": R / (2 * half) * (0.4 - 0.4),
                "phi": 0.01, "phi_dot": 0.05}
    y = np.array([measured[o] for o in est.outputs])
    x_op = est._x_op
    dx0 = x_init - x_op
    expected = x_op + dx0 + est.gain @ (y - est.C @ x_op - est.C @ dx0)
    # a few products of order 1: rounding only
    np.testing.assert_allclose(xhat, expected, rtol=0, atol=1e-12)
    # the start shows through: one started at the operating point estimates otherwise
    assert np.max(np.abs(xhat - estimate_offline(_observer(), readings)[0])) > 1e-3


def test_an_observer_without_a_tilt_sensor_takes_its_tilt_from_the_accelerometer():
    # LinearKalmanObserver with an accelerometer and no tilt sensor measures phi as
    # atan2(-forward, up) (laws.tilt_angle's documented formula): the same observer fed that
    # angle from a tilt sensor gives the same estimates (same outputs, variances, gain)
    from tests.test_estimators import _observer

    imu = ("wheel_left", "wheel_right", "gyro_pitch", "accel_forward", "accel_up")
    by_accel = _observer(sensors=imu)
    assert by_accel._source["phi"] == "accelerometer"
    fwd, up = -9.81 * math.sin(0.04), 9.81 * math.cos(0.04)
    n = 5
    wheels = {"wheel_left": np.linspace(0.0, 0.2, n), "wheel_right": np.linspace(0.0, 0.3, n),
              "gyro_pitch": np.full(n, 0.05)}
    got = estimate_offline(by_accel, {**wheels, "accel_forward": np.full(n, fwd),
                                      "accel_up": np.full(n, up)})
    want = estimate_offline(_observer(), {**wheels, "tilt": np.full(n, math.atan2(-fwd, up))})
    # the same arithmetic after one atan2 (rounding only)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.max(np.abs(got[..., 4])) > 0.01              # phi (state 4) shows the tilt


# ------------------------------------------------------------ the seed-24 sample's survivors

def test_end_index_is_the_integer_sample_where_a_fallen_robot_stopped(model):
    # SimResult.end_index (N,) of int: samples 0 .. end_index are a robot's trajectory; on
    # the tick kernel (sensors given), with no command, a robot started upright stays up
    # and one tilted 0.5 rad falls
    from twipkit.control.playback import CommandPlayback

    x0 = np.array([[0, 0, 0, 0, 0.0, 0], [0, 0, 0, 0, 0.5, 0]], dtype=float)
    res = simulate(model, CommandPlayback(np.zeros((1, 2)), dt=DT), duration=1.0, x0=x0,
                   sensors=[Gyro(rate_hz=None)])
    assert res.kernel == "compiled" and res.status == ("ok", "fallen")
    assert res.end_index.dtype.kind == "i"
    assert res.end_index[0] == len(res.t) - 1
    k = int(res.end_index[1])
    # the first recorded sample past the 80 degree limit, and no earlier one
    assert abs(res.states[1, k, 4]) > math.radians(80.0)
    assert np.all(np.abs(res.states[1, :k, 4]) <= math.radians(80.0))
    # it fell within the substep that ends at or before that sample's tick
    assert res.t[k - 1] < res.end_time[1] <= res.t[k] + 1e-12


# --------------------------------------------------------------------------- the full run's
# survivors (session 8): each test states what a docstring promises, against a value
# computed here (tests/mutation/results/engine-full.txt lists the mutants they kill)

class _CountingLaw(ReferenceLaw):
    """A reference law of one's own that records the times it is asked at."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.batch = None

    def reset(self, batch):
        self.times, self.batch = [], batch

    def __call__(self, t, x, XY):
        self.times.append(t)
        r = np.zeros_like(x)
        r[:, 0] = 0.3
        return r


class _EchoReference(Controller):
    """A controller of one's own whose request is (r_x, phi seen): what it was given."""

    def step(self, t, observation, reference):
        return np.column_stack([reference[:, 0], observation[:, 4]])


def test_given_commands_under_a_reference_law_are_held_and_the_law_asked_every_tick(
        model, lqr):
    # Stepper.advance(commands): "the request held over every one of these ticks, in place
    # of the controller's output"; a ReferenceLaw "is called in Python once per tick"
    law = _CountingLaw()
    s = Stepper(model, lqr, x0=X0, reference=law)
    assert law.batch == 1                   # reset for the Stepper's robots
    s.advance([0.2, -0.1], ticks=3)
    np.testing.assert_array_equal(s.requested, [[0.2, -0.1]])
    # once at each tick advanced
    assert law.times == pytest.approx([0.0, DT, 2 * DT], abs=1e-15)


def test_advance_follows_a_callable_reference_at_each_tick(model, lqr):
    # a compiled controller under a callable reference: the request of the tick advanced
    # is the law on the state and r(t) at that tick, not a zero reference
    def ref(t):
        return np.array([0.1 + 2.0 * t, 0, 0.05, 0, 0, 0])

    s = Stepper(model, lqr, x0=X0, reference=ref)
    s.advance(ticks=2)
    x1, t1 = s.state, s.t
    s.advance(ticks=1)
    np.testing.assert_allclose(s.requested, _law(lqr, x1, ref(t1)), rtol=1e-12, atol=1e-12)


def test_command_of_a_python_controller_is_given_the_reference(model):
    s = Stepper(model, _EchoReference(dt=DT), x0=X0,
                reference=np.array([0.4, 0, 0, 0, 0, 0]))
    np.testing.assert_array_equal(s.command(), [[0.4, X0[4]]])


@pytest.mark.parametrize("delay", [0, 1])
def test_command_then_advance_with_it_is_the_tick_advance_runs(model, lqr, delay):
    # Stepper.command(): "the controller's state steps once, as at a tick (give it to
    # advance next to run that tick)": nothing else moves, so the tick run with it reads,
    # estimates and moves as the plain advance (noisy gyro, filter, delay line)
    def build():
        sensors = [Gyro(rate_hz=None, noise_std=0.01, seed=3),
                   Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05, seed=4)]
        est = ComplementaryEstimator(dt=DT, a=0.98, encoders=False)
        return Stepper(model, lqr, x0=X0, sensors=sensors, estimator=est,
                       delay_ticks=delay)

    a, b = build(), build()
    for _ in range(3):
        a.advance(a.command())
        b.advance()
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.estimate, b.estimate)
    for key in b.readings:
        np.testing.assert_array_equal(a.readings[key], b.readings[key])


def test_a_python_controller_sees_a_restarted_robot_at_its_new_state(model):
    # reset_robots without sensors (ideal sensing): the controller's observation of the
    # restarted robot is its new state at once
    s = Stepper(model, _EchoReference(dt=DT), x0=np.tile(X0, (2, 1)))
    s.advance(ticks=2)
    s.reset_robots([False, True], np.array([[0, 0, 0, 0, -0.07, 0]]))
    u = s.command()
    assert u[1, 1] == -0.07
    assert u[0, 1] == s.state[0, 4]


def test_a_run_of_more_ticks_than_a_reference_chunk_advances_them_all(model, lqr,
                                                                      monkeypatch):
    # Session.advance splits a run into kernel calls bounded by the tabulated reference's
    # chunk: 12 values per call here (2 ticks of one row), 7 ticks in one advance
    from twipkit.sim.engine import run as engine_run

    def ref(t):
        return np.array([0.1 + t, 0, 0, 0, 0, 0])

    whole = Stepper(model, lqr, x0=X0, reference=ref)
    monkeypatch.setattr(engine_run, "_CHUNK_VALUES", 12)
    split = Stepper(model, lqr, x0=X0, reference=ref)
    assert split._s.chunk == 2
    whole.advance(ticks=7)
    split.advance(ticks=7)
    assert split.t == pytest.approx(7 * DT, abs=1e-15)
    np.testing.assert_allclose(split.state, whole.state, rtol=1e-12, atol=1e-15)


def test_a_tabulated_reference_that_changes_shape_later_is_refused(model, lqr):
    def ref(t):
        return np.zeros(6) if t < DT / 2 else np.zeros(5)

    s = Stepper(model, lqr, x0=X0, reference=ref)
    with pytest.raises(SimulationError) as err:
        s.advance(ticks=2)
    assert str(err.value) == "reference(0.005) must have shape (6,) or (1, 6); got (5,)"


def test_hold_with_commands_holds_them_and_accept_opens_the_next_tick(model, lqr):
    # Stepper.hold(commands): the given request through the (ideal) actuator is the plant
    # input over the tick; accept() closes it, so the next advance runs
    s = Stepper(model, lqr, x0=X0)
    np.testing.assert_array_equal(s.hold([0.25, -0.5]), [[0.25, -0.5]])
    s.accept(s.state, s.XY)
    s.advance(ticks=1)
    assert s.t == pytest.approx(2 * DT, abs=1e-15)


def test_a_steppers_params_and_substeps_are_the_runs(model, lqr):
    # Stepper(params=..., substeps=...) as for simulate: the same plant and integration
    from twipkit.sim.disturbances import varied_params

    p = varied_params(model.param_vector(), mass_scale=1.5)
    for kw in ({"params": p}, {"substeps": 1}):
        s = Stepper(model, lqr, x0=X0, **kw)
        s.advance(ticks=10)
        res = simulate(model, lqr, duration=10 * DT, x0=X0, **kw)
        np.testing.assert_allclose(s.state, res.states[:, -1], rtol=1e-12, atol=1e-14)
    plain = Stepper(model, lqr, x0=X0)
    plain.advance(ticks=10)
    assert not np.allclose(plain.state, s.state, rtol=1e-9, atol=0)


def test_a_robot_restarted_past_the_limit_ends_now_and_a_01_mask_is_boolean(model, lqr):
    # reset_robots: a robot restarted beyond the fall limit is fallen at once, its end
    # time the present t; a mask of 0/1 selects as the booleans it stands for
    sensors = [Gyro(rate_hz=None, noise_std=0.01, seed=5)]
    s = Stepper(model, lqr, x0=np.tile(X0, (2, 1)), sensors=sensors)
    s.advance(ticks=3)
    s.reset_robots(np.array([1, 0]), np.array([[0, 0, 0, 0, 1.5, 0]]))
    assert s.status.tolist() == ["fallen", "ok"]
    assert s.end_time[0] == pytest.approx(3 * DT, abs=1e-15) and np.isinf(s.end_time[1])
    b = Stepper(model, lqr, x0=np.tile(X0, (2, 1)),
                sensors=[Gyro(rate_hz=None, noise_std=0.01, seed=5)])
    b.advance(ticks=3)
    b.reset_robots(np.array([True, False]), np.array([[0, 0, 0, 0, 1.5, 0]]))
    for key in b.readings:
        np.testing.assert_array_equal(s.readings[key], b.readings[key])


@pytest.mark.parametrize("interpolation", ["nearest", "linear"])
def test_the_scheduled_controller_runs_its_interpolation_on_the_engine(model,
                                                                       interpolation):
    # ScheduledController (Muhammad et al. 2013's schedule, mirrored): the engine's first
    # request is u = -K(phi, phi_dot) x with K the schedule's gains for that interpolation
    # (GainSchedule.gains), zero reference and operating point; phi between grid points
    from twipkit.control.scheduled import ScheduledController, muhammad2013_schedule

    full = muhammad2013_schedule(model, mirror="full")
    c = ScheduledController(full, dt=DT, interpolation=interpolation)
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 1.3 * np.pi / 18, 2.0])
    K, _ = full.gains(np.array([x0[4]]), np.array([x0[5]]), interpolation=interpolation)
    res = simulate(model, c, duration=DT, x0=x0)
    np.testing.assert_allclose(res.requested[0, 0], -K[0] @ x0, rtol=1e-12, atol=1e-12)
    other = "linear" if interpolation == "nearest" else "nearest"
    K2, _ = full.gains(np.array([x0[4]]), np.array([x0[5]]), interpolation=other)
    assert not np.allclose(-K2[0] @ x0, -K[0] @ x0, rtol=1e-6, atol=0)


def test_estimate_offline_gives_an_own_estimator_the_commands_for_every_robot():
    # estimate_offline with an estimator of one's own: its update gets each tick's command,
    # and readings (N, T) give estimates (N, T, 6)
    from twipkit.estimation.base import Estimator

    class Commanded(Estimator):
        required_measurements = ("gyro_pitch",)

        def update(self, t, measurements, command):
            out = np.zeros((command.shape[0], 6))
            out[:, 0], out[:, 1] = command[:, 0], measurements["gyro_pitch"]
            return out

    u = np.arange(2 * 3 * 2, dtype=float).reshape(2, 3, 2)
    gyro = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    x = estimate_offline(Commanded(dt=DT), {"gyro_pitch": gyro}, commands=u)
    assert x.shape == (2, 3, 6)
    np.testing.assert_array_equal(x[:, :, 0], u[:, :, 0])
    np.testing.assert_array_equal(x[:, :, 1], gyro)


def test_disturbance_forces_are_one_robots_by_default():
    from twipkit.sim.engine.offline import disturbance_forces

    F = disturbance_forces([force_step(start=0.0, force=2.0)], 0.1)
    np.testing.assert_array_equal(F, [[2.0, 0.0, 0.0]])


def test_varied_params_defaults_keep_mass_and_inertia_and_one_row(model):
    # varied_params: mass_scale and inertia_scale 1 by default; batch: "by default the
    # length of the longest sequence given (1 if none)", else the batch given
    from twipkit.sim.disturbances import varied_params

    p = model.param_vector()
    one = varied_params(p, slope=0.1)
    assert one.shape == (1, p.shape[0])
    expected = p.copy()
    expected[-1] = 0.1                      # slope is PARAM_NAMES' last
    np.testing.assert_array_equal(one[0], expected)
    three = varied_params(p, mass_scale=1.5, batch=3)
    assert three.shape == (3, p.shape[0])


def test_an_impulse_describes_itself_as_an_impulse():
    d = force_impulse(start=0.1, impulse=0.5, duration=0.01)
    assert d.kind == "impulse" and d.describe()["kind"] == "impulse"


def test_actuator_steps_read_the_motor_from_the_robot_parameters_given():
    # ActuatorSteps(params=...): the PWM driver's battery sag at rest is
    # R_int * sum(duty * V / R_a) with each robot's own armature resistance R_a
    # (test_actuators.py's battery-sag law), here R_a doubled for the second robot
    from twipkit.model import load_model
    from twipkit.params import PARAM_NAMES
    from twipkit.sim.actuators import PWMMotorDriver
    from twipkit.sim.engine import ActuatorSteps

    robot = load_model("arduino_pd")
    p = np.tile(robot.param_vector(), (2, 1))
    p[1, PARAM_NAMES.index("resistance")] *= 2.0
    Ra = p[:, PARAM_NAMES.index("resistance")]
    drv = ActuatorSteps(PWMMotorDriver(nominal_voltage=12.0, internal_resistance=0.3,
                                       pwm_bits=None), robot, batch=2, h=1e-3, params=p)
    drv.set_request(np.array([6.0, 12.0]))
    x = np.zeros(6)
    drv.apply(x)
    drv.apply(x)
    v = 12.0 - 0.3 * (0.5 * 6.0 / Ra + 12.0 / Ra)
    np.testing.assert_allclose(drv.supply_voltage, v, rtol=1e-12)


def test_a_run_reported_by_progress_is_the_run_without_it(model, lqr):
    # simulate(progress=...) on the tick kernel reports "about 100 times", so it runs in
    # chunks of (ticks + 1) // 100 ticks (at least 1): 198 ticks, chunks of 1, each tick
    # reported with its whole count; the chunks join so that nothing is sampled twice (a
    # noisy gyro and accelerometer, a complementary filter): the same run as in one call
    def run(progress=None):
        sensors = [Gyro(rate_hz=None, noise_std=0.01, seed=3),
                   Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05, seed=4)]
        est = ComplementaryEstimator(dt=DT, a=0.98, encoders=False)
        return simulate(model, lqr, duration=198 * DT, x0=X0, sensors=sensors,
                        estimator=est, progress=progress)

    calls = []
    chunked = run(lambda done, total: calls.append((done, total)))
    whole = run()
    assert calls == [(k, 198) for k in range(1, 199)] + [(198, 198)]
    for name in ("states", "commands", "requested", "references"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))
    for key in whole.measurements:
        np.testing.assert_array_equal(chunked.measurements[key], whole.measurements[key])
    for key in whole.estimates:
        np.testing.assert_array_equal(chunked.estimates[key], whole.estimates[key])


def test_a_constant_reference_per_robot_on_the_tick_kernel_is_each_robots(model, lqr):
    # a (N, 6) constant reference: robot i's request is the law on its own row
    ref = np.array([[0.1, 0, 0, 0, 0, 0], [0.3, 0, 0.2, 0, 0, 0]])
    s = Stepper(model, lqr, x0=np.zeros((2, 6)), reference=ref)
    np.testing.assert_allclose(s.command(), _law(lqr, np.zeros((2, 6)), ref), rtol=1e-12,
                               atol=1e-12)


def test_a_per_robot_callable_reference_on_the_tick_kernel_is_each_robots(model, lqr):
    # a callable returning (N, 6): robot i follows its own row, each tick; a later value
    # of another shape is refused with the engine's message
    def ref(t):
        return np.array([[0.1 + t, 0, 0, 0, 0, 0], [-0.2, 0, 0.3 * t, 0, 0, 0]])

    s = Stepper(model, lqr, x0=np.zeros((2, 6)), reference=ref)
    s.advance(ticks=2)
    np.testing.assert_allclose(s.command(), _law(lqr, s.state, ref(s.t)), rtol=1e-12,
                               atol=1e-12)

    def changes(t):
        return np.zeros((2, 6)) if t < DT / 2 else np.zeros((2, 5))

    s = Stepper(model, lqr, x0=np.zeros((2, 6)), reference=changes)
    with pytest.raises(SimulationError) as err:
        s.advance(ticks=2)
    assert str(err.value) == "reference(0.005) must have shape (6,) or (2, 6); got (2, 5)"


def test_a_shared_constant_reference_is_every_robots_on_the_tick_kernel(model, lqr):
    ref = np.array([0.2, 0, 0.1, 0, 0, 0])
    s = Stepper(model, lqr, x0=np.zeros((3, 6)), reference=ref)
    np.testing.assert_allclose(s.command(), _law(lqr, np.zeros((3, 6)), np.tile(ref, (3, 1))),
                               rtol=1e-12, atol=1e-12)


def test_controller_steps_are_for_one_robot_by_default(lqr):
    steps = ControllerSteps(lqr)
    assert steps.batch == 1
    u = steps.step(0.0, X0)
    np.testing.assert_allclose(u, _law(lqr, X0, np.zeros(6)), rtol=1e-12, atol=1e-12)


def test_with_one_substep_empty_substep_states_are_accepted_on_every_read(model):
    # SensorSteps.read: substep_states are "the states at the RK4 substep boundaries ...
    # j = 1 .. substeps - 1": with one substep there are none, so a caller that always
    # passes them (empty) is read as one passing none, the first read included
    from twipkit.sim.engine import SensorSteps

    def reads(empty):
        steps = SensorSteps(Gyro(rate_hz=1000.0, noise_std=0.01, seed=2), model, dt=0.002,
                            substeps=1)
        kw = {"substep_states": np.zeros((0, 6))} if empty else {}
        return [steps.read(k * 0.002, X0, **kw)["gyro_pitch"] for k in range(3)]

    np.testing.assert_array_equal(reads(True), reads(False))


def test_a_fast_accelerometers_mean_is_the_mean_of_its_samples_at_the_boundaries(model):
    # SensorSteps.read with substep_xdot: a 1 kHz accelerometer (readout "mean") under a
    # 200 Hz loop with 5 substeps reads, at the tick, the mean of its samples at the four
    # boundaries and the tick; the same sensor read "latest" at each of those instants (a
    # 1 kHz loop, one substep) gives the samples (noise-free: the law alone)
    from twipkit.sim.engine import SensorSteps

    rng = np.random.default_rng(1)
    xs = 0.05 * rng.standard_normal((6, 6))       # the states at 0, 1, ..., 5 ms
    xds = rng.standard_normal((6, 6))             # and their derivatives
    mean = SensorSteps(Accelerometer(rate_hz=1000.0, mount_height=0.1, readout="mean"),
                       model, dt=0.005, substeps=5)
    mean.read(0.0, xs[0], xds[0])
    got = mean.read(0.005, xs[5], xds[5], substep_states=xs[1:5], substep_xdot=xds[1:5])
    one = SensorSteps(Accelerometer(rate_hz=1000.0, mount_height=0.1), model, dt=0.001,
                      substeps=1)
    samples = [one.read(0.001 * k, xs[k], xds[k]) for k in range(6)]
    for key in ("accel_forward", "accel_up"):
        expected = np.mean([r[key][0] for r in samples[1:]])
        assert got[key][0] == pytest.approx(expected, rel=1e-12, abs=0)
        assert not np.isclose(samples[1][key][0], samples[5][key][0])


def test_simulate_reference_runs_the_robots_of_the_params_given(model, lqr):
    # simulate_reference(params=...): the per-robot plant, as simulate's; RK4 at 1 ms
    # against DOP853 at rtol 1e-10 over 0.1 s agree to well within 1e-6 (fourth order:
    # test_sim_engine.py measures the error), while 1.5 times the body mass moves the
    # tilt by far more; SciPy carries each tick whole (no RK4 substeps recorded)
    from twipkit.sim.disturbances import varied_params
    from twipkit.sim.engine import simulate_reference

    p = varied_params(model.param_vector(), mass_scale=1.5)
    ref = simulate_reference(model, lqr, duration=0.1, x0=X0, params=p)
    rk4 = simulate(model, lqr, duration=0.1, x0=X0, params=p)
    nominal = simulate(model, lqr, duration=0.1, x0=X0)
    np.testing.assert_allclose(ref.states, rk4.states, rtol=0, atol=1e-6)
    assert np.max(np.abs(nominal.states - rk4.states)) > 1e-4
    assert ref.substeps == 1


def test_a_sensor_at_exactly_the_fast_threshold_is_read_as_a_tick_sensor(model):
    # SensorSteps (and the engine) count a sensor as faster than the controller when its
    # period is below dt (1 - 1e-9): at exactly that period it samples at the ticks only,
    # so its reads need no substep states
    from twipkit.sim.engine import SensorSteps

    gyro = Gyro(rate_hz=200.0000002)
    steps = SensorSteps(gyro, model, dt=0.005, substeps=5)
    assert gyro.period == 0.005 * (1.0 - 1e-9)       # (this rate's period, exactly)
    steps.read(0.0, X0)
    out = steps.read(0.005, X0)
    assert out["gyro_pitch"][0] == X0[5]


def test_accept_reads_the_sensors_at_the_new_state_and_falls_past_the_limit_only(model,
                                                                                  lqr):
    # Stepper.accept: "then the sensors and the estimator sample at the new t" (a
    # noise-free gyro reads the accepted pitch rate); a robot "past the fall limit" is
    # fallen: at exactly the limit it still runs
    s = Stepper(model, lqr, x0=np.tile(X0, (2, 1)), sensors=[Gyro(rate_hz=None)],
                fall_limit=1.0)
    s.hold()
    new = np.array([[0, 0, 0, 0, 1.0, 0.3], [0, 0, 0, 0, -np.nextafter(1.0, 2.0), 0.0]])
    s.accept(new, np.zeros((2, 2)))
    np.testing.assert_array_equal(s.readings["gyro_pitch"], [0.3, 0.0])
    assert s.status.tolist() == ["ok", "fallen"]


def test_a_tick_kernel_result_records_its_settings_and_a_fall_at_t0(model, lqr):
    # SimResult from the tick kernel: the input unit, tick, recording interval, substeps
    # and fall limit the run used; a robot fallen at t = 0 stopped at sample 0
    x0 = np.array([[0, 0, 0, 0, 0.05, 0], [0, 0, 0, 0, 1.4, 0]])
    res = simulate(model, lqr, duration=10 * DT, x0=x0, sensors=[Gyro(rate_hz=None)],
                   record_every=2, substeps=3, fall_limit=1.2)
    assert res.kernel == "compiled"
    assert (res.input_unit, res.dt, res.record_every, res.substeps, res.fall_limit) == (
        model.input_unit, DT, 2, 3, 1.2)
    assert res.status == ("ok", "fallen")
    assert res.end_index.tolist() == [len(res.t) - 1, 0]
    # end_time: when each robot stopped, the run's end for one still running
    np.testing.assert_allclose(res.end_time, [10 * DT, 0.0], rtol=1e-15, atol=0)


def test_hold_decides_on_a_callable_reference_at_the_tick(model, lqr):
    # Stepper.hold(): the controller's request at t (through an ideal actuator, no delay:
    # the input held) on the callable reference r(t), here after two ticks
    def ref(t):
        return np.array([0.1 + 2.0 * t, 0, 0.05, 0, 0, 0])

    s = Stepper(model, lqr, x0=X0, reference=ref)
    s.advance(ticks=2)
    np.testing.assert_allclose(s.hold(), _law(lqr, s.state, ref(s.t)), rtol=1e-12,
                               atol=1e-12)


class _FromXY(ReferenceLaw):
    """A reference law of one's own on the world position: half a metre beyond X."""

    def reset(self, batch):
        pass

    def __call__(self, t, x, XY):
        r = np.zeros_like(x)
        r[:, 0] = XY[:, 0] + 0.5
        return r


def test_a_python_controller_gets_the_callable_reference_at_each_ticks_time(model):
    # under a controller run in Python, a callable reference is evaluated at t = k dt of
    # each tick: the echo's request is r_x(t) of the last tick advanced
    s = Stepper(model, _EchoReference(dt=DT), x0=X0,
                reference=lambda t: np.array([1.0 + t, 0, 0, 0, 0, 0]))
    s.advance(ticks=3)
    assert s.requested[0, 0] == pytest.approx(1.0 + 2 * DT, rel=1e-15, abs=0)


def test_a_reference_law_is_given_the_world_position(model):
    # ReferenceLaw.__call__(t, x, XY): XY the robots' world position at t
    s = Stepper(model, _EchoReference(dt=DT), x0=np.array([0, 0.5, 0, 0, 0, 0]),
                reference=_FromXY())
    s.advance([0.0, 0.0], ticks=4)
    assert s.XY[0, 0] > 0.005
    assert s.command()[0, 0] == pytest.approx(s.XY[0, 0] + 0.5, rel=1e-15, abs=0)


def test_progress_of_a_python_controller_run_every_hundredth_of_an_odd_length(model):
    # 350 ticks: reported every 350 // 100 = 3 ticks done (3, 6, ..., 348), then at the end
    calls = []
    simulate(model, _ZeroCommand(dt=DT), duration=350 * DT, x0=np.zeros(6),
             progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 350) for k in range(3, 349, 3)] + [(350, 350)]


def test_a_python_controller_runs_description_keeps_the_callers_entries(model):
    res = simulate(model, _ZeroCommand(dt=DT), duration=2 * DT, x0=X0,
                   description={"scenario": "push"})
    assert res.kernel == "compiled+python controller"
    assert res.description["scenario"] == "push"


def test_hold_samples_nothing_again(model, lqr):
    # Session.hold resumes the tick the last call closed: the readings and estimate at t
    # stay as they are (a noisy gyro would read a new sample if it sampled again)
    est = ComplementaryEstimator(dt=DT, a=0.98, encoders=False)
    sensors = [Gyro(rate_hz=None, noise_std=0.01, seed=3),
               Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05, seed=4)]
    s = Stepper(model, lqr, x0=X0, sensors=sensors, estimator=est)
    s.advance(ticks=2)
    before, estimate = s.readings, s.estimate
    s.hold()
    for key in before:
        np.testing.assert_array_equal(s.readings[key], before[key])
    np.testing.assert_array_equal(s.estimate, estimate)


def test_a_run_of_one_tick_records_its_start_and_end(model, lqr):
    # simulate(duration=...): "rounded up to whole ticks": one tick, two samples (t = 0, dt)
    res = simulate(model, lqr, duration=DT, x0=X0)
    np.testing.assert_allclose(res.t, [0.0, DT], rtol=0, atol=1e-15)


def test_the_course_follower_runs_compiled_beside_an_estimator_of_ones_own(model, lqr):
    # an estimator of one's own runs in Python between ticks; the course follower stays
    # the compiled law: its reference at t = 0 is the compiled run's
    from twipkit.estimation.base import Estimator
    from twipkit.sim.course import Course, CourseFollower

    class Zero(Estimator):
        required_measurements = ("gyro_pitch",)

        def update(self, t, measurements, command):
            return np.zeros((command.shape[0], 6))

    course = Course([[0, 0], [1, 0]], speed=0.5, lookahead=0.3)
    res = simulate(model, lqr, duration=0.02, x0=np.zeros(6), sensors=[Gyro(rate_hz=None)],
                   estimator=Zero(dt=DT), reference=CourseFollower(course))
    plain = simulate(model, lqr, duration=0.02, x0=np.zeros(6),
                     reference=CourseFollower(course))
    assert res.kernel == "compiled+python estimator"
    np.testing.assert_array_equal(res.references[:, 0], plain.references[:, 0])
    # the reference at t = 0 is the follower's law at the start (called from Python)
    follower = CourseFollower(course)
    follower.reset(1)
    r0 = follower(0.0, np.zeros((1, 6)), np.zeros((1, 2)))
    assert np.any(r0 != 0.0)
    np.testing.assert_allclose(plain.references[:, 0], r0, rtol=1e-12, atol=1e-15)


def test_a_run_reports_progress_and_keeps_the_callers_description(model, lqr):
    # progress and description: about 100 reports, rising to the total, the caller's
    # entries in the description
    calls = []
    res = simulate(model, lqr, duration=200 * DT, x0=X0, description={"scenario": "calm"},
                   progress=lambda done, total: calls.append((done, total)))
    assert res.kernel == "compiled"
    assert res.description["scenario"] == "calm"
    done = [c[0] for c in calls]
    assert {c[1] for c in calls} == {200} and done[-1] == 200
    assert done == sorted(done) and 90 <= len(calls) <= 110


def test_a_robot_starting_at_exactly_the_fall_limit_runs(model, lqr):
    # "|phi| (rad) beyond which a robot has fallen": at the limit itself it is upright
    s = Stepper(model, lqr, x0=np.array([[0, 0, 0, 0, 1.0, 0], [0, 0, 0, 0, -1.0, 0]]),
                fall_limit=1.0)
    assert s.status.tolist() == ["ok", "ok"]


def test_a_force_per_robot_or_shared_on_the_tick_kernel_pushes_each_robot_its_own(model,
                                                                                   lqr):
    # disturbances on the tick kernel (sensors given): a per-robot magnitude pushes robot i
    # with its own force, a shared one every robot alike (three robots as one)
    def run(force, n, **kw):
        return simulate(model, lqr, duration=0.05, x0=np.zeros((n, 6)),
                        sensors=[Gyro(rate_hz=None)],
                        disturbances=[force_pulse(start=0.0, duration=0.02, force=force)],
                        **kw)

    both = run([10.0, 30.0], 2)
    for i, f in enumerate((10.0, 30.0)):
        one = run(f, 1)
        np.testing.assert_allclose(both.states[i], one.states[0], rtol=1e-12, atol=1e-15)
    shared = run(20.0, 3)
    one = run(20.0, 1)
    for i in range(3):
        np.testing.assert_allclose(shared.states[i], one.states[0], rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(one.states[0, :, 4])) > 1e-5          # the push tilts the robot
    assert not np.allclose(both.states[0], both.states[1], rtol=1e-6, atol=0)


def test_a_runs_sensors_read_each_robots_own_geometry(model, lqr):
    # per-robot params reach the sensors' geometry: encoders of 1024 counts per revolution
    # on robots rolled 5 cm forward, upright, read floor(0.05 / R / q) q with each robot's
    # wheel radius R (q = 2 pi / 1024: SensorSteps' docstring example), here R and 2 R
    from twipkit.params import PARAM_NAMES

    p = np.tile(model.param_vector(), (2, 1))
    p[1, PARAM_NAMES.index("wheel_radius")] *= 2.0
    R = p[:, PARAM_NAMES.index("wheel_radius")]
    x0 = np.array([0.05, 0, 0, 0, 0, 0])
    res = simulate(model, lqr, duration=DT, x0=x0, params=p,
                   sensors=[WheelEncoders(rate_hz=None, counts_per_rev=1024)])
    q = 2 * np.pi / 1024
    np.testing.assert_allclose(res.measurements["wheel_left"][:, 0],
                               np.floor(0.05 / R / q) * q, rtol=1e-12, atol=0)


def test_a_pwm_drivers_battery_sags_under_load_on_the_tick_kernel():
    # PWMMotorDriver(internal_resistance=...) on a voltage-input robot (the Arduino
    # adaptive-PD robot): the supply sags by R_int times the motors' current, so the plant
    # gets less than the same driver with a stiff battery (test_actuators.py has the law)
    from twipkit.model import load_model
    from twipkit.sim.actuators import PWMMotorDriver

    robot = load_model("arduino_pd")
    applied = []
    for r_int in (0.0, 0.5):
        s = Stepper(robot, dt=0.01, x0=np.zeros(6),
                    actuator=PWMMotorDriver(nominal_voltage=12.0, internal_resistance=r_int,
                                            pwm_bits=None))
        s.advance([6.0, 12.0], ticks=2)
        applied.append(s.applied)
    assert np.all(applied[1] < applied[0] - 1e-3)


def test_a_complementary_filter_with_yaw_rate_gyro_reads_psi_dot_from_the_gyro():
    # ComplementaryEstimator(yaw_rate="gyro"): "psi_dot from ... gyro_yaw" (encoders=False:
    # no odometry, so nothing else gives it)
    est = ComplementaryEstimator(dt=DT, a=0.98, encoders=False, yaw_rate="gyro")
    x = estimate_offline(est, {"accel_forward": np.zeros(5), "accel_up": np.full(5, 9.81),
                               "gyro_pitch": np.zeros(5), "gyro_yaw": np.full(5, 0.3)})
    np.testing.assert_array_equal(x[:, 3], np.full(5, 0.3))


def test_a_fast_gyro_read_latest_reads_the_ticks_sample_not_the_mean(model):
    # readout="latest" (the default): the tick reads its own sample, even when the sensor
    # sampled four times between ticks (SensorSteps' docstring example, read "latest")
    from twipkit.sim.engine import SensorSteps

    gyro = SensorSteps(Gyro(rate_hz=1000.0), model, dt=0.005, substeps=5)

    def rate(ms):
        return np.array([0, 0, 0, 0, 0, 0.1 * ms])

    gyro.read(0.0, rate(0))
    between = np.array([rate(ms) for ms in (1, 2, 3, 4)])
    out = gyro.read(0.005, rate(5), substep_states=between)
    assert out["gyro_pitch"][0] == pytest.approx(0.5, rel=1e-12, abs=0)


def test_a_runs_gyro_saturates_at_its_range_and_a_plain_tilt_sensor_reads_the_tilt(model,
                                                                                    lqr):
    # on the tick kernel: a gyro with range=0.2 rad/s reads a 0.5 rad/s pitch rate as 0.2
    # at t = 0; a tilt sensor without bandwidth or range, resolution 0, reads phi at each tick
    from twipkit.sim.sensors import TiltSensor

    x0 = np.array([0, 0, 0, 0, 0.05, 0.5])
    res = simulate(model, lqr, duration=5 * DT, x0=x0,
                   sensors=[Gyro(rate_hz=None, range=0.2),
                            TiltSensor(rate_hz=None, resolution=0.0)])
    assert res.measurements["gyro_pitch"][0, 0] == 0.2
    np.testing.assert_allclose(res.measurements["tilt"][0], res.states[0, :, 4], rtol=1e-12,
                               atol=0)


@pytest.mark.parametrize(("options", "dt"), [({"noise_std": 1.0}, 0.01),
                                           ({"bias_random_walk": 2.0}, 0.25)],
                         ids=["noise-std-1", "bias-walk-step-1"])
def test_a_gyro_noise_level_or_bias_walk_step_of_exactly_one_is_drawn(model, options, dt):
    # a white-noise level of 1.0 rad/s per sample, or a bias walk whose step per sample is 1.0
    # rad/s (2.0 rad/s/sqrt(s) sampled every 0.25 s: 2.0 * sqrt(0.25), exactly 1.0), is noise
    # like any other level: a gyro on robots at rest reads something else at each tick
    steps = SensorSteps([Gyro(rate_hz=None, seed=3, **options)], model, dt=dt, batch=4)
    rest = np.zeros((4, 6))
    reads = np.array([steps.read(k * dt, rest)["gyro_pitch"] for k in range(5)])
    assert np.all(np.ptp(reads, axis=0) > 1e-3)


# ------------------------------------------------- laws designed about a nonzero operating
# point (the Q-parameterised controller, the observer) and the noise keys: every design
# elsewhere in the tests is about the upright at rest (x_op = 0, u_op = 0)

# a Jacobian model of Muhammad et al. 2013's robot about a point that is not the upright at
# rest: 0.3 m along, 0.2 m/s forward, 0.05 rad tilt, 0.4 N m on each wheel (equilibrium or
# not, the linearisation holds about it; what matters here is x_op != 0 and u_op != 0)
_OP_STATE = {"x": 0.3, "v": 0.2, "phi": 0.05}
_OP_INPUT = [0.4, 0.4]


def test_a_q_parameterised_controller_about_a_nonzero_point_runs_its_deviation_form(model):
    # QParamController's docstring, written out per robot with the design's matrices: on the
    # first tick xk starts at (x - x_op) on the drive states (x, v, phi, phi_dot: the
    # observation start), then e = (x - r)[outputs], u_c = Ck xk + Dk e, xk <- Ak xk + Bk e,
    # u_d = -yaw_gain (x - r)[psi, psi_dot], (left, right) = u_op + (u_c - u_d, u_c + u_d)
    from twipkit.control.specs import design_spec
    from twipkit.control.youla import QParamController, qparam_design
    from twipkit.names import STATE_INDEX

    dt = 0.001
    lin = model.linearize(x_op=_OP_STATE, u_op=_OP_INPUT)
    d = qparam_design(lin, dt=dt, q="scalar", outputs=("x", "phi"),
                      drive_poles=design_spec(overshoot=10, settling_time=2.0).poles((6, 10)),
                      observer_poles=[-30.0, -40.0, -50.0, -60.0])
    steps = ControllerSteps(QParamController(d, dt=dt), batch=2)
    x_op = np.array([0.3, 0.2, 0.0, 0.0, 0.05, 0.0])         # _OP_STATE in STATE_NAMES order
    u_op = np.array(_OP_INPUT)
    drive = [STATE_INDEX[s] for s in ("x", "v", "phi", "phi_dot")]
    out = [STATE_INDEX[s] for s in ("x", "phi")]
    yaw = [STATE_INDEX["psi"], STATE_INDEX["psi_dot"]]
    r = x_op + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])       # 5 cm ahead of the point
    g = np.random.default_rng(7)
    xk = [None, None]
    for k in range(4):
        x = x_op + g.uniform(-1, 1, (2, 6)) * [0.02, 0.05, 0.02, 0.05, 0.01, 0.05]
        u = steps.step(k * dt, x, r)
        for i in range(2):
            if k == 0:
                xk[i] = (x[i] - x_op)[drive]
            e = (x[i] - r)[out]
            uc = (d.Ck @ xk[i] + d.Dk @ e)[0]
            xk[i] = d.Ak @ xk[i] + d.Bk @ e
            ud = -(d.yaw_gain @ (x[i] - r)[yaw])[0]
            want = u_op + np.array([uc - ud, uc + ud])
            # sums of a few products, commands of order 10-100 N m: rounding only
            np.testing.assert_allclose(u[i], want, rtol=1e-12, atol=1e-10)


def test_an_observer_about_a_nonzero_point_estimates_x_op_plus_its_deviation(model):
    # LinearKalmanObserver on a Jacobian model about (x_op, u_op): the estimate is x_op + dx,
    # the command enters as u - u_op (its docstring); the predictor-corrector written out on
    # dx: tick 0 corrects the start (dx = 0: the estimate starts at the operating point),
    # later ticks predict dx <- Ad dx + Bd (u_prev - u_op) first; the measurement is
    # y = (x, psi) from the encoders, phi from the tilt sensor, phi_dot from the gyro
    from tests.test_estimators import L_HALF, R_WHEEL, SENSORS, _observer

    lin = model.linearize(x_op=_OP_STATE, u_op=_OP_INPUT)
    est = _observer(model=lin)
    x_op = np.array([0.3, 0.2, 0.0, 0.0, 0.05, 0.0])
    u_op = np.array(_OP_INPUT)
    n = 6
    g = np.random.default_rng(3)
    readings = {"wheel_left": np.linspace(6.0, 6.2, n), "wheel_right": np.linspace(6.0, 6.3, n),
                "gyro_pitch": g.uniform(-0.1, 0.1, n), "tilt": 0.05 + g.uniform(-0.02, 0.02, n)}
    assert set(readings) == set(SENSORS)
    commands = np.zeros((n, 2))
    commands[1:] = u_op + g.uniform(-0.2, 0.2, (n - 1, 2))     # tick 0's is zeros
    got = estimate_offline(est, readings, commands)
    assert est.outputs == ("x", "psi", "phi", "phi_dot")
    dx = np.zeros(6)
    for k in range(n):
        wl, wr = readings["wheel_left"][k], readings["wheel_right"][k]
        y = np.array([0.5 * R_WHEEL * (wl + wr), R_WHEEL / (2 * L_HALF) * (wr - wl),
                      readings["tilt"][k], readings["gyro_pitch"][k]])
        prior = dx if k == 0 else est.Ad @ dx + est.Bd @ (commands[k] - u_op)
        dx = prior + est.gain @ (y - est.C @ (x_op + prior))
        # a few products of order 1 per entry: rounding only
        np.testing.assert_allclose(got[k], x_op + dx, rtol=0, atol=1e-12)


def test_a_noisy_sensors_normals_come_from_its_seeds_keys(model, lqr):
    # a tilt sensor read every tick (no bandwidth, no range) reads phi + resolution z0, with
    # z0 the first normal of sample k under the sensor's keys (twipkit.sim.engine.rng: the
    # key row stream_keys(seed, N)[i], stream 2 for a tilt sensor, sample index k): each
    # robot's readings against the normals computed here from the seed. The seed's 64-bit
    # key 2^62 + 12345 has bits below a float64's 53 (a key held as a float would differ)
    from twipkit.sim.engine.rng import normals_rows, stream_keys
    from twipkit.sim.sensors import TiltSensor

    seed, res_rad, n = 2 ** 62 + 12345, 0.01, 2
    run = simulate(model, lqr, duration=5 * DT, x0=np.tile(X0, (n, 1)),
                   sensors=[TiltSensor(rate_hz=None, resolution=res_rad, seed=seed)])
    assert run.kernel == "compiled"
    keys = stream_keys(seed, n)
    z = np.empty((n, 4))
    for k in range(len(run.t)):
        normals_rows(keys, k, 2, z)
        # on level ground the true tilt is phi (atan2 of its own sine and cosine: rounding)
        np.testing.assert_allclose(run.measurements["tilt"][:, k],
                                   run.states[:, k, 4] + res_rad * z[:, 0], rtol=0, atol=1e-14)
