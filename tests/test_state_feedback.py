"""State feedback: Muhammad et al. (2013)'s K_i and N_i, MIMO placement, LQR, reference scaling,
controller.

Published values: Muhammad et al. 2013 section III.2 (A_i, B_i) and section IV
(K_i, N_i), as cleaned up in /work/shared/reference/published-values.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.closed_loop import balance
from twipkit.control.state_feedback import (
    MUHAMMAD2013_DRIVE_POLES,
    MUHAMMAD2013_YAW_POLES,
    StateFeedbackController,
    lqr,
    pole_placement,
    pole_placement_decoupled,
    pole_placement_mimo,
    reference_gain,
    split_poles,
)
from twipkit.errors import ConfigError, DesignError, SimulationError
from twipkit.model.linear import LinearModel, discretize_zoh
from twipkit.sim.engine import ControllerSteps
from twipkit.studies.published.muhammad2013 import K as K_TABLE
from twipkit.studies.published.muhammad2013 import N as N_TABLE

# ------------------------------------------------------------- tables of Muhammad et al. 2013
# (A(v,phi), A(v,phi'), A(phi',phi), A(phi',phi')) magnitudes; signs per published-values.md:
# A(v,phi) negative (model 2: positive, its phi'^2 terms moved into the phi column),
# A(v,phi') positive, A(phi',phi) positive, A(phi',phi') negative.
# Model 2 is not printed in the table; (5.5712, 7.5127) follow from Muhammad et al. 2013, eq. 7-9 at
# phi = 0, phi' = 6 ((-9.81 + 0.5642*36)/1.8849 and (50.1606 - 36)/1.8849).
A_ROWS = [
    (-5.2045, 0, 26.6118, 0), (5.5712, 0, 7.5127, 0),
    (-5.02, 0, 26.0643, 0), (-5.02, 0.3069, 26.0643, -0.5358),
    (-4.5114, 0, 24.5483, 0), (-4.5114, 0.5784, 24.5483, -0.9632),
    (-3.8001, 0, 22.4366, 0), (-3.8001, 0.7929, 22.4366, -1.217),
    (-3.011, 0, 20.0978, 0), (-3.011, 0.9469, 20.0978, -1.2856),
    (-2.2394, 0, 17.8138, 0), (-2.2394, 1.0492, 17.8138, -1.1953),
    (-1.5395, 0, 15.7435, 0), (-1.5395, 1.1126, 15.7435, -0.986),
]
# (B(v), B(psi'), B(phi')) per wheel, models 2i+1 and 2i+2 share them.
B_ROWS = [(1.0549, 2.7633, 2.4270), (1.0357, 2.6834, 2.3652), (0.9840, 2.4772, 2.1958),
          (0.9116, 2.2163, 1.9566), (0.8332, 1.9627, 1.6886), (0.7290, 1.7496, 1.6295),
          (0.6949, 1.5876, 1.1732)]
# Printed gains (Muhammad et al. 2013, section IV), order (phi', phi, psi', psi, v, x), magnitudes.
K_PRINTED = np.array(K_TABLE)
N_PRINTED = np.array(N_TABLE)
PRINTED_ORDER = [5, 4, 3, 2, 1, 0]  # (phi', phi, psi', psi, v, x) -> state indices
# The printed entries have 4-5 significant digits (e.g. A = 5.02, 1.217), so gains computed
# from them agree with the printed gains to about 1e-4 relative (max observed 2.1e-4);
# 5e-4 is "4 significant digits" with a margin for the rounding of the inputs.
RTOL_PRINTED = 5e-4


def published_model(i: int, *, b_override: tuple[float, float, float] | None = None
                    ) -> LinearModel:
    """Muhammad et al. (2013)'s model i (1-based) from the printed A_i, B_i."""
    avp, avw, awp, aww = A_ROWS[i - 1]
    bv, bpsi, bw = b_override or B_ROWS[(i - 1) // 2]
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1, 4], A[1, 5], A[5, 4], A[5, 5] = avp, avw, awp, aww
    B = np.array([[0, 0], [bv, bv], [0, 0], [-bpsi, bpsi], [0, 0], [-bw, -bw]])
    return LinearModel(A=A, B=B, E=None, operating_point={}, operating_input=np.zeros(2),
                       method="sector", robot="muhammad2013",
                       source=f"Muhammad et al. 2013, eq. 10-11, model {i}")


