"""Muhammad et al. (2013)'s 14 multiple-operating-point models and Lee, Kim and Kwak's printed LQR
loop (issue 2, items 5 and 7)."""

import numpy as np
import pytest

from tests.reference.muhammad2013 import A_TABLE, B_TABLE, MISPRINTED_B
from twipkit.model import load_model, load_robot

# The paper prints 4-5 significant digits, and its rounded normalised coefficients (eq. 7-9:
# 50.1606, 2.8849, ...) reproduce its own tables only to ~1.6e-4 relative (e.g. model 3's
# A(phi',phi): 50.1606 * sinc / (2.8849 - cos^2) = 26.0600 against the printed 26.0643).
# 5e-4 relative is "4 significant digits" with that slack, and still catches any wrong term.
RTOL = 5e-4

MODEL = load_model("muhammad2013")


@pytest.mark.parametrize("row", A_TABLE, ids=[f"model{r[0]}" for r in A_TABLE])
def test_sector_state_matrices_reproduce_muhammad2013(row):
    """Muhammad et al. 2013, eq. 10-11 / published-values.md, A_i table."""
    _, phi, phi_dot, a_v_phi, a_v_phid, a_pd_phi, a_pd_pd = row
    A = MODEL.sector_model(phi, phi_dot).A
    assert A[1, 4] == pytest.approx(-a_v_phi, rel=RTOL)
    assert A[1, 5] == pytest.approx(a_v_phid, rel=RTOL, abs=1e-9)
    assert A[5, 4] == pytest.approx(a_pd_phi, rel=RTOL)
    assert A[5, 5] == pytest.approx(-a_pd_pd, rel=RTOL, abs=1e-9)
    # kinematic rows, and a yaw channel decoupled from the rest (as printed)
    expected_zero = np.ones((6, 6), bool)
    expected_zero[[0, 2, 4], [1, 3, 5]] = False
    expected_zero[1, [4, 5]] = expected_zero[5, [4, 5]] = False
    assert np.all(A[expected_zero] == 0)
    assert A[0, 1] == A[2, 3] == A[4, 5] == 1


def test_model2_puts_the_rate_terms_into_the_phi_column():
    """Model 2 (phi_i = 0, phi_dot_i = 6): sin(phi) phi'^2 -> 36 phi (published-values.md).

    x'' gains 0.5642 * 36 / 1.8849 and phi'' loses 36 / 1.8849 (Muhammad et al. 2013, eq. 7, 9).
    """
    A1, A2 = MODEL.sector_model(0.0, 0.0).A, MODEL.sector_model(0.0, 6.0).A
    assert A2[1, 4] == pytest.approx(A1[1, 4] + 0.5642 * 36 / 1.8849, rel=RTOL)
    assert A2[5, 4] == pytest.approx(A1[5, 4] - 36 / 1.8849, rel=RTOL)
    assert A2[1, 5] == 0 and A2[5, 5] == 0


@pytest.mark.parametrize("pair", sorted(B_TABLE), ids=[f"B{a}_{b}" for a, b in sorted(B_TABLE)])
def test_sector_input_matrices(pair):
    b_v, b_psid, b_phid = B_TABLE[pair]
    phi = next(r[1] for r in A_TABLE if r[0] == pair[1]) if pair != (1, 2) else 0.0
    B = MODEL.sector_model(phi, 0.0).B
    ours = np.array([B[1, 0], B[3, 1], -B[5, 0]])
    np.testing.assert_allclose(B[:, 0] * [1, 1, -1, -1, 1, 1], B[:, 1])  # wheel symmetry
    if pair in MISPRINTED_B:
        # The printed B11/B12 do not follow from the paper's own equations (7)-(9): at
        # phi = 5 pi/18 they give B(v) = (1.6738 + 0.3145 cos) / (2.8849 - cos^2) = 0.759 per
        # wheel and B(phi') = (1.6079 + 2.9667 cos) / (2.8849 - cos^2) = 1.422. We assert
        # our value and that the print differs.
        assert ours[0] == pytest.approx(0.759, rel=1e-3)
        assert ours[2] == pytest.approx(1.422, rel=1e-3)
        assert abs(ours[0] - b_v) / b_v > 0.03 and abs(ours[2] - b_phid) / b_phid > 0.1
        assert ours[1] == pytest.approx(b_psid, rel=RTOL)  # the yaw entry is printed right
    else:
        np.testing.assert_allclose(ours, [b_v, b_psid, b_phid], rtol=RTOL)


def test_jacobian_differs_from_sector_away_from_upright():
    """A Jacobian about phi = 10 deg is not the sector model: the paper's models are secants."""
    jac = MODEL.linearize({"phi": np.pi / 18}).A
    sec = MODEL.sector_model(np.pi / 18, 0.0).A
    assert not np.isclose(jac[5, 4], sec[5, 4], rtol=1e-3)
    np.testing.assert_allclose(MODEL.linearize().A, MODEL.sector_model(0.0, 0.0).A, atol=1e-12)


def test_lee_kaist_printed_lqr_gain_on_its_printed_model():
    """Lee, Kim and Kwak's printed LQR gain [3.1623, 4.1756, 1.5811, 0.7481, 11.7320, 2.0908] on its
    printed (A, B), against its printed closed-loop poles.

    Only one sign pattern stabilises (every gain acting against its state). With it the yaw
    pair comes out within 1 % of the printed (-44.1030, -2.2389); the tilt/drive poles within
    8 % (we get -10.84 +/- 8.18i and -1.23 +/- 0.73i against -11.4653 +/- 7.3506i and
    -1.1780 +/- 0.8080i). Rounding of the printed 4-digit A and B moves them by far less
    (~0.1 %), so the paper's gain was computed on a model more precise than, or different
    from, the one it prints; the second row's 2.0988 does not explain it either.
    """
    lin = load_robot("lee_kaist")
    k = np.array([3.1623, 4.1756, 1.5811, 0.7481, 11.7320, 2.0908])
    K = -np.vstack([k, k])
    K[1, 2:4] = -K[0, 2:4]  # yaw gains change sign between the wheels
    poles = np.linalg.eigvals(lin.A - lin.B @ K)
    assert poles.real.max() < 0
    printed = {
        "yaw": [-44.1030, -2.2389],
        "drive": [-11.4653 + 7.3506j, -11.4653 - 7.3506j, -1.1780 + 0.8080j, -1.1780 - 0.8080j],
    }
    for group, tol in (("yaw", 0.01), ("drive", 0.08)):
        for p in printed[group]:
            nearest = poles[np.argmin(np.abs(poles - p))]
            assert abs(nearest - p) / abs(p) < tol, (group, p, nearest)
