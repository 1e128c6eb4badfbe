"""Estimators: complementary filter (the Arduino adaptive-PD robot's), wheel odometry, Kalman,
LQG. The built-in estimators' laws run compiled in the engine: they are stepped here with
twipkit.sim.engine.EstimatorSteps (the same compiled code simulate runs)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.linalg

from tests import engine_oracles
from twipkit.errors import ConfigError, DesignError, SimulationError
from twipkit.estimation.base import Estimator
from twipkit.estimation.complementary import (
    ComplementaryEstimator,
    ComplementaryFilter,
    complementary_coefficient,
    tilt_from_accelerometer,
)
from twipkit.estimation.direct import DirectEstimator
from twipkit.estimation.kalman import (
    KalmanTiltEstimator,
    LinearKalmanObserver,
    encoder_variance,
    odometry_variances,
)
from twipkit.model import load_robot
from twipkit.model.linear import discretize_zoh
from twipkit.names import STATE_INDEX
from twipkit.sim.engine import EstimatorSteps, estimate_offline

G = 9.81
DT = 0.01
X, V, PSI, PSI_DOT, PHI, PHI_DOT = (STATE_INDEX[n] for n in
                                    ("x", "v", "psi", "psi_dot", "phi", "phi_dot"))


# ---------------------------------------------------------------------------- accelerometer
def test_tilt_from_accelerometer_inverts_the_contract_reading() -> None:
    phi = np.linspace(-1.2, 1.2, 25)
    # docs/internal-contracts.md: at rest tilted forward by phi, (-g sin phi, g cos phi)
    assert tilt_from_accelerometer(-G * np.sin(phi), G * np.cos(phi)) == pytest.approx(phi)
    assert tilt_from_accelerometer(-1.0, 0.0) == pytest.approx(math.pi / 2)   # forward


def test_coefficient_from_tau_or_a() -> None:
    assert complementary_coefficient(tau=0.04, dt=DT) == pytest.approx(0.8)      # eq. 2
    by_tau = ComplementaryFilter(dt=DT, tau=0.04)
    by_a = ComplementaryFilter(dt=DT, a=0.8)
    assert by_tau.a == pytest.approx(0.8) and by_a.tau == pytest.approx(0.04)
    with pytest.raises(ConfigError, match="exactly one of a"):
        ComplementaryFilter(dt=DT, a=0.8, tau=0.04)
    with pytest.raises(ConfigError, match=r"must be in \(0, 1\)"):
        ComplementaryFilter(dt=DT, a=1.0)


def _tilt_only(angle: float, gyro: float) -> dict[str, np.ndarray]:
    """An accelerometer reading whose static angle is ``angle`` (rad), and the gyro's rate."""
    return {"accel_forward": np.array([-G * math.sin(angle)]),
            "accel_up": np.array([G * math.cos(angle)]), "gyro_pitch": np.array([gyro])}


def test_filter_step_matches_the_formula() -> None:
    f = EstimatorSteps(ComplementaryEstimator(dt=DT, a=0.8, encoders=False))
    assert f.update(0.0, _tilt_only(0.1, 0.0))[0, PHI] == pytest.approx(0.1)   # seeded
    # 0.8 (0.1 + 0.5 * 0.01) + 0.2 * 0.2 = 0.124
    assert f.update(DT, _tilt_only(0.2, 0.5))[0, PHI] == pytest.approx(0.124)


# ---------------------------------------------------------------------------- bias and noise
def _accelerometer_run(a: float, *, bias: float, accel_noise: float, ticks: int,
                       n_robots: int, seed: int) -> np.ndarray:
    """Upright robots (phi = 0), gyro with a constant bias, noisy accelerometer."""
    rng = np.random.default_rng(seed)
    est = EstimatorSteps(ComplementaryEstimator(dt=DT, a=a, encoders=False), n_robots)
    out = np.empty((ticks, n_robots))
    for k in range(ticks):
        m = {"gyro_pitch": np.full(n_robots, bias),
             "accel_forward": accel_noise * rng.standard_normal(n_robots),
             "accel_up": np.full(n_robots, G)}
        out[k] = est.update(k * DT, m, None)[:, PHI]
    return out


