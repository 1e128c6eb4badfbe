"""Verdict logic of the paper reproductions: four verdicts, matrices as one claim, Monte Carlo
rates with Wilson intervals, numbers printed to the precision they deserve."""

import math

import pytest

from twipkit.errors import ConfigError
from twipkit.studies.claims import (
    DIFFERS,
    NOT_APPLICABLE,
    NOT_REPRODUCED,
    REPRODUCED,
    Claim,
    compare_bool,
    compare_number,
    compare_rate,
    format_difference,
    format_number,
    matrix_claim,
    tally,
    tally_text,
    value_text,
    wilson_interval,
)


def test_within_tolerance_is_reproduced():
    c = compare_number("settling", 8.5, 8.9, unit="s", rel_tol=0.1)
    assert c.verdict == REPRODUCED and c.reproduced and "10 %" in c.reason


def test_outside_tolerance_differs_with_the_difference_beside_it():
    c = compare_number("overshoot", 12.8, 16.0, unit="%", rel_tol=0.1)
    assert c.verdict == DIFFERS and c.difference == "+25 %"
    c = compare_number("overshoot", 12.8, 6.4, unit="%", abs_tol=1.0)
    assert c.verdict == DIFFERS and c.difference == "-50 %"
    # past 1000 % a ratio, never "+132681248.4%"
    c = compare_number("scalar Q", 3.4459e10, 4.57e16, rel_tol=0.01)
    assert c.difference == "1.3e6x"


def test_zero_paper_value_uses_absolute_difference():
    c = compare_number("orientation overshoot", 0.0, 0.5, unit="%", abs_tol=0.1)
    assert c.verdict == DIFFERS and c.difference == "+0.5 %"
    assert compare_number("x", 0.0, 0.05, unit="%", abs_tol=0.1).verdict == REPRODUCED
    # no negative zero reaches the report
    assert compare_number("x", 0.0, -0.0, abs_tol=0.1).ours == 0.0
    assert math.copysign(1.0, compare_number("x", 0.0, -0.0, abs_tol=0.1).ours) == 1.0


def test_missing_value_is_not_reproduced():
    for ours in (None, math.nan, math.inf):
        c = compare_number("settling", 10.5, ours, unit="s", rel_tol=0.1)
        assert c.verdict == NOT_REPRODUCED and c.ours is None


def test_tolerance_is_required():
    with pytest.raises(ConfigError, match="a tolerance"):
        compare_number("x", 1.0, 1.0)


def test_boolean_claims_and_untestable_ones():
    assert compare_bool("falls", True, True).verdict == REPRODUCED
    assert compare_bool("falls", True, False).verdict == NOT_REPRODUCED
    assert compare_bool("falls", True, None, reason="it never stood").verdict == NOT_APPLICABLE
    with pytest.raises(ConfigError, match="verdict must be one of"):
        Claim("x", 1, 1, "", "differs by 3 %", "")


def test_a_matrix_is_one_claim_decided_by_its_worst_entry():
    entries = [compare_number(f"a{i}", 1.0, 1.0 + 1e-4 * i, rel_tol=5e-4) for i in range(4)]
    entries += [compare_number("zero", 0.0, -0.0, abs_tol=1e-9)]     # structural zero
    m = matrix_claim("A", entries)
    assert m.verdict == REPRODUCED and m.claim == "A"
    assert len(m.entries) == 5 and m.uncounted == 1
    assert "worst a3" in m.reason and "not counted" in m.reason
    entries.append(compare_number("bad", 2.0, 2.5, rel_tol=5e-4))
    m = matrix_claim("A", entries, by_construction=[compare_number("N", 1.0, 1.0,
                                                                   rel_tol=1e-3)])
    assert m.verdict == DIFFERS and m.ours == 2.5 and m.difference == "+25 %"
    assert m.uncounted == 2 and len(m.entries) == 7
    assert tally([m]) == {REPRODUCED: 0, DIFFERS: 1, NOT_REPRODUCED: 0, NOT_APPLICABLE: 0}
    assert tally_text([m, entries[0]]) == "1 reproduced, 1 differ"


