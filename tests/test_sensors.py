"""Sensors: statistics measured from samples match their settings; geometry of the
accelerometer, gyro, tilt sensor and encoders (twipkit.sim.sensors). The sensors are read
through SensorSteps (twipkit.sim.engine.offline): the compiled laws and noise the engine
runs, at times and states given here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.errors import ConfigError
from twipkit.estimation.complementary import tilt_from_accelerometer
from twipkit.model import load_model
from twipkit.sim.engine.offline import SensorSteps
from twipkit.sim.sensors import (
    Accelerometer,
    Gyro,
    SensorSuite,
    TiltSensor,
    WheelEncoders,
    geometry_from_params,
)

G = 9.81
N = 20000   # robots per sample: one read gives N independent draws


def _reset(sensor, model, batch=1, dt=0.001, params=None):
    """The sensor's compiled law for ``batch`` robots under a controller of period ``dt``."""
    return SensorSteps(sensor, model, dt=dt, batch=batch, params=params)


def _state(batch=1, **values):
    x = np.zeros((batch, 6))
    for k, name in enumerate(("x", "v", "psi", "psi_dot", "phi", "phi_dot")):
        x[:, k] = values.get(name, 0.0)
    return x


# ------------------------------------------------------------------ accelerometer
def test_accelerometer_upright_at_rest_reads_0_g(model):
    acc = _reset(Accelerometer(rate_hz=None, mount_height=0.3), model)
    x = _state()
    r = acc.read(0.0, x, model.state_derivative(x, np.zeros(2)))
    assert r["accel_forward"][0] == pytest.approx(0.0, abs=1e-12)
    assert r["accel_up"][0] == pytest.approx(G, abs=1e-12)


def test_accelerometer_static_tilt_matches_contract(model):
    """Held still (zero accelerations) at phi: (-g sin phi, g cos phi); the contract's tilt
    formula recovers phi."""
    acc = _reset(Accelerometer(rate_hz=None, mount_height=0.3), model)
    x = _state(phi=0.2)
    r = acc.read(0.0, x, np.zeros((1, 6)))
    assert r["accel_forward"][0] == pytest.approx(-G * math.sin(0.2), abs=1e-12)
    assert r["accel_up"][0] == pytest.approx(G * math.cos(0.2), abs=1e-12)
    assert tilt_from_accelerometer(r["accel_forward"], r["accel_up"])[0] == pytest.approx(0.2)


def test_accelerometer_includes_the_bodys_acceleration(model):
    """Upright with a wheel torque: the sensor point at h accelerates by v' + h phi'' along the
    heading, and that appears in accel_forward (the reason the Arduino adaptive-PD paper
    filters)."""
    h = 0.3
    acc = _reset(Accelerometer(rate_hz=None, mount_height=h), model)
    x = _state()
    xdot = model.state_derivative(x, np.array([[5.0, 5.0]]))
    r = acc.read(0.0, x, xdot)
    expected = xdot[0, 1] + h * xdot[0, 5]
    assert abs(expected) > 1.0
    assert r["accel_forward"][0] == pytest.approx(expected, rel=1e-12)
    assert r["accel_up"][0] == pytest.approx(G, abs=1e-12)
    # centripetal: spinning in pitch at phi_dot, the point is pulled toward the axle
    x = _state(phi_dot=2.0)
    r = acc.read(1.0, x, np.zeros((1, 6)))
    assert r["accel_up"][0] == pytest.approx(G - h * 4.0, abs=1e-12)


def test_accelerometer_on_a_slope_sees_true_gravity(model):
    """On a 0.1 rad slope (uphill ahead), held still with the body along the true vertical
    (phi = slope): reads (0, g)."""
    params = model.param_vector()
    params[-1] = 0.1
    acc = _reset(Accelerometer(rate_hz=None, mount_height=0.3), model, params=params)
    r = acc.read(0.0, _state(phi=0.1), np.zeros((1, 6)))
    assert r["accel_forward"][0] == pytest.approx(0.0, abs=1e-12)
    assert r["accel_up"][0] == pytest.approx(G, abs=1e-12)


@pytest.mark.parametrize("setting", [{"noise_std": 0.05}, {"noise_density": 0.004}])
def test_accelerometer_noise_std_from_samples(model, setting):
    """Per-sample std: 0.05 m/s^2, or density 0.004 m/s^2/sqrt(Hz) at 200 Hz = 0.0566. Over
    20000 samples the sample std's relative standard error is 0.5 %: 3 % tolerance."""
    acc = _reset(Accelerometer(rate_hz=200.0, mount_height=0.0, seed=1, **setting), model,
                 batch=N)
    r = acc.read(0.0, _state(N), np.zeros((N, 6)))
    expected = setting.get("noise_std", 0.004 * math.sqrt(200.0))
    assert np.std(r["accel_forward"]) == pytest.approx(expected, rel=0.03)
    assert np.std(r["accel_up"]) == pytest.approx(expected, rel=0.03)
    assert np.mean(r["accel_up"]) == pytest.approx(G, abs=4 * expected / math.sqrt(N))


