"""The sensors' settings: every check refuses what it names with its whole message, and
the settings the engine's set-up reads (the sample period, the noise per sample, the
geometry, the description) are what their definitions give, computed here by hand.

The sensor laws run compiled (tests/test_sensors.py reads them through SensorSteps); this
file checks the Python side that describes them. The messages are those a user sees for
bad input, so they are matched whole.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from twipkit.errors import ConfigError
from twipkit.model import load_model
from twipkit.params import PARAM_NAMES
from twipkit.sim.sensors import (
    Accelerometer,
    Gyro,
    SensorSuite,
    TiltSensor,
    WheelEncoders,
    geometry_from_params,
    white_noise_std,
)

GEOMETRY = {"gravity": np.array([9.81, 9.81]), "wheel_radius": np.array([0.05, 0.06]),
            "half_track": np.array([0.1, 0.1]), "slope": np.zeros(2)}


def _raises(message: str):
    """pytest.raises(ConfigError) matching the whole message (not a part of it)."""
    return pytest.raises(ConfigError, match="^" + re.escape(message) + "$")


BAD = [
    (lambda: Accelerometer(rate_hz=0, mount_height=0.1),
     "accelerometer rate_hz must be positive; got 0"),
    (lambda: Gyro(rate_hz=-5.0), "gyro rate_hz must be positive; got -5.0"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, readout="median"),
     "accelerometer readout must be one of ['latest', 'mean']; got 'median'"),
    (lambda: Accelerometer(rate_hz=None, mount_height=-0.1),
     "accelerometer mount_height (m) must not be negative; got -0.1"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, noise_std=-1.0, seed=1),
     "accelerometer noise_std must not be negative; got -1.0"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, noise_density=-1.0, seed=1),
     "accelerometer noise_density must not be negative; got -1.0"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.1, noise_density=0.1,
                           seed=1),
     "accelerometer: give noise_std or noise_density, not both; got noise_std=0.1, "
     "noise_density=0.1"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, noise_std=[], seed=1),
     "accelerometer noise_std must be one number or a non-empty list of one per robot; "
     "got []"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, noise_std=[[0.1]], seed=1),
     "accelerometer noise_std must be one number or a non-empty list of one per robot; "
     "got [[0.1]]"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, bias=[1.0, 2.0, 3.0]),
     "accelerometer bias (m/s^2) must be one number or two; got [1.0, 2.0, 3.0]"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, bias=[0.0, "x"]),
     "accelerometer bias (m/s^2) must be a number; got 'x'"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, bias="x"),
     "accelerometer bias (m/s^2) must be a number; got 'x'"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, range=0.0),
     "accelerometer range (m/s^2) must be positive; got 0.0"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.1),
     "accelerometer has noise but no seed; give it a seed"),
    (lambda: Accelerometer(rate_hz=None, mount_height=0.1, noise_density=[0.0, 0.1]),
     "accelerometer has noise but no seed; give it a seed"),
    (lambda: Gyro(rate_hz=None, bias=(0.1, 0.2, 0.3)),
     "gyro bias (rad/s) must be one number or two; got (0.1, 0.2, 0.3)"),
    (lambda: Gyro(rate_hz=None, bias_random_walk=-1.0),
     "gyro bias_random_walk (rad/s/sqrt(s)) must not be negative; got -1.0"),
    (lambda: Gyro(rate_hz=None, range=0.0), "gyro range (rad/s) must be positive; got 0.0"),
    (lambda: Gyro(rate_hz=None, bandwidth_hz=0.0),
     "gyro bandwidth_hz (Hz) must be positive; got 0.0"),
    (lambda: Gyro(rate_hz=None, resolution=-1.0),
     "gyro resolution (rad/s rms) must not be negative; got -1.0"),
    (lambda: Gyro(rate_hz=None, noise_std=-1.0, seed=1),
     "gyro noise_std must not be negative; got -1.0"),
    (lambda: Gyro(rate_hz=None, noise_density=-1.0, seed=1),
     "gyro noise_density must not be negative; got -1.0"),
    (lambda: Gyro(rate_hz=None, noise_std=0.1, noise_density=0.1, seed=1),
     "gyro: give noise_std or noise_density, not both; got noise_std=0.1, noise_density=0.1"),
    (lambda: Gyro(rate_hz=None, noise_std=0.1),
     "gyro has noise, resolution or a bias random walk but no seed; give it a seed"),
    (lambda: Gyro(rate_hz=None, noise_density=0.1),
     "gyro has noise, resolution or a bias random walk but no seed; give it a seed"),
    (lambda: Gyro(rate_hz=None, resolution=[0.0, 0.1]),
     "gyro has noise, resolution or a bias random walk but no seed; give it a seed"),
    (lambda: Gyro(rate_hz=None, bias_random_walk=0.01),
     "gyro has noise, resolution or a bias random walk but no seed; give it a seed"),
    (lambda: TiltSensor(rate_hz=None, resolution=-1.0, seed=1),
     "tilt resolution (rad rms) must not be negative; got -1.0"),
    (lambda: TiltSensor(rate_hz=None, resolution=0.0, bandwidth_hz=0.0),
     "tilt bandwidth_hz (Hz) must be positive; got 0.0"),
    (lambda: TiltSensor(rate_hz=None, resolution=0.0, range=0.0),
     "tilt range (rad) must be positive; got 0.0"),
    (lambda: TiltSensor(rate_hz=None, resolution=0.001),
     "tilt sensor has resolution noise but no seed; give it a seed"),
    (lambda: WheelEncoders(rate_hz=None, counts_per_rev=0),
     "encoders counts_per_rev must be a positive integer; got 0"),
    (lambda: WheelEncoders(rate_hz=None, counts_per_rev=True),
     "encoders counts_per_rev must be a positive integer; got True"),
    (lambda: WheelEncoders(rate_hz=None, counts_per_rev=512.0),
     "encoders counts_per_rev must be a positive integer; got 512.0"),
    (lambda: WheelEncoders(rate_hz=None, counts_per_rev=512, wheel_radius=0.05),
     "encoders: give wheel_radius and half_track (m) together; got wheel_radius=0.05, "
     "half_track=None"),
    (lambda: WheelEncoders(rate_hz=None, counts_per_rev=512, half_track=0.1),
     "encoders: give wheel_radius and half_track (m) together; got wheel_radius=None, "
     "half_track=0.1"),
    (lambda: WheelEncoders(rate_hz=None, counts_per_rev=512, wheel_radius=0.0, half_track=0.1),
     "encoders wheel_radius (m) must be positive; got 0.0"),
    (lambda: WheelEncoders(rate_hz=None, counts_per_rev=512, wheel_radius=0.05, half_track=0.0),
     "encoders half_track (m) must be positive; got 0.0"),
    (lambda: Gyro(rate_hz=None, seed=-1),
     "gyro seed must be an int in [0, 2**96), a numpy SeedSequence, a Generator, or a sequence "
     "of per-robot ints / SeedSequences; got -1"),
    (lambda: Gyro(rate_hz=None, seed=True),
     "gyro seed must be an int in [0, 2**96), a numpy SeedSequence, a Generator, or a sequence "
     "of per-robot ints / SeedSequences; got True"),
    (lambda: Gyro(rate_hz=None, seed=np.zeros((2, 2), dtype=int)),
     "gyro seed must be an int in [0, 2**96), a numpy SeedSequence, a Generator, or a sequence "
     "of per-robot ints / SeedSequences; got array([[0, 0],\n       [0, 0]])"),
    (lambda: Gyro(rate_hz=None, seed=[1, -2]),
     "gyro per-robot seeds must be ints in [0, 2**96) or numpy SeedSequences; seed[1] is -2"),
    (lambda: Gyro(rate_hz=None, seed=[1, 2.0]),
     "gyro per-robot seeds must be ints in [0, 2**96) or numpy SeedSequences; seed[1] is 2.0"),
    (lambda: Gyro(rate_hz=None, seed=2 ** 96),       # a noise key has 96 bits
     "gyro seed must be an int in [0, 2**96), a numpy SeedSequence, a Generator, or a sequence "
     f"of per-robot ints / SeedSequences; got {2 ** 96}"),
    (lambda: Gyro(rate_hz=None, seed=[1, 2 ** 96]),
     "gyro per-robot seeds must be ints in [0, 2**96) or numpy SeedSequences; seed[1] is "
     f"{2 ** 96}"),
    (lambda: Gyro(rate_hz=None, seed=[]),
     "gyro per-robot seeds must be a non-empty sequence; got []"),
    # (bools among ints: numpy would hold them as ints; the seed-by-seed check refuses them)
    (lambda: Gyro(rate_hz=None, seed=[3, True]),
     "gyro per-robot seeds must be ints in [0, 2**96) or numpy SeedSequences; seed[1] is True"),
    (lambda: Gyro(rate_hz=None, seed=np.array([True, False])),
     "gyro per-robot seeds must be ints in [0, 2**96) or numpy SeedSequences; seed[0] is "
     "np.True_"),
    (lambda: SensorSuite([Gyro(rate_hz=None), 3]), "sensors must be Sensor objects; got int"),
    (lambda: SensorSuite([Gyro(rate_hz=None), Gyro(rate_hz=100.0)]),
     "measurement 'gyro_pitch' would come from two sensors (gyro and gyro); fit one"),
]


@pytest.mark.parametrize("call, message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_every_sensor_setting_refuses_bad_input_with_its_whole_message(call, message):
    with _raises(message):
        call()


def test_per_robot_int_seeds_are_kept_as_ints_however_given():
    """A batch's per-robot int seeds (checked at once, in numpy) are the same Python ints
    and noise keys as when they are checked one by one (a SeedSequence or an int above
    2**64 among them)."""
    from twipkit.sim.engine.rng import stream_keys

    ints = [0, 7, 2 ** 63 + 5, 2 ** 64 - 1]
    for given in (ints, tuple(ints), np.array(ints, dtype=np.uint64)):
        seed = Gyro(rate_hz=None, seed=given).seed
        assert seed == tuple(ints) and all(type(s) is int for s in seed)
        np.testing.assert_array_equal(stream_keys(seed, 4)[:, 0],
                                      np.array(ints, dtype=np.uint64))
    seq = np.random.SeedSequence(3)
    mixed = Gyro(rate_hz=None, seed=[5, seq, 2 ** 64 + 9]).seed
    assert mixed == (5, seq, 2 ** 64 + 9)
    keys = stream_keys(mixed, 3)
    assert keys[0, :2].tolist() == [5, 0] and keys[2, :2].tolist() == [9, 1]
    w = [int(v) for v in seq.generate_state(3, np.uint32)]    # (a SeedSequence's key)
    assert keys[1, :2].tolist() == [w[0] | (w[1] << 32), w[2]]


def test_reset_checks_the_batch_and_the_geometry():
    """At reset: per-robot seeds and per-robot noise levels must number the batch, and a
    sensor that needs the robot's geometry says which quantity is missing."""
    with _raises("gyro has 3 per-robot seeds but the batch has 2 robots; give one seed per "
                 "robot or one int for the batch"):
        Gyro(rate_hz=None, seed=[1, 2, 3]).reset(2, dt=0.01, geometry=GEOMETRY)
    with _raises("accelerometer noise has 3 per-robot values but the batch has 2 robots; "
                 "give one number or one per robot"):
        Accelerometer(rate_hz=None, mount_height=0.1, noise_std=[0.1, 0.1, 0.1],
                      seed=1).reset(2, dt=0.01, geometry=GEOMETRY)
    with _raises("gyro noise and resolution has 3 per-robot values but the batch has 2 "
                 "robots; give one number or one per robot"):
        Gyro(rate_hz=None, resolution=[0.1, 0.1, 0.1], seed=1).reset(2, dt=0.01,
                                                                      geometry=GEOMETRY)
    with _raises("tilt resolution has 3 per-robot values but the batch has 2 robots; give "
                 "one number or one per robot"):
        TiltSensor(rate_hz=None, resolution=[0.1, 0.1, 0.1], seed=1).reset(
            2, dt=0.01, geometry=GEOMETRY)
    with _raises("the accelerometer needs the robot's gravity, but the model has no physical "
                 "parameters (a published linear model); an accelerometer needs a physical "
                 "robot"):
        Accelerometer(rate_hz=None, mount_height=0.1).reset(1, dt=0.01, geometry={})
    with _raises("the encoders needs the robot's wheel_radius, but the model has no physical "
                 "parameters (a published linear model); give the encoders wheel_radius and "
                 "half_track (m)"):
        WheelEncoders(rate_hz=None, counts_per_rev=512).reset(1, dt=0.01, geometry={})
    with _raises("the encoders needs the robot's half_track, but the model has no physical "
                 "parameters (a published linear model); give the encoders wheel_radius and "
                 "half_track (m)"):
        WheelEncoders(rate_hz=None, counts_per_rev=512).reset(
            1, dt=0.01, geometry={"wheel_radius": np.ones(1)})
    with _raises("encoders: the robot's model has its own wheel radius and half track; "
                 "wheel_radius = 0.05 m and half_track = 0.1 m are only for a model without "
                 "physical parameters (a published linear model). Remove them"):
        WheelEncoders(rate_hz=None, counts_per_rev=512, wheel_radius=0.05,
                      half_track=0.1).reset(2, dt=0.01, geometry=GEOMETRY)


