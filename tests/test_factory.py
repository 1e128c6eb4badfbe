"""Building controllers and estimators from configuration dicts."""

import pytest

from twipkit.control.factory import build_controller, build_estimator, parse_pole
from twipkit.errors import ConfigError, DesignError
from twipkit.model import load_model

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
    # seed 000 eq. 24-26 round the dominant pair to 4 digits: -0.4 +/- 0.5458j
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


def test_estimators():
    assert build_estimator(MODEL, None, 1e-3, ()) is None
    comp = build_estimator(MODEL, {"kind": "complementary"}, 0.01,
                           ("accel_forward", "accel_up", "gyro_pitch", "wheel_left",
                            "wheel_right"))
    assert comp is not None
    with pytest.raises(ConfigError, match="noise variances are physics"):
        build_estimator(MODEL, {"kind": "kalman"}, 0.01, ())
    with pytest.raises(ConfigError, match="unknown kind 'ekf'"):
        build_estimator(MODEL, {"kind": "ekf"}, 0.01, ())
