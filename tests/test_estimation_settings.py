"""The estimators' settings: every check refuses what it names with its whole message, the
settings reach the description and the engine's tables as given, and the derived settings
(the filter coefficient, the tilt Kalman filter's matrices, the observer's noise matrices)
are what their definitions give, computed here by hand.

The laws themselves run compiled (tests/test_estimators.py steps them); this file checks the
Python side that builds them. The messages are the ones a user sees for bad input (the
project's rule: what was expected and what was given), so they are matched whole.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from twipkit.errors import ConfigError, DesignError, SimulationError
from twipkit.estimation.base import (
    MEASUREMENT_NAMES,
    check_command,
    check_measurements,
    check_sensor_names,
)
from twipkit.estimation.complementary import (
    ComplementaryEstimator,
    ComplementaryFilter,
    WheelOdometry,
    complementary_coefficient,
    complementary_time_constant,
)
from twipkit.estimation.direct import DirectEstimator
from twipkit.estimation.kalman import (
    KalmanTiltEstimator,
    LinearKalmanObserver,
    TiltBiasKalman,
    encoder_variance,
    odometry_variances,
    outputs_for_sensors,
)
from twipkit.model import load_robot
from twipkit.names import STATE_NAMES
from twipkit.params import load_params

DT = 0.01
R_WHEEL, L_HALF = 0.05, 0.10
ODOMETRY = {"wheel_radius": R_WHEEL, "half_track": L_HALF}
KALMAN = {"gyro_variance": 1e-4, "bias_walk": 1e-6, "angle_variance": 1e-3}
SENSORS = ("wheel_left", "wheel_right", "gyro_pitch", "tilt")
VARIANCES = {"x": 1e-8, "psi": 1e-6, "phi": 1e-6, "phi_dot": 1e-5}
PROCESS = {"x": 1e-8, "v": 1e-6, "psi": 1e-8, "psi_dot": 1e-6, "phi": 1e-8, "phi_dot": 1e-5}


def _observer(**kwargs) -> LinearKalmanObserver:
    options = {"model": load_robot("lee_kaist"), "dt": DT, "sensors": SENSORS,
               "process_covariance": PROCESS, "measurement_variance": VARIANCES, **ODOMETRY}
    options.update(kwargs)
    return LinearKalmanObserver(**options)


def _raises(error: type[Exception], message: str):
    """pytest.raises matching the whole message (not a part of it)."""
    return pytest.raises(error, match="^" + re.escape(message) + "$")


# every number check of the estimators' settings: (call with one bad value, whole message)
BAD_NUMBERS = [
    (lambda: complementary_coefficient(tau=0.0, dt=DT),
     "complementary filter time constant tau (s) must be positive; got 0.0"),
    (lambda: complementary_coefficient(tau=0.1, dt=-1.0),
     "sample period dt (s) must be positive; got -1.0"),
    (lambda: complementary_time_constant(a=0.8, dt=0.0),
     "sample period dt (s) must be positive; got 0.0"),
    (lambda: ComplementaryFilter(dt=0.0, a=0.8),
     "sample period dt (s) must be positive; got 0.0"),
    (lambda: WheelOdometry(dt=0.0, **ODOMETRY), "sample period dt (s) must be positive; got 0.0"),
    (lambda: WheelOdometry(dt=DT, wheel_radius=0.0, half_track=L_HALF),
     "wheel_radius R (m) must be positive; got 0.0"),
    (lambda: WheelOdometry(dt=DT, wheel_radius=R_WHEEL, half_track=-0.1),
     "half_track L (m) must be positive; got -0.1"),
    (lambda: WheelOdometry(dt=DT, rate_tau=-0.02, **ODOMETRY),
     "rate_tau (s) must be positive; got -0.02"),
    (lambda: encoder_variance(0), "counts_per_rev must be positive; got 0"),
    (lambda: odometry_variances(counts_per_rev=0, **ODOMETRY),
     "counts_per_rev must be positive; got 0"),
    (lambda: odometry_variances(counts_per_rev=1024, wheel_radius=0.0, half_track=L_HALF),
     "wheel_radius (m) must be positive; got 0.0"),
    (lambda: odometry_variances(counts_per_rev=1024, wheel_radius=R_WHEEL, half_track=0.0),
     "half_track (m) must be positive; got 0.0"),
    (lambda: TiltBiasKalman(dt=0.0, **KALMAN), "sample period dt (s) must be positive; got 0.0"),
    (lambda: TiltBiasKalman(dt=DT, **{**KALMAN, "gyro_variance": -1e-4}),
     "gyro_variance ((rad/s)^2) must not be negative; got -0.0001"),
    (lambda: TiltBiasKalman(dt=DT, **{**KALMAN, "bias_walk": 0.0}),
     "bias_walk ((rad/s)^2/s) must be positive; got 0.0"),
    (lambda: TiltBiasKalman(dt=DT, **{**KALMAN, "angle_variance": 0.0}),
     "angle_variance (rad^2) must be positive; got 0.0"),
    (lambda: TiltBiasKalman(dt=DT, initial_angle_variance=-1.0, **KALMAN),
     "initial_angle_variance must not be negative; got -1.0"),
    (lambda: TiltBiasKalman(dt=DT, initial_bias_variance=-1.0, **KALMAN),
     "initial_bias_variance must not be negative; got -1.0"),
    (lambda: _observer(wheel_radius=0.0), "wheel_radius (m) must be positive; got 0.0"),
    (lambda: _observer(half_track=-0.1), "half_track (m) must be positive; got -0.1"),
    (lambda: _observer(process_covariance={**PROCESS, "v": -1e-6}),
     "process variance of 'v' must not be negative; got -1e-06"),
    (lambda: _observer(measurement_variance={**VARIANCES, "psi": 0.0}),
     "measurement variance of 'psi' must be positive; got 0.0"),
]


@pytest.mark.parametrize("call, message", BAD_NUMBERS,
                         ids=[f"{i}" for i in range(len(BAD_NUMBERS))])
def test_every_number_setting_refuses_a_bad_value_with_its_name_and_unit(call, message):
    with _raises(ConfigError, message):
        call()


def test_the_boundary_values_of_the_number_settings_are_accepted():
    """Zero is allowed where a setting must only be non-negative (a noiseless gyro, a prior
    known exactly), and rate_tau 0 means no low-pass."""
    assert TiltBiasKalman(dt=DT, **{**KALMAN, "gyro_variance": 0.0}).gyro_variance == 0.0
    k = TiltBiasKalman(dt=DT, initial_angle_variance=0.0, initial_bias_variance=0.0, **KALMAN)
    np.testing.assert_array_equal(k.P0, np.zeros((2, 2)))
    assert WheelOdometry(dt=DT, rate_tau=0, **ODOMETRY).rate_tau == 0.0
    assert WheelOdometry(dt=DT, rate_tau=None, **ODOMETRY).rate_tau == 0.0
    obs = _observer(process_covariance={**PROCESS, "v": 0.0})
    assert obs.Q[1, 1] == 0.0


@pytest.mark.parametrize("a", [0.0, 1.0, 1.5, -0.5, math.nan, math.inf])
def test_the_complementary_coefficient_must_lie_strictly_between_0_and_1(a):
    with _raises(ConfigError, f"complementary filter coefficient a must be in (0, 1); "
                              f"got {a!r}"):
        complementary_time_constant(a=a, dt=DT)
    with _raises(ConfigError, f"complementary filter coefficient a must be in (0, 1); "
                              f"got {a!r}"):
        ComplementaryFilter(dt=DT, a=a)


def test_the_complementary_filter_takes_exactly_one_of_a_and_tau():
    for a, tau in ((None, None), (0.8, 0.04)):
        with _raises(ConfigError, f"give the complementary filter exactly one of a "
                                  f"(coefficient) or tau (time constant, s); got a={a!r}, "
                                  f"tau={tau!r}"):
            ComplementaryFilter(dt=DT, a=a, tau=tau)
    # the Arduino adaptive-PD paper, eq. 2: a = tau / (tau + dt), and back
    f = ComplementaryFilter(dt=DT, tau=0.04)
    assert f.a == pytest.approx(0.04 / 0.05, rel=1e-15)
    assert f.tau == pytest.approx(0.04, rel=1e-12)
    g = ComplementaryFilter(dt=DT, a=0.8)
    assert g.tau == pytest.approx(0.8 * DT / 0.2, rel=1e-12)


def test_odometry_rates_low_pass_coefficient_is_the_backward_euler_one():
    """beta = dt / (tau + dt) (backward-Euler first-order low-pass); tau 0 passes the raw
    difference (beta 1)."""
    assert WheelOdometry(dt=DT, rate_tau=0.03, **ODOMETRY).beta == pytest.approx(0.25, rel=1e-15)
    assert WheelOdometry(dt=DT, rate_tau=1.0, **ODOMETRY).rate_tau == 1.0
    assert WheelOdometry(dt=DT, **ODOMETRY).beta == 1.0


def test_tilt_odometry_options_refuse_bad_choices_and_reach_the_description():
    with _raises(ConfigError, "tilt_source must be 'accelerometer' or 'tilt'; got 'lidar'"):
        ComplementaryEstimator(dt=DT, a=0.8, tilt_source="lidar", **ODOMETRY)
    with _raises(ConfigError, "yaw_rate must be 'encoders' or 'gyro'; got 'compass'"):
        ComplementaryEstimator(dt=DT, a=0.8, yaw_rate="compass", **ODOMETRY)
    for given in ({"wheel_radius": R_WHEEL}, {"half_track": L_HALF}, {}):
        wr, ht = given.get("wheel_radius"), given.get("half_track")
        with _raises(ConfigError, f"wheel odometry needs wheel_radius and half_track (m); got "
                                  f"wheel_radius={wr!r}, half_track={ht!r} (or pass "
                                  f"encoders=False)"):
            ComplementaryEstimator(dt=DT, a=0.8, **given)
    e = ComplementaryEstimator(dt=DT, tau=0.04, tilt_source="tilt", yaw_rate="gyro",
                               rate_tau=0.02, **ODOMETRY)
    assert e.describe() == {
        "kind": "complementary", "dt": DT,
        "measurements": ["gyro_pitch", "tilt", "wheel_left", "wheel_right", "gyro_yaw"],
        "tilt_source": "tilt", "encoders": True, "yaw_rate": "gyro",
        "wheel_radius": R_WHEEL, "half_track": L_HALF, "rate_tau": 0.02,
        "a": pytest.approx(0.8, rel=1e-15), "tau": pytest.approx(0.04, rel=1e-12)}
    assert e.yaw_rate == "gyro" and e.odometry.rate_tau == 0.02
    assert e.a == e.filter.a and e.tau == e.filter.tau
    bare = ComplementaryEstimator(dt=DT, a=0.8, encoders=False)
    assert bare.describe() == {"kind": "complementary", "dt": DT,
                               "measurements": ["gyro_pitch", "accel_forward", "accel_up"],
                               "tilt_source": "accelerometer", "encoders": False,
                               "yaw_rate": "encoders", "a": 0.8,
                               "tau": pytest.approx(0.04, rel=1e-12)}
    assert bare.odometry is None


def test_complementary_estimator_from_params_takes_the_robots_geometry():
    p = load_params("muhammad2013")
    e = ComplementaryEstimator.from_params(p, dt=0.005, tau=0.02, yaw_rate="gyro")
    assert e.dt == 0.005 and e.tau == pytest.approx(0.02, rel=1e-12)
    assert e.odometry.radius == p.wheel_radius and e.odometry.half_track == p.half_track
    assert e.yaw_rate == "gyro"
    f = ComplementaryEstimator.from_params(p, dt=0.005, a=0.9)
    assert f.a == 0.9


def test_kalman_tilt_estimator_matrices_are_the_tilt_and_bias_model():
    """The tilt + gyro-bias model phi_{k+1} = phi_k + dt (gyro - b_k), b_{k+1} = b_k:
    transition F = [[1, -dt], [0, 1]]; process noise Q = diag(dt^2 gyro_variance,
    dt bias_walk); prior P0 = diag of the two initial variances (defaults (10 deg)^2 and
    (5 deg/s)^2). The estimator's description carries the noise model as given."""
    k = TiltBiasKalman(dt=0.02, gyro_variance=4e-4, bias_walk=3e-6, angle_variance=2e-3,
                       initial_angle_variance=0.5, initial_bias_variance=0.25)
    np.testing.assert_array_equal(k.F, [[1.0, -0.02], [0.0, 1.0]])
    np.testing.assert_allclose(k.Q, np.diag([0.02 ** 2 * 4e-4, 0.02 * 3e-6]), rtol=1e-15)
    np.testing.assert_array_equal(k.P0, np.diag([0.5, 0.25]))
    assert (k.dt, k.gyro_variance, k.bias_walk, k.angle_variance) == (0.02, 4e-4, 3e-6, 2e-3)
    d = TiltBiasKalman(dt=DT, **KALMAN)
    np.testing.assert_allclose(np.diag(d.P0), [math.radians(10) ** 2, math.radians(5) ** 2],
                               rtol=1e-15)
    e = KalmanTiltEstimator(dt=DT, **KALMAN, **ODOMETRY)
    assert e.describe() == {
        "kind": "kalman_tilt", "dt": DT,
        "measurements": ["gyro_pitch", "accel_forward", "accel_up", "wheel_left",
                         "wheel_right"],
        "tilt_source": "accelerometer", "encoders": True, "yaw_rate": "encoders",
        "wheel_radius": R_WHEEL, "half_track": L_HALF, "rate_tau": 0.0, **KALMAN}


