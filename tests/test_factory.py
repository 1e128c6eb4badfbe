"""Building controllers and estimators from configuration dicts."""

import numpy as np
import pytest

from twipkit.control.factory import build_controller, build_estimator, parse_pole
from twipkit.control.state_feedback import design_from_gains
from twipkit.errors import ConfigError, DesignError
from twipkit.estimation.direct import DirectEstimator
from twipkit.model import load_model
from twipkit.sim.engine import ControllerSteps

MODEL = load_model("muhammad2013")


def test_parse_pole_forms():
    assert parse_pole("-0.4+0.5458j") == complex(-0.4, 0.5458)
    assert parse_pole([-0.4, -0.5458]) == complex(-0.4, -0.5458)
    assert parse_pole(-4) == -4 and parse_pole(complex(1, 2)) == complex(1, 2)


def test_spec_and_explicit_poles_give_the_same_design():
    a = build_controller(MODEL, {"kind": "pole-placement", "overshoot": 10, "settling": 10},
                         1e-3)
    b = build_controller(MODEL, {"kind": "pole-placement", "poles": [
        [-0.4, 0.5458], [-0.4, -0.5458], -4, -4, -8, -8]}, 1e-3)
    # Muhammad et al. 2013, eq. 24-26 round the dominant pair to 4 digits: -0.4 +/- 0.5458j
    assert a.design.K == pytest.approx(b.design.K, rel=1e-3)


@pytest.mark.parametrize(
    ("config", "error", "message"),
    [
        ({}, ConfigError, "missing key 'kind'"),
        ({"kind": "fuzzy"}, ConfigError, "unknown kind 'fuzzy'"),
        ({"kind": "lqr", "q": {"phi": 1}, "gain": 3}, ConfigError, "unknown option 'gain'"),
        ({"kind": "lqr"}, ConfigError, "'q' must be a table"),
        ({"kind": "pole-placement", "method": "sector", "at": {"x": 1.0}, "poles": [-1] * 6},
         ConfigError, "scheduled on phi and phi_dot"),
        ({"kind": "pid", "gains": "P"}, ConfigError, "battery_voltage"),
        ({"kind": "pid", "gains": {"kp": 1, "kx": 2}}, ConfigError, "unknown option 'kx'"),
        ({"kind": "qparam", "q": "huge"}, ConfigError, "q must be"),
        ({"kind": "lqr", "q": {"phi": 1, "x": 1, "psi": -1}}, DesignError, "psi"),
    ],
)
def test_bad_configurations(config, error, message):
    with pytest.raises(error, match=message):
        build_controller(MODEL, config, 1e-3)


def test_estimators_none_complementary_defaults_and_bad_kinds():
    assert build_estimator(MODEL, None, 1e-3, ()) is None
    comp = build_estimator(MODEL, {"kind": "complementary"}, 0.01,
                           ("accel_forward", "accel_up", "gyro_pitch", "wheel_left",
                            "wheel_right"))
    from twipkit.estimation.complementary import ComplementaryEstimator

    assert isinstance(comp, ComplementaryEstimator) and comp.dt == 0.01
    d = comp.describe()
    # without a or tau the factory takes the Arduino adaptive-PD paper's a = 0.80 (section
    # 4.2); tau follows from a = tau / (tau + dt): 0.8 * 0.01 / 0.2 = 0.04 s
    assert d["kind"] == "complementary" and d["a"] == 0.80
    assert d["tau"] == pytest.approx(0.80 * 0.01 / (1 - 0.80), rel=1e-12)
    with pytest.raises(ConfigError, match="noise variances are physics"):
        build_estimator(MODEL, {"kind": "kalman"}, 0.01, ())
    with pytest.raises(ConfigError, match="unknown kind 'ekf'"):
        build_estimator(MODEL, {"kind": "ekf"}, 0.01, ())


# ------------------------------------------------------------------ a given gain
LINEAR = load_model("lee_kaist")      # Lee, Kim and Kwak's published linear model (no params)
# Lee, Kim and Kwak (KAIST), eq. 8 with the sign pattern that stabilises the printed model (rows
# left, right)
K_LEE_KAIST = np.array([[-3.1623, -4.1756, -1.5811, -0.7481, -11.732, -2.0988],
                        [-3.1623, -4.1756, 1.5811, 0.7481, -11.732, -2.0908]])


def assert_tracks(lin, design):
    """The closed loop's equilibrium for r = (0.7 m, 0, 0.3 rad, 0, 0, 0) is r itself."""
    r = np.array([0.7, 0.0, 0.3, 0.0, 0.0, 0.0])
    x_ss = np.linalg.solve(lin.A - lin.B @ design.K, -lin.B @ design.N @ r)
    # a 6x6 solve on a stable closed loop: 1e-9 of the 0.7 m reference
    np.testing.assert_allclose(x_ss, r, atol=1e-9)