def test_settled_settings_are_the_definitions():
    """After reset: the sample period is 1/rate (the controller's dt without a rate); white
    noise given as a density has std density * sqrt(rate) per sample; the gyro's noise and
    resolution add in quadrature (per robot when either is per robot); the encoders take
    the plant's geometry, or their own for a model without one; the step is 2 pi/counts."""
    acc = Accelerometer(rate_hz=400.0, mount_height=0.1, noise_density=0.002, seed=3)
    acc.reset(2, dt=0.01, geometry=GEOMETRY)
    assert acc.batch == 2 and acc.period == 1.0 / 400.0
    assert acc.noise_std == pytest.approx(0.002 * math.sqrt(400.0), rel=1e-15)
    slow = Accelerometer(rate_hz=None, mount_height=0.0, noise_std=[0.1, 0.2], seed=3)
    slow.reset(2, dt=0.01, geometry=GEOMETRY)
    assert slow.period == 0.01 and slow.noise_std.tolist() == [0.1, 0.2]
    assert slow.mount_height == 0.0
    gyro = Gyro(rate_hz=100.0, noise_std=0.03, resolution=0.04, seed=1)
    gyro.reset(1, dt=0.01, geometry=GEOMETRY)
    assert gyro.noise_std == pytest.approx(0.05, rel=1e-15)
    per = Gyro(rate_hz=None, noise_density=[0.003, 0.004], resolution=0.0, seed=[1, 2])
    per.reset(2, dt=0.0025, geometry=GEOMETRY)
    np.testing.assert_allclose(per.noise_std, np.array([0.003, 0.004]) * math.sqrt(400.0),
                               rtol=1e-15)
    assert per.per_robot_seeds and per.seed == (1, 2)
    mixed = Gyro(rate_hz=None, noise_std=0.03, resolution=[0.04, 0.0], seed=1)
    mixed.reset(2, dt=0.01, geometry=GEOMETRY)
    np.testing.assert_allclose(mixed.noise_std, [0.05, 0.03], rtol=1e-15)
    assert not mixed.per_robot_seeds
    quiet = Gyro(rate_hz=None)
    quiet.reset(1, dt=0.01, geometry=GEOMETRY)
    assert quiet.noise_std == 0.0 and quiet.seed is None
    enc = WheelEncoders(rate_hz=None, counts_per_rev=1000)
    enc.reset(2, dt=0.01, geometry=GEOMETRY)
    assert enc.step == pytest.approx(2 * math.pi / 1000, rel=1e-15)
    assert enc._R.tolist() == [0.05, 0.06] and enc._L.tolist() == [0.1, 0.1]
    own = WheelEncoders(rate_hz=None, counts_per_rev=np.int64(1000), wheel_radius=0.07,
                        half_track=0.2)
    own.reset(3, dt=0.01, geometry={})
    assert own.counts_per_rev == 1000 and type(own.counts_per_rev) is int
    assert own._R.tolist() == [0.07] * 3 and own._L.tolist() == [0.2] * 3
    ss = np.random.SeedSequence(5)
    assert Gyro(rate_hz=None, seed=ss).seed is ss
    gen = np.random.default_rng(1)
    assert Gyro(rate_hz=None, seed=gen).seed is gen
    assert Gyro(rate_hz=None, seed=np.int64(4)).seed == 4
    assert Gyro(rate_hz=None, seed=np.array([1, 2])).seed == (1, 2)
    assert Gyro(rate_hz=None, bias=0.2).bias0.tolist() == [0.2, 0.2]
    assert Gyro(rate_hz=None, bias=(0.1, -0.2)).bias0.tolist() == [0.1, -0.2]