def printed(row: np.ndarray) -> np.ndarray:
    return np.abs(row[PRINTED_ORDER])


def muhammad2013_design(model: LinearModel):
    return pole_placement_decoupled(model, drive_poles=MUHAMMAD2013_DRIVE_POLES,
                                    yaw_poles=MUHAMMAD2013_YAW_POLES)


# --------------------------------------------------------------------------- K_i, N_i
@pytest.mark.parametrize("i", [i for i in range(1, 15) if i not in (11, 12)])
def test_muhammad2013_gains_from_printed_models(i):
    # Muhammad et al. 2013, section IV: every K_i except K11/K12 follows from its printed A_i, B_i
    # with drive poles {-0.4 +/- 0.5458j, -4, -8} and yaw poles {-4, -8}; each wheel's gain
    # is the common-mode (drive) / differential (yaw) gain (state_feedback docstring).
    d = muhammad2013_design(published_model(i))
    for wheel in (0, 1):
        np.testing.assert_allclose(printed(d.K[wheel]), K_PRINTED[i - 1], rtol=RTOL_PRINTED)
    # drive columns equal for both wheels, yaw columns of opposite sign
    np.testing.assert_allclose(d.K[0, [0, 1, 4, 5]], d.K[1, [0, 1, 4, 5]], rtol=1e-12)
    np.testing.assert_allclose(d.K[0, [2, 3]], -d.K[1, [2, 3]], rtol=1e-12)
    np.testing.assert_allclose(d.closed_loop_poles,
                               np.sort_complex(np.r_[MUHAMMAD2013_DRIVE_POLES,
                                                     MUHAMMAD2013_YAW_POLES]),
                               atol=1e-8)


@pytest.mark.parametrize("i", [i for i in range(1, 15) if i not in (4, 6, 11, 12)])
def test_muhammad2013_reference_scaling_eq21(i):
    # Muhammad et al. 2013, eq. 21, N = (B^T B)^-1 B^T (B K - A): printed N_i reproduced.
    d = muhammad2013_design(published_model(i))
    np.testing.assert_allclose(printed(d.N[1]), N_PRINTED[i - 1], rtol=RTOL_PRINTED)
    np.testing.assert_allclose(printed(d.N[0]), N_PRINTED[i - 1], rtol=RTOL_PRINTED)


@pytest.mark.parametrize("i", [4, 6])
def test_muhammad2013_n4_n6_phi_dot_entry_is_a_copy_of_k(i):
    # The printed N4 and N6 phi' entries equal the printed K4/K6 phi' entries, which eq. 21
    # cannot give when A has a phi' column (models 4 and 6 do; models 8-14 are printed with
    # the eq. 21 value). Everything else in N4/N6 matches; the phi' entry is a misprint.
    d = muhammad2013_design(published_model(i))
    ours = printed(d.N[1])
    np.testing.assert_allclose(ours[1:], N_PRINTED[i - 1][1:], rtol=RTOL_PRINTED)
    assert N_PRINTED[i - 1][0] == K_PRINTED[i - 1][0]
    assert abs(ours[0] - N_PRINTED[i - 1][0]) / N_PRINTED[i - 1][0] > 0.03


# B(v), B(phi') at phi = 5 pi/18 from Muhammad et al. (2013)'s own eq. 7-9 (published-values.md:
# "about
# 0.759 and 1.422"): torque factors (1.6738 + 0.3145 cos phi) and -(1.6079 + 2.9667 cos phi)
# over (2.8849 - cos^2 phi). (published-values.md prints the x'' factor as
# 0.3145 + 1.6738 cos phi; that order does not reproduce B3..B10, the one used here does.)
_C50 = np.cos(5 * np.pi / 18)
B11_FROM_EQUATIONS = ((1.6738 + 0.3145 * _C50) / (2.8849 - _C50**2), 1.7496,
                      (1.6079 + 2.9667 * _C50) / (2.8849 - _C50**2))


