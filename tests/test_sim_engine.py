"""Closed-loop engine: accuracy against an adaptive reference, ZOH timing and delay, falls and
divergence, batches, determinism (twipkit.sim.engine)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from twipkit.control.base import Controller
from twipkit.errors import SimulationError
from twipkit.estimation.base import Estimator
from twipkit.model import LinearModel, load_model
from twipkit.names import STATE_INDEX
from twipkit.sim.actuators import TorqueActuator
from twipkit.sim.disturbances import force_impulse, force_pulse, force_step, varied_params
from twipkit.sim.engine import default_substeps, simulate, simulate_reference
from twipkit.sim.engine.offline import disturbance_forces
from twipkit.sim.sensors import Gyro, TiltSensor

PHI = STATE_INDEX["phi"]


@pytest.fixture(scope="module")
def gain(model):
    lin = model.linearize()
    K, _, _ = control.lqr(lin.A, lin.B, np.diag([1.0, 1.0, 1.0, 1.0, 100.0, 1.0]), np.eye(2))
    return np.asarray(K)


class StateFeedback(Controller):
    """u = -K (x - r): a local controller so these tests need no other module."""

    kind = "test-state-feedback"

    def __init__(self, K: np.ndarray, *, dt: float) -> None:
        super().__init__(dt=dt)
        self.K = K

    def step(self, t, observation, reference):
        return -(observation - reference) @ self.K.T


class Scripted(Controller):
    """Open loop: u_k = (sin(k), cos(2k)) at tick k, independent of the state."""

    kind = "scripted"

    def reset(self, batch=1):
        super().reset(batch)
        self.k = 0

    def step(self, t, observation, reference):
        k = self.k
        self.k += 1
        return np.tile([math.sin(k), math.cos(2 * k)], (self.batch, 1))


class NaNAfter(Controller):
    """Zero command until t_bad, then NaN (a controller that blew up)."""

    kind = "nan"

    def __init__(self, t_bad, *, dt):
        super().__init__(dt=dt)
        self.t_bad = t_bad

    def step(self, t, observation, reference):
        value = math.nan if t >= self.t_bad else 0.0
        return np.full((self.batch, 2), value)


class TiltGyroEstimator(Estimator):
    """x_hat = (0, 0, 0, 0, tilt, gyro_pitch)."""

    kind = "test"

    @property
    def required_measurements(self):
        return ("tilt", "gyro_pitch")

    def update(self, t, measurements, command):
        out = np.zeros((self.batch, 6))
        out[:, PHI] = measurements["tilt"]
        out[:, PHI + 1] = measurements["gyro_pitch"]
        return out


def integrator_plant() -> LinearModel:
    """v' = u_left, psi_dot' = u_right: the state's increments show the held input."""
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = 1.0
    B = np.zeros((6, 2))
    B[1, 0] = 1.0
    B[3, 1] = 1.0
    return load_model(LinearModel(A=A, B=B, E=None, operating_point={},
                                  operating_input=np.zeros(2), method="test",
                                  robot="integrator"))


X0 = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0])


# ------------------------------------------------------------------ accuracy
def test_rk4_at_1ms_matches_adaptive_reference_integration_to_1e_6(model, gain):
    """RK4 with 1 ms substeps (10 per 100 Hz tick) vs solve_ivp DOP853 rtol 1e-10, same ZOH
    controller, released from 0.3 rad with a body pulse at substep boundaries. RK4's global
    error is O(h^4): ~1e-12 here (measured 8e-12); the bound 1e-6 leaves room for other
    platforms' rounding while failing on an integration bug (a wrong RK4 stage gives >1e-4).
    Both run the same tick loop, so this measures integration error only: the loop's timing
    (hold, delay, sensor instants) is checked against a hand-written loop in
    test_oracles.py."""
    ctrl = StateFeedback(gain, dt=0.01)
    dist = [force_pulse(start=0.5, duration=0.1, force=20.0)]
    fixed = simulate(model, ctrl, duration=1.5, x0=X0, substeps=10, disturbances=dist)
    ref = simulate_reference(model, ctrl, duration=1.5, x0=X0, disturbances=dist)
    assert fixed.status == ref.status == ("ok",)
    err = np.max(np.abs(fixed.states - ref.states))
    assert err < 1e-6, err
    assert np.max(np.abs(fixed.X - ref.X)) < 1e-6
    # the pulse did something (not a vacuous comparison)
    quiet = simulate(model, ctrl, duration=1.5, x0=X0, substeps=10)
    assert np.max(np.abs(quiet.states - fixed.states)) > 1e-3


