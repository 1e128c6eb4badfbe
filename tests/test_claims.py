"""Verdict logic of the paper reproductions (issue 5, item 6)."""

import math

import pytest

from twipkit.errors import ConfigError
from twipkit.studies.claims import NOT_REPRODUCED, REPRODUCED, compare_bool, compare_number


def test_within_tolerance_is_reproduced():
    c = compare_number("settling", 8.5, 8.9, unit="s", rel_tol=0.1)
    assert c.verdict == REPRODUCED and c.reproduced and "rel 0.1" in c.reason


def test_outside_tolerance_differs_by_relative_amount():
    c = compare_number("overshoot", 12.8, 16.0, unit="%", rel_tol=0.1)
    assert c.verdict == "differs by +25.0%"
    c = compare_number("overshoot", 12.8, 6.4, unit="%", abs_tol=1.0)
    assert c.verdict == "differs by -50.0%"


def test_zero_paper_value_uses_absolute_difference():
    c = compare_number("orientation overshoot", 0.0, 0.5, unit="%", abs_tol=0.1)
    assert c.verdict == "differs by +0.5 %"
    assert compare_number("x", 0.0, 0.05, unit="%", abs_tol=0.1).verdict == REPRODUCED


def test_missing_value_is_not_reproduced():
    for ours in (None, math.nan, math.inf):
        c = compare_number("settling", 10.5, ours, unit="s", rel_tol=0.1)
        assert c.verdict == NOT_REPRODUCED and c.ours is None


def test_tolerance_is_required():
    with pytest.raises(ConfigError, match="a tolerance"):
        compare_number("x", 1.0, 1.0)


def test_boolean_claims():
    assert compare_bool("falls", True, True).verdict == REPRODUCED
    assert compare_bool("falls", True, False).verdict == NOT_REPRODUCED
    assert compare_bool("falls", True, None).verdict == NOT_REPRODUCED