def test_constant_gyro_bias_leaves_the_predicted_steady_error_and_noise() -> None:
    a, bias, sigma_a = 0.8, 0.01, 0.2          # rad/s; m/s^2 -> about 0.0204 rad of tilt
    est = _accelerometer_run(a, bias=bias, accel_noise=sigma_a, ticks=1000, n_robots=2000,
                             seed=1)[200:]      # after 200 ticks (50 filter time constants)
    tau = a * DT / (1 - a)                      # 0.04 s
    # steady-state error of phi_hat = a (phi_hat + b dt) + (1 - a) * 0: a dt b / (1 - a)
    expected_mean = tau * bias                  # 4.0e-4 rad
    sigma_phi = sigma_a / G
    expected_std = sigma_phi * math.sqrt((1 - a) / (1 + a))   # first-order low-pass of white
    # standard error of the mean ~ 0.0068 / sqrt(1.6e6 / 9) ~ 1.6e-5 rad: 5e-5 is 3 of them
    assert est.mean() == pytest.approx(expected_mean, abs=5e-5)
    assert est.std() == pytest.approx(expected_std, rel=0.02)
    assert abs(est.mean()) < 3 * expected_mean                 # the error bound, stated plainly


def _gyro_lagged(rate: np.ndarray, tau_g: float) -> np.ndarray:
    beta = DT / (tau_g + DT)
    out = np.empty_like(rate)
    g = rate[0]
    for k, w in enumerate(rate):
        g = g + beta * (w - g)
        out[k] = g
    return out


def _predicted_response(a: float, f: float, tau_g: float) -> complex:
    # phi_hat = [a dt G + (1 - a) Phi] / (1 - a z^-1), G = beta / (1 - (1 - beta) z^-1) j w Phi
    w = 2 * math.pi * f
    zi = np.exp(-1j * w * DT)
    beta = DT / (tau_g + DT)
    gyro = beta / (1 - (1 - beta) * zi) * 1j * w
    return (a * DT * gyro + (1 - a)) / (1 - a * zi)


def test_delay_distortion_trade_off_across_adaptive_pd_coefficients() -> None:
    # the Arduino adaptive-PD paper compares a = 0.90, 0.85, 0.80, 0.75 (Figs. 8-11): larger a, more
    # delay, less distortion. Synthetic signals: a 1 Hz, 0.1 rad tilt swing seen by a gyro
    # band-limited to 7 Hz (Lee, Kim and Kwak's gyro bandwidth) and an exact accelerometer (for the
    # delay), and an upright robot whose accelerometer carries white "linear acceleration" noise
    # (distortion).
    f, amp, tau_g = 1.0, 0.1, 1 / (2 * math.pi * 7.0)
    t = np.arange(0, 10, DT)
    phi = amp * np.sin(2 * math.pi * f * t)
    gyro = _gyro_lagged(amp * 2 * math.pi * f * np.cos(2 * math.pi * f * t), tau_g)
    basis = np.stack([np.sin(2 * math.pi * f * t), np.cos(2 * math.pi * f * t)], axis=1)
    late = t >= 2.0
    delays, noise = [], []
    for a in (0.90, 0.85, 0.80, 0.75):
        # an exact accelerometer: its static angle is the tilt itself
        est = estimate_offline(ComplementaryEstimator(dt=DT, a=a, encoders=False),
                               {"accel_forward": -G * np.sin(phi), "accel_up": G * np.cos(phi),
                                "gyro_pitch": gyro})[:, PHI]
        s, c = np.linalg.lstsq(basis[late], est[late], rcond=None)[0]
        lag = -math.atan2(c, s)                           # rad, positive = estimate lags
        predicted = -np.angle(_predicted_response(a, f, tau_g))
        assert lag == pytest.approx(predicted, abs=math.radians(0.05))
        delays.append(lag / (2 * math.pi * f))            # s
        run = _accelerometer_run(a, bias=0.0, accel_noise=0.5, ticks=600, n_robots=1000,
                                 seed=2)[100:]
        noise.append(run.std())
        # the stationary std of a first-order filter on white noise, sigma sqrt((1-a)/(1+a));
        # 1000 robots x 500 ticks, correlated over ~(1+a)/(1-a) ticks: >= 25 000 effective
        # samples, a relative standard error of the std below 0.5 %, so 3 % is 6 errors
        assert noise[-1] == pytest.approx(0.5 / G * math.sqrt((1 - a) / (1 + a)), rel=0.03)
    # measured: delays 5.4, 3.0, 1.8, 1.2 ms; noise 11.6, 14.4, 16.9, 19.2 mrad (predicted
    # 11.7, 14.5, 17.0, 19.3: sigma sqrt((1 - a) / (1 + a)) for sigma = 0.5 / g rad)
    assert all(d1 > d2 for d1, d2 in itertools.pairwise(delays))
    assert all(n1 < n2 for n1, n2 in itertools.pairwise(noise))


