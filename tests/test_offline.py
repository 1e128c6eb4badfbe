"""twipkit.sim.engine.estimate_offline: an estimator on given readings runs the engine's
compiled estimator law, so it reproduces a closed-loop run's estimates from that run's
readings and commands, and it equals the scalar oracles of tests/engine_oracles.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests import engine_oracles
from tests.test_engine_conformance import ESTIMATORS as CONFORMANCE_ESTIMATORS
from twipkit.control.factory import build_controller, build_estimator
from twipkit.errors import SimulationError
from twipkit.estimation.base import Estimator
from twipkit.estimation.complementary import ComplementaryEstimator
from twipkit.sim.engine import estimate_offline, simulate
from twipkit.sim.sensors import Accelerometer, Gyro, TiltSensor, WheelEncoders

# the estimator options of the conformance matrix, less its ideal sensing (no estimator)
ESTIMATORS = {name: options for name, options in CONFORMANCE_ESTIMATORS.items()
              if options is not None}
STATES = ("x", "v", "psi", "psi_dot", "phi", "phi_dot")
DT = 0.005


def _sensors(name):
    out = [Accelerometer(rate_hz=None, mount_height=0.15, noise_std=0.02, seed=[1, 11]),
           Gyro(rate_hz=None, noise_density=1e-3, bias=0.003, seed=[2, 12]),
           WheelEncoders(rate_hz=None, counts_per_rev=2048)]
    if name in ("direct-tilt", "observer"):
        out[0] = TiltSensor(rate_hz=None, resolution=math.radians(0.05), seed=[3, 13])
    return out


def _closed_loop(model, name):
    sensors = _sensors(name)
    est = build_estimator(model, ESTIMATORS[name], DT, tuple(k for s in sensors
                                                             for k in s.keys))
    ctrl = build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0,
                                                         "psi": 1.0}}, DT)
    x0 = np.array([[0, 0, 0, 0, 0.08, 0], [0.01, 0.1, 0.02, 0, -0.05, 0.1]])
    res = simulate(model, ctrl, duration=0.3, x0=x0, sensors=sensors, estimator=est,
                   reference=[0.05, 0.1, 0.0, 0.0, 0.0, 0.0])
    return res, est


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_offline_estimates_equal_the_closed_loops(model, name):
    """The estimator given a run's recorded readings and the commands held before each
    tick (the previous tick's request: no delay, no actuator) gives the run's estimates,
    for a batch of two. The same compiled law on the same numbers; 1e-12 allows a
    different fused multiply-add in another compiled entry (measured: 0)."""
    res, est = _closed_loop(model, name)
    held = np.concatenate([np.zeros((2, 1, 2)), res.requested[:, :-1]], axis=1)
    got = estimate_offline(est, res.measurements, held)
    want = np.stack([res.estimates[s] for s in STATES], -1)
    assert got.shape == want.shape == (2, res.t.size, 6)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # one robot's series alone: (T,) in, (T, 6) out, the same numbers
    alone = estimate_offline(est, {k: v[1] for k, v in res.measurements.items()}, held[1])
    np.testing.assert_allclose(alone, want[1], rtol=0, atol=1e-12)
    if name == "observer":      # the commands reach the model's prediction
        assert np.max(np.abs(estimate_offline(est, res.measurements) - got)) > 1e-6


@pytest.mark.parametrize("name", ["complementary", "kalman"])
def test_offline_estimates_equal_the_scalar_oracle(model, name):
    """Made-up readings (a swaying tilt, a biased noisy gyro, turning wheels): the
    scalar oracle of the estimator (engine_oracles.TiltOdometry) fed the same readings.
    The same arithmetic in another order: 1e-12 of the estimate's size (about 1)."""
    rng = np.random.default_rng(4)
    T = 200
    t = np.arange(T) * DT
    phi = 0.1 * np.sin(2 * math.pi * t)
    readings = {"accel_forward": -9.81 * np.sin(phi) + 0.05 * rng.standard_normal(T),
                "accel_up": 9.81 * np.cos(phi) + 0.05 * rng.standard_normal(T),
                "gyro_pitch": np.gradient(phi, DT) + 0.01 + 0.01 * rng.standard_normal(T),
                "gyro_yaw": 0.2 + 0.01 * rng.standard_normal(T),
                "wheel_left": np.floor((2.0 * t - phi) / 0.003) * 0.003,
                "wheel_right": np.floor((2.5 * t - phi) / 0.003) * 0.003}
    est = build_estimator(model, ESTIMATORS[name], DT, tuple(readings))
    got = estimate_offline(est, readings)
    oracle = engine_oracles.estimator(est)
    want = np.array([oracle.update({k: float(v[k_]) for k, v in readings.items()},
                                   [0.0, 0.0]) for k_ in range(T)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_an_estimator_of_ones_own_runs_its_update():
    class Halves(Estimator):
        required_measurements = ("gyro_pitch",)

        def update(self, t, measurements, command):
            out = np.zeros((self.batch, 6))
            out[:, 5] = 0.5 * measurements["gyro_pitch"] + t
            return out

    got = estimate_offline(Halves(dt=0.1), {"gyro_pitch": [2.0, 4.0, 6.0]})
    np.testing.assert_allclose(got[:, 5], [1.0, 2.1, 3.2])


def test_bad_readings_and_commands_are_errors():
    est = ComplementaryEstimator(dt=0.01, a=0.9, encoders=False)
    ok = {"accel_forward": np.zeros(5), "accel_up": np.full(5, 9.81),
          "gyro_pitch": np.zeros(5)}
    with pytest.raises(SimulationError, match="reads \\['gyro_pitch'\\]"):
        estimate_offline(est, {k: v for k, v in ok.items() if k != "gyro_pitch"})
    with pytest.raises(SimulationError, match="unknown keys \\['gyro'\\]"):
        estimate_offline(est, {**ok, "gyro": np.zeros(5)})
    with pytest.raises(SimulationError, match="one shape"):
        estimate_offline(est, {**ok, "gyro_pitch": np.zeros(4)})
    with pytest.raises(SimulationError, match="finite"):
        estimate_offline(est, {**ok, "gyro_pitch": np.array([0, 0, np.nan, 0, 0])})
    with pytest.raises(SimulationError, match="commands must be finite, of shape \\(5, 2\\)"):
        estimate_offline(est, ok, np.zeros((5, 3)))
    with pytest.raises(SimulationError, match="must be an Estimator"):
        estimate_offline(object(), ok)