# ------------------------------------------------------------------ gyro
def test_gyro_noise_and_constant_bias(model):
    gyro = _reset(Gyro(rate_hz=None, noise_std=0.02, bias=[0.01, -0.03], seed=5), model,
                  batch=N)
    r = gyro.read(0.0, _state(N, phi_dot=0.5, psi_dot=0.2), None)
    # N = 20000 draws: the sample std's relative standard error is 1/sqrt(2N) = 0.5 %, so
    # 3 % is 6 standard errors; the mean's standard error is sigma/sqrt(N), 4 of them allowed
    assert np.std(r["gyro_pitch"]) == pytest.approx(0.02, rel=0.03)
    se = 4 * 0.02 / math.sqrt(N)
    assert np.mean(r["gyro_pitch"]) == pytest.approx(0.51, abs=se)
    assert np.mean(r["gyro_yaw"]) == pytest.approx(0.17, abs=se)


def test_gyro_yaw_axis_tilts_with_the_body(model):
    gyro = _reset(Gyro(rate_hz=None), model)
    r = gyro.read(0.0, _state(psi_dot=1.0, phi=0.5), None)
    assert r["gyro_yaw"][0] == pytest.approx(math.cos(0.5))


def test_gyro_bias_random_walk_variance_grows_linearly(model):
    """Bias random walk 0.01 rad/s/sqrt(s) at 100 Hz: after t s the bias variance is
    1e-4 t. 4000 robots give the variance to ~2.2 % (standard error sqrt(2/4000)); 10 %."""
    n, rate, b = 4000, 100.0, 0.01
    gyro = _reset(Gyro(rate_hz=rate, bias_random_walk=b, seed=9), model, batch=n, dt=0.01)
    x = _state(n)
    variances = {}
    for k in range(301):
        gyro.read(k / rate, x, None)
        if k in (100, 300):
            variances[k / rate] = np.var(gyro.gyro_bias[:, 0])
    assert variances[1.0] == pytest.approx(b * b * 1.0, rel=0.10)
    assert variances[3.0] == pytest.approx(b * b * 3.0, rel=0.10)


def test_same_seed_same_noise_different_seed_differs(model):
    def draw(seed):
        g = _reset(Gyro(rate_hz=None, noise_std=0.1, seed=seed), model, batch=5)
        return g.read(0.0, _state(5), None)["gyro_pitch"]

    np.testing.assert_array_equal(draw(3), draw(3))
    assert not np.array_equal(draw(3), draw(4))
    seq = np.random.SeedSequence(7).spawn(2)
    np.testing.assert_array_equal(draw(seq[0]), draw(seq[0]))   # re-expanded at reset


# ------------------------------------------------------------------ tilt sensor
def test_tilt_resolution_and_range(model):
    """Lee, Kim and Kwak's inclinometer: 0.05 deg rms, +/-20 deg linear range (saturates)."""
    res = math.radians(0.05)
    tilt = _reset(TiltSensor(rate_hz=None, resolution=res, range=math.radians(20), seed=2),
                  model, batch=N)
    r = tilt.read(0.0, _state(N, phi=0.1), None)["tilt"]
    # as for the gyro: 3 % = 6 standard errors of the std, 4 of the mean (N = 20000)
    assert np.std(r) == pytest.approx(res, rel=0.03)
    assert np.mean(r) == pytest.approx(0.1, abs=4 * res / math.sqrt(N))
    clipped = _reset(TiltSensor(rate_hz=None, resolution=0.0, range=math.radians(20)), model)
    assert clipped.read(0.0, _state(phi=0.6), None)["tilt"][0] == pytest.approx(
        math.radians(20))


def test_tilt_bandwidth_is_a_first_order_low_pass(model):
    """A 125 Hz tilt sine through the 125 Hz first-order low-pass: gain 1/sqrt(2), phase -45
    deg (sampled at 50 kHz; FOH discretisation error is O((f dt)^2), far below 0.5 %)."""
    f, dt = 125.0, 2e-5
    tilt = _reset(TiltSensor(rate_hz=None, resolution=0.0, bandwidth_hz=f), model, dt=dt)
    t = np.arange(0, 0.08, dt)
    amp = 0.01
    out = np.array([tilt.read(tk, _state(phi=amp * math.sin(2 * math.pi * f * tk)),
                              None)["tilt"][0] for tk in t])
    last = t >= 0.04    # after 5 time constants (tau = 1.27 ms) x 6
    tt = t[last]
    basis = np.column_stack([np.sin(2 * math.pi * f * tt), np.cos(2 * math.pi * f * tt)])
    (a, b), *_ = np.linalg.lstsq(basis, out[last], rcond=None)
    # the discretised low-pass's gain is low by (omega dt)^2 / 12 = 2.1e-5 here (measured
    # 2.06e-5) and its phase exact (measured 2e-8 deg): bands of twice that error and 1e-6
    # deg, so a half-sample timing slip (omega dt / 2 = 0.45 deg) or a 1e-4 gain error fails
    wdt = 2 * math.pi * f * dt
    assert math.hypot(a, b) / amp == pytest.approx(1 / math.sqrt(2), rel=wdt**2 / 6)
    assert math.degrees(math.atan2(b, a)) == pytest.approx(-45.0, abs=1e-6)