def test_equation_b_reproduces_printed_b_elsewhere():
    for i, (bv, _, bw) in enumerate(B_ROWS):
        phi = i * np.pi / 9  # models 2i+1 at i pi/18 ... B rows every two models
        c = np.cos(i * np.pi / 18)
        if i == 5:
            continue
        # the equations' coefficients and the B entries are printed to 4-5 significant
        # digits: RTOL_PRINTED (5e-4); B11's recomputed entries to 3 decimals, half a unit
        assert (1.6738 + 0.3145 * c) / (2.8849 - c**2) == pytest.approx(bv, rel=5e-4), phi
        assert (1.6079 + 2.9667 * c) / (2.8849 - c**2) == pytest.approx(bw, rel=5e-4), phi
    assert B11_FROM_EQUATIONS[0] == pytest.approx(0.759, abs=5e-4)
    assert B11_FROM_EQUATIONS[2] == pytest.approx(1.422, abs=5e-4)


# What the paper's K11/K12/N11/N12 were computed with: B(v) = 0.7590 (the equations' value;
# the printed 0.7290 is a one-digit typo) and B(phi') = 1.6295 (printed, not the equations'
# 1.422). Found by trying the combinations; it reproduces all printed K11/K12/N11/N12
# entries to 1e-4.
B11_AS_DESIGNED = (0.7590, 1.7496, 1.6295)


@pytest.mark.parametrize("i", [11, 12])
def test_muhammad2013_k11_k12_inherit_the_b_misprint(i):
    # Ours: designed on B from the model's equations (B(v) 0.759, B(phi') 1.422). The
    # printed K11/K12/N11/N12 inherit the wrong B(phi') and differ from ours by 10-16 %.
    ours = muhammad2013_design(published_model(i, b_override=B11_FROM_EQUATIONS))
    k, n = printed(ours.K[1]), printed(ours.N[1])
    # yaw gains do not involve the misprinted entries and agree
    np.testing.assert_allclose(k[2:4], K_PRINTED[i - 1][2:4], rtol=RTOL_PRINTED)
    drive = [0, 1, 4, 5]
    assert np.max(np.abs(k[drive] - K_PRINTED[i - 1][drive]) / K_PRINTED[i - 1][drive]) > 0.1
    assert np.max(np.abs(n[drive] - N_PRINTED[i - 1][drive]) / N_PRINTED[i - 1][drive]) > 0.1
    # The printed B11/B12 as printed do not give the printed gains either (B(v) typo) ...
    as_printed = muhammad2013_design(published_model(i))
    assert np.max(np.abs(printed(as_printed.K[1]) - K_PRINTED[i - 1])
                  / K_PRINTED[i - 1]) > 0.05
    # ... but B(v) = 0.7590 with the printed B(phi') does, to the printed digits.
    theirs = muhammad2013_design(published_model(i, b_override=B11_AS_DESIGNED))
    np.testing.assert_allclose(printed(theirs.K[1]), K_PRINTED[i - 1], rtol=RTOL_PRINTED)
    np.testing.assert_allclose(printed(theirs.N[1]), N_PRINTED[i - 1], rtol=RTOL_PRINTED)


@pytest.mark.parametrize("i", range(1, 15))
def test_muhammad2013_gains_from_our_model(model, i):
    # The same design on our Kane's-method sector model (Muhammad et al. 2013, eq. 10-11). Its A, B
    # agree with the printed ones to ~2e-4 (26.0603 vs 26.0643 for A3(phi',phi)), so the gains agree
    # to 1e-3 relative; K11/K12 differ because the printed B11/B12 are misprinted.
    m = model
    phi, rate = (i - 1) // 2 * np.pi / 18, 6.0 * ((i - 1) % 2)
    d = muhammad2013_design(m.sector_model(phi, rate))
    k = printed(d.K[1])
    if i in (11, 12):
        ref = muhammad2013_design(published_model(i, b_override=B11_FROM_EQUATIONS))
        np.testing.assert_allclose(k, printed(ref.K[1]), rtol=2e-3)
        assert np.max(np.abs(k - K_PRINTED[i - 1]) / K_PRINTED[i - 1]) > 0.05
    else:
        np.testing.assert_allclose(k, K_PRINTED[i - 1], rtol=1e-3)
    if i not in (4, 6, 11, 12):
        np.testing.assert_allclose(printed(d.N[1]), N_PRINTED[i - 1], rtol=1e-3)


