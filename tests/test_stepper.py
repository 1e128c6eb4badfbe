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
from twipkit.sim.engine import CommandPlayback, Stepper, simulate, simulate_reference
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


def _pid(model, dt):
    from twipkit.control.factory import build_controller

    return build_controller(model, {"kind": "pid", "gains": {"kp": 60.0, "ki": 20.0,
                                                             "kd": 6.0}}, dt)


def _combinations(model, lqr):
    """(name, controller, simulate/Stepper keywords): law combinations the kernel runs."""
    from twipkit.estimation.kalman import KalmanTiltEstimator
    from twipkit.sim.actuators import PWMMotorDriver

    push = [force_pulse(start=0.1, duration=0.05, force=10.0)]
    return [
        ("lqr, lag, push, complementary", lqr,
         dict(actuator=TorqueActuator(torque_limit=5.0, time_constant=0.01),
              disturbances=push, sensors=_sensors(), estimator=_estimator(model, lqr.dt))),
        ("lqr, kalman, slow encoders, delay", lqr,
         dict(sensors=[Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05, seed=5),
                       Gyro(rate_hz=1000.0, noise_std=0.002, seed=6),
                       WheelEncoders(rate_hz=100.0, counts_per_rev=512)],
              estimator=KalmanTiltEstimator(dt=lqr.dt, gyro_variance=4e-6, bias_walk=1e-6,
                                            angle_variance=1e-3,
                                            wheel_radius=model.params.wheel_radius,
                                            half_track=model.params.half_track),
              delay_ticks=2)),
        ("pid, ideal sensing, pwm on the voltage robot", None,
         dict(actuator=PWMMotorDriver(nominal_voltage=12.0, pwm_bits=8,
                                      internal_resistance=0.3))),
    ]


@pytest.mark.parametrize("case", range(3))
def test_stepping_with_the_controller_is_simulate(model, lqr, case):
    """Ticks advanced one by one with the Stepper's own controller reproduce simulate() bit
    for bit (the same compiled kernel runs both): states, readings and estimates, for
    several law combinations (sensors at their own rates, estimators, actuator lag, PWM,
    delay, a push)."""
    name, ctrl, kw = _combinations(model, lqr)[case]
    if ctrl is None:
        from twipkit.model import load_model

        model = load_model("arduino_pd")
        ctrl = _pid(model, 0.01)
    res = simulate(model, ctrl, duration=0.25, x0=X0, **kw)
    assert res.kernel.startswith("compiled"), name
    kw = _combinations(model, lqr)[case][2]     # fresh law objects
    s = Stepper(model, ctrl, x0=X0, **kw)
    assert s.t == 0.0 and s.batch == 1
    np.testing.assert_array_equal(s.state[0], X0)
    for k in range(res.t.size):
        assert s.t == pytest.approx(res.t[k], abs=1e-12)
        np.testing.assert_array_equal(s.state[0], res.states[0, k])
        np.testing.assert_array_equal(s.XY[0], [res.X[0, k], res.Y[0, k]])
        for key, values in res.measurements.items():
            assert s.readings[key][0] == values[0, k], (name, key, k)
        for j, est_name in enumerate(("x", "v", "psi", "psi_dot", "phi", "phi_dot")):
            if res.estimates:
                assert s.estimate[0, j] == res.estimates[est_name][0, k], (name, k)
        if k < res.t.size - 1:
            s.advance()
            np.testing.assert_array_equal(s.requested[0], res.requested[0, k])
    assert list(s.status) == list(res.status) and s.active.all()