def test_white_noise_std_and_the_geometry_of_a_model():
    assert white_noise_std(noise_std=None, noise_density=None, rate_hz=100.0, what="x") == 0.0
    assert white_noise_std(noise_std=0.2, noise_density=None, rate_hz=100.0, what="x") == 0.2
    assert white_noise_std(noise_std=None, noise_density=0.02, rate_hz=100.0,
                           what="x") == pytest.approx(0.2, rel=1e-15)
    model = load_model("muhammad2013")
    p = model.param_vector()
    g = geometry_from_params(model, None, 3)
    assert set(g) == {"gravity", "wheel_radius", "half_track", "slope"}
    for key in g:
        assert g[key].tolist() == [p[PARAM_NAMES.index(key)]] * 3
    params = np.tile(p, (2, 1))
    params[1, PARAM_NAMES.index("wheel_radius")] = 0.123
    assert geometry_from_params(None, params, 2)["wheel_radius"].tolist() == [
        p[PARAM_NAMES.index("wheel_radius")], 0.123]
    assert geometry_from_params(None, None, 2) == {}


def test_sensor_descriptions_carry_every_setting():
    acc = Accelerometer(rate_hz=400.0, mount_height=0.1, noise_std=[0.1, 0.2], bias=(0.1, 0.2),
                        range=19.6, seed=1, readout="mean")
    assert acc.describe() == {"name": "accelerometer", "rate_hz": 400.0, "readout": "mean",
                              "mount_height": 0.1, "noise_std": [0.1, 0.2],
                              "noise_density": None, "bias": [0.1, 0.2], "range": 19.6}
    gyro = Gyro(rate_hz=None, noise_density=0.01, bias=0.1, bias_random_walk=0.02, range=5.0,
                bandwidth_hz=7.0, resolution=[0.001, 0.002], seed=2)
    assert gyro.describe() == {"name": "gyro", "rate_hz": None, "noise_std": None,
                               "noise_density": 0.01, "bias": [0.1, 0.1],
                               "bias_random_walk": 0.02, "range": 5.0, "bandwidth_hz": 7.0,
                               "resolution": [0.001, 0.002]}
    tilt = TiltSensor(rate_hz=125.0, resolution=0.001, bandwidth_hz=125.0, range=0.35, seed=3)
    assert tilt.describe() == {"name": "tilt", "rate_hz": 125.0, "resolution": 0.001,
                               "bandwidth_hz": 125.0, "range": 0.35}
    enc = WheelEncoders(rate_hz=200.0, counts_per_rev=1024, wheel_radius=0.05, half_track=0.1)
    assert enc.describe() == {"name": "encoders", "rate_hz": 200.0, "counts_per_rev": 1024,
                              "wheel_radius": 0.05, "half_track": 0.1}
    suite = SensorSuite([acc, gyro, tilt, enc])
    assert suite.keys == ("accel_forward", "accel_up", "gyro_pitch", "gyro_yaw", "tilt",
                          "wheel_left", "wheel_right")
    assert suite.needs_derivative and not SensorSuite([gyro, tilt]).needs_derivative
    assert suite.by_name() == {"accelerometer": acc, "gyro": gyro, "tilt": tilt,
                               "encoders": enc}
    assert suite.describe() == [acc.describe(), gyro.describe(), tilt.describe(),
                                enc.describe()]
    suite = SensorSuite([acc, gyro, tilt, WheelEncoders(rate_hz=200.0, counts_per_rev=1024)])
    suite.reset(2, dt=0.01, geometry=GEOMETRY)
    assert [s.batch for s in suite.sensors] == [2, 2, 2, 2]
    assert [s.period for s in suite.sensors] == [1 / 400.0, 0.01, 1 / 125.0, 1 / 200.0]