def test_odometry_and_encoder_variances_by_hand():
    """Quantisation of a counts-per-revolution encoder: (2 pi / counts)^2 / 12 rad^2 per
    wheel; x = R/2 (th_L + th_R) has R^2 s^2 / 2, psi = R/(2L) (th_R - th_L) R^2 s^2 / (2 L^2)."""
    s2 = (2 * math.pi / 500) ** 2 / 12
    assert encoder_variance(500) == pytest.approx(s2, rel=1e-15)
    v = odometry_variances(counts_per_rev=500, wheel_radius=0.04, half_track=0.08)
    assert v == {"x": pytest.approx(0.04 ** 2 * s2 / 2, rel=1e-15),
                 "psi": pytest.approx(0.04 ** 2 * s2 / (2 * 0.08 ** 2), rel=1e-15)}


def test_estimator_base_checks_and_description():
    with _raises(ConfigError, "estimator sample period dt must be a positive number of "
                              "seconds; got 0.0"):
        DirectEstimator(dt=0.0, **ODOMETRY)
    for dt in (math.nan, math.inf, -math.inf):
        with _raises(ConfigError, f"estimator sample period dt must be a positive number of "
                                  f"seconds; got {dt!r}"):
            DirectEstimator(dt=dt, **ODOMETRY)
    with _raises(ConfigError, "estimator sample period dt must be a positive number of "
                              "seconds; got '0.01'"):
        DirectEstimator(dt="0.01", **ODOMETRY)
    e = DirectEstimator(dt=DT, **ODOMETRY)
    assert e.batch == 1
    with _raises(ConfigError, "batch must be a positive number of robots; got 0"):
        e.reset(0)
    e.reset(3)
    assert e.batch == 3
    e.reset()
    assert e.batch == 1
    d = e.describe()
    assert (d["kind"], d["dt"]) == ("direct", DT)
    assert d["measurements"] == list(e.required_measurements)
    with pytest.raises(SimulationError, match=r"^DirectEstimator describes a compiled law and "
                                              r"has no update of its own"):
        e.update(0.0, {}, None)
    for cls, kwargs in ((ComplementaryEstimator, {"a": 0.8}), (KalmanTiltEstimator, KALMAN),
                        (DirectEstimator, {})):
        assert cls(dt=DT, **kwargs, **ODOMETRY).batch == 1