# ---------------------------------------------------------------------------- odometry
R_WHEEL, L_HALF = 0.05, 0.10


def _trajectory(t: np.ndarray) -> dict[str, np.ndarray]:
    x = 0.5 * t + 0.1 * np.sin(t)
    v = 0.5 + 0.1 * np.cos(t)
    psi = 0.3 * np.sin(0.5 * t)
    psi_dot = 0.15 * np.cos(0.5 * t)
    phi = 0.05 * np.sin(3 * t)
    phi_dot = 0.15 * np.cos(3 * t)
    return {"x": x, "v": v, "psi": psi, "psi_dot": psi_dot, "phi": phi, "phi_dot": phi_dot}


def _encoders(traj: dict[str, np.ndarray], counts: int | None = None) -> tuple[np.ndarray, ...]:
    # contract: absolute spin = v/R -/+ L psi_dot/R; the encoder reads absolute - phi
    left = (traj["x"] - L_HALF * traj["psi"]) / R_WHEEL - traj["phi"]
    right = (traj["x"] + L_HALF * traj["psi"]) / R_WHEEL - traj["phi"]
    if counts is not None:
        q = 2 * math.pi / counts
        left, right = np.round(left / q) * q, np.round(right / q) * q
    return left, right


@pytest.mark.parametrize("counts", [None, 1024])
def test_odometry_geometry_recovers_position_heading_and_rates(counts: int | None) -> None:
    t = np.arange(0, 5, DT)
    traj = _trajectory(t)
    left, right = _encoders(traj, counts)
    # the odometry of the direct estimator, fed the true tilt and tilt rate
    est = DirectEstimator(dt=DT, tilt_source="tilt", wheel_radius=R_WHEEL, half_track=L_HALF)
    out = estimate_offline(est, {"tilt": traj["phi"], "gyro_pitch": traj["phi_dot"],
                                 "wheel_left": left, "wheel_right": right})
    out = out[:, [X, V, PSI, PSI_DOT]]                # columns x, v, psi, psi_dot
    # with the true tilt, x and psi are exact up to quantisation (R q / 2 per wheel for x,
    # R q / (2 L) for psi)
    q = 0.0 if counts is None else 2 * math.pi / counts
    assert np.max(np.abs(out[:, 0] - traj["x"])) <= R_WHEEL * q / 2 + 1e-12
    assert np.max(np.abs(out[:, 2] - traj["psi"])) <= R_WHEEL * q / (2 * L_HALF) + 1e-12
    # backward differences lag by dt/2: |error| <= dt/2 max|encoder part''| (x'' - R phi'',
    # at most 0.1 + 0.05 * 0.45) plus two quantisation steps over dt
    v_tol = DT / 2 * (0.1 + R_WHEEL * 0.45) + 2 * R_WHEEL * q / 2 / DT + 1e-9
    assert np.max(np.abs(out[1:, 1] - traj["v"][1:])) <= v_tol
    psi_dot_tol = DT / 2 * 0.075 + 2 * R_WHEEL * q / (2 * L_HALF) / DT + 1e-9
    assert np.max(np.abs(out[1:, 3] - traj["psi_dot"][1:])) <= psi_dot_tol