def test_state_feedback_runs_the_given_gain():
    """kind state-feedback: K as given; N by eq. 21 (the designs' default) unless given or
    told otherwise; closed-loop poles eig(A - B K) on the model's linearisation."""
    ctrl = build_controller(LINEAR, {"kind": "state-feedback", "K": K_LEE_KAIST.tolist()}, 5e-3)
    d = ctrl.design
    lin = LINEAR.linearize()
    np.testing.assert_array_equal(d.K, K_LEE_KAIST)
    # N's defining property (Muhammad et al. 2013, eq. 18-21): the closed loop
    # 0 = (A - B K) x + B N r rests at x = r for references on the states that can rest
    # anywhere (x and psi)
    assert_tracks(lin, d)
    np.testing.assert_allclose(np.sort_complex(d.closed_loop_poles),
                               np.sort_complex(np.linalg.eigvals(lin.A - lin.B @ K_LEE_KAIST)),
                               rtol=1e-12)
    assert d.closed_loop_poles.real.max() < 0        # the printed gain stabilises it
    assert (ctrl.kind, d.method, d.reference_scaling) == ("state-feedback", "given", "eq21")
    assert ctrl.describe()["kind"] == "state-feedback"
    # u = -K x + N r, per robot
    x = np.array([[0.1, 0.0, 0.05, 0.0, 0.02, -0.1]])
    np.testing.assert_allclose(ControllerSteps(ctrl).step(0.0, x, np.zeros((1, 6))),
                               -x @ K_LEE_KAIST.T,
                               rtol=1e-12)

    N = np.arange(12.0).reshape(2, 6)
    given = build_controller(LINEAR, {"kind": "state-feedback", "K": K_LEE_KAIST.tolist(),
                                      "N": N.tolist()}, 5e-3).design
    np.testing.assert_array_equal(given.N, N)
    assert given.reference_scaling == "given"
    steady = build_controller(LINEAR, {"kind": "state-feedback", "K": K_LEE_KAIST.tolist(),
                                       "reference_scaling": "steady-state"}, 5e-3).design
    assert steady.reference_scaling == "steady-state"
    assert_tracks(lin, steady)


def test_design_from_gains_matches_a_designed_gain():
    """Feeding an LQR's own K back gives the LQR's N and poles (one mechanism for both)."""
    lqr = build_controller(MODEL, {"kind": "lqr", "q": {"x": 1, "psi": 1, "phi": 100}},
                           1e-3).design
    given = design_from_gains(lqr.model, lqr.K)
    np.testing.assert_allclose(given.N, lqr.N, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(given.closed_loop_poles, lqr.closed_loop_poles, rtol=1e-9)
    assert given.form == lqr.form == "deviation"


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({}, ConfigError, "missing option 'K'"),
        ({"K": [[1, 2, 3]]}, DesignError, r"gain K must be a \(2, 6\) matrix \(rows left, "
                                          r"right; .* got shape \(1, 3\)"),
        ({"K": [[1] * 6, [1] * 5]}, DesignError, r"gain K must be a \(2, 6\) matrix of numbers"),
        ({"K": [[1] * 6, ["a"] * 6]}, DesignError, "gain K must be a"),
        ({"K": [[1] * 6] * 2, "N": [[0] * 6]}, DesignError,
         r"reference gain N must be a \(2, 6\) matrix"),
        ({"K": [[1] * 6] * 2, "N": [[0] * 6] * 2, "reference_scaling": "eq21"}, ConfigError,
         "give N or reference_scaling"),
        ({"K": [[1] * 6] * 2, "gain": 1}, ConfigError, "unknown option 'gain'"),
        ({"K": [[1] * 6] * 2, "reference_scaling": "exact"}, DesignError,
         "reference scaling must be"),
    ],
)
def test_state_feedback_configuration_errors(options, error, message):
    with pytest.raises(error, match=message):
        build_controller(LINEAR, {"kind": "state-feedback", **options}, 5e-3)


def test_design_from_gains_rejects_a_wrong_shape():
    with pytest.raises(DesignError, match=r"\(2, 6\) matrix .* got shape \(6,\)"):
        design_from_gains(LINEAR.linearize(), np.ones(6))
    with pytest.raises(DesignError, match="must be finite"):
        design_from_gains(LINEAR.linearize(), np.full((2, 6), np.nan))


# ------------------------------------------------------------------ estimators
LEE_KAIST_KEYS = ("tilt", "gyro_pitch", "gyro_yaw", "wheel_left", "wheel_right")


def test_direct_estimator_on_a_published_linear_model_takes_geometry_from_options():
    est = build_estimator(LINEAR, {"kind": "direct", "tilt_source": "tilt",
                                   "wheel_radius": 0.073, "half_track": 0.15}, 5e-3,
                          LEE_KAIST_KEYS)
    assert isinstance(est, DirectEstimator)
    assert (est.odometry.radius, est.odometry.half_track) == (0.073, 0.15)
    # a physical robot's own geometry is used
    phys = build_estimator(MODEL, {"kind": "direct"}, 5e-3, LEE_KAIST_KEYS)
    assert phys.odometry.radius == MODEL.params.wheel_radius
    # the other odometry estimators take the same options
    comp = build_estimator(LINEAR, {"kind": "complementary", "wheel_radius": 0.073,
                                    "half_track": 0.15}, 5e-3, LEE_KAIST_KEYS)
    assert comp.odometry.radius == 0.073
    # no encoders, no geometry needed
    assert build_estimator(LINEAR, {"kind": "direct", "encoders": False}, 5e-3,
                           LEE_KAIST_KEYS).odometry is None


@pytest.mark.parametrize(
    ("model", "options", "message"),
    [
        (LINEAR, {}, r"published linear model without wheel geometry; .* needs wheel_radius "
                     r"and half_track \(m\) in the estimator options"),
        (LINEAR, {"wheel_radius": 0.07}, "together; got wheel_radius without half_track"),
        (LINEAR, {"wheel_radius": 0.07, "half_track": -1}, "half_track must be a positive"),
        (MODEL, {"wheel_radius": 0.07, "half_track": 0.2},
         "has its own wheel radius and half track"),
    ],
)
def test_estimator_geometry_errors(model, options, message):
    with pytest.raises(ConfigError, match=message):
        build_estimator(model, {"kind": "direct", **options}, 5e-3, LEE_KAIST_KEYS)