def _sine_response(sensor, model, f, dt, key, channel):
    """Amplitude ratio and phase (deg) of ``key`` for a 0.01 sine at ``f`` Hz on state
    ``channel``, fitted over the second half of a 12-period run (the transient gone)."""
    sensor = _reset(sensor, model, dt=dt)
    duration = max(0.08, 12.0 / f)
    t = np.arange(0, duration, dt)
    amp = 0.01
    out = np.array([sensor.read(tk, _state(**{channel: amp * math.sin(2 * math.pi * f * tk)}),
                                None)[key][0] for tk in t])
    last = t >= duration / 2
    tt = t[last]
    basis = np.column_stack([np.sin(2 * math.pi * f * tt), np.cos(2 * math.pi * f * tt)])
    (a, b), *_ = np.linalg.lstsq(basis, out[last], rcond=None)
    return math.hypot(a, b) / amp, math.degrees(math.atan2(b, a))


@pytest.mark.parametrize(("key", "channel"), [("gyro_pitch", "phi_dot"),
                                              ("gyro_yaw", "psi_dot")])
def test_gyro_bandwidth_is_a_first_order_low_pass(model, key, channel):
    """Lee, Kim and Kwak's gyro: a 7 Hz rate sine through the 7 Hz first-order low-pass gives gain
    1/sqrt(2) and phase -45 deg on both axes (sampled at 10 kHz; the FOH discretisation
    error is O((f dt)^2) ~ 5e-7; the fit is over 6 whole periods starting 38 time
    constants in)."""
    f = 7.0
    gain, phase = _sine_response(Gyro(rate_hz=None, bandwidth_hz=f), model, f, 1e-4, key,
                                 channel)
    # as for the tilt sensor: gain low by (omega dt)^2 / 12 = 1.6e-6 (measured), phase
    # exact to 1e-9 deg; a half-sample slip would move the phase by 0.13 deg
    wdt = 2 * math.pi * f * 1e-4
    assert gain == pytest.approx(1 / math.sqrt(2), rel=wdt**2 / 6)
    assert phase == pytest.approx(-45.0, abs=1e-6)
    # a decade below, the first-order magnitude 1/sqrt(1.01) and phase -atan(0.1)
    gain, phase = _sine_response(Gyro(rate_hz=None, bandwidth_hz=10 * f), model, f, 1e-4,
                                 key, channel)
    assert gain == pytest.approx(1 / math.sqrt(1.01), rel=wdt**2 / 6)
    assert phase == pytest.approx(-math.degrees(math.atan(0.1)), abs=1e-6)


def test_gyro_filter_starts_settled_and_passes_dc(model):
    """At power-on the filter sits on the first reading (no start-up transient), and a
    constant rate passes unchanged."""
    gyro = _reset(Gyro(rate_hz=None, bandwidth_hz=7.0), model, dt=0.005)
    for k in range(50):
        r = gyro.read(k * 0.005, _state(phi_dot=0.3, psi_dot=-0.2), None)
        assert r["gyro_pitch"][0] == pytest.approx(0.3, abs=1e-12)
        assert r["gyro_yaw"][0] == pytest.approx(-0.2, abs=1e-12)


def test_gyro_resolution_is_rms_noise_like_the_tilt_sensors(model):
    """Lee, Kim and Kwak's 0.1 deg/s resolution is white noise of that rms per sample (as
    TiltSensor's resolution), the same at every sample rate; with noise_std the two add in
    quadrature. N = 20000 draws: the sample std is within 3 % (about 4 standard errors, 0.5 %
    each)."""
    res = math.radians(0.1)
    for dt in (0.001, 0.01):
        gyro = _reset(Gyro(rate_hz=None, resolution=res, seed=4), model, batch=N, dt=dt)
        r = gyro.read(0.0, _state(N, phi_dot=0.5, psi_dot=0.2), None)
        assert np.std(r["gyro_pitch"]) == pytest.approx(res, rel=0.03)
        assert np.std(r["gyro_yaw"]) == pytest.approx(res, rel=0.03)
        assert np.mean(r["gyro_pitch"]) == pytest.approx(0.5, abs=4 * res / math.sqrt(N))
    both = _reset(Gyro(rate_hz=None, noise_std=2 * res, resolution=res, seed=4), model,
                  batch=N)
    r = both.read(0.0, _state(N), None)
    assert np.std(r["gyro_pitch"]) == pytest.approx(math.sqrt(5) * res, rel=0.03)
    # resolution alone draws exactly what the same noise_std draws (one stream, one draw)
    a = _reset(Gyro(rate_hz=None, resolution=res, seed=8), model, batch=5)
    b = _reset(Gyro(rate_hz=None, noise_std=res, seed=8), model, batch=5)
    np.testing.assert_array_equal(a.read(0.0, _state(5), None)["gyro_pitch"],
                                  b.read(0.0, _state(5), None)["gyro_pitch"])
    with pytest.raises(ConfigError, match="no seed"):
        Gyro(rate_hz=None, resolution=res)
    with pytest.raises(ConfigError, match="gyro bandwidth_hz"):
        Gyro(rate_hz=None, bandwidth_hz=0.0)