def test_stepper_fed_the_recorded_commands_is_simulate(model, lqr):
    """A Stepper without a controller, given the requests simulate() recorded, one tick at
    a time, runs the same ticks bit for bit (sensors sampled and noise drawn as in the
    closed loop); several ticks per advance give the same as one per advance."""
    _, ctrl, kw = _combinations(model, lqr)[1]
    res = simulate(model, ctrl, duration=0.2, x0=X0, **kw)
    _, _, kw = _combinations(model, lqr)[1]
    s = Stepper(model, dt=lqr.dt, x0=X0, **kw)
    for k in range(res.t.size - 1):
        s.advance(res.requested[:, k])
        np.testing.assert_array_equal(s.state, res.states[:, k + 1])
        for key, values in res.measurements.items():
            np.testing.assert_array_equal(s.readings[key], values[:, k + 1])
    # one held command over many ticks == that many single advances, noise included
    _, _, kw_a = _combinations(model, lqr)[0]
    _, _, kw_b = _combinations(model, lqr)[0]
    kw_a.pop("estimator")
    kw_b.pop("estimator")
    a = Stepper(model, dt=lqr.dt, x0=X0, **kw_a)
    b = Stepper(model, dt=lqr.dt, x0=X0, **kw_b)
    a.advance([0.2, -0.1], ticks=7)
    for _ in range(7):
        b.advance([0.2, -0.1])
    np.testing.assert_array_equal(a.state, b.state)
    for key in a.readings:
        np.testing.assert_array_equal(a.readings[key], b.readings[key])


def test_a_restarted_robot_runs_as_a_fresh_one(model):
    """reset_robots clears every law state of the restarted robots (actuator lag, the
    complementary filter, the PID integrator, the delay line) and re-samples their
    sensors: robot 0 restarted at x0 after 30 ticks then runs exactly as a fresh Stepper
    started at x0 (noise-free sensors at the tick rate, no timed disturbance: the batch
    clock is then not seen); robot 1, not restarted, is unaffected."""
    dt = 0.01

    def make(x0):
        ctrl = _pid(model, dt)
        return Stepper(model, ctrl, x0=x0,
                       actuator=TorqueActuator(torque_limit=5.0, time_constant=0.03),
                       sensors=[Accelerometer(rate_hz=None, mount_height=0.1),
                                Gyro(rate_hz=None), WheelEncoders(rate_hz=None,
                                                                  counts_per_rev=1024)],
                       estimator=_estimator(model, dt), delay_ticks=1)

    start = np.array([[0, 0, 0, 0, 0.15, 0.3], [0, 0, 0, 0, -0.1, 0]])
    s = make(start)
    other = make(start)
    s.advance(ticks=30)
    other.advance(ticks=30)
    x0 = np.array([[0.0, 0.1, 0.0, 0.2, -0.12, 0.1]])
    s.reset_robots(np.array([True, False]), x0)
    fresh = make(x0)
    np.testing.assert_array_equal(s.estimate[0], fresh.estimate[0])
    for key in fresh.readings:
        np.testing.assert_array_equal(s.readings[key][0], fresh.readings[key][0])
    for _ in range(40):
        s.advance()
        other.advance()
        fresh.advance()
        np.testing.assert_array_equal(s.state[0], fresh.state[0])
        np.testing.assert_array_equal(s.estimate[0], fresh.estimate[0])
        np.testing.assert_array_equal(s.applied[0], fresh.applied[0])
        np.testing.assert_array_equal(s.state[1], other.state[1])
    assert np.max(np.abs(s.state[0] - other.state[0])) > 1e-3


def test_a_restarted_robots_gyro_low_pass_starts_afresh(model):
    """reset_robots clears the sensors' own state too: a gyro with a low-pass (state of
    its own, one row per field of the sensor state), robot 0 of 12 restarted after 30
    ticks, reads and estimates as a fresh Stepper's robot does over 40 more ticks, to
    1e-12 (not bit for bit: the low-pass's step comes from the batch clock, t - t_prev,
    which rounds differently at t = 0.3 s than at 0, by about 1e-17 s; measured 2.8e-17 on
    the rate estimate). A reset that missed the sensor state's layout (a row of one field
    reset instead of the robot's column) fails here."""
    dt = 0.01

    def make(x0):
        return Stepper(model, _pid(model, dt), x0=x0,
                       sensors=[Accelerometer(rate_hz=None, mount_height=0.1),
                                Gyro(rate_hz=None, bandwidth_hz=20.0),
                                WheelEncoders(rate_hz=None, counts_per_rev=1024)],
                       estimator=_estimator(model, dt))

    start = np.zeros((12, 6))
    start[:, 4] = np.linspace(-0.15, 0.15, 12)
    start[:, 5] = 0.4
    s = make(start)
    s.advance(ticks=30)
    x0 = np.array([[0.0, 0.1, 0.0, 0.2, -0.12, 0.1]])
    s.reset_robots(np.eye(12, dtype=bool)[0], x0)
    fresh = make(x0)
    for _ in range(40):
        np.testing.assert_allclose(s.readings["gyro_pitch"][0], fresh.readings["gyro_pitch"][0],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.estimate[0], fresh.estimate[0], rtol=0, atol=1e-12)
        s.advance()
        fresh.advance()