def test_split_poles_and_pole_placement_dispatch():
    drive, yaw = split_poles([-0.4 + 0.5458j, -0.4 - 0.5458j, -4, -4, -8, -8])
    np.testing.assert_allclose(np.sort_complex(drive), np.sort_complex(MUHAMMAD2013_DRIVE_POLES))
    np.testing.assert_allclose(np.sort(yaw.real), [-8, -4])
    m = published_model(4)
    a = pole_placement(m, poles=[-0.4 + 0.5458j, -0.4 - 0.5458j, -4, -4, -8, -8])
    np.testing.assert_allclose(printed(a.K[1]), K_PRINTED[3], rtol=RTOL_PRINTED)
    with pytest.raises(DesignError, match="structure must be"):
        pole_placement(m, poles=[-1, -2, -3, -4, -5, -6], structure="both")


# --------------------------------------------------------------------------- MIMO
def test_mimo_places_poles():
    m = published_model(8)
    poles = [-0.4 + 0.5458j, -0.4 - 0.5458j, -4, -4, -8, -8]
    d = pole_placement_mimo(m, poles=poles)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(m.A - m.B @ d.K)),
                               np.sort_complex(np.array(poles)), atol=1e-8)
    assert d.method == "pole-placement-mimo"


def test_mimo_multiplicity_beyond_inputs():
    with pytest.raises(DesignError, match="repeated 3 times but the system has 2 inputs"):
        pole_placement_mimo(published_model(1), poles=[-1, -1, -1, -2, -3, -4])


def test_bad_poles():
    with pytest.raises(DesignError, match="has no conjugate"):
        pole_placement_mimo(published_model(1), poles=[-1 + 1j, -1, -2, -3, -4, -5])
    with pytest.raises(DesignError, match="needs exactly 4 poles"):
        pole_placement_decoupled(published_model(1), drive_poles=[-1, -2], yaw_poles=[-1, -2])


def test_uncontrollable_design_point():
    m = published_model(1)
    B = m.B.copy()
    B[5] = 0.0  # no torque reaches the tilt
    bad = LinearModel(A=m.A, B=B, E=None, operating_point={}, operating_input=np.zeros(2),
                      method="sector", robot="test")
    with pytest.raises(DesignError, match=r"drive subsystem .* is not controllable.*rank 2, "
                                          r"expected 4"):
        muhammad2013_design(bad)
    with pytest.raises(DesignError, match=r"not controllable.*rank 4, expected 6"):
        pole_placement_mimo(bad, poles=[-1, -2, -3, -4, -5, -6])


def test_coupled_model_refused_by_decoupled_design():
    m = published_model(1)
    A = m.A.copy()
    A[1, 3] = 0.3  # yaw rate into the drive
    coupled = LinearModel(A=A, B=m.B, E=None, operating_point={},
                          operating_input=np.zeros(2), method="jacobian", robot="test")
    with pytest.raises(DesignError, match=r"does not decouple.*A\[drive, yaw\]"):
        muhammad2013_design(coupled)
    d = pole_placement_mimo(coupled, poles=[-1, -2, -3, -4, -5, -6])
    assert np.all(d.closed_loop_poles.real < 0)


# --------------------------------------------------------------------------- LQR
def test_lqr_continuous_matches_python_control():
    """The gain is python-control's (without Slycot, as installed) to the last bit: the
    same SciPy solver and the same arithmetic after it."""
    import control

    m = published_model(1)
    q = {"x": 1.0, "phi": 100.0, "psi": 1.0}
    d = lqr(m, q=q, r=1.0)
    K, _, _ = control.lqr(m.A, m.B, np.diag([1, 0, 1, 0, 100, 0]), np.eye(2))
    np.testing.assert_array_equal(d.K, K)
    assert np.all(d.closed_loop_poles.real < 0) and d.method == "lqr"