# ------------------------------------------------------------------ encoders
def test_encoder_quantisation_step(model):
    """The Arduino adaptive-PD paper: 1024 counts/rev. Readings are whole counts, floor of the true
    relative angle, and a slow roll steps through them one count at a time."""
    sensor = WheelEncoders(rate_hz=None, counts_per_rev=1024)
    enc = _reset(sensor, model)
    q = 2 * math.pi / 1024
    assert sensor.step == pytest.approx(q)
    R, L = model.params.wheel_radius, model.params.half_track
    xs = np.linspace(0.0, 0.01, 2001)
    left = []
    for k, xv in enumerate(xs):
        r = enc.read(k * 0.001, _state(x=xv, psi=0.01, phi=0.02), None)
        true_left = (xv - L * 0.01) / R - 0.02
        assert true_left - q < r["wheel_left"][0] <= true_left + 1e-12
        counts = r["wheel_left"][0] / q
        assert counts == pytest.approx(round(counts), abs=1e-9)
        left.append(r["wheel_left"][0])
    steps = np.unique(np.round(np.diff(left) / q, 9))
    np.testing.assert_array_equal(steps, [0.0, 1.0])


def test_sensor_read_between_its_due_times_holds_its_reading(model):
    """A 100 Hz gyro read every 1 ms samples at 0, 10, 20 ms and holds in between (its
    bias walk steps once per sample); a 2 kHz one read every 1 ms samples at every read
    (the engine samples it at substep boundaries too: tests/test_engine_conformance.py)."""
    slow = _reset(Gyro(rate_hz=100.0, bias_random_walk=0.1, seed=3), model, dt=0.001)
    reads = np.array([slow.read(k * 0.001, _state(), None)["gyro_pitch"][0]
                      for k in range(21)])
    np.testing.assert_array_equal(reads[1:10], reads[0])
    np.testing.assert_array_equal(reads[11:20], reads[10])
    assert reads[0] != reads[10] != reads[20]
    fast = _reset(Gyro(rate_hz=2000.0, bias_random_walk=0.1, seed=3), model, dt=0.001)
    reads = [fast.read(k * 0.001, _state(), None)["gyro_pitch"][0] for k in range(5)]
    assert len(set(reads)) == 5


def test_noisy_sensor_needs_a_seed():
    with pytest.raises(ConfigError, match="no seed"):
        Gyro(rate_hz=None, noise_std=0.1)
    with pytest.raises(ConfigError, match="noise_std or noise_density, not both"):
        Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.1, noise_density=0.1,
                      seed=1)


def test_suite_rejects_duplicate_keys():
    with pytest.raises(ConfigError, match="two sensors"):
        SensorSuite([Gyro(rate_hz=None), Gyro(rate_hz=None)])


def test_linear_plant_needs_geometry():
    plant = load_model("lee_kaist")
    enc = WheelEncoders(rate_hz=None, counts_per_rev=100)
    with pytest.raises(ConfigError, match="give the encoders wheel_radius and half_track"):
        enc.reset(1, dt=0.01, geometry=geometry_from_params(plant, None, 1))


def test_encoders_take_the_geometry_a_linear_plant_lacks():
    """Lee, Kim and Kwak's published model: the encoders read the relative wheel angle with the R
    and L given to them, exactly as they would with a physical model's."""
    plant = load_model("lee_kaist")
    R, L, counts = 0.073, 0.15, 2000
    enc = WheelEncoders(rate_hz=None, counts_per_rev=counts, wheel_radius=R, half_track=L)
    x = _state(3, x=0.4, psi=0.3, phi=-0.05)
    r = _reset(enc, plant, batch=3, dt=0.01).read(0.0, x, None)
    q = 2 * math.pi / counts
    left, right = (0.4 - L * 0.3) / R + 0.05, (0.4 + L * 0.3) / R + 0.05
    np.testing.assert_allclose(r["wheel_left"], np.floor(left / q) * q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["wheel_right"], np.floor(right / q) * q, rtol=0, atol=1e-12)
    assert enc.describe()["wheel_radius"] == R and enc.describe()["half_track"] == L


def test_encoder_geometry_settings_are_checked(model):
    with pytest.raises(ConfigError, match=r"wheel_radius and half_track \(m\) together"):
        WheelEncoders(rate_hz=None, counts_per_rev=100, wheel_radius=0.07)
    with pytest.raises(ConfigError, match=r"half_track \(m\) must be"):
        WheelEncoders(rate_hz=None, counts_per_rev=100, wheel_radius=0.07, half_track=-1.0)
    # a physical robot has its own: two values for one quantity is an error
    enc = WheelEncoders(rate_hz=None, counts_per_rev=100, wheel_radius=0.07, half_track=0.2)
    with pytest.raises(ConfigError, match="has its own wheel radius and half track"):
        _reset(enc, model)