def test_given_commands_replace_the_controller(model):
    """Commands given to advance() reach the plant exactly as a CommandPlayback of the same
    table does in simulate() (through the actuator), for a batch of two."""
    dt, n = 0.01, 30
    rng = np.random.default_rng(0)
    table = rng.uniform(-0.5, 0.5, size=(2, n + 1, 2))
    act = TorqueActuator(torque_limit=0.3, time_constant=0.02)
    x0 = np.array([X0, -X0])
    res = simulate(model, CommandPlayback(table, dt=dt), duration=n * dt, x0=x0,
                   actuator=act)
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
    from twipkit.sim.engine import ControllerSteps

    c = ControllerSteps(CommandPlayback(table, dt=0.1), batch=3)   # the compiled law
    obs = np.zeros((3, 6))
    np.testing.assert_array_equal(c.step(0.2, obs, obs), np.tile([4.0, 5.0], (3, 1)))
    # past the end: the last row held; the index is round(t / dt), not a call count
    np.testing.assert_array_equal(c.step(7.0, obs, obs), np.tile([8.0, 9.0], (3, 1)))
    np.testing.assert_array_equal(c.step(0.1 - 1e-12, obs, obs), np.tile([2.0, 3.0], (3, 1)))
    assert c.controller.describe() == {"kind": "playback", "dt": 0.1, "ticks": 5,
                                       "per_robot": False}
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
    # (an actuator lag: the closed loop's requests go through the lane-by-lane actuator
    # path, as the replay's do)
    closed = simulate(model, lqr, duration=0.5, x0=X0,
                      actuator=TorqueActuator(torque_limit=None, time_constant=0.01))
    replay = simulate(model, CommandPlayback(closed.requested, dt=lqr.dt), duration=0.5,
                      x0=X0, actuator=TorqueActuator(torque_limit=None, time_constant=0.01))
    assert closed.kernel == replay.kernel == "compiled"
    np.testing.assert_array_equal(replay.states, closed.states)


class _UserFeedback:
    """A user's own controller (the Controller protocol, its own step): u = -K x + N r,
    written here in numpy; the compiled state feedback is the same law."""

    def __new__(cls, design, dt):
        from twipkit.control.base import Controller

        class UserFeedback(Controller):
            kind = "user"

            def __init__(self) -> None:
                super().__init__(dt=dt)
                self.calls = 0

            def step(self, t, observation, reference):
                self.calls += 1
                return -observation @ design.K.T + reference @ design.N.T

            def describe(self):
                return {"kind": "user", "dt": self.dt}

        return UserFeedback()


def test_a_python_controller_runs_with_every_other_law_compiled(model, lqr):
    """A controller that is not a built-in law runs in Python once per tick, the sensors,
    estimator, delay, actuator and plant compiled (SimResult.kernel says so); it agrees with
    the compiled state feedback of the same gains to rounding (1e-9: the two evaluate
    -K x + N r in different orders, and the loop is closed for 0.3 s), and the Stepper
    driven by it is simulate() bit for bit."""
    _, _, kw = _combinations(model, lqr)[0]
    ref = simulate(model, lqr, duration=0.3, x0=X0, **kw)
    user = _UserFeedback(lqr.design, lqr.dt)
    _, _, kw = _combinations(model, lqr)[0]
    res = simulate(model, user, duration=0.3, x0=X0, **kw)
    assert res.kernel == "compiled+python controller"
    assert user.calls == res.t.size
    np.testing.assert_allclose(res.states, ref.states, rtol=0, atol=1e-9)
    for key in ref.measurements:
        np.testing.assert_allclose(res.measurements[key], ref.measurements[key], atol=1e-6)
    _, _, kw = _combinations(model, lqr)[0]
    s = Stepper(model, _UserFeedback(lqr.design, lqr.dt), x0=X0, **kw)
    s.advance(ticks=res.t.size - 1)
    np.testing.assert_array_equal(s.state[0], res.states[0, -1])
    np.testing.assert_array_equal(s.estimate[0], [res.estimates[n][0, -1] for n in
                                                  ("x", "v", "psi", "psi_dot", "phi",
                                                   "phi_dot")])


