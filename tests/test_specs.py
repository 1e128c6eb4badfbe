"""Specifications -> poles (Muhammad et al. 2013, eq. 24-26; Q-parameterisation paper (2016), s.
4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.control.specs import (
    MUHAMMAD2013_EXTRA_FACTORS,
    QPARAM2016_EXTRA_FACTORS,
    damping_from_overshoot,
    design_spec,
    overshoot_from_damping,
    settling_factor,
)
from twipkit.errors import DesignError


def test_muhammad2013_spec():
    # Muhammad et al. 2013, section IV / published-values.md: 10 %, 10 s -> zeta 0.5912, omega_n
    # 0.6767, poles -0.4 +/- 0.5458j, other poles -4, -4, -8, -8. The paper prints 4 digits; ours
    # omega_n is 0.67664 (the paper rounds to 0.6767), so compare to 2e-4 relative.
    s = design_spec(overshoot=10, settling_time=10)
    assert s.zeta == pytest.approx(0.5912, abs=5e-5)
    assert s.omega_n == pytest.approx(0.6767, rel=2e-4)
    # printed to 4 decimals: within half a unit of the last digit (ours 0.545751 -> 0.5458)
    np.testing.assert_allclose(s.dominant_poles, [-0.4 + 0.5458j, -0.4 - 0.5458j], atol=5e-5)
    np.testing.assert_allclose(s.poles(MUHAMMAD2013_EXTRA_FACTORS)[2:], [-4, -4, -8, -8],
                               atol=1e-12)


def test_qparam2016_variant_rounds_zeta():
    # the Q-parameterisation paper (2016), section 4: zeta rounded to 0.6, 0.1 s -> omega_n 66.67,
    # -40 +/- 53.33j, remaining poles -240, -400.
    s = design_spec(overshoot=10, settling_time=0.1, zeta_decimals=1)
    assert s.zeta == 0.6
    assert s.omega_n == pytest.approx(66.67, rel=1e-4)
    # printed to 2 decimals: half a unit of the last digit (ours 53.3333)
    np.testing.assert_allclose(s.poles(QPARAM2016_EXTRA_FACTORS),
                               [-40 + 53.33j, -40 - 53.33j, -240, -400], atol=5e-3)


def test_overshoot_round_trip_and_rules():
    for mp in (1.0, 5.0, 10.0, 25.0, 60.0):
        assert overshoot_from_damping(damping_from_overshoot(mp)) == pytest.approx(mp, rel=1e-12)
    assert settling_factor(zeta=0.5, criterion=0.05) == 3.0
    env = settling_factor(zeta=0.5, criterion=0.02, rule="envelope")
    assert env == pytest.approx(math.log(1 / (0.02 * math.sqrt(0.75))), rel=1e-12)
    s = design_spec(overshoot=10, settling_time=2, criterion=0.01, rule="envelope")
    assert s.sigma * 2 == pytest.approx(settling_factor(zeta=s.zeta, criterion=0.01,
                                                        rule="envelope"))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"overshoot": 0, "settling_time": 1}, "overshoot must be a percentage"),
    ({"overshoot": 100, "settling_time": 1}, "overshoot must be a percentage"),
    ({"overshoot": 10, "settling_time": -1}, "settling time must be a positive"),
    ({"overshoot": 10, "settling_time": 1, "criterion": 0.1}, "textbook settling rule"),
    ({"overshoot": 10, "settling_time": 1, "rule": "exact"}, "settling rule must be"),
    ({"overshoot": 99.9, "settling_time": 1, "zeta_decimals": 0}, "rounding zeta"),
])
def test_bad_specs(kwargs, match):
    with pytest.raises(DesignError, match=match):
        design_spec(**kwargs)


def test_bad_extra_factor():
    with pytest.raises(DesignError, match="extra pole factors must be positive"):
        design_spec(overshoot=10, settling_time=1).poles([-2])


# ------------------------------------------------------------------ the edges of each range
@pytest.mark.parametrize("zeta", [0.0, 1.0, 1.5, -0.1])
def test_overshoot_from_damping_refuses_zeta_outside_the_open_unit_interval(zeta):
    with pytest.raises(DesignError, match="strictly between 0 and 1"):
        overshoot_from_damping(zeta)


@pytest.mark.parametrize("criterion", [0.0, 1.0, 1.5])
def test_envelope_settling_rule_refuses_bands_outside_0_1(criterion):
    with pytest.raises(DesignError, match=r"fraction in \(0, 1\)"):
        settling_factor(zeta=0.5, criterion=criterion, rule="envelope")


def test_textbook_settling_factor_is_4_for_2_percent_and_3_for_5_percent():
    # Muhammad et al. 2013, eq. 26: ts = 4 / (zeta omega_n) for 2 %; 3 for the 5 % band
    assert settling_factor(zeta=0.5) == 4
    assert settling_factor(zeta=0.5, criterion=0.05) == 3


def test_extra_pole_factors_must_be_positive_and_the_poles_are_real_multiples():
    s = design_spec(overshoot=10, settling_time=10)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(DesignError, match="must be positive"):
            s.poles([bad])
    # factors in (0, 1] are allowed: a real pole between the pair's real part and the axis
    poles = s.poles([0.5, 1.0, 4.0])
    assert poles.dtype == complex and poles.shape == (5,)
    np.testing.assert_array_equal(poles[2:], [-0.5 * s.sigma + 0j, -s.sigma + 0j,
                                              -4 * s.sigma + 0j])
    assert s.poles([]).dtype == complex


@pytest.mark.parametrize("settling_time", [0, 0.0, -1.0])
def test_design_spec_refuses_a_zero_or_negative_settling_time(settling_time):
    with pytest.raises(DesignError, match="positive number of seconds"):
        design_spec(overshoot=10, settling_time=settling_time)


def test_design_spec_keeps_what_was_asked_and_refuses_rounding_zeta_to_1():
    s = design_spec(overshoot=10, settling_time=2.5, criterion=0.05, rule="envelope")
    assert (s.overshoot, s.settling_time, s.criterion, s.rule) == (10.0, 2.5, 0.05, "envelope")
    assert isinstance(s.overshoot, float) and isinstance(s.criterion, float)
    # 0.01 % overshoot needs zeta = 0.946, which rounds to 1 with no decimals: refused
    with pytest.raises(DesignError, match="not in \\(0, 1\\)"):
        design_spec(overshoot=0.01, settling_time=1.0, zeta_decimals=0)
    # ... and to 0.9 with one decimal (below 1): allowed
    assert design_spec(overshoot=0.01, settling_time=1.0, zeta_decimals=1).zeta == 0.9