# ------------------------------------------------------------------ random streams
_SEEDS = (3, np.random.SeedSequence(9), 17, 5, 101)   # ints and SeedSequences mix


def _noisy(kind: str, seed, level):
    """A noisy sensor of ``kind``; ``level`` its noise setting (one or one per robot)."""
    if kind == "accelerometer":
        return Accelerometer(rate_hz=None, mount_height=0.1, noise_std=level, seed=seed)
    if kind == "gyro":   # below the tick rate, with a bias walk: 4 values per sample
        return Gyro(rate_hz=500.0, noise_density=level, bias_random_walk=1e-4,
                    resolution=1e-3, seed=seed)
    return TiltSensor(rate_hz=None, resolution=level, bandwidth_hz=100.0, seed=seed)


_LEVELS = {"accelerometer": [0.05, 0.0, 0.02, 0.05, 0.1], "gyro": [3e-4] * 5,
           "tilt": [1e-3, 2e-3, 0.0, 1e-3, 5e-4]}


def _readings(sensor, model, rows, ticks=2500):
    """Readings of robots ``rows`` of a fixed 5-robot state history, (ticks, len(rows))
    per key; 2500 ticks cross several per-robot block refills."""
    xs = np.random.default_rng(0).standard_normal((ticks, 5, 6)) * 0.1
    steps = _reset(sensor, model, batch=len(rows), dt=0.001, params=None)
    out = [steps.read(k * 0.001, xs[k, rows], 0.5 * xs[k, rows]) for k in range(ticks)]
    return {key: np.array([o[key] for o in out]) for key in sensor.keys}


@pytest.mark.parametrize("kind", ["accelerometer", "gyro", "tilt"])
def test_per_robot_seeds_robot_alone_equals_row_of_any_batch(model, kind):
    """With one seed per robot, robot i's readings are bit for bit the same alone (a batch
    of one, with its seed given per robot or as the one seed of the batch) as in a batch of
    five or as row 1 of a batch of three in another order -- zero-noise robots included
    (they draw nothing, as a zero-noise sensor draws nothing)."""
    level = _LEVELS[kind]
    big = _readings(_noisy(kind, list(_SEEDS), level), model, [0, 1, 2, 3, 4])
    for i in range(5):
        for seed in ([_SEEDS[i]], _SEEDS[i]):
            alone = _readings(_noisy(kind, seed, [level[i]]), model, [i])
            for key in big:
                np.testing.assert_array_equal(alone[key][:, 0], big[key][:, i], err_msg=key)
    rows = [4, 2, 0]
    other = _readings(_noisy(kind, [_SEEDS[r] for r in rows], [level[r] for r in rows]),
                      model, rows)
    for key in big:
        np.testing.assert_array_equal(other[key][:, 1], big[key][:, 2], err_msg=key)


def test_int_seed_is_one_key_for_the_batch_pinned_to_philox(model):
    """An int seed keys every robot's stream, robot i's counter word its index i: sample k
    of robot i takes the four normals of sample index k, stream 1 (the gyro's), word i, bias
    walk from the first two (from the second sample on), pitch and yaw noise from the last
    two -- pinned against the Python Philox4x32-10 (tests/engine_oracles.Philox)."""
    from tests.engine_oracles import Philox

    s, b, dt, n = 0.01, 0.002, 0.001, 3
    gyro = _reset(Gyro(rate_hz=None, noise_std=s, bias_random_walk=b, seed=4), model,
                  batch=n, dt=dt)
    streams = [Philox(4, 1, i) for i in range(n)]

    def block(k):
        for st in streams:
            st.draw(k)
        return np.array([st.normals for st in streams])

    first = gyro.read(0.0, _state(n), None)
    z = block(0)
    # rounding only: the engine's Box-Muller and the oracle's are the same formulas
    np.testing.assert_allclose(first["gyro_pitch"], s * z[:, 2], rtol=1e-14, atol=0)
    np.testing.assert_allclose(first["gyro_yaw"], s * z[:, 3], rtol=1e-14, atol=0)
    second = gyro.read(dt, _state(n), None)
    z = block(1)
    bias = b * math.sqrt(dt) * z[:, :2]
    np.testing.assert_allclose(second["gyro_pitch"], bias[:, 0] + s * z[:, 2], rtol=1e-13)
    np.testing.assert_allclose(second["gyro_yaw"], bias[:, 1] + s * z[:, 3], rtol=1e-13)
    # robot 0 of that batch is what a one-robot run with seed 4 sees; robot 1 is not
    alone = _reset(Gyro(rate_hz=None, noise_std=s, seed=4), model).read(0.0, _state(), None)
    assert alone["gyro_pitch"][0] == first["gyro_pitch"][0]
    assert alone["gyro_pitch"][0] != first["gyro_pitch"][1]