def test_complementary_estimator_full_state_from_exact_sensors() -> None:
    t = np.arange(0, 5, DT)
    traj = _trajectory(t)
    left, right = _encoders(traj)
    a = 0.8
    est = EstimatorSteps(ComplementaryEstimator(dt=DT, a=a, tilt_source="tilt",
                                                wheel_radius=R_WHEEL, half_track=L_HALF))
    out = np.array([est.update(k * DT, {"gyro_pitch": traj["phi_dot"][k:k + 1],
                                        "tilt": traj["phi"][k:k + 1],
                                        "wheel_left": left[k:k + 1],
                                        "wheel_right": right[k:k + 1]}, None)[0]
                    for k in range(t.size)])
    # exact tilt and gyro still leave the filter's Euler integration error: the gyro step
    # gyro(k) dt misses dt^2/2 phi'' per tick and the filter accumulates a/(1-a) of it:
    # 4 * 5e-5 * 0.45 = 9e-5 rad (measured 8.9e-5)
    phi_bound = a / (1 - a) * DT**2 / 2 * 0.45
    assert np.max(np.abs(out[:, PHI] - traj["phi"])) <= phi_bound
    assert np.max(np.abs(out[:, X] - traj["x"])) <= R_WHEEL * phi_bound + 1e-12
    assert np.max(np.abs(out[:, PSI] - traj["psi"])) < 1e-12   # phi cancels in psi
    assert np.all(out[:, PHI_DOT] == traj["phi_dot"])