def test_a_reference_law_runs_per_tick_with_the_compiled_controller(model, lqr):
    """A ReferenceLaw (here a made-up one: ask for 0.3 m/s while x > -1 cm, read from the
    true state) is evaluated in Python each tick from the true state and position, and the
    built-in controller runs compiled on it: the same run as a tabulated reference of the
    values it returned."""
    from twipkit.sim.reference import ReferenceLaw

    class Creep(ReferenceLaw):
        def reset(self, batch):
            self.seen = 0

        def __call__(self, t, x, XY):
            self.seen += 1
            r = np.zeros((x.shape[0], 6))
            r[:, 1] = np.where(x[:, 0] > -0.01, 0.3, 0.0)
            return r

    law = Creep()
    res = simulate(model, lqr, duration=0.4, x0=X0, reference=law,
                   actuator=TorqueActuator(torque_limit=None, time_constant=0.01))
    assert res.kernel == "compiled+python reference"
    assert law.seen == res.t.size
    table = res.references.copy()
    again = simulate(model, lqr, duration=0.4, x0=X0,
                     reference=lambda t: table[:, round(t / lqr.dt)],
                     actuator=TorqueActuator(torque_limit=None, time_constant=0.01))
    np.testing.assert_array_equal(again.states, res.states)
    assert np.any(table[:, :, 1] == 0.3)


def test_the_stepper_gives_its_controllers_command_without_advancing(model, lqr):
    """command() returns the built-in controller's request at t (its state stepped once);
    advancing with it is the closed-loop tick (PID with integral action: the state steps
    exactly once per tick either way)."""
    dt = 0.01
    a = Stepper(model, _pid(model, dt), x0=X0)
    b = Stepper(model, _pid(model, dt), x0=X0)
    for _ in range(20):
        u = a.command()
        a.advance(u)
        b.advance()
        np.testing.assert_array_equal(a.requested, b.requested)
        np.testing.assert_array_equal(a.state, b.state)
    assert a.t == b.t
    with pytest.raises(SimulationError, match="no controller"):
        Stepper(model, dt=dt, x0=X0).command()


def test_simulate_reference_runs_the_engines_laws_with_scipy_between_ticks(model, lqr):
    """simulate_reference: the engine's controller and delay line decide each tick, SciPy's
    DOP853 carries the plant; it agrees with simulate()'s RK4 at a fine substep (0.25 ms:
    RK4's error there is ~1e-10 over this 0.6 s run; bound 1e-7) through a one-tick delay
    and a push, and the held commands are the same."""
    push = [force_pulse(start=0.1, duration=0.05, force=10.0)]
    ref = simulate_reference(model, lqr, duration=0.6, x0=X0, delay_ticks=1,
                             disturbances=push)
    fine = simulate(model, lqr, duration=0.6, x0=X0, delay_ticks=1, disturbances=push,
                    substeps=20)
    assert ref.kernel == "compiled laws+solve_ivp DOP853"
    assert ref.description["integrator"].startswith("solve_ivp DOP853")
    np.testing.assert_allclose(ref.states, fine.states, rtol=0, atol=1e-7)
    np.testing.assert_allclose(ref.commands, fine.commands, rtol=0, atol=1e-6)
    # the delay: the first tick's command is the zero the line starts with
    np.testing.assert_array_equal(ref.commands[0, 0], [0.0, 0.0])
    assert np.any(ref.requested[0, 0] != 0.0)


