"""Independent oracles for what the rest of the suite checks against the code itself.

Each test here computes its expected value without the code under test (a hand-written
loop, a defining property, a hand computation, a brute-force count) and goes through public
behaviour only (``simulate``, controllers' ``step``, ``run_sweep``, ``run_scenario``), so the
oracles survive a rewrite of the engine's internals. docs/mutation.md lists the deliberate
bugs each of them was checked to catch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.control.factory import build_controller
from twipkit.control.state_feedback import (
    StateFeedbackController,
    design_from_gains,
    discretize_zoh,
    lqr,
    pole_placement,
)
from twipkit.model import load_model
from twipkit.names import STATE_INDEX
from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator
from twipkit.sim.disturbances import force_step
from twipkit.sim.engine import simulate
from twipkit.sim.sensors import Gyro

PHI, PHI_DOT, X, V, PSI = (STATE_INDEX[s] for s in ("phi", "phi_dot", "x", "v", "psi"))


@pytest.fixture(scope="module")
def voltage_model():
    """The Arduino adaptive-PD robot: motor-voltage inputs (for the PWM driver)."""
    return load_model("arduino_pd")


# =========================================================================== falls
# Every controller kind the factory builds, on the torque robot (Muhammad et al. 2013).
CONTROLLER_CONFIGS = {
    "pole-placement": {"kind": "pole-placement", "overshoot": 10, "settling": 3},
    "lqr": {"kind": "lqr", "q": {"x": 1, "psi": 1, "phi": 100}},
    "lqr-integral": {"kind": "lqr", "q": {"x": 1, "psi": 1, "phi": 100, "integral_x": 1},
                     "discrete": True, "integral": ["x"]},
    "state-feedback": {"kind": "state-feedback",
                       "K": [[-1.0, -3.0, 1.0, 1.0, -60.0, -8.0],
                             [-1.0, -3.0, -1.0, -1.0, -60.0, -8.0]]},
    "scheduled": {"kind": "scheduled"},
    "conventional": {"kind": "conventional"},
    "qparam": {"kind": "qparam"},
    "pid": {"kind": "pid", "gains": {"kp": 80.0, "ki": 0.0, "kd": 8.0}, "units": "si"},
}
# Paths through the engine's tick loop: ideal actuator without delay (state feedback on
# its lanes at once), a one-tick delay and a lagged torque drive (lane by lane), noise-free
# sensors read by a complementary filter (the controller sees estimates, not the state).
PATHS = {
    "ideal": {},
    "delay": {"delay_ticks": 1},
    "lagged-drive": {"actuator": "lag"},
    "sensed": {"sensors": "imu"},
}
FALL_LIMIT = 0.6      # rad: a small limit, so a fall happens within a few ticks
DT = 5e-3


def _fall_kwargs(path: str) -> dict:
    """The path's keyword arguments, with fresh stateful objects (actuators, sensors and
    estimators hold state, so each run gets its own)."""
    kw = dict(PATHS[path])
    if kw.get("actuator") == "lag":
        kw["actuator"] = TorqueActuator(torque_limit=50.0, time_constant=0.004)
    if kw.pop("sensors", None) == "imu":
        from twipkit.estimation.complementary import ComplementaryEstimator
        from twipkit.sim.sensors import Accelerometer, WheelEncoders

        kw["sensors"] = [Accelerometer(rate_hz=None, mount_height=0.1),
                         Gyro(rate_hz=None), WheelEncoders(rate_hz=None, counts_per_rev=1024)]
        kw["estimator"] = ComplementaryEstimator.from_params(load_model("muhammad2013").params,
                                                             dt=DT, a=0.98)
    return kw


@pytest.fixture(scope="module")
def controllers(model):
    return {name: build_controller(model, cfg, DT) for name, cfg in CONTROLLER_CONFIGS.items()}


@pytest.mark.parametrize("path", sorted(PATHS))
@pytest.mark.parametrize("kind", sorted(CONTROLLER_CONFIGS))
def test_falls_forwards_and_backwards_are_both_fallen(model, controllers, kind, path):
    """A batch of three: tilted 0.55 rad and spinning at 20 rad/s forwards, the mirror
    image backwards, and one upright at rest. The first two cross |phi| = 0.6 rad on their
    own side within the first tick (0.05 rad at 20 rad/s is 2.5 ms; no controller here can
    reverse 20 rad/s that fast), the third stays up; the same robots one at a time give the
    same statuses."""
    ctrl = controllers[kind]
    x0 = np.zeros((3, 6))
    x0[0, [PHI, PHI_DOT]] = 0.55, 20.0
    x0[1, [PHI, PHI_DOT]] = -0.55, -20.0
    kw = dict(duration=0.1, fall_limit=FALL_LIMIT, **_fall_kwargs(path))
    res = simulate(model, ctrl, x0=x0, **kw)
    assert res.status == ("fallen", "fallen", "ok")
    for i, sign in ((0, 1.0), (1, -1.0)):
        assert 0.0 < res.end_time[i] <= DT, res.end_time
        n = res.trajectory_length(i)
        # frozen at the first state past the limit, on the side it fell to (the
        # Q-parameterised design of the 2016 paper answers a 20 rad/s start with hundreds of
        # N m and throws the robot over the other side within the first substep)
        assert abs(res.states[i, n - 1, PHI]) > FALL_LIMIT
        if kind != "qparam":
            assert sign * res.states[i, n - 1, PHI] > FALL_LIMIT
        assert np.all(np.abs(res.states[i, : n - 1, PHI]) <= FALL_LIMIT)
    assert res.end_time[2] == pytest.approx(0.1)
    for i in range(3):   # single robots: the same answer outside a batch
        alone = simulate(model, ctrl, x0=x0[i], **_fall_again(kw, path))
        assert alone.status == (res.status[i],)
        assert alone.end_time[0] == pytest.approx(res.end_time[i], abs=1e-12)


def _fall_again(kw: dict, path: str) -> dict:
    """The same keyword arguments with a fresh actuator (actuators hold state)."""
    return {**kw, **_fall_kwargs(path)}


@pytest.mark.parametrize("kind", ["lqr", "conventional", "pid"])
def test_robots_starting_beyond_the_limit_either_side_are_fallen_at_t0(model, controllers,
                                                                       kind):
    x0 = np.zeros((2, 6))
    x0[:, PHI] = FALL_LIMIT + 0.01, -(FALL_LIMIT + 0.01)
    res = simulate(model, controllers[kind], x0=x0, duration=0.05, fall_limit=FALL_LIMIT)
    assert res.status == ("fallen", "fallen")
    np.testing.assert_array_equal(res.end_time, [0.0, 0.0])


@pytest.mark.parametrize("kind", ["lqr", "conventional", "pid"])
def test_stepper_counts_falls_forwards_and_backwards(model, controllers, kind):
    """The stepping API (gymnasium environments, software in the loop) reports the same
    falls: tilted 0.55 rad at +-20 rad/s, both robots past |phi| = 0.6 rad within the first
    tick (see the test above), frozen there; the upright one stays active."""
    from twipkit.sim.engine import Stepper

    x0 = np.zeros((3, 6))
    x0[0, [PHI, PHI_DOT]] = 0.55, 20.0
    x0[1, [PHI, PHI_DOT]] = -0.55, -20.0
    s = Stepper(model, controllers[kind], dt=DT, batch=3, x0=x0, fall_limit=FALL_LIMIT)
    s.advance(ticks=1)
    assert tuple(s.status) == ("fallen", "fallen", "ok")
    assert s.active.tolist() == [False, False, True]
    assert s.state[0, PHI] > FALL_LIMIT and s.state[1, PHI] < -FALL_LIMIT
    frozen = s.state[:2].copy()
    s.advance(ticks=3)
    np.testing.assert_array_equal(s.state[:2], frozen)


def test_pwm_voltage_robot_falls_forwards_and_backwards(voltage_model):
    """The motor-voltage robot (the Arduino adaptive-PD robot) through the PWM driver: the
    same mirrored starts at +-20 rad/s both fall within the first tick."""
    ctrl = build_controller(voltage_model, {"kind": "pid", "gains": "P",
                                            "battery_voltage": 12.0}, 0.01)
    x0 = np.zeros((3, 6))
    x0[0, [PHI, PHI_DOT]] = 0.55, 20.0
    x0[1, [PHI, PHI_DOT]] = -0.55, -20.0
    res = simulate(voltage_model, ctrl, x0=x0, duration=0.1, fall_limit=FALL_LIMIT,
                   actuator=PWMMotorDriver(nominal_voltage=12.0))
    assert res.status == ("fallen", "fallen", "ok")
    for i, sign in ((0, 1.0), (1, -1.0)):
        assert 0.0 < res.end_time[i] <= 0.01
        assert sign * res.states[i, res.trajectory_length(i) - 1, PHI] > FALL_LIMIT


# =========================================================================== reference gains
def _steady_state_continuous(A, B, K, N, r):
    """x_ss with 0 = (A - B K) x_ss + B N r (the closed loop's equilibrium), directly."""
    return np.linalg.solve(A - B @ K, -B @ N @ r)


def _steady_state_discrete(Ad, Bd, K, N, r):
    """x_ss with x_ss = (Ad - Bd K) x_ss + Bd N r, directly."""
    return np.linalg.solve(np.eye(6) - (Ad - Bd @ K), Bd @ N @ r)


# references on the states that can rest anywhere (x, psi): 0.7 m and 0.3 rad
R_TRACK = np.array([0.7, 0.0, 0.3, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("scaling", ["eq21", "steady-state"])
def test_continuous_reference_gain_gives_zero_steady_state_error(model, scaling):
    lin = model.linearize()
    designs = [pole_placement(lin, poles=[-2, -3, -4, -5, -6, -7], reference_scaling=scaling),
               lqr(lin, q={"x": 1, "psi": 1, "phi": 100}, reference_scaling=scaling)]
    for d in designs:
        x_ss = _steady_state_continuous(lin.A, lin.B, d.K, d.N, R_TRACK)
        # linear algebra on a well-conditioned 6x6 system: 1e-9 of the 0.7 m reference
        np.testing.assert_allclose(x_ss, R_TRACK, atol=1e-9)
        if scaling == "eq21":
            _assert_least_squares(lin.A, lin.B, d)


def _assert_least_squares(A_ss, B_ss, design):
    """Muhammad et al. 2013, eq. 18-21: N solves (A - B K) r + B N r = 0 for every r in the
    least-squares sense, so B N - (B K - A) is orthogonal to B's columns (the normal
    equations). For references on x and psi alone A r = 0, so this is what pins N's other
    columns (a sign error on A there leaves the x/psi steady state exact)."""
    residual = B_ss.T @ (B_ss @ design.N - (B_ss @ design.K - A_ss))
    scale = np.max(np.abs(B_ss.T @ B_ss @ design.N))
    np.testing.assert_allclose(residual, 0.0, atol=1e-10 * scale)


@pytest.mark.parametrize("scaling", ["eq21", "steady-state"])
@pytest.mark.parametrize("dt", [1e-3, 0.02])
def test_discrete_reference_gain_gives_zero_steady_state_error(model, scaling, dt):
    """For a discrete design the equilibrium is x = Ad x + Bd u; with the continuous N
    instead the error is of order dt (0.02 s makes the difference large)."""
    lin = model.linearize()
    d = lqr(lin, q={"x": 1, "psi": 1, "phi": 100}, dt=dt, reference_scaling=scaling)
    Ad, Bd = discretize_zoh(lin.A, lin.B, dt)
    x_ss = _steady_state_discrete(Ad, Bd, d.K, d.N, R_TRACK)
    np.testing.assert_allclose(x_ss, R_TRACK, atol=1e-9)
    if scaling == "eq21":     # the equilibrium condition x = Ad x + Bd u: A -> Ad - I
        _assert_least_squares(Ad - np.eye(6), Bd, d)


def test_discrete_lqr_tracks_a_position_step_on_the_nonlinear_plant(model):
    """The closed loop itself: a discrete LQR at 50 Hz told to go to x = 0.2 m ends there.
    Its slowest closed-loop pole decays as exp(-1.4 t), so at 6 s the transient is below
    exp(-8.4) ~ 2e-4 of the 0.2 m step (measured 9e-6 m); the plant is its linearisation to
    O(phi^2) and phi stays below 0.07 rad. With the continuous-time N in place of the
    discrete one the robot stops short by a steady error instead."""
    dt = 0.02
    ctrl = StateFeedbackController(
        lqr(model.linearize(), q={"x": 100, "psi": 1, "phi": 100}, dt=dt), dt=dt)
    ref = np.zeros(6)
    ref[X] = 0.2
    res = simulate(model, ctrl, x0=np.zeros(6), reference=ref, duration=6.0, substeps=2)
    assert res.status == ("ok",)
    assert abs(res.states[0, -1, X] - 0.2) < 1e-4


# =========================================================================== integral action
def test_integral_action_steps_its_state_by_dt_times_error():
    """u_k = -K x - K_i z_k + N r with z_{k+1} = z_k + dt (x_i - r_i): for a constant
    observation 0.1 m ahead of the reference, u changes by -K_i dt 0.1 per tick."""
    model = load_model("muhammad2013")
    dt = 0.01
    d = lqr(model.linearize(), q={"x": 1, "psi": 1, "phi": 100, "integral_x": 1}, dt=dt,
            integral=["x"])
    from twipkit.sim.engine import ControllerSteps

    steps = ControllerSteps(StateFeedbackController(d, dt=dt))    # the engine's compiled law
    x = np.zeros((1, 6))
    x[0, X] = 0.1
    r = np.zeros((1, 6))
    u = [steps.step(k * dt, x, r)[0] for k in range(4)]
    expected_u0 = -d.K @ x[0]
    np.testing.assert_allclose(u[0], expected_u0, rtol=1e-12)     # z_0 = 0
    for k in range(1, 4):
        np.testing.assert_allclose(u[k] - u[k - 1], -d.K_integral[:, 0] * dt * 0.1,
                                   rtol=1e-10, atol=1e-14)


def test_integral_action_rejects_a_constant_push(model):
    """A constant 5 N push on the body from t = 0.5 s. Without integral action the robot
    settles at an offset x; with integral action on x the offset goes to zero. A sign error
    in the integral makes it a positive feedback: the robot runs away or falls."""
    dt = 0.02
    lin = model.linearize()
    q = {"x": 1, "psi": 1, "phi": 100}
    push = force_step(start=0.5, force=5.0, on="body")
    plain = StateFeedbackController(lqr(lin, q=q, dt=dt), dt=dt)
    design = lqr(lin, q={**q, "integral_x": 20.0}, dt=dt, integral=["x"])
    integ = StateFeedbackController(design, dt=dt)
    # one RK4 step per 20 ms tick: the fastest closed-loop pole is far below 1/h (this is
    # about the integral's sign, not the plant's accuracy)
    kw = dict(x0=np.zeros(6), duration=15.0, disturbances=[push],
              substeps=1, record_every=5)
    res_plain = simulate(model, plain, **kw)
    res_int = simulate(model, integ, **kw)
    assert res_plain.status == res_int.status == ("ok",)
    offset = abs(res_plain.states[0, -1, X])
    # the proportional loop's offset is a definite fraction of a metre (measured 0.89 m) ...
    assert offset > 0.1
    # ... and integral action removes it: its slowest closed-loop pole decays as
    # exp(-0.72 t) (log|z| / dt of the design's slowest pole), so after 14.5 s the offset is
    # below exp(-10) ~ 5e-5 of the push's effect; 1e-3 leaves room for the transient's phase
    slowest = np.min(-np.log(np.abs(design.closed_loop_poles)) / dt)
    assert slowest > 0.7
    assert abs(res_int.states[0, -1, X]) < 1e-3 * offset
    # and the tail is quiet (not an oscillation crossing zero at the last sample)
    assert np.max(np.abs(res_int.states[0, -10:, X])) < 1e-2 * offset


# =========================================================================== PWM duty
# (request V, duty by hand): V_nom = 12 V, 3-bit PWM -> 7 levels per direction; duty =
# round_half_away(clip(V / 12) * 7) / 7
PWM_CASES = [
    (5.0, 3 / 7),      # 5/12*7 = 2.917 -> 3
    (-5.0, -3 / 7),
    (1.0, 1 / 7),      # 0.583 -> 1 (truncation would give 0)
    (0.2, 0.0),        # 0.117 -> 0
    (-3.3, -2 / 7),    # -1.925 -> -2
    (20.0, 1.0),       # clipped to full duty
    (8.0, 5 / 7),      # 4.667 -> 5
]


def test_pwm_duty_rounds_to_the_nearest_level_by_hand():
    from twipkit.sim.engine import ActuatorSteps

    act = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=3)
    req = np.array([[v, v] for v, _ in PWM_CASES])
    expected = np.array([[d, d] for _, d in PWM_CASES])
    steps = ActuatorSteps(act, load_model("arduino_pd"), batch=len(PWM_CASES), h=1e-3)
    # the compiled law's duty; it divides by the level count as a multiply by its
    # reciprocal (fastmath "arcp"), so a level may be 1 ulp (1.1e-16) off the exact n/7
    np.testing.assert_allclose(steps.duty(req), expected, rtol=0, atol=2.3e-16)


def test_pwm_applied_voltage_is_duty_level_times_battery(voltage_model):
    """Seven robots, each asking for a constant voltage (K = 0: u = N r, with N picking r's
    v entry), on a 12 V battery without sag: the motors get exactly level/7 * 12 V."""
    lin = voltage_model.linearize()
    N = np.zeros((2, 6))
    N[:, V] = 1.0
    ctrl = StateFeedbackController(design_from_gains(lin, np.zeros((2, 6)), N=N), dt=0.01)
    ref = np.zeros((len(PWM_CASES), 6))
    ref[:, V] = [v for v, _ in PWM_CASES]
    res = simulate(voltage_model, ctrl, x0=np.zeros((len(PWM_CASES), 6)), reference=ref,
                   duration=0.03,
                   actuator=PWMMotorDriver(nominal_voltage=12.0, pwm_bits=3))
    expected = np.array([d * 12.0 for _, d in PWM_CASES])
    for c in range(2):
        np.testing.assert_allclose(res.requested[:, :, c], ref[:, V, None] *
                                   np.ones(res.t.size), rtol=0, atol=1e-12)
        # one multiply of exact levels: equal to 1 ulp of 12 V
        np.testing.assert_allclose(res.commands[:, :, c], expected[:, None] *
                                   np.ones(res.t.size), rtol=0, atol=1e-14)


# =========================================================================== tick timing
def _hand_loop(model, K, N, r, x0, *, dt, substeps, delay, ticks):
    """The engine's tick contract in scalar code: u_req(k) = -K x(t_k) + N r; the plant gets
    u_req(k - delay) (zeros before) held over [t_k, t_k+1) (zero-order hold), integrated by
    `substeps` classical RK4 steps on model.state_derivative. Returns x(t_k), u_req(k) and
    the applied u for k = 0..ticks."""
    h = dt / substeps
    x = np.array(x0, dtype=float)
    xs, reqs, applied = [x.copy()], [], []
    queue = [np.zeros(2)] * delay
    for _k in range(ticks):
        u_req = -K @ x + N @ r
        reqs.append(u_req)
        queue.append(u_req)
        u = queue.pop(0)
        applied.append(u)
        for _ in range(substeps):
            def f(s, u=u):
                return model.state_derivative(s[None, :], u[None, :])[0]
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x.copy())
    return np.array(xs), np.array(reqs), np.array(applied)


K_TIMING = np.array([[-2.0, -4.0, 1.5, 1.0, -70.0, -9.0],
                     [-2.0, -4.0, -1.5, -1.0, -70.0, -9.0]])


@pytest.mark.parametrize("delay, substeps", [(0, 1), (0, 4), (2, 4), (3, None)])
def test_tick_loop_matches_a_hand_written_zoh_delay_loop(model, delay, substeps):
    dt = 0.01
    N = np.zeros((2, 6))
    N[:, X] = -2.0
    r = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    ctrl = StateFeedbackController(design_from_gains(model.linearize(), K_TIMING, N=N), dt=dt)
    x0 = np.array([0.0, 0.0, 0.05, 0.0, 0.1, -0.2])
    ticks = 30
    res = simulate(model, ctrl, x0=x0, reference=r, duration=ticks * dt, delay_ticks=delay,
                   substeps=substeps)
    n_sub = substeps if substeps is not None else 10   # the default: substeps <= 1 ms
    xs, reqs, applied = _hand_loop(model, K_TIMING, N, r, x0, dt=dt, substeps=n_sub,
                                   delay=delay, ticks=ticks)
    assert res.t.size == ticks + 1
    # the same arithmetic in another order: 1e-12 of the state's size (states ~0.1)
    np.testing.assert_allclose(res.states[0], xs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.requested[0, :ticks], reqs, rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.commands[0, :ticks], applied, rtol=0, atol=1e-10)


def test_tick_loop_timing_differs_from_the_hand_loop_with_another_delay(model):
    """The oracle above can tell timings apart: one tick of delay more is visible."""
    dt = 0.01
    N = np.zeros((2, 6))
    ctrl = StateFeedbackController(design_from_gains(model.linearize(), K_TIMING, N=N), dt=dt)
    x0 = np.array([0.0, 0.0, 0.05, 0.0, 0.1, -0.2])
    res = simulate(model, ctrl, x0=x0, duration=0.2, delay_ticks=1, substeps=4)
    xs, _, _ = _hand_loop(model, K_TIMING, N, np.zeros(6), x0, dt=dt, substeps=4, delay=2,
                          ticks=20)
    assert np.max(np.abs(res.states[0] - xs)) > 1e-4


def test_sensors_are_read_at_the_tick_from_the_state_at_that_instant(model):
    """A noise-free gyro at the controller rate reads phi_dot(t_k) at tick k; one at half
    the rate reads it at the even ticks and holds it over the odd ones. The state is the
    hand loop's (sensors do not change the plant under ideal sensing)."""
    dt = 0.01
    N = np.zeros((2, 6))
    ctrl = StateFeedbackController(design_from_gains(model.linearize(), K_TIMING, N=N), dt=dt)
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 0.1, -0.2])
    xs, _, _ = _hand_loop(model, K_TIMING, N, np.zeros(6), x0, dt=dt, substeps=10, delay=0,
                          ticks=20)
    for rate, held in ((100.0, 1), (50.0, 2)):
        res = simulate(model, ctrl, x0=x0, duration=0.2, sensors=[Gyro(rate_hz=rate)])
        want = xs[(np.arange(21) // held) * held, PHI_DOT]
        np.testing.assert_allclose(res.measurements["gyro_pitch"][0], want, rtol=0,
                                   atol=1e-12)
        # and the controller still saw the true state (no estimator: ideal sensing)
        np.testing.assert_allclose(res.states[0], xs, rtol=0, atol=1e-12)


# =========================================================================== sweeps
def test_wilson_bounds_are_where_the_score_test_stops_rejecting():
    """Wilson's interval is {p : |k/n - p| <= z sqrt(p (1 - p) / n)}: found here by brute
    force on a grid of p spaced 1e-6, so the bounds agree to that spacing."""
    from twipkit.analysis.robustness import wilson_interval

    z = 1.959963984540054          # the 97.5 % normal quantile (scipy.stats.norm.ppf)
    p = np.linspace(0.0, 1.0, 1_000_001)
    for k, n in ((18, 24), (1, 7), (97, 100), (0, 10), (10, 10), (500, 1000)):
        accepted = p[np.abs(k / n - p) <= z * np.sqrt(p * (1 - p) / n)]
        lo, hi = wilson_interval(k, n)
        # the first (last) accepted grid point lies within one spacing, 1e-6, inside the
        # exact bound; 1.5e-6 adds room for the rounding of the score test at the edge
        assert lo == pytest.approx(accepted.min(), abs=1.5e-6), (k, n)
        assert hi == pytest.approx(accepted.max(), abs=1.5e-6), (k, n)


def _deterministic_base(tmp_path):
    """A noise-free base scenario (ideal sensing and drive) written to a file."""
    path = tmp_path / "base.toml"
    path.write_text(BASE_TOML)
    return path


# a 5 N m drive limit: from rest, tilts up to ~40 deg balance and ~50 deg or more fall
# (measured: 50 deg falls at 0.65 s, 70 deg at 0.21 s)
ACTUATOR = {"kind": "torque", "torque_limit": 5.0}
BASE_TOML = ('[scenario]\nname = "roa-base"\nduration = 1.0\nseed = 1\n'
             '[robot]\npreset = "muhammad2013"\n'
             '[controller]\nkind = "conventional"\nrate_hz = 500.0\n'
             '[actuator]\nkind = "torque"\ntorque_limit = 5.0\n')


def _one_run(tmp_path, kind: str, duration: float, **initial) -> str:
    """Status of one robot run alone through run_scenario (no sweep code)."""
    from twipkit.config.assembly import run_scenario
    from twipkit.sim.scenario import scenario_from_dict

    one = scenario_from_dict({
        "scenario": {"name": "one", "duration": duration, "seed": 1},
        "robot": {"preset": "muhammad2013"},
        "controller": {"kind": kind, "rate_hz": 500.0},
        "actuator": ACTUATOR,
        "initial": {k: float(v) for k, v in initial.items()}},
        where="one.toml", base_dir=tmp_path)
    return run_scenario(one).status[0]


def test_roa_map_equals_individual_runs_at_each_grid_point(tmp_path):
    """Each cell of the region-of-attraction map against the same start run on its own
    through run_scenario (no sweep code): balanced where that run balances."""
    from twipkit.analysis.robustness import load_roa_results, run_sweep, sweep_from_dict

    base = _deterministic_base(tmp_path)
    doc = {"sweep": {"name": "roa-oracle", "scenario": str(base), "runs": 1, "seed": 1},
           "controller": [{"kind": "conventional", "rate_hz": 500.0},
                          {"kind": "scheduled", "rate_hz": 500.0}],
           "roa": {"phi": {"low": "-75deg", "high": "75deg", "points": 3},
                   "phi_dot": {"low": -1.0, "high": 1.0, "points": 2}, "duration": 0.6}}
    spec = sweep_from_dict(doc, where="roa.toml", base_dir=tmp_path)
    out = run_sweep(spec, tmp_path / "out", monte_carlo=False, plots=False)
    roa = out.summary["roa"]
    phis, rates = np.array(roa["phi"]), np.array(roa["phi_dot"])
    table = load_roa_results(tmp_path / "out")
    seen = {"ok": 0, "fallen": 0}
    for name in ("conventional", "scheduled"):
        frac = np.array(roa["controllers"][name]["balanced_fraction"])
        for i, phi0 in enumerate(phis):
            for j, rate0 in enumerate(rates):
                status = _one_run(tmp_path, name, 0.6, phi=phi0, phi_dot=rate0)
                seen[status] = seen.get(status, 0) + 1
                assert frac[i, j] == (1.0 if status == "ok" else 0.0), (name, phi0, rate0)
        # brute-force count of the table's rows per cell
        rows = [r for r in table.to_pylist() if r["controller"] == name]
        for r in rows:
            assert frac[r["i_phi"], r["i_phi_dot"]] == (1.0 if r["status"] == "ok" else 0.0)
    # the grid has both outcomes, so an inverted map cannot pass
    assert seen["ok"] > 0 and seen["fallen"] > 0


def test_sweep_success_rates_and_intervals_by_hand(tmp_path):
    """A sweep whose outcome is known by construction: the initial tilt is drawn from a
    uniform distribution across the edge of the conventional controller's region of attraction
    under a 5 N m drive limit,
    so runs fall or balance. Success rate and Wilson interval are recomputed by hand from a
    brute-force count of the statuses of individual runs (run_scenario, one at a time)."""
    from twipkit.analysis.robustness import load_results, run_sweep, sweep_from_dict

    base = _deterministic_base(tmp_path)
    doc = {"sweep": {"name": "rates", "scenario": str(base), "runs": 12, "seed": 5,
                     "duration": 0.8},
           "controller": [{"kind": "conventional", "rate_hz": 500.0}],
           "initial": {"phi": {"dist": "uniform", "low": "20deg", "high": "70deg"}}}
    spec = sweep_from_dict(doc, where="rates.toml", base_dir=tmp_path)
    out = run_sweep(spec, tmp_path / "out", roa=False, plots=False)
    result = out.summary["results"]["conventional"]
    table = load_results(tmp_path / "out").to_pylist()
    k = 0
    for row in table:
        status = _one_run(tmp_path, "conventional", 0.8, phi=row["draw.initial.phi"])
        assert status == row["status"], row["run"]
        k += status == "ok"
    n = 12
    assert 0 < k < n                       # both outcomes occur (the draw spans the edge)
    assert result["runs"] == n and result["balanced"] == k
    assert result["success_rate"] == pytest.approx(k / n, abs=1e-15)
    # Wilson 1927 by hand, z = 1.959964
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert result["ci95"] == pytest.approx([centre - half, centre + half], abs=1e-12)
    assert result["status"]["ok"] == k and result["status"]["fallen"] == n - k


ESTIMATOR_CONFIGS = {
    "complementary": {"kind": "complementary", "a": 0.98},
    "kalman": {"kind": "kalman", "gyro_variance": 1e-4, "bias_walk": 1e-6,
               "angle_variance": 1e-4},
    "direct": {"kind": "direct"},
    "observer": {"kind": "observer",
                 "process": {"x": 1e-8, "v": 1e-6, "psi": 1e-8, "psi_dot": 1e-6, "phi": 1e-8,
                             "phi_dot": 1e-5},
                 "measurement": {"x": 1e-8, "psi": 1e-6, "psi_dot": 1e-6, "phi": 1e-6,
                                 "phi_dot": 1e-6}},
}


@pytest.mark.parametrize("estimator", sorted(ESTIMATOR_CONFIGS))
def test_falls_forwards_and_backwards_with_every_estimator_kind(model, controllers,
                                                                estimator):
    """The fall check is on the plant's state whatever the controller sees: with each
    estimator kind between the sensors and the LQR, the mirrored +-20 rad/s starts both
    fall within the first tick and the upright robot stays up."""
    from twipkit.control.factory import build_estimator
    from twipkit.sim.sensors import Accelerometer, WheelEncoders

    sensors = [Accelerometer(rate_hz=None, mount_height=0.1), Gyro(rate_hz=None),
               WheelEncoders(rate_hz=None, counts_per_rev=1024)]
    keys = ("accel_forward", "accel_up", "gyro_pitch", "gyro_yaw", "wheel_left", "wheel_right")
    est = build_estimator(model, ESTIMATOR_CONFIGS[estimator], DT, keys)
    x0 = np.zeros((3, 6))
    x0[0, [PHI, PHI_DOT]] = 0.55, 20.0
    x0[1, [PHI, PHI_DOT]] = -0.55, -20.0
    res = simulate(model, controllers["lqr"], x0=x0, duration=0.1, fall_limit=FALL_LIMIT,
                   sensors=sensors, estimator=est)
    assert res.status == ("fallen", "fallen", "ok")
    for i, sign in ((0, 1.0), (1, -1.0)):
        assert 0.0 < res.end_time[i] <= DT
        assert sign * res.states[i, res.trajectory_length(i) - 1, PHI] > FALL_LIMIT