@pytest.mark.parametrize("dt", [None, 0.005])
def test_lqr_with_integral_action_is_python_controls_on_the_augmented_plant(dt):
    import control

    m = published_model(2)
    q = {"x": 2.0, "phi": 50.0, "psi": 1.0, "v": 0.5, "integral_x": 0.3, "integral_psi": 0.2}
    d = lqr(m, q=q, r={"left": 1.0, "right": 1.5}, dt=dt, integral=["x", "psi"])
    Ci = np.zeros((2, 6))
    Ci[0, 0], Ci[1, 2] = 1.0, 1.0       # x, psi (in the order x, v, psi, psi_dot, phi, ...)
    Q = np.diag([2.0, 0.5, 1.0, 0.0, 50.0, 0.0, 0.3, 0.2])
    if dt is None:
        Aa = np.block([[m.A, np.zeros((6, 2))], [Ci, np.zeros((2, 2))]])
        K, _, _ = control.lqr(Aa, np.vstack([m.B, np.zeros((2, 2))]), Q, np.diag([1, 1.5]))
    else:
        Ad, Bd = discretize_zoh(m.A, m.B, dt)
        Aa = np.block([[Ad, np.zeros((6, 2))], [dt * Ci, np.eye(2)]])
        K, _, _ = control.dlqr(Aa, np.vstack([Bd, np.zeros((2, 2))]), Q, np.diag([1, 1.5]))
    np.testing.assert_array_equal(np.hstack([d.K, d.K_integral]), K)