def test_sensor_names_measurements_and_commands_are_checked():
    assert check_sensor_names(["tilt", "gyro_pitch"]) == ("tilt", "gyro_pitch")
    with _raises(ConfigError, f"sensors must be measurement names from "
                              f"{list(MEASUREMENT_NAMES)}; got unknown ['lidar']"):
        check_sensor_names(["tilt", "lidar"])
    with _raises(ConfigError, "measurements must be a dict of sensor name -> array (N,); got "
                              "list"):
        check_measurements([1.0], ["tilt"], 2)
    with _raises(ConfigError, "estimator needs measurements ['tilt', 'gyro_pitch']; missing "
                              "['gyro_pitch'] (given ['tilt'])"):
        check_measurements({"tilt": [0.0, 0.0]}, ["tilt", "gyro_pitch"], 2)
    with _raises(ConfigError, "measurement 'tilt' must have shape (2,) (one value per robot); "
                              "got (3,)"):
        check_measurements({"tilt": [0.0, 0.0, 0.0]}, ["tilt"], 2)
    out = check_measurements({"tilt": 2, "gyro_pitch": [1, 2], "other": 5},
                             ["tilt", "gyro_pitch"], 2)
    assert list(out) == ["tilt", "gyro_pitch"]
    np.testing.assert_array_equal(out["tilt"], [2.0, 2.0])       # a scalar for every robot
    assert out["tilt"].dtype == np.float64 and out["gyro_pitch"].dtype == np.float64
    np.testing.assert_array_equal(check_command(None, 3), np.zeros((3, 2)))
    u = check_command([1, -2], 3)                                   # one command for all
    assert u.shape == (3, 2) and u.dtype == np.float64
    np.testing.assert_array_equal(u, [[1.0, -2.0]] * 3)
    np.testing.assert_array_equal(check_command([[1, 2]], 1), [[1.0, 2.0]])
    for bad, shape in (([1.0, 2.0, 3.0], "(3,)"), (np.zeros((2, 2)), "(2, 2)"),
                       (np.zeros((3, 2, 1)), "(3, 2, 1)")):
        with _raises(ConfigError, f"command must have shape (3, 2) (left, right per robot); "
                                  f"got {shape}"):
            check_command(bad, 3)