def test_wilson_interval_matches_the_textbook_values():
    # Wilson (1927) / Agresti & Coull (1998): 30 of 30 -> (0.886, 1); 15 of 30 -> (0.332,
    # 0.668) at 95 %
    # the textbook prints 4 decimals: within half a unit of the last digit
    lo, hi = wilson_interval(30, 30)
    assert lo == pytest.approx(0.8865, abs=5e-5) and hi == 1.0
    lo, hi = wilson_interval(15, 30)
    assert (lo, hi) == pytest.approx((0.3315, 0.6685), abs=5e-5)
    with pytest.raises(ConfigError):
        wilson_interval(4, 3)


def test_stochastic_claims_need_a_monte_carlo_and_report_its_interval():
    with pytest.raises(ConfigError, match="at least 30"):
        compare_rate("P balances", True, 3, 3, what="balanced")
    assert compare_rate("P balances", True, 40, 40, what="balanced").verdict == REPRODUCED
    assert compare_rate("P balances", True, 2, 40, what="balanced").verdict == NOT_REPRODUCED
    c = compare_rate("P balances", True, 20, 40, what="balanced")
    assert c.verdict == DIFFERS and c.difference == "sometimes"
    assert c.ours == "balanced 20/40" and "95 % interval" in c.reason
    assert c.interval[0] < 0.5 < c.interval[1]


def test_numbers_print_to_the_precision_they_deserve():
    assert format_number(13.928371486058882, "s") == "13.9 s"
    assert format_number(-0.0) == "0"
    assert format_number(4.6e16, "N m") == "4.6e16 N m"
    assert format_number(None) == "\u2014" and format_number(True) == "yes"
    # as many figures as the paper printed: 5.02 beside 5.02, not 5.019
    assert value_text(5.019, "", 5.02) == "5.02"
    assert value_text(26.61183, "", 26.6118) == "26.6118"
    assert format_difference(8.5, -90.0) == "-11x"
    # negligible magnitudes in units a reader judges by eye print as a bound, not a number
    assert format_number(4.01e-6, "%") == "< 0.001 %"
    assert format_number(-4e-6, "%") == "> -0.001 %"
    assert format_number(2e-5, "rad/s") == "< 0.0001 rad/s"
    assert format_number(0.0012, "%") == "0.0012 %"          # at the bound: a number
    assert format_number(2.5e-5) == "2.5e-5"                  # no unit: no bound
    assert format_number(1e-6, "%", floor=1e-9) == "1e-6 %"
    assert format_difference(1.0, 1.0 + 4e-8) == "< 0.001 %"


def test_a_printed_zero_within_its_precision_is_not_the_matrix_s_worst_entry():
    # F2 printed as 0.0000 x 1e10 (the Q-parameterisation paper, section 4): ours 3600 is
    # within the printout's precision (5e5), so it has no relative distance and the
    # headline is the entry with the largest relative distance (0.0005e10 vs 0.00052e10)
    zero = compare_number("F2 on X", 0.0, 3600.0, abs_tol=5e5, printed="0.0000 x 1e10")
    near = compare_number("F2 on v", 5e6, 5.2e6, abs_tol=5e5, printed="0.0005 x 1e10")
    m = matrix_claim("F2", [zero, near])
    assert m.verdict == REPRODUCED and m.paper == 5e6 and m.printed == "0.0005 x 1e10"
    assert "worst F2 on v" in m.reason
    # outside its tolerance a printed zero is worse than any relative miss
    bad = compare_number("F2 on X", 0.0, 9e5, abs_tol=5e5)
    far = compare_number("F2 on v", 5e6, 9e6, abs_tol=5e5)
    assert matrix_claim("F2", [far, bad]).ours == 9e5


def test_the_report_shows_the_paper_s_value_as_printed(tmp_path):
    from twipkit.report.document import claims_markdown
    from twipkit.studies.claims import paper_text

    c = compare_number("F2 on X", 0.0, 3600.0, abs_tol=5e5, printed="0.0000 x 1e10")
    assert paper_text(c) == "0.0000 x 1e10" and c.to_dict()["printed"] == "0.0000 x 1e10"
    row = claims_markdown([c]).splitlines()[-1]
    assert row.split("|")[2].strip() == "0.0000 x 1e10"
    # without a printed form the number is shown as before
    assert paper_text(compare_number("t", 8.5, 8.9, unit="s", rel_tol=0.1)) == "8.5 s"