def test_per_robot_streams_are_independent_with_the_set_std(model):
    """4000 robots, each on its own stream, one sample: the spread across robots is the set
    std (within 5 %, about 4 standard errors of 1.1 %) and no two robots read alike."""
    n, std = 4000, 0.02
    acc = Accelerometer(rate_hz=None, mount_height=0.0, noise_std=std, seed=list(range(n)))
    r = _reset(acc, model, batch=n).read(0.0, _state(n), np.zeros((n, 6)))
    assert np.std(r["accel_forward"]) == pytest.approx(std, rel=0.05)
    assert np.unique(r["accel_forward"]).size == n
    assert acc.per_robot_seeds and acc.describe()["noise_std"] == std


def test_per_robot_seed_and_setting_errors(model):
    gyro = Gyro(rate_hz=None, noise_std=0.01, seed=[1, 2, 3])
    with pytest.raises(ConfigError, match="gyro has 3 per-robot seeds but the batch has 2"):
        _reset(gyro, model, batch=2)
    with pytest.raises(ConfigError, match=r"per-robot seeds must be ints in \[0, 2\*\*96\) or "
                       r"numpy SeedSequences; seed\[1\] is -1"):
        Gyro(rate_hz=None, noise_std=0.01, seed=[1, -1])
    with pytest.raises(ConfigError, match=r"seed\[0\] is Generator"):
        Gyro(rate_hz=None, noise_std=0.01, seed=[np.random.default_rng(1)])
    with pytest.raises(ConfigError, match="non-empty sequence; got \\[\\]"):
        TiltSensor(rate_hz=None, resolution=0.001, seed=[])
    tilt = TiltSensor(rate_hz=None, resolution=[0.001, 0.002, 0.0], seed=1)
    with pytest.raises(ConfigError, match="tilt resolution has 3 per-robot values but the "
                       "batch has 2 robots"):
        _reset(tilt, model, batch=2)
    with pytest.raises(ConfigError, match="accelerometer noise_std must not be negative"):
        Accelerometer(rate_hz=None, mount_height=0.1, noise_std=[0.1, -0.1], seed=1)
    with pytest.raises(ConfigError, match="gyro has noise"):
        Gyro(rate_hz=None, noise_density=[0.0, 1e-4])


# ------------------------------------------------------------------ the engine's readings
@pytest.mark.parametrize("seed", [[11, np.random.SeedSequence(12)], 5])
def test_sensor_steps_read_what_simulate_reads(model, seed):
    """SensorSteps on simulate's recorded states reads, bit for bit, the readings simulate
    recorded at every tick: the same laws, schedule (a 50 Hz gyro under a 100 Hz loop),
    filters, bias walk and noise streams (per-robot seeds, and one seed for the batch)."""
    from twipkit.control.factory import build_controller
    from twipkit.sim.engine import simulate

    def sensors():
        return [Gyro(rate_hz=50.0, noise_std=0.01, bias_random_walk=0.01, bandwidth_hz=20.0,
                     seed=seed),
                TiltSensor(rate_hz=None, resolution=1e-3, bandwidth_hz=30.0, seed=seed),
                WheelEncoders(rate_hz=None, counts_per_rev=1024)]

    ctrl = build_controller(model, {"kind": "conventional"}, 0.01)
    x0 = np.array([[0, 0, 0, 0, 0.05, 0], [0.1, 0, 0.2, 0, -0.03, 0.1]])
    res = simulate(model, ctrl, duration=0.5, x0=x0, sensors=sensors())
    steps = SensorSteps(sensors(), model, dt=0.01, batch=2)
    assert steps.keys == tuple(res.measurements)
    for k, t in enumerate(res.t):
        r = steps.read(t, res.states[:, k])
        for key, values in res.measurements.items():
            np.testing.assert_array_equal(r[key], values[:, k], err_msg=f"{key} at {t}")
    assert np.ptp(res.measurements["gyro_pitch"]) > 0.0


def _fast_imu_run(model, readout):
    """simulate with a 1 kHz IMU (accelerometer, gyro with bias walk and a 100 Hz band) and
    a tick-rate encoder under a 200 Hz conventional loop, 5 RK4 substeps, two robots, a
    push on the body; and the same plant run again at 1 kHz (substeps 1) replaying the
    first run's commands, each held over its 5 substeps, so its ticks are the first run's
    substep boundaries: the states a fast sensor samples between the first run's ticks."""
    from twipkit.control.factory import build_controller
    from twipkit.control.playback import CommandPlayback
    from twipkit.sim.disturbances import force_pulse
    from twipkit.sim.engine import simulate

    def sensors():
        return [Accelerometer(rate_hz=1000.0, mount_height=0.1, noise_std=0.05, seed=3,
                              readout=readout),
                Gyro(rate_hz=1000.0, noise_std=0.01, bias_random_walk=0.05,
                     bandwidth_hz=100.0, seed=[4, 5], readout=readout),
                WheelEncoders(rate_hz=None, counts_per_rev=1024)]

    dt, S, duration = 0.005, 5, 0.3
    push = [force_pulse(start=0.1, duration=0.02, force=5.0)]
    x0 = np.array([[0, 0, 0, 0, 0.05, 0], [0.1, 0.2, 0.3, 0.5, -0.08, 0.4]])
    ctrl = build_controller(model, {"kind": "conventional"}, dt)
    res = simulate(model, ctrl, duration=duration, x0=x0, sensors=sensors(), substeps=S,
                   disturbances=push)
    fine = simulate(model, CommandPlayback(np.repeat(res.commands, S, axis=1), dt=dt / S),
                    duration=duration, x0=x0, substeps=1, disturbances=push)
    return res, fine, sensors, push, dt, S