def test_observer_outputs_follow_the_sensors():
    """outputs_for_sensors: encoders give x and psi, gyros phi_dot and psi_dot, a tilt sensor
    or both accelerometer axes phi (the tilt sensor preferred); half a pair is refused."""
    assert outputs_for_sensors(["gyro_yaw"]) == (("psi_dot",), {})
    assert outputs_for_sensors(["accel_forward", "accel_up", "gyro_pitch"]) == (
        ("phi", "phi_dot"), {"phi": "accelerometer"})
    assert outputs_for_sensors(["tilt", "accel_forward", "accel_up"]) == (
        ("phi",), {"phi": "tilt"})
    assert outputs_for_sensors(["wheel_right", "wheel_left"]) == (("x", "psi"), {})
    assert outputs_for_sensors(SENSORS)[0] == tuple(
        n for n in STATE_NAMES if n in ("x", "psi", "phi", "phi_dot"))
    with _raises(ConfigError, "the observer needs both wheel encoders for x and psi; got only "
                              "['wheel_left']"):
        outputs_for_sensors(["wheel_left", "tilt"])
    for half in ("accel_forward", "accel_up"):
        with _raises(ConfigError, f"an accelerometer tilt needs both accel_forward and "
                                  f"accel_up; got only ['{half}']"):
            outputs_for_sensors([half, "gyro_pitch"])
    with _raises(ConfigError, "the observer needs at least one sensor; got []"):
        outputs_for_sensors([])
    with _raises(ConfigError, f"observer sensors must be measurement names from "
                              f"{list(MEASUREMENT_NAMES)}; got unknown ['lidar']"):
        outputs_for_sensors(["lidar"])


