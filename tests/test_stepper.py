"""The engine's stepping API (twipkit.sim.engine.Stepper) and open-loop playback
(CommandPlayback): the same tick loop as simulate(), driven from outside."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.errors import ConfigError, SimulationError
from twipkit.estimation.complementary import ComplementaryEstimator
from twipkit.sim.actuators import TorqueActuator
from twipkit.sim.disturbances import force_pulse
from twipkit.sim.engine import CommandPlayback, Stepper, simulate
from twipkit.sim.sensors import Accelerometer, Gyro, WheelEncoders

X0 = np.array([0.0, 0.0, 0.0, 0.0, 0.1, 0.0])


@pytest.fixture(scope="module")
def lqr(model):
    from twipkit.control.factory import build_controller

    return build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}},
                            0.005)


def _sensors(seed=3):
    return [Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05, seed=seed),
            Gyro(rate_hz=None, noise_std=0.002, bias_random_walk=0.001, seed=seed + 1),
            WheelEncoders(rate_hz=None, counts_per_rev=1024)]


def _estimator(model, dt):
    return ComplementaryEstimator.from_params(model.params, dt=dt, a=0.98)


def test_stepping_with_the_controller_is_simulate(model, lqr):
    """Ticks advanced one by one reproduce simulate()'s numpy loop bit for bit (the same
    loop object runs both), sensors, estimator, actuator lag and a push included."""
    kw = dict(actuator=TorqueActuator(torque_limit=5.0, time_constant=0.01),
              disturbances=[force_pulse(start=0.1, duration=0.05, force=10.0)])
    sensors, est = _sensors(), _estimator(model, lqr.dt)
    res = simulate(model, lqr, duration=0.25, x0=X0, sensors=sensors, estimator=est,
                   backend="python", **kw)
    s = Stepper(model, lqr, x0=X0, sensors=sensors, estimator=est, **kw)
    assert s.t == 0.0 and s.batch == 1
    np.testing.assert_array_equal(s.state[0], X0)
    for k in range(res.t.size):
        assert s.t == pytest.approx(res.t[k], abs=1e-12)
        np.testing.assert_array_equal(s.state[0], res.states[0, k])
        np.testing.assert_array_equal(s.XY[0], [res.X[0, k], res.Y[0, k]])
        for key, values in res.measurements.items():
            assert s.readings[key][0] == values[0, k], key
        for j, name in enumerate(("x", "v", "psi", "psi_dot", "phi", "phi_dot")):
            assert s.estimate[0, j] == res.estimates[name][0, k], name
        if k < res.t.size - 1:
            s.advance()
            np.testing.assert_array_equal(s.requested[0], res.requested[0, k])
    assert list(s.status) == list(res.status) and s.active.all()


def test_given_commands_replace_the_controller(model):
    """Commands given to advance() reach the plant exactly as a CommandPlayback of the same
    table does in simulate() (through the actuator), for a batch of two."""
    dt, n = 0.01, 30
    rng = np.random.default_rng(0)
    table = rng.uniform(-0.5, 0.5, size=(2, n + 1, 2))
    act = TorqueActuator(torque_limit=0.3, time_constant=0.02)
    x0 = np.array([X0, -X0])
    res = simulate(model, CommandPlayback(table, dt=dt), duration=n * dt, x0=x0,
                   actuator=act, backend="python")
    s = Stepper(model, dt=dt, x0=x0, actuator=act)
    assert s.batch == 2 and s.estimate is None and s.readings == {}
    for k in range(n):
        s.advance(table[:, k])
        np.testing.assert_array_equal(s.requested, table[:, k])
        # the limit acts: what the plant got is within +-0.3 N m
        assert np.all(np.abs(s.applied) <= 0.3 + 1e-15)
    np.testing.assert_array_equal(s.state, res.states[:, -1])
    # several ticks with one held command == that many single advances (each Stepper its
    # own actuator: a stateful law object belongs to one run at a time)
    a = Stepper(model, dt=dt, x0=x0, actuator=act)
    b = Stepper(model, dt=dt, x0=x0,
                actuator=TorqueActuator(torque_limit=0.3, time_constant=0.02))
    a.advance([0.1, -0.1], ticks=5)
    for _ in range(5):
        b.advance(np.array([[0.1, -0.1], [0.1, -0.1]]))
    np.testing.assert_array_equal(a.state, b.state)
    assert a.t == pytest.approx(5 * dt)


def test_reset_repeats_the_run_and_takes_a_new_state(model, lqr):
    s = Stepper(model, lqr, x0=X0, sensors=_sensors(), estimator=_estimator(model, lqr.dt))
    s.advance(ticks=20)
    first, readings = s.state, s.readings
    s.reset()
    assert s.t == 0.0
    s.advance(ticks=20)
    np.testing.assert_array_equal(s.state, first)     # sensor streams re-seeded
    assert set(s.readings) == set(readings)
    for key, value in readings.items():
        np.testing.assert_array_equal(s.readings[key], value)
    s.reset(x0=np.zeros(6))
    np.testing.assert_array_equal(s.state, np.zeros((1, 6)))
    s.advance(ticks=20)
    assert np.max(np.abs(s.state - first)) > 1e-3


def test_a_fall_is_a_status_and_the_robot_freezes(model):
    s = Stepper(model, dt=0.01, x0=[0, 0, 0, 0, 0.5, 0], fall_limit=math.radians(45))
    s.advance(np.zeros(2), ticks=200)
    assert list(s.status) == ["fallen"] and not s.active.any()
    assert 0.0 < s.end_time[0] < 2.0
    frozen = s.state
    s.advance(np.zeros(2), ticks=3)
    np.testing.assert_array_equal(s.state, frozen)


def test_delay_applies_to_given_commands(model):
    """With delay_ticks = 2 a command given at tick k acts from tick k + 2: two advances
    with a push then nothing are, after them, still at rest (zeros were applied)."""
    s = Stepper(model, dt=0.01, x0=np.zeros(6), delay_ticks=2)
    s.advance([1.0, 1.0])
    s.advance([0.0, 0.0])
    np.testing.assert_array_equal(s.state, np.zeros((1, 6)))
    s.advance([0.0, 0.0])
    assert abs(s.state[0, 1]) > 0     # the delayed push reached the wheels


def test_stepper_errors_name_the_problem(model, lqr):
    with pytest.raises(SimulationError, match="give dt"):
        Stepper(model, x0=X0)
    with pytest.raises(SimulationError, match="disagrees with the controller"):
        Stepper(model, lqr, dt=0.01, x0=X0)
    s = Stepper(model, dt=0.01, x0=X0, batch=3)
    assert s.batch == 3 and s.state.shape == (3, 6)
    with pytest.raises(SimulationError, match="no controller"):
        s.advance()
    with pytest.raises(SimulationError, match=r"commands must have shape \(3, 2\)"):
        s.advance(np.zeros((2, 2)))
    with pytest.raises(SimulationError, match="finite"):
        s.advance([math.nan, 0.0])
    with pytest.raises(SimulationError, match="ticks must be a positive integer"):
        s.advance([0.0, 0.0], ticks=0)
    with pytest.raises(SimulationError, match="batch = 3 robots"):
        Stepper(model, dt=0.01, x0=np.zeros((2, 6)), batch=3)


def test_playback_rows_hold_and_shapes(model):
    table = np.arange(10.0).reshape(5, 2)
    c = CommandPlayback(table, dt=0.1)
    c.reset(3)
    obs = np.zeros((3, 6))
    np.testing.assert_array_equal(c.step(0.2, obs, obs), np.tile([4.0, 5.0], (3, 1)))
    # past the end: the last row held; the index is round(t / dt), not a call count
    np.testing.assert_array_equal(c.step(7.0, obs, obs), np.tile([8.0, 9.0], (3, 1)))
    np.testing.assert_array_equal(c.step(0.1 - 1e-12, obs, obs), np.tile([2.0, 3.0], (3, 1)))
    assert c.describe() == {"kind": "playback", "dt": 0.1, "ticks": 5, "per_robot": False}
    with pytest.raises(ConfigError, match=r"shape \(ticks, 2\) or \(N, ticks, 2\)"):
        CommandPlayback(np.zeros((4, 3)), dt=0.1)
    with pytest.raises(ConfigError, match="finite"):
        CommandPlayback([[0.0, math.inf]], dt=0.1)
    per_robot = CommandPlayback(np.zeros((2, 4, 2)), dt=0.1)
    with pytest.raises(ConfigError, match="2 per-robot tables but the batch has 3"):
        per_robot.reset(3)


def test_playback_replays_a_closed_loop_run(model, lqr):
    """Recording a closed-loop run's requests and replaying them open loop reproduces the
    run (ideal sensing, no noise): the same requests drive the same plant."""
    closed = simulate(model, lqr, duration=0.5, x0=X0, backend="python")
    replay = simulate(model, CommandPlayback(closed.requested, dt=lqr.dt), duration=0.5,
                      x0=X0, backend="python")
    np.testing.assert_array_equal(replay.states, closed.states)