def _derivative(model, x, u, push, t, h):
    """The derivative an accelerometer sample at ``t`` sees inside simulate: under the
    input applied over the substep just ended and the force at that substep's midpoint
    (at t = 0: no input yet, the force at 0)."""
    from twipkit.sim.engine import plant_rhs
    from twipkit.sim.engine.offline import disturbance_forces

    y = np.zeros((x.shape[0], 8))
    y[:, :6] = x
    d = disturbance_forces(push, max(t - 0.5 * h, 0.0), x.shape[0])
    return plant_rhs(model, y, u, d, None)[:, :6]


@pytest.mark.parametrize("readout", ["mean", "latest"])
def test_sensor_steps_fast_imu_reads_what_simulate_reads(model, readout):
    """A sensor faster than the controller (a 1 kHz IMU under a 200 Hz loop, readout mean
    or latest) samples inside simulate at the RK4 substep boundaries too; SensorSteps
    given the states there (substep_states, substep_xdot) reads simulate's recorded
    readings at every tick, and from the tick states alone it refuses, naming the sensors
    and their rates."""
    from twipkit.errors import SimulationError

    res, fine, sensors, push, dt, S = _fast_imu_run(model, readout)
    h = dt / S
    # the premise: the 1 kHz replay's ticks are the first run's substep boundaries. The
    # same RK4 step h on the same held inputs from the same states: equal to rounding
    # (the two runs may take different compiled loops, whose fused multiply-adds differ in
    # the last bits: states of order 1, ~1e-16 per step, 300 steps)
    np.testing.assert_allclose(fine.states[:, ::S], res.states, rtol=0, atol=1e-12)
    U = res.commands
    steps = SensorSteps(sensors(), model, dt=dt, batch=2, substeps=S)
    worst = {key: 0.0 for key in res.measurements}
    for k, t in enumerate(res.t):
        x = res.states[:, k]
        if k == 0:
            r = steps.read(t, x, _derivative(model, x, np.zeros((2, 2)), push, t, h))
        else:
            tj = [res.t[k - 1] + j * h for j in range(1, S)]
            xs = fine.states[:, S * (k - 1) + 1:S * k]
            xds = np.stack([_derivative(model, xs[:, j - 1], U[:, k - 1], push, tj[j - 1],
                                        h) for j in range(1, S)], axis=1)
            r = steps.read(t, x, _derivative(model, x, U[:, k - 1], push, t, h),
                           substep_states=xs, substep_xdot=xds)
        for key, values in res.measurements.items():
            worst[key] = max(worst[key], float(np.max(np.abs(r[key] - values[:, k]))))
    # Bound: the same compiled laws and the same normals (the sample counters agree), on
    # states that equal the engine's substep states to rounding (the premise above) and on
    # derivatives from plant_rhs instead of the kernel's vectorised first RK4 stage, which
    # round differently: a few ulps of accelerations of order 10 m/s^2, ~2e-15 each. A
    # reading is a sum of those with O(1) weights (a low-pass step, a mean of 5), so 1e-13
    # allows ~50 ulps of rounding (measured: 1.8e-15 accelerometer, 0 gyro) and is 11 orders
    # below the noise (0.01 rad/s, 0.05 m/s^2) that a wrong sample count changes. The
    # encoders sample at the ticks only, on the tick states themselves: bit for bit.
    for key, err in worst.items():
        assert err <= (0.0 if key.startswith("wheel") else 1e-13), (key, err)
    # what the fix is for: a tick-only read (as if the run had one substep per tick) is
    # another number, by far more than the bound: its noise streams are at another sample
    # (1 sample per tick instead of 5) and a mean readout averages one sample
    ticks_only = SensorSteps(sensors(), model, dt=dt, batch=2, substeps=1)
    diff = 0.0
    for k, t in enumerate(res.t):
        x = res.states[:, k]
        u = np.zeros((2, 2)) if k == 0 else U[:, k - 1]
        r = ticks_only.read(t, x, _derivative(model, x, u, push, t, h))
        diff = max(diff, float(np.max(np.abs(r["gyro_pitch"] - res.measurements[
            "gyro_pitch"][:, k]))))
    assert diff > 1e-3
    # from the tick states alone, the engine's substeps: an error naming sensor and rate
    steps.reset()
    steps.read(0.0, res.states[:, 0], np.zeros((2, 6)))
    with pytest.raises(SimulationError, match=r"the accelerometer \(1000 Hz, readout "
                       rf"'{readout}'\), the gyro \(1000 Hz, readout '{readout}'\) "
                       r"sample\(s\) faster than the ticks \(dt = 0.005 s\).*4 RK4 "
                       r"substep boundaries.*substep_states \(2, 4, 6\)"):
        steps.read(dt, res.states[:, 1], np.zeros((2, 6)))