def test_observer_refuses_bad_models_and_noise_settings_with_the_whole_message():
    with _raises(ConfigError, "model must be a LinearModel; got dict"):
        _observer(model={})
    with _raises(ConfigError, f"observer sensors must be measurement names from "
                              f"{list(MEASUREMENT_NAMES)}; got unknown ['lidar']"):
        _observer(sensors=("lidar",))
    with _raises(ConfigError, "encoder outputs need wheel_radius and half_track (m); got "
                              "wheel_radius=0.05, half_track=None"):
        _observer(half_track=None)
    with _raises(ConfigError, f"process_covariance names must be state names "
                              f"{list(STATE_NAMES)}; got unknown ['theta']"):
        _observer(process_covariance={"theta": 1.0})
    for bad, shape in ((np.eye(5), "(5, 5)"), (np.full((6, 6), np.nan), "(6, 6)")):
        with _raises(ConfigError, f"process_covariance must be a finite (6, 6) matrix or a "
                                  f"mapping of state name to variance; got shape {shape}"):
            _observer(process_covariance=bad)
    asym = np.eye(6) * 1e-6
    asym[0, 1] = 1e-3
    indefinite = np.diag([1e-6, 1e-6, 1e-6, 1e-6, 1e-6, -1e-3])
    for bad in (asym, indefinite):
        with pytest.raises(ConfigError, match=r"^process_covariance must be symmetric positive "
                                              r"semi-definite; got eigenvalues \["):
            _observer(process_covariance=bad)
    with _raises(ConfigError, "measurement_variance must be a mapping of output name to "
                              "variance for ['x', 'psi', 'phi', 'phi_dot']; got list"):
        _observer(measurement_variance=[1.0])
    with _raises(ConfigError, "measurement_variance needs exactly the outputs ['x', 'psi', "
                              "'phi', 'phi_dot']; missing [], not measured ['v']"):
        _observer(measurement_variance={**VARIANCES, "v": 1.0})
    with _raises(ConfigError, "initial_state must be 6 finite numbers in STATE_NAMES order; "
                              "got shape (5,)"):
        _observer(initial_state=np.zeros(5))
    with _raises(ConfigError, "initial_state must be 6 finite numbers in STATE_NAMES order; "
                              "got shape (6,)"):
        _observer(initial_state=np.full(6, np.inf))