def test_hold_and_accept_let_a_caller_integrate_the_plant(model, lqr):
    """hold() gives the input over the tick (the controller's request through the delay);
    accept() takes the caller's state, marks a non-finite one diverged (kept at its last
    state) and one past the fall limit fallen; advance() refuses while a tick is open."""
    s = Stepper(model, lqr, x0=np.tile(X0, (3, 1)), delay_ticks=1)
    u = s.hold()
    np.testing.assert_array_equal(u, np.zeros((3, 2)))       # the delay line's zero
    with pytest.raises(SimulationError, match="accept"):
        s.advance()
    state = np.tile(X0, (3, 1))
    state[1, 0] = math.nan
    state[2, 4] = 1.5                                         # past 80 deg
    s.accept(state, np.zeros((3, 2)))
    assert list(s.status) == ["ok", "diverged", "fallen"]
    np.testing.assert_array_equal(s.state[1], X0)
    assert s.t == pytest.approx(lqr.dt) and s.end_time[2] == pytest.approx(lqr.dt)
    u2 = s.hold()
    assert u2.shape == (3, 2) and np.all(u2[0] != 0.0)   # the first request, a tick late
    with pytest.raises(SimulationError, match="ideal actuator"):
        Stepper(model, lqr, x0=X0, actuator=TorqueActuator(time_constant=0.01,
                                                           torque_limit=None)).hold()


def test_a_python_estimator_updates_once_per_tick_between_kernel_calls(model, lqr):
    """An estimator without a compiled law (a user's own: here phi_dot read off the gyro,
    the rest zero) runs in Python once per tick, on the readings the compiled sensors took
    at that tick and the command held before it; its estimate is what the (compiled)
    controller sees and what the result records; the Stepper updates it once per tick."""
    from twipkit.estimation.base import Estimator

    class GyroOnly(Estimator):
        kind = "gyro-only"
        required_measurements = ("gyro_pitch",)

        def reset(self, batch=1):
            super().reset(batch)
            self.calls = []

        def update(self, t, measurements, command):
            self.calls.append((t, measurements["gyro_pitch"].copy(), command.copy()))
            x = np.zeros((self.batch, 6))
            x[:, 5] = measurements["gyro_pitch"]
            return x

    sensors = lambda: [Gyro(rate_hz=None, noise_std=0.01, seed=4)]  # noqa: E731
    est = GyroOnly(dt=lqr.dt)
    res = simulate(model, lqr, duration=0.1, x0=X0, sensors=sensors(), estimator=est)
    assert res.kernel == "compiled+python estimator"
    assert len(est.calls) == res.t.size
    for k, (t, gyro, command) in enumerate(est.calls):
        assert t == pytest.approx(res.t[k])
        np.testing.assert_array_equal(gyro, res.measurements["gyro_pitch"][:, k])
        np.testing.assert_array_equal(command, res.commands[:, k - 1] if k else 0.0 * command)
    np.testing.assert_array_equal(res.estimates["phi_dot"], res.measurements["gyro_pitch"])
    np.testing.assert_array_equal(res.estimates["phi"], 0.0 * res.estimates["phi"])
    # the controller saw the estimate (phi = 0 seen: no balancing push from the tilt)
    seen = simulate(model, lqr, duration=0.1, x0=X0 * 0, sensors=sensors())
    assert not np.allclose(res.requested, seen.requested)
    est2 = GyroOnly(dt=lqr.dt)
    s = Stepper(model, lqr, x0=X0, sensors=sensors(), estimator=est2)
    s.advance(ticks=5)
    assert len(est2.calls) == 6
    np.testing.assert_array_equal(s.estimate[:, 5], s.readings["gyro_pitch"])
    np.testing.assert_array_equal(s.state, res.states[:, 5])


def test_a_law_the_engine_cannot_run_is_an_error_never_a_fallback(model, lqr):
    """An actuator class of one's own has no compiled form: simulate() and the Stepper say
    so and name it, instead of running some other loop."""
    from twipkit.sim.actuators import IdealActuator

    class MyDrive(IdealActuator):
        pass

    with pytest.raises(SimulationError, match=r"cannot run this configuration.*MyDrive"):
        simulate(model, lqr, duration=0.05, x0=X0, actuator=MyDrive())
    with pytest.raises(SimulationError, match=r"cannot run this configuration.*MyDrive"):
        Stepper(model, lqr, x0=X0, actuator=MyDrive())