def test_direct_estimator_uses_the_readings_as_read() -> None:
    """Lee, Kim and Kwak's sensing: phi is the tilt reading and phi_dot the gyro reading, unfiltered
    (noise and all), and x, v, psi, psi_dot are the odometry's on the same readings (the
    scalar oracle of tests/engine_oracles.py, written from WheelOdometry's docstring)."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 2, DT)
    traj = _trajectory(t)
    left, right = _encoders(traj, 2000)
    tilt = traj["phi"] + 0.001 * rng.standard_normal(t.size)     # noisy, as a sensor reads
    gyro = traj["phi_dot"] + 0.01 * rng.standard_normal(t.size)
    est = DirectEstimator(dt=DT, tilt_source="tilt", wheel_radius=R_WHEEL, half_track=L_HALF)
    odo = engine_oracles.estimator(est)
    assert est.kind == "direct" and est.filter is None
    assert set(est.required_measurements) == {"tilt", "gyro_pitch", "wheel_left",
                                              "wheel_right"}
    est = EstimatorSteps(est)
    for k in range(t.size):
        m = {"tilt": tilt[k:k + 1], "gyro_pitch": gyro[k:k + 1], "wheel_left": left[k:k + 1],
             "wheel_right": right[k:k + 1]}
        out = est.update(k * DT, m, None)[0]
        assert out[PHI] == tilt[k] and out[PHI_DOT] == gyro[k]
        want = odo.update({key: float(value[0]) for key, value in m.items()}, [0.0, 0.0])
        # the compiled law and the oracle round differently (fused multiply-adds): equal
        # to 1e-15 of the values (about 1)
        np.testing.assert_allclose(out[[X, V, PSI, PSI_DOT]],
                                   [want[X], want[V], want[PSI], want[PSI_DOT]], rtol=0,
                                   atol=1e-15)


def test_direct_estimator_from_the_accelerometer_angle() -> None:
    """tilt_source = "accelerometer": phi is the accelerometer's static angle as read (its
    own linear acceleration and all); encoders=False leaves x, v, psi, psi_dot at 0."""
    est = EstimatorSteps(DirectEstimator(dt=DT, encoders=False), 2)
    phi = np.array([0.1, -0.2])
    out = est.update(0.0, {"accel_forward": -G * np.sin(phi) + 0.5, "accel_up": G * np.cos(phi),
                           "gyro_pitch": np.array([0.3, 0.4])}, None)
    np.testing.assert_allclose(out[:, PHI], tilt_from_accelerometer(-G * np.sin(phi) + 0.5,
                                                                    G * np.cos(phi)))
    np.testing.assert_array_equal(out[:, PHI_DOT], [0.3, 0.4])
    np.testing.assert_array_equal(out[:, [X, V, PSI, PSI_DOT]], 0.0)
    with pytest.raises(ConfigError, match="needs wheel_radius and half_track"):
        DirectEstimator(dt=DT, tilt_source="tilt")


def test_tilting_in_place_does_not_move_the_odometry() -> None:
    # the body rocks, the wheels stay put on the ground: both encoders read -phi, x stays 0
    phi = 0.2 * np.sin(4 * np.arange(0, 1, DT))
    est = DirectEstimator(dt=DT, tilt_source="tilt", wheel_radius=R_WHEEL, half_track=L_HALF,
                          rate_tau=0.02)
    out = estimate_offline(est, {"tilt": phi, "gyro_pitch": np.zeros(phi.size),
                                 "wheel_left": -phi, "wheel_right": -phi})
    assert np.max(np.abs(out[:, X])) < 1e-12 and np.all(out[:, PSI] == 0.0)


def test_missing_measurement_is_a_config_error() -> None:
    est = ComplementaryEstimator(dt=DT, a=0.8, wheel_radius=R_WHEEL, half_track=L_HALF)
    with pytest.raises(ConfigError, match=r"missing \['wheel_left', 'wheel_right'\]"):
        EstimatorSteps(est, 2).update(0.0, {"gyro_pitch": np.zeros(2),
                                            "accel_forward": np.zeros(2),
                                            "accel_up": np.full(2, G)}, None)
    with pytest.raises(ConfigError, match="needs wheel_radius and half_track"):
        ComplementaryEstimator(dt=DT, a=0.8)
    assert isinstance(est, Estimator)
    # the description has no update of its own: it names the engine's entries
    with pytest.raises(SimulationError, match="EstimatorSteps"):
        est.update(0.0, {}, None)


# ---------------------------------------------------------------------------- Kalman tilt
def test_kalman_gyro_bias_converges_and_beats_the_raw_tilt() -> None:
    rng = np.random.default_rng(7)
    n_robots, ticks = 200, 3000                   # 30 s
    bias, sigma_g, sigma_z = 0.05, 0.01, 0.01     # rad/s, rad/s, rad
    kf = EstimatorSteps(KalmanTiltEstimator(dt=DT, gyro_variance=sigma_g**2, bias_walk=1e-6,
                                            angle_variance=sigma_z**2, tilt_source="tilt",
                                            encoders=False), n_robots)
    errors = []
    for k in range(ticks):
        tk = k * DT
        phi = 0.1 * np.sin(np.pi * tk)
        rate = 0.1 * np.pi * np.cos(np.pi * tk)
        gyro = rate + bias + sigma_g * rng.standard_normal(n_robots)
        z = phi + sigma_z * rng.standard_normal(n_robots)
        out = kf.update(tk, {"gyro_pitch": gyro, "tilt": z})
        b = gyro - out[:, PHI_DOT]                    # phi_dot = gyro - b_hat
        errors.append(out[:, PHI] - phi)
    errors = np.array(errors)
    # converged: every robot within 0.01 rad/s (the estimate's steady sigma is ~1.4e-3)
    assert np.mean(b) == pytest.approx(bias, abs=1e-3)
    assert np.max(np.abs(b - bias)) < 0.01
    # tilt error well below the measurement's own noise once converged
    assert np.sqrt(np.mean(errors[1000:] ** 2)) < 0.5 * sigma_z


def test_kalman_tilt_estimator_reports_bias_corrected_rate() -> None:
    est = EstimatorSteps(KalmanTiltEstimator(dt=DT, gyro_variance=1e-4, bias_walk=1e-6,
                                             angle_variance=1e-4, tilt_source="tilt",
                                             encoders=False), 3)
    for k in range(2000):
        out = est.update(k * DT, {"gyro_pitch": np.full(3, 0.02), "tilt": np.zeros(3)}, None)
    # noise-free inputs: the error decays geometrically with the steady-state gain (by a
    # factor of about 4e3 every 1000 ticks, a 1.2 s time constant), from 0.02 rad/s to
    # ~5e-13 after 2000 ticks; 1e-9 leaves three orders for rounding, while a filter that
    # only approaches the bias (a wrong gain, a lost sign) stays many orders above it
    # phi_dot = gyro - b_hat: the bias estimate has converged to the 0.02 rad/s offset
    assert out[:, PHI_DOT] == pytest.approx([0.0] * 3, abs=1e-9)
    assert out[:, PHI] == pytest.approx([0.0] * 3, abs=1e-9)


# ---------------------------------------------------------------------------- LQG observer
SENSORS = ("wheel_left", "wheel_right", "gyro_pitch", "tilt")


def _observer(dt: float = DT, **kwargs) -> LinearKalmanObserver:
    model = load_robot("lee_kaist")                # Lee, Kim and Kwak's published linear model
    variances = odometry_variances(counts_per_rev=1024, wheel_radius=R_WHEEL,
                                   half_track=L_HALF)
    variances.update({"phi": math.radians(0.05) ** 2,          # Lee, Kim and Kwak's tilt sensor
                      "phi_dot": math.radians(0.1) ** 2})      # and its gyro resolution
    options = {"model": model, "dt": dt, "sensors": SENSORS,
               "process_covariance": {"x": 1e-8, "v": 1e-6, "psi": 1e-8, "psi_dot": 1e-6,
                                      "phi": 1e-8, "phi_dot": 1e-5},
               "measurement_variance": variances, "wheel_radius": R_WHEEL,
               "half_track": L_HALF}
    options.update(kwargs)
    return LinearKalmanObserver(**options)


def _lqr_gain(Ad: np.ndarray, Bd: np.ndarray) -> np.ndarray:
    Q = np.diag([10.0, 1.0, 10.0, 1.0, 100.0, 1.0])
    R = np.eye(2)
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


def _sensor_readings(x: np.ndarray, rng: np.random.Generator | None) -> dict[str, np.ndarray]:
    n = x.shape[0]
    left = (x[:, X] - L_HALF * x[:, PSI]) / R_WHEEL - x[:, PHI]
    right = (x[:, X] + L_HALF * x[:, PSI]) / R_WHEEL - x[:, PHI]
    m = {"wheel_left": left, "wheel_right": right, "gyro_pitch": x[:, PHI_DOT].copy(),
         "tilt": x[:, PHI].copy()}
    if rng is not None:
        q = 2 * math.pi / 1024
        m["wheel_left"] = np.round(left / q) * q
        m["wheel_right"] = np.round(right / q) * q
        m["gyro_pitch"] += math.radians(0.1) * rng.standard_normal(n)
        m["tilt"] += math.radians(0.05) * rng.standard_normal(n)
    return m


@pytest.mark.parametrize("noisy", [False, True])
def test_lqg_observer_estimate_converges_on_lee_kaist_model(noisy: bool) -> None:
    obs = _observer()
    assert obs.outputs == ("x", "psi", "phi", "phi_dot")
    assert np.max(np.abs(obs.poles)) < 1.0
    model = load_robot("lee_kaist")
    Ad, Bd = discretize_zoh(model.A, model.B, DT)
    K = _lqr_gain(Ad, Bd)
    rng = np.random.default_rng(11) if noisy else None
    n = 50
    init = np.random.default_rng(5).uniform(-1, 1, (n, 6)) * [0.2, 0.2, 0.3, 0.2, 0.1, 0.2]
    x = init.copy()
    obs = EstimatorSteps(obs, n)
    u = np.zeros((n, 2))
    errors = []
    for k in range(300):                          # 3 s of LQG: control from the estimate
        x_hat = obs.update(k * DT, _sensor_readings(x, rng), u)
        errors.append(np.abs(x_hat - x).max(axis=0))
        u = -x_hat @ K.T
        x = x @ Ad.T + u @ Bd.T
    errors = np.array(errors)
    assert np.all(errors[0] > 1e-3)                # it started wrong (estimate 0)
    if not noisy:
        # exact measurements: the error decays with the observer's poles (largest |z| 0.904
        # per 10 ms tick) down to rounding (measured 2e-13 after 3 s)
        assert np.all(errors[-1] < 1e-8)
    else:
        # quantised 1024-count encoders and Lee, Kim and Kwak's sensor noise; measured after 3 s:
        # x 1.4e-4 m, v 1.2e-3 m/s, psi 2.8e-4 rad, phi 5.2e-4 rad, phi_dot 3.3e-3 rad/s
        assert errors[-1, X] < 1e-3 and errors[-1, V] < 0.01
        assert errors[-1, PSI] < 2e-3 and errors[-1, PSI_DOT] < 0.02
        assert errors[-1, PHI] < math.radians(0.1) and errors[-1, PHI_DOT] < 0.02
    # and the LQG loop (control from the estimate) is bringing the robots upright
    assert np.max(np.abs(x[:, PHI])) < 0.02 < np.max(np.abs(init[:, PHI]))


def test_unobservable_output_set_is_a_design_error_naming_it() -> None:
    with pytest.raises(DesignError, match=r"measuring \['phi_dot'\].*unobservable"):
        _observer(sensors=("gyro_pitch",), measurement_variance={"phi_dot": 1e-6})
    with pytest.raises(DesignError, match=r"measuring \['phi'\].*observability rank"):
        _observer(sensors=("tilt",), measurement_variance={"phi": 1e-6})


def test_observer_configuration_errors() -> None:
    with pytest.raises(ConfigError, match="both wheel encoders"):
        _observer(sensors=("wheel_left", "tilt"))
    with pytest.raises(ConfigError, match=r"missing \['phi_dot'\]"):
        _observer(measurement_variance={"x": 1e-8, "psi": 1e-6, "phi": 1e-6})
    with pytest.raises(ConfigError, match="unknown"):
        _observer(sensors=("lidar",))
    with pytest.raises(ConfigError, match="need wheel_radius"):
        _observer(wheel_radius=None)
    assert encoder_variance(1024) == pytest.approx((2 * math.pi / 1024) ** 2 / 12)


def test_lqg_observer_gain_is_the_limit_of_the_kalman_recursion_by_hand() -> None:
    """The stationary gain by its definition: iterate the Kalman filter's covariance
    recursion (predict P <- Ad P Ad^T + Q, gain K = P C^T (C P C^T + R)^-1, update
    P <- (I - K C) P) from P = I until it stops changing, with C, Q and R written out from
    the model and the settings here, not taken from the observer."""
    obs = _observer()
    model = load_robot("lee_kaist")
    Ad, _ = discretize_zoh(model.A, model.B, DT)
    # outputs x, psi, phi, phi_dot; the encoders turn with the body: x_meas = x - R phi
    C = np.zeros((4, 6))
    C[0, X], C[0, PHI] = 1.0, -R_WHEEL
    C[1, PSI] = C[2, PHI] = C[3, PHI_DOT] = 1.0
    np.testing.assert_array_equal(obs.C, C)
    Q = np.diag([1e-8, 1e-6, 1e-8, 1e-6, 1e-8, 1e-5])
    np.testing.assert_array_equal(obs.Q, Q)
    variances = odometry_variances(counts_per_rev=1024, wheel_radius=R_WHEEL,
                                   half_track=L_HALF)
    R = np.diag([variances["x"], variances["psi"], math.radians(0.05) ** 2,
                 math.radians(0.1) ** 2])
    np.testing.assert_array_equal(obs.R, R)
    P = np.eye(6)                                    # a-priori covariance
    for _ in range(20000):
        S = C @ P @ C.T + R
        K = P @ C.T @ np.linalg.inv(S)
        P_next = Ad @ ((np.eye(6) - K @ C) @ P) @ Ad.T + Q
        if np.max(np.abs(P_next - P)) <= 1e-15 * np.max(np.abs(P)):
            break
        P = P_next
    else:
        pytest.fail("the Kalman recursion did not settle in 20000 ticks")
    K = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    # the recursion's limit to its last change (1e-15 of |P|) against the Riccati solution:
    # the gain is a smooth function of P, so 1e-8 relative leaves room for the conditioning
    # of S (its entries span 1e-9 ... 1e-5)
    np.testing.assert_allclose(obs.covariance, P, rtol=1e-8, atol=1e-8 * np.max(np.abs(P)))
    np.testing.assert_allclose(obs.gain, K, rtol=1e-8, atol=1e-8 * np.max(np.abs(K)))
    # its error dynamics (I - K C) Ad: inside the unit circle, as the observer reports
    np.testing.assert_allclose(np.sort_complex(obs.poles),
                               np.sort_complex(np.linalg.eigvals((np.eye(6) - K @ C) @ Ad)),
                               atol=1e-8)
    assert np.max(np.abs(obs.poles)) < 1.0
    assert obs.describe()["outputs"] == ["x", "psi", "phi", "phi_dot"]