def test_every_sensor_keeps_its_readout_and_the_rest_of_its_settings():
    """The readout option reaches every sensor kind (the description names it when it is
    not the default); a one-count encoder is a positive integer count; the descriptions
    carry a noise density and a noise std when they are set; an object without physical
    parameters gives no geometry."""
    for sensor in (Accelerometer(rate_hz=400.0, mount_height=0.1, readout="mean"),
                   Gyro(rate_hz=400.0, readout="mean"),
                   TiltSensor(rate_hz=400.0, resolution=0.0, readout="mean"),
                   WheelEncoders(rate_hz=400.0, counts_per_rev=512, readout="mean")):
        assert sensor.readout == "mean" and sensor.describe()["readout"] == "mean"
        assert sensor.seed is None
    assert WheelEncoders(rate_hz=None, counts_per_rev=1).step == pytest.approx(2 * math.pi)
    acc = Accelerometer(rate_hz=None, mount_height=0.1, noise_density=0.003, seed=1)
    assert acc.describe()["noise_density"] == 0.003 and acc.describe()["noise_std"] is None
    gyro = Gyro(rate_hz=None, noise_std=[0.01, 0.02], seed=1)
    assert gyro.describe()["noise_std"] == [0.01, 0.02]
    assert gyro.describe()["noise_density"] is None
    assert geometry_from_params(object(), None, 2) == {}