def test_default_substeps_keep_1ms():
    assert default_substeps(0.01) == 10
    assert default_substeps(0.001) == 1
    assert default_substeps(0.0025) == 3
    assert default_substeps(0.0001) == 1


# ------------------------------------------------------------------ ZOH and delay
def test_command_held_constant_between_ticks():
    """On v' = u_left the increment over a tick is exactly dt * u_k, whatever the substeps:
    the input did not change inside the tick."""
    plant = integrator_plant()
    ctrl = Scripted(dt=0.01)
    res = simulate(plant, ctrl, duration=0.2, x0=np.zeros(6), substeps=7)
    v = res.state("v")[0]
    u = res.commands[0, :, 0]
    np.testing.assert_allclose(np.diff(v), 0.01 * u[:-1], rtol=0, atol=1e-14)
    np.testing.assert_allclose(u, np.sin(np.arange(len(u))), atol=0)
    # x is the exact integral of a piecewise-constant v' (RK4 is exact for polynomials <= 4)
    x = res.state("x")[0]
    np.testing.assert_allclose(np.diff(x), 0.01 * v[:-1] + 0.5 * 0.01**2 * u[:-1],
                               atol=1e-14)


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_shifts_command_by_whole_ticks(delay):
    plant = integrator_plant()
    base = simulate(plant, Scripted(dt=0.01), duration=0.2, x0=np.zeros(6))
    late = simulate(plant, Scripted(dt=0.01), duration=0.2, x0=np.zeros(6),
                    delay_ticks=delay)
    np.testing.assert_array_equal(late.requested, base.requested)
    np.testing.assert_array_equal(late.commands[0, :delay], 0.0)
    np.testing.assert_array_equal(late.commands[0, delay:], base.commands[0, :-delay])
    # the state is the undelayed one shifted by exactly `delay` ticks
    np.testing.assert_allclose(late.states[0, delay:], base.states[0, :-delay], atol=1e-14)


# ------------------------------------------------------------------ termination
def test_fall_is_a_status_and_keeps_the_trajectory(model):
    class Zero(Controller):
        def step(self, t, observation, reference):
            return np.zeros((self.batch, 2))

    limit = math.radians(80)
    res = simulate(model, Zero(dt=0.01), duration=3.0, x0=[0, 0, 0, 0, 0.2, 0])
    assert res.status == ("fallen",)
    # the fall time by hand: the unforced plant from 0.2 rad, RK4 with the engine's 1 ms
    # substeps (10 per 10 ms tick); the run ends at the end of the first substep past 80 deg
    x, h, t_fall = np.array([[0, 0, 0, 0, 0.2, 0.0]]), 1e-3, None
    for j in range(1, 3001):
        def f(s):
            return model.state_derivative(s, np.zeros((1, 2)))
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if abs(x[0, 4]) > limit:
            t_fall = j * h
            break
    assert t_fall is not None
    assert res.end_time[0] == pytest.approx(t_fall, abs=1e-9)
    i = res.end_index[0]
    phi = res.state("phi")[0]
    assert abs(phi[i]) > limit                        # the state that ended the run
    assert np.all(np.abs(phi[:i]) <= limit)           # the trajectory before it
    assert np.all(np.diff(phi[:i]) > 0)               # falling forward, monotonically
    np.testing.assert_array_equal(res.states[0, i:], np.broadcast_to(res.states[0, i],
                                                                     res.states[0, i:].shape))
    assert res.trajectory_length(0) == i + 1
    assert res.t[i] >= res.end_time[0] > res.t[i - 1]


def test_divergence_is_a_status_and_keeps_the_last_finite_state(model):
    res = simulate(model, NaNAfter(0.25, dt=0.01), duration=1.0, x0=[0, 0, 0, 0, 0.01, 0])
    assert res.status == ("diverged",)
    assert res.end_time[0] == pytest.approx(0.25 + 0.01 / 10, abs=1e-12)
    assert np.all(np.isfinite(res.states))
    i = res.end_index[0]
    assert res.t[i] == pytest.approx(0.26)