def test_an_lqr_design_does_not_import_python_control():
    """python-control imports scipy.signal and matplotlib (about 2 s): a process that
    designs an LQR and runs it never pays for that."""
    import subprocess
    import sys

    code = ("import sys; from twipkit import load_model, lqr; "
            "m = load_model('muhammad2013').linearize(); "
            "lqr(m, q={'phi': 100, 'x': 1, 'psi': 1}); lqr(m, q={'phi': 100, 'x': 1, "
            "'psi': 1}, dt=1e-3); print(sorted({'control', 'matplotlib'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_lqr_discrete_and_integral():
    import control

    m = published_model(1)
    dt = 0.01
    d = lqr(m, q={"x": 1, "phi": 100, "psi": 1}, r={"left": 1.0, "right": 2.0}, dt=dt)
    Ad, Bd = discretize_zoh(m.A, m.B, dt)
    K, _, _ = control.dlqr(Ad, Bd, np.diag([1, 0, 1, 0, 100, 0]), np.diag([1, 2]))
    np.testing.assert_array_equal(d.K, K)
    assert np.all(np.abs(d.closed_loop_poles) < 1) and d.dt == dt
    di = lqr(m, q={"x": 1, "phi": 100, "psi": 1, "integral_x": 0.5}, r=1, integral=["x"])
    assert di.K_integral.shape == (2, 1) and di.closed_loop_poles.size == 7
    assert np.all(di.closed_loop_poles.real < 0)


@pytest.mark.parametrize(("q", "r", "match"), [
    ({"theta": 1.0}, 1.0, r"unknown LQR weight name\(s\) \['theta'\]"),
    ({"phi": -1.0}, 1.0, r"non-negative numbers; got \{'phi': -1.0\}"),
    ({"phi": 1.0}, -2.0, "input weights must be positive"),
    ({"phi": 1.0}, {"left": 1.0, "middle": 1.0}, r"unknown LQR input weight.*'middle'"),
    ({"integral_x": 1.0}, 1.0, r"unknown LQR weight name\(s\) \['integral_x'\]"),
    ({"phi": True}, 1.0, r"non-negative numbers; got \{'phi': True\}"),
    ({"phi": 1.0}, True, "input weights must be positive"),
    ({"phi": 1.0}, {"left": 1.0, "right": np.True_}, "input weights must be positive"),
])
def test_lqr_bad_weights(q, r, match):
    with pytest.raises(DesignError, match=match):
        lqr(published_model(1), q=q, r=r)


def test_lqr_unweighted_integrator():
    with pytest.raises(DesignError, match="LQR"):
        lqr(published_model(1), q={"phi": 1.0}, r=1.0)


# --------------------------------------------------------------------------- N
def test_steady_state_scaling_tracks_exactly():
    m = published_model(3)
    d = pole_placement_decoupled(m, reference_scaling="steady-state")
    Acl = m.A - m.B @ d.K
    for name, idx in (("x", 0), ("psi", 2)):
        r = np.zeros(6)
        r[idx] = 1.0
        x_ss = -np.linalg.solve(Acl, m.B @ d.N @ r)
        expected = np.zeros(6)
        expected[idx] = 1.0
        np.testing.assert_allclose(x_ss, expected, atol=1e-12), name
    with pytest.raises(DesignError, match="no equilibrium holds the tracked states"):
        reference_gain(m.A, m.B, d.K, scaling="steady-state", tracked=("x", "phi"))
    with pytest.raises(DesignError, match="reference scaling must be"):
        reference_gain(m.A, m.B, d.K, scaling="exact")


# --------------------------------------------------------------------------- controller
def test_controller_law_and_checks():
    d = muhammad2013_design(published_model(1))
    c = StateFeedbackController(d, dt=0.001)
    steps = ControllerSteps(c, batch=3)       # the engine's compiled law, stepped here
    rng = np.random.default_rng(1)
    x, r = rng.normal(size=(3, 6)), rng.normal(size=(3, 6))
    np.testing.assert_allclose(steps.step(0.0, x, r), -x @ d.K.T + r @ d.N.T)
    assert c.kind == "pole-placement" and d.form == "absolute"
    with pytest.raises(SimulationError, match=r"shape \(3, 6\) for the 3 robots"):
        steps.step(0.0, x[:2], r[:2])
    with pytest.raises(SimulationError, match="ControllerSteps"):
        c.step(0.0, x, r)                     # the description has no step of its own
    dd = lqr(published_model(1), q={"x": 1, "phi": 1, "psi": 1}, dt=0.01)
    with pytest.raises(ConfigError, match=r"discretised for dt = 0\.01 s"):
        StateFeedbackController(dd, dt=0.001)


def test_controller_deviation_form_about_operating_point():
    m = published_model(1)
    jac = LinearModel(A=m.A, B=m.B, E=None, operating_point={"phi": 0.1, "v": 1.0},
                      operating_input=np.array([0.5, 0.5]), method="jacobian", robot="t")
    d = muhammad2013_design(jac)
    c = StateFeedbackController(d, dt=0.001)
    x_op = jac.state_vector()
    u = ControllerSteps(c).step(0.0, x_op, x_op)
    np.testing.assert_allclose(u, [[0.5, 0.5]], atol=1e-12)
    assert d.form == "deviation"


def test_integral_action_updates():
    di = lqr(published_model(1), q={"x": 1, "phi": 100, "psi": 1, "integral_x": 1},
             integral=["x"])
    c = StateFeedbackController(di, dt=0.01)
    x = np.zeros((1, 6))
    x[0, 0] = 1.0
    steps = ControllerSteps(c)
    u0 = steps.step(0.0, x, np.zeros(6))
    u1 = steps.step(0.01, x, np.zeros(6))
    np.testing.assert_allclose(u1 - u0, -0.01 * di.K_integral[:, 0][None, :])


# --------------------------------------------------------------------------- nonlinear


def test_state_feedback_balances_nonlinear_model(model):
    # 0.2 rad initial tilt, 1 ms ZOH ticks, 12 s: |phi| < 0.01 rad at the end and never beyond 1 rad
    # (a fall). Muhammad et al. (2013)'s poles decay as exp(-0.4 t): 0.2 * e^-4.8 < 0.002.
    m = model
    lin = m.linearize()
    ctrls = [
        StateFeedbackController(muhammad2013_design(lin), dt=1e-3),
        StateFeedbackController(pole_placement_mimo(lin, poles=[-2 + 1j, -2 - 1j, -3, -4, -5,
                                                                  -6]), dt=1e-3),
        StateFeedbackController(lqr(lin, q={"x": 1, "phi": 100, "psi": 1}), dt=1e-3),
        StateFeedbackController(lqr(lin, q={"x": 1, "phi": 100, "psi": 1}, dt=1e-3), dt=1e-3),
    ]
    phis = balance(m, ctrls, t_end=12.0)
    assert np.all(np.isfinite(phis))
    assert np.all(np.abs(phis) < 1.0)
    np.testing.assert_array_less(np.abs(phis[:, -1]), 0.01)