def test_observer_noise_matrices_initial_state_and_description():
    """A full (6, 6) process covariance is kept as its symmetric part (the given matrix,
    symmetric here); a tiny negative eigenvalue from rounding (-1e-13 of a matrix of scale
    1) is accepted; the initial state is kept relative to the operating point; the
    description has the outputs, the gain and the poles (as [re, im] pairs)."""
    Q = np.diag([1e-8, 1e-6, 1e-8, 1e-6, 1e-8, 1e-5])
    Q[1, 5] = Q[5, 1] = 1e-7
    obs = _observer(process_covariance=Q)
    np.testing.assert_array_equal(obs.Q, Q)
    rounding = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, -1e-13])
    assert _observer(process_covariance=rounding).Q[5, 5] == -1e-13
    init = np.array([0.1, 0.0, 0.2, 0.0, 0.05, 0.0])
    assert _observer(initial_state=init.tolist())._initial.tolist() == pytest.approx(
        (init - load_robot("lee_kaist").state_vector()).tolist(), abs=0)
    d = obs.describe()
    assert d["outputs"] == ["x", "psi", "phi", "phi_dot"] and d["kind"] == "linear_kalman"
    assert d["gain"] == obs.gain.tolist()
    assert d["poles"] == [[float(p.real), float(p.imag)] for p in obs.poles]
    assert obs.model is not None and obs.model.A.shape == (6, 6)
    assert obs.sensors == SENSORS
    assert (obs.wheel_radius, obs.half_track) == (R_WHEEL, L_HALF)
    gyro = _observer(sensors=("gyro_pitch", "gyro_yaw", "tilt", "wheel_left", "wheel_right"),
                     measurement_variance={**VARIANCES, "psi_dot": 1e-5})
    assert gyro.outputs == ("x", "psi", "psi_dot", "phi", "phi_dot")
    assert gyro.required_measurements == ("wheel_left", "wheel_right", "gyro_pitch",
                                          "gyro_yaw", "tilt")
    with pytest.raises(DesignError, match=r"^the state observer cannot be designed: measuring "
                                          r"\['phi_dot'\] \(from sensors \['gyro_pitch'\]\) "
                                          r"leaves the model of 'lee_kaist' unobservable "
                                          r"\(observability rank \d of 6\); add sensors that "
                                          r"measure the missing states \(encoders give x and "
                                          r"psi, a tilt sensor or accelerometer phi, gyros the "
                                          r"rates\)$"):
        _observer(sensors=("gyro_pitch",), measurement_variance={"phi_dot": 1e-6})


def test_observer_initial_state_is_kept_relative_to_its_operating_point(model):
    """On a Jacobian model about x = 0.5 m, psi = 0.2 rad, an initial estimate of all zeros
    is (-0.5, 0, -0.2, 0, 0, 0) from the operating point (the observer works in deviations)."""
    J = model.linearize(x_op={"x": 0.5, "psi": 0.2})
    obs = _observer(model=J, initial_state=np.zeros(6))
    np.testing.assert_array_equal(obs._initial, [-0.5, 0.0, -0.2, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(obs._x_op, [0.5, 0.0, 0.2, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(obs._initial, np.zeros(6) - J.state_vector())


def test_observer_process_covariance_tolerance_and_riccati_failure():
    """A full process covariance may have a negative eigenvalue down to -1e-12 x (1 + its
    largest entry) (rounding); -1e-12 at scale 1 is accepted, -2.5e-12 refused. Without any
    process noise the Riccati equation has no stabilising solution, and the message says
    which outputs and what to do. Without encoders the observer has no wheel geometry."""
    accepted = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, -1e-12])
    assert _observer(process_covariance=accepted).Q[5, 5] == -1e-12
    refused = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, -2.5e-12])
    with pytest.raises(ConfigError, match=r"^process_covariance must be symmetric positive "
                                          r"semi-definite"):
        _observer(process_covariance=refused)
    with pytest.raises(DesignError, match=r"^the observer's Riccati equation has no "
                                          r"stabilising solution for outputs \['x', 'psi', "
                                          r"'phi', 'phi_dot'\] \(.+\); give every state some "
                                          r"process variance$"):
        _observer(process_covariance={})