def test_batch_mixes_outcomes_and_equals_single_runs(model, gain):
    """Three robots under a 5 N m torque limit with a 10 ms lag: nominal, doubled mass and inertia
    (Muhammad et al. 2013), and one released too far to be caught. Each row of the batch equals its
    own single run (stateful actuator included)."""
    x0 = np.array([[0, 0, 0, 0, 0.3, 0], [0, 0, 0, 0, 0.3, 0], [0, 0, 0, 0, 0.8, 0]])
    params = varied_params(model.param_vector(), mass_scale=[1.0, 2.0, 1.0],
                           inertia_scale=[1.0, 2.0, 1.0])
    ctrl = StateFeedback(gain, dt=0.01)
    act = TorqueActuator(torque_limit=5.0, time_constant=0.01)
    batch = simulate(model, ctrl, duration=1.0, x0=x0, params=params, actuator=act)
    assert batch.states.shape == (3, 101, 6)
    assert batch.status == ("ok", "ok", "fallen")
    for i in range(3):
        single = simulate(model, ctrl, duration=1.0, x0=x0[i], params=params[i],
                          actuator=act)
        assert single.status[0] == batch.status[i]
        np.testing.assert_allclose(batch.states[i], single.states[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.commands[i], single.commands[0], rtol=0, atol=1e-12)
    # the heavier robot responds differently
    assert np.max(np.abs(batch.states[0] - batch.states[1])) > 1e-3


# ------------------------------------------------------------------ sensors in the loop
def _noisy_run(model, gain, seed, *, rng_gyro=None):
    sensors = [TiltSensor(rate_hz=None, resolution=math.radians(0.05), bandwidth_hz=125.0,
                          range=math.radians(20.0), seed=seed),
               Gyro(rate_hz=None, noise_std=0.01, bias_random_walk=0.01,
                    seed=seed + 1 if rng_gyro is None else rng_gyro)]
    return simulate(model, StateFeedback(gain, dt=0.005), duration=0.5,
                    x0=[0, 0, 0, 0, 0.1, 0], sensors=sensors, estimator=TiltGyroEstimator(
                        dt=0.005))


def test_same_seed_identical_different_seed_differs(model, gain):
    a = _noisy_run(model, gain, 11)
    b = _noisy_run(model, gain, 11)
    c = _noisy_run(model, gain, 12)
    np.testing.assert_array_equal(a.states, b.states)
    for key in a.measurements:
        np.testing.assert_array_equal(a.measurements[key], b.measurements[key])
    assert not np.array_equal(a.measurements["tilt"], c.measurements["tilt"])
    assert not np.array_equal(a.states, c.states)
    assert a.status == ("ok",)
    # the estimate is what the controller saw: the noisy tilt reading
    np.testing.assert_array_equal(a.estimates["phi"], a.measurements["tilt"])
    assert set(a.columns(0)) >= {"tilt", "gyro_pitch", "est_phi"}


def test_sensor_held_between_its_samples(model, gain):
    """A 100 Hz gyro under a 1 kHz controller changes its reading only every 10th tick."""
    gyro = Gyro(rate_hz=100.0, noise_std=0.01, seed=3)
    res = simulate(model, StateFeedback(gain, dt=0.001), duration=0.1, x0=X0, sensors=[gyro])
    g = res.measurements["gyro_pitch"][0]
    changes = np.flatnonzero(np.diff(g) != 0) + 1
    np.testing.assert_array_equal(changes, np.arange(10, 101, 10))


# ------------------------------------------------------------------ actuators, disturbances
def test_torque_limit_applies_in_the_loop(model, gain):
    act = TorqueActuator(torque_limit=5.0)
    res = simulate(model, StateFeedback(gain, dt=0.01), duration=0.5, x0=X0, actuator=act)
    assert np.max(np.abs(res.requested)) > 5.0
    assert np.max(np.abs(res.commands)) == pytest.approx(5.0)
    np.testing.assert_array_equal(res.commands, np.clip(res.requested, -5, 5))


def test_force_at_height_matches_generalised_forces(model, gain):
    """A push at G through `height = com_height` equals the plain body force; at height 0 it
    equals the same force split over the wheel centres."""
    d = model.params.com_height
    ctrl = StateFeedback(gain, dt=0.01)
    kw = {"duration": 0.6, "x0": np.zeros(6)}
    at_g = simulate(model, ctrl, disturbances=[force_step(start=0.1, force=10.0)], **kw)
    via_h = simulate(model, ctrl, disturbances=[force_step(start=0.1, force=10.0, height=d,
                                                           com_height=d)], **kw)
    np.testing.assert_allclose(via_h.states, at_g.states, atol=1e-12)
    low = simulate(model, ctrl, disturbances=[force_step(start=0.1, force=10.0, height=0.0,
                                                         com_height=d)], **kw)
    wheels = simulate(model, ctrl, disturbances=[force_step(start=0.1, force=10.0,
                                                            on="wheels")], **kw)
    np.testing.assert_allclose(low.states, wheels.states, atol=1e-12)
    assert np.max(np.abs(low.states - at_g.states)) > 1e-4


def test_impulse_is_a_pulse_of_impulse_over_duration():
    imp = force_impulse(start=0.2, impulse=3.0, duration=0.005)
    f = disturbance_forces([imp], 0.201, 2)
    np.testing.assert_allclose(f, [[600.0, 0, 0]] * 2)
    assert not disturbance_forces([imp], 0.2051, 1).any()
    assert not disturbance_forces([imp], 0.1999, 1).any()


def test_disturbance_forces_sum_active_forces_per_robot():
    """The compiled force law: active forces summed, each robot its own magnitude; a
    per-robot magnitude of the wrong length is refused."""
    step = force_step(start=0.1, force=[2.0, -4.0], on="wheels")
    pulse = force_pulse(start=0.0, duration=0.2, force=1.0, on="left")
    np.testing.assert_allclose(disturbance_forces([step, pulse], 0.05, 2),
                               [[0, 1, 0], [0, 1, 0]])
    np.testing.assert_allclose(disturbance_forces([step, pulse], 0.15, 2),
                               [[0, 2, 1], [0, -1, -2]])
    np.testing.assert_allclose(disturbance_forces([step, pulse], 9.0, 2),
                               [[0, 1, 1], [0, -2, -2]])
    with pytest.raises(SimulationError, match="2 values; the batch has 3"):
        disturbance_forces([step], 0.0, 3)


# ------------------------------------------------------------------ bookkeeping
def test_progress_and_record_every(model, gain):
    calls = []
    res = simulate(model, StateFeedback(gain, dt=0.01), duration=0.55, x0=X0, record_every=10,
                   progress=lambda done, total: calls.append((done, total)))
    np.testing.assert_allclose(res.t, [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.55])
    assert calls[-1] == (55, 55)
    assert len(calls) >= 10


def test_bad_inputs_are_errors(model, gain):
    ctrl = StateFeedback(gain, dt=0.01)
    with pytest.raises(SimulationError, match=r"x0 must have shape \(6,\) or \(N, 6\)"):
        simulate(model, ctrl, duration=1.0, x0=[0, 0, 0])
    with pytest.raises(SimulationError, match="different numbers of robots"):
        simulate(model, ctrl, duration=1.0, x0=np.zeros((2, 6)),
                 params=np.tile(model.param_vector(), (3, 1)))
    with pytest.raises(SimulationError, match="duration must be positive"):
        simulate(model, ctrl, duration=0.0, x0=X0)

    class Bad(Controller):
        def step(self, t, observation, reference):
            return np.zeros(3)

    with pytest.raises(SimulationError, match=r"must return shape \(1, 2\)"):
        simulate(model, Bad(dt=0.01), duration=0.1, x0=X0)


def test_rk4_step_is_fourth_order_on_the_pendulum(model):
    """``rk4_step`` (the public classical RK4 step) has a local error of order h^5: on the
    robot's unforced fall from 0.2 rad, one step of h and of h/2 against a tight DOP853
    solution of the same held-input ODE, the error shrinks 32x (2^5) per halving. A wrong
    stage weight or stage point (k2 at y + h k1, say) makes the method first or second
    order, whose ratio is 4-8x. Bound: between 24x and 40x (the h^6 term moves the ratio a
    few per cent at these steps; measured about 32)."""
    from scipy.integrate import solve_ivp

    from twipkit.sim.engine import plant_rhs, rk4_step

    y0 = np.array([[0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0]])
    u = np.zeros((1, 2))

    def f(y):
        return plant_rhs(model, y, u, None, None)

    def exact(h):
        sol = solve_ivp(lambda t, y: f(y[None, :])[0], (0.0, h), y0[0], method="DOP853",
                        rtol=1e-13, atol=1e-15)
        return sol.y[:, -1]

    errors = [np.max(np.abs(rk4_step(f, y0, h)[0] - exact(h))) for h in (0.04, 0.02)]
    assert 24.0 < errors[0] / errors[1] < 40.0, errors