def test_sensor_steps_fast_sensor_errors(model):
    """A fast sensor's reads: substep states of the right shape, on every read after the
    first and never on the first, reads a tick apart, derivatives for an accelerometer."""
    from twipkit.errors import SimulationError

    gyro = SensorSteps(Gyro(rate_hz=1000.0), model, dt=0.005, substeps=5)
    with pytest.raises(SimulationError, match="substep_states on the first read"):
        gyro.read(0.0, np.zeros(6), substep_states=np.zeros((4, 6)))
    gyro.read(0.0, np.zeros(6))
    with pytest.raises(SimulationError, match=r"substep_states must be finite, of shape "
                       r"\(1, 4, 6\) or \(4, 6\).*substeps = 5\); got \(1, 3, 6\)"):
        gyro.read(0.005, np.zeros(6), substep_states=np.zeros((3, 6)))
    with pytest.raises(SimulationError, match=r"the gyro \(1000 Hz, readout 'latest'\) "
                       r"sample\(s\) faster than the ticks \(dt = 0.005 s\): read every "
                       r"tick, dt apart; got t = 0.01 s after t = 0 s"):
        gyro.read(0.01, np.zeros(6), substep_states=np.zeros((4, 6)))
    acc = SensorSteps(Accelerometer(rate_hz=1000.0, mount_height=0.1), model, dt=0.005,
                      substeps=5)
    acc.read(0.0, np.zeros(6), np.zeros(6))
    with pytest.raises(SimulationError, match=r"samples between ticks and needs the state "
                       r"derivative there; give substep_xdot \(1, 4, 6\)"):
        acc.read(0.005, np.zeros(6), np.zeros(6), substep_states=np.zeros((4, 6)))
    # a sensor no faster than the controller never needs them (the engine samples it at
    # the ticks only); one substep per tick leaves none between ticks
    slow = SensorSteps(Gyro(rate_hz=200.0), model, dt=0.005, substeps=5)
    for k in range(3):
        slow.read(0.005 * k, np.zeros(6))
    one = SensorSteps(Gyro(rate_hz=1000.0), model, dt=0.005, substeps=1)
    for k in range(3):
        one.read(0.005 * k, np.zeros(6))
    with pytest.raises(SimulationError, match="substeps must be a positive integer"):
        SensorSteps(Gyro(rate_hz=1000.0), model, dt=0.005, substeps=0)


def test_sensor_steps_input_errors(model):
    from twipkit.errors import SimulationError

    acc = SensorSteps(Accelerometer(rate_hz=None, mount_height=0.1), model, dt=0.01)
    with pytest.raises(SimulationError, match="needs the state derivative"):
        acc.read(0.0, np.zeros(6))
    with pytest.raises(SimulationError, match=r"state x must be finite, of shape \(1, 6\)"):
        acc.read(0.0, np.zeros((2, 6)), np.zeros((2, 6)))
    with pytest.raises(SimulationError, match="batch must be a positive integer"):
        SensorSteps(Gyro(rate_hz=None), model, dt=0.01, batch=0)
    with pytest.raises(ConfigError, match="an accelerometer needs a physical robot"):
        SensorSteps(Accelerometer(rate_hz=None, mount_height=0.1), load_model("lee_kaist"),
                    dt=0.01)


def test_accelerometer_saturates_each_axis_at_its_range(model):
    """Held still at phi = 60 deg the axes read (-g sin 60, g cos 60) = (-8.50, 4.90) m/s^2;
    with a 6 m/s^2 range the forward axis saturates at -6 and the up axis is untouched; at
    phi = -30 deg, (4.90, 8.50) -> (4.90, 6). Each axis is clipped on its own."""
    acc = _reset(Accelerometer(rate_hz=None, mount_height=0.3, range=6.0), model)
    r = acc.read(0.0, _state(phi=math.radians(60)), np.zeros((1, 6)))
    assert r["accel_forward"][0] == pytest.approx(-6.0, abs=1e-12)
    assert r["accel_up"][0] == pytest.approx(G * math.cos(math.radians(60)), abs=1e-12)
    acc = _reset(Accelerometer(rate_hz=None, mount_height=0.3, range=6.0), model)
    r = acc.read(0.0, _state(phi=math.radians(-30)), np.zeros((1, 6)))
    assert r["accel_forward"][0] == pytest.approx(G * math.sin(math.radians(30)), abs=1e-12)
    assert r["accel_up"][0] == pytest.approx(6.0, abs=1e-12)
