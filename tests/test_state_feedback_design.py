"""State-feedback design code at its edges: the design's JSON summary field by field, the
pole split's real/complex threshold, the decoupling check's tolerance and scale, the
subsystem named in each refusal, the pole-placement dispatch passing every option on, given
gains, and the controller's construction (docs/mutation.md: what these were written to
kill). Expected values come from the definitions (eigenvalues of A - B K computed here,
the thresholds as documented), not from the code under test."""

from __future__ import annotations

import numpy as np
import pytest

from tests.test_state_feedback import published_model
from twipkit.control.state_feedback import (
    WHEEL_TRANSFORM,
    StateFeedbackController,
    design_from_gains,
    lqr,
    pole_placement,
    pole_placement_decoupled,
    pole_placement_mimo,
    reference_gain,
    split_poles,
)
from twipkit.errors import ConfigError, DesignError
from twipkit.model.linear import LinearModel, discretize_zoh
from twipkit.names import INPUT_NAMES, STATE_NAMES
from twipkit.sim.engine import ControllerSteps

POLES = [-0.4 + 0.5458j, -0.4 - 0.5458j, -4, -4, -8, -8]   # Muhammad et al. 2013, section IV


def _model(A=None, B=None, method="sector", **op) -> LinearModel:
    base = published_model(1)
    return LinearModel(A=base.A if A is None else A, B=base.B if B is None else B, E=None,
                       operating_point=op, operating_input=np.zeros(2), method=method,
                       robot="test")


# ------------------------------------------------------------------------- to_dict
def test_design_summary_names_every_field_with_its_value():
    m = _model(method="jacobian", phi=0.1)
    d = lqr(m, q={"x": 1.0, "phi": 100.0, "psi": 1.0, "integral_x": 0.5}, r=1.0, dt=0.01,
            integral=["x"])
    out = d.to_dict()
    assert list(out) == ["method", "robot", "model_method", "operating_point", "states",
                         "inputs", "dt", "form", "K", "N", "reference_scaling", "tracked",
                         "integral_states", "K_integral", "closed_loop_poles"]
    assert out["method"] == d.method == "dlqr"
    assert (out["robot"], out["model_method"]) == ("test", "jacobian")
    assert out["operating_point"] == {"phi": 0.1} and type(out["operating_point"]["phi"]) is float
    assert out["states"] == list(STATE_NAMES) and out["inputs"] == list(INPUT_NAMES)
    assert out["dt"] == 0.01 and out["form"] == "deviation"
    assert out["K"] == d.K.tolist() and out["N"] == d.N.tolist()
    assert out["reference_scaling"] == "eq21" and out["tracked"] == []
    assert out["integral_states"] == ["x"]
    assert out["K_integral"] == d.K_integral.tolist() and np.shape(out["K_integral"]) == (2, 1)
    # [re, im] pairs sorted by real part, then imaginary part
    poles = np.array([complex(re, im) for re, im in out["closed_loop_poles"]])
    assert poles.size == 7                          # six states and one integral
    keys = list(zip(poles.real, poles.imag))
    assert keys == sorted(keys)
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(d.closed_loop_poles),
                               rtol=0, atol=0)
    sector = pole_placement(_model(), poles=POLES, reference_scaling="steady-state",
                            tracked=("x", "psi")).to_dict()
    assert sector["form"] == "absolute" and sector["dt"] is None
    assert sector["reference_scaling"] == "steady-state" and sector["tracked"] == ["x", "psi"]
    assert sector["integral_states"] == [] and sector["K_integral"] == [[], []]


# ------------------------------------------------------------------------- split_poles
def test_split_poles_threshold_between_real_and_complex_is_1e_9_relative():
    """A pole counts as complex when |Im p| > 1e-9 max(1, |p|): a pair -8 +- 2e-9j is real
    (the threshold is 8e-9 at |p| = 8), so its copies go one to drive and one to yaw like
    two real -8 poles; -1 +- 1.5e-9j is complex (threshold 1e-9 at |p| < 1 ... 1.0) and
    both go to the drive; exactly at the threshold (-0.5 +- 1e-9j) a pole is real."""
    drive, yaw = split_poles([-0.4 + 0.5458j, -0.4 - 0.5458j, -4, -4, -8 + 2e-9j, -8 - 2e-9j])
    np.testing.assert_array_equal(np.sort(drive.real), [-8, -4, -0.4, -0.4])
    np.testing.assert_array_equal(np.sort(yaw.real), [-8, -4])
    drive, yaw = split_poles([-1 + 1.5e-9j, -1 - 1.5e-9j, -4, -4, -8, -8])
    assert sorted(drive.imag.tolist()) == [-1.5e-9, 0.0, 0.0, 1.5e-9]
    np.testing.assert_array_equal(np.sort(yaw.real), [-8, -4])
    drive, yaw = split_poles([-0.5 + 1e-9j, -0.5 - 1e-9j, -4, -4, -8, -8])
    # both -0.5 are real: distinct reals first (-0.5, -4, -8), then the repeats (-0.5, ...)
    np.testing.assert_array_equal(drive, [-0.5, -4, -8, -0.5])
    np.testing.assert_array_equal(yaw, [-4, -8])
    assert drive.dtype == complex and yaw.dtype == complex


def test_split_poles_takes_up_to_four_complex_poles_for_the_drive():
    drive, yaw = split_poles([-1 + 1j, -1 - 1j, -2 + 2j, -2 - 2j, -4, -8])
    assert np.all(drive.imag != 0) and np.all(yaw.imag == 0)
    with pytest.raises(DesignError) as err:
        split_poles([-1 + 1j, -1 - 1j, -2 + 2j, -2 - 2j, -3 + 3j, -3 - 3j])
    assert str(err.value).startswith("the yaw subsystem (psi, psi_dot) takes the last two "
                                     "poles; with 6 complex poles give drive_poles and "
                                     "yaw_poles explicitly; got ")


def test_split_poles_refuses_a_near_conjugate_pair_that_leaves_the_drive_complex():
    # within the 1e-6 conjugate match but not exact: the drive set's imaginary parts sum
    # to -5e-7, more than the 1e-9 a real gain needs
    poles = [-1 + 1j, -1 - (1 + 5e-7) * 1j, -4, -4, -8, -8]
    with pytest.raises(DesignError) as err:
        split_poles(poles)
    assert "into conjugate-closed drive and yaw sets; give drive_poles and yaw_poles" in str(
        err.value)
    with pytest.raises(DesignError, match=r"^decoupled pole placement needs exactly 6 poles"):
        split_poles([-1, -2, -3])


# ------------------------------------------------------------------------- decoupled
def test_decoupled_refusals_name_the_subsystem():
    m = _model()
    with pytest.raises(DesignError, match=r"^drive subsystem \(x, v, phi, phi_dot\) needs "
                                          r"exactly 4 poles; got 3"):
        pole_placement_decoupled(m, drive_poles=[-1, -2, -3], yaw_poles=[-1, -2])
    with pytest.raises(DesignError, match=r"^yaw subsystem \(psi, psi_dot\) needs exactly 2 "
                                          r"poles; got 1"):
        pole_placement_decoupled(m, drive_poles=[-1, -2, -3, -4], yaw_poles=[-1])
    B = m.B.copy()
    B[3] = 0.0                                 # no differential torque reaches the yaw
    with pytest.raises(DesignError, match=r"^the yaw subsystem \(psi, psi_dot\) with the "
                                          r"differential input is not controllable"):
        pole_placement_decoupled(_model(B=B))
    B = m.B.copy()
    B[5] = 0.0
    with pytest.raises(DesignError, match=r"^the drive subsystem \(x, v, phi, phi_dot\) with "
                                          r"the common-mode input is not controllable"):
        pole_placement_decoupled(_model(B=B))


CROSS = {   # entry to couple -> the name the refusal gives
    "A[drive, yaw]": ("A", (1, 3)),
    "A[yaw, drive]": ("A", (3, 1)),
    "B[drive rows] (differential input)": ("B", (1, 0)),
    "B[yaw rows] (common-mode input)": ("B", (3, 0)),
}


@pytest.mark.parametrize("name", sorted(CROSS))
def test_decoupling_tolerance_is_relative_to_the_largest_entry_of_a_and_b(name):
    """An entry coupling the subsystems is refused above 1e-9 x max(|A|, |B|) and accepted
    below; the refusal names the block, the entry and the tolerance. Checked with A's
    entries the largest (26.6), with B's (scaled to 266) and with both below 1."""
    which, (i, j) = CROSS[name]
    base = published_model(1)
    for a_scale, b_scale in ((1.0, 1.0), (1.0, 100.0), (1e-3, 1e-3)):
        A, B = base.A * a_scale, base.B * b_scale
        scale = max(np.max(np.abs(A)), np.max(np.abs(B)))
        tol = 1e-9 * scale
        for factor, refused in ((0.5, False), (2.0, True)):
            A2, B2 = A.copy(), B.copy()
            if which == "A":
                A2[i, j] = factor * tol
            else:
                # the entry in the (common-mode, differential) input columns W = B T
                dW = np.zeros((6, 2))
                dW[i, 1 if "differential" in name else 0] = factor * tol
                B2 = B + dW @ np.linalg.inv(WHEEL_TRANSFORM)
            model = _model(A=A2, B=B2)
            if not refused:
                pole_placement_decoupled(model)
                continue
            with pytest.raises(DesignError) as err:
                pole_placement_decoupled(model)
            text = str(err.value)
            assert text.startswith("the model does not decouple into drive and yaw "
                                   f"subsystems: {name} has an entry of "), text
            assert f"(tolerance {tol:.3g}); use pole_placement_mimo" in text


def test_decoupled_design_places_the_requested_poles_and_records_them():
    m = _model()
    d = pole_placement_decoupled(m, drive_poles=POLES[:4], yaw_poles=[-5, -7])
    # the eigenvalues of A - B K, computed here
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(m.A - m.B @ d.K)),
                               np.sort_complex(np.array([*POLES[:4], -5, -7])), atol=1e-9)
    np.testing.assert_array_equal(d.requested_poles, np.array([*POLES[:4], -5, -7]))
    assert d.method == "pole-placement-decoupled" and d.dt is None


# ------------------------------------------------------------------------- dispatch
# not Muhammad et al.'s poles, which are pole_placement_decoupled's defaults: a dispatch that
# dropped the drive or yaw poles would otherwise give the same design
OTHER_POLES = [-1 + 1j, -1 - 1j, -3, -5, -6, -7]


@pytest.mark.parametrize("structure", ["decoupled", "mimo"])
def test_pole_placement_passes_the_poles_and_reference_options_on(structure):
    m = _model()
    d = pole_placement(m, poles=OTHER_POLES, structure=structure,
                       reference_scaling="steady-state", tracked=("psi", "x"))
    direct = (pole_placement_mimo(m, poles=OTHER_POLES, reference_scaling="steady-state",
                                  tracked=("psi", "x")) if structure == "mimo" else
              pole_placement_decoupled(m, drive_poles=[-1 + 1j, -1 - 1j, -3, -5],
                                       yaw_poles=[-6, -7], reference_scaling="steady-state",
                                       tracked=("psi", "x")))
    np.testing.assert_array_equal(d.K, direct.K)
    np.testing.assert_array_equal(d.N, direct.N)
    assert d.tracked == ("psi", "x") and d.reference_scaling == "steady-state"
    assert d.method == f"pole-placement-{structure}"
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(m.A - m.B @ d.K)),
                               np.sort_complex(np.array(OTHER_POLES, dtype=complex)), atol=1e-8)
    # N by its definition (the steady-state reference gain for v and psi)
    np.testing.assert_array_equal(d.N, reference_gain(m.A, m.B, d.K, scaling="steady-state",
                                                      tracked=("psi", "x")))
    with pytest.raises(DesignError, match="structure must be 'decoupled' or 'mimo'; got "
                                          "'MIMO'"):
        pole_placement(m, poles=POLES, structure="MIMO")


# ------------------------------------------------------------------------- given gains
K_GIVEN = np.array([[-1.0, -3.0, 1.0, 1.0, -60.0, -8.0], [-1.0, -3.0, -1.0, -1.0, -60.0, -8.0]])


def test_given_gains_with_and_without_n():
    m = _model()
    eig = np.sort_complex(np.linalg.eigvals(m.A - m.B @ K_GIVEN))
    with_n = design_from_gains(m, K_GIVEN, N=2 * K_GIVEN)
    without = design_from_gains(m, K_GIVEN)
    for d in (with_n, without):
        assert d.method == "given"
        np.testing.assert_allclose(np.sort_complex(d.closed_loop_poles), eig, atol=1e-12)
        assert d.requested_poles is None and d.dt is None
    assert with_n.reference_scaling == "given"
    np.testing.assert_array_equal(with_n.K, K_GIVEN)
    np.testing.assert_array_equal(without.K, K_GIVEN)
    np.testing.assert_array_equal(with_n.N, 2 * K_GIVEN)
    assert without.reference_scaling == "eq21"
    np.testing.assert_array_equal(without.N, reference_gain(m.A, m.B, K_GIVEN))
    columns = ", ".join(STATE_NAMES)
    with pytest.raises(DesignError) as err:
        design_from_gains(m, [[1, 2, 3]])
    assert str(err.value) == ("the gain K must be a (2, 6) matrix (rows left, right; columns "
                              f"{columns}); got shape (1, 3)")
    with pytest.raises(DesignError) as err:
        design_from_gains(m, K_GIVEN, N=[["a"] * 6] * 2)
    assert str(err.value).startswith("the reference gain N must be a (2, 6) matrix of numbers "
                                     f"(rows left, right; columns {columns}); got ")


# ------------------------------------------------------------------------- controller
def test_controller_kind_follows_the_design_method():
    m = _model()
    cases = {"lqr": lqr(m, q={"x": 1.0, "phi": 100.0, "psi": 1.0}),
             "dlqr": lqr(m, q={"x": 1.0, "phi": 100.0, "psi": 1.0}, dt=0.01),
             "given": design_from_gains(m, K_GIVEN),
             "pole-placement-decoupled": pole_placement(m, poles=POLES)}
    kinds = {"lqr": "lqr", "dlqr": "lqr", "given": "state-feedback",
             "pole-placement-decoupled": "pole-placement"}
    for method, d in cases.items():
        assert d.method == method
        c = StateFeedbackController(d, dt=0.01)
        assert c.kind == kinds[method]
        out = c.describe()
        assert out["kind"] == kinds[method] and out["dt"] == 0.01
        if d.dt is None:
            # the fastest closed-loop pole times dt (the sampling check of the docstring)
            fastest = np.max(np.abs(np.linalg.eigvals(m.A - m.B @ d.K)))
            assert out["max_pole_times_dt"] == pytest.approx(fastest * 0.01, rel=1e-12)
        else:
            assert out["max_pole_times_dt"] is None


def test_controller_refuses_another_design_and_another_period():
    with pytest.raises(ConfigError) as err:
        StateFeedbackController({"K": K_GIVEN}, dt=0.01)
    assert str(err.value) == "StateFeedbackController needs a StateFeedbackDesign; got dict"
    d = lqr(_model(), q={"x": 1.0, "phi": 100.0, "psi": 1.0}, dt=0.01)
    StateFeedbackController(d, dt=0.01 * (1 + 5e-10))       # within the 1e-9 relative match
    with pytest.raises(ConfigError, match=r"discretised for dt = 0.01 s and must run at that "
                                          r"period; got dt = 0.0100000001 s"):
        StateFeedbackController(d, dt=0.0100000001)         # 1e-8 relative: refused
    with pytest.raises(ConfigError, match="must run at that period"):
        StateFeedbackController(d, dt=0.02)


def test_deviation_controller_holds_the_operating_input_as_floats():
    base = published_model(1)
    m = LinearModel(A=base.A, B=base.B, E=None, operating_point={"phi": 0.05},
                    operating_input=[1, -2], method="jacobian", robot="test")
    c = StateFeedbackController(design_from_gains(m, K_GIVEN), dt=0.01)
    x = m.state_vector()[None, :]
    u = ControllerSteps(c).step(0.0, x, x)   # at the operating point, on the reference: u_op
    np.testing.assert_array_equal(u, [[1.0, -2.0]])
    assert u.dtype == float


def test_discrete_reference_gain_uses_the_zoh_model():
    m = _model()
    d = lqr(m, q={"x": 1.0, "phi": 100.0, "psi": 1.0}, dt=0.02)
    Ad, Bd = discretize_zoh(m.A, m.B, 0.02)
    # eq. 21 with A -> Ad - I, B -> Bd, by hand
    N = np.linalg.solve(Bd.T @ Bd, Bd.T @ (Bd @ d.K - (Ad - np.eye(6))))
    np.testing.assert_allclose(d.N, N, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------- LQR
Q3 = {"x": 1.0, "phi": 100.0, "psi": 1.0}


def test_lqr_weights_at_their_edges():
    m = _model()
    # zero state weights and integer weights are allowed; a zero input weight is not
    d = lqr(m, q={"x": 1, "v": 0, "phi": 100, "psi": 1}, r=2)
    import control

    K, _, _ = control.lqr(m.A, m.B, np.diag([1.0, 0, 1, 0, 100, 0]), 2 * np.eye(2))
    np.testing.assert_allclose(d.K, K, rtol=1e-9, atol=1e-12)     # solver round-off
    for r, bad in ((0.0, "{'left': 0.0, 'right': 0.0}"),
                   (float("inf"), "{'left': inf, 'right': inf}"),
                   ({"left": 1.0, "right": "1"}, "{'right': '1'}")):
        with pytest.raises(DesignError) as err:
            lqr(m, q=Q3, r=r)
        assert str(err.value) == f"LQR input weights must be positive numbers; got {bad}"
    for q, bad in (({**Q3, "v": float("nan")}, "{'v': nan}"), ({**Q3, "v": "1"}, "{'v': '1'}")):
        with pytest.raises(DesignError) as err:
            lqr(m, q=q)
        assert str(err.value) == f"LQR weights must be non-negative numbers; got {bad}"
    with pytest.raises(DesignError) as err:
        lqr(m, q=[("x", 1.0)])
    assert str(err.value) == ("LQR state weights must be a dict of state name -> weight; got "
                              "list")
    with pytest.raises(DesignError) as err:
        lqr(m, q=Q3, r={"left": 1.0})
    assert str(err.value) == ("LQR input weights need every input ['left', 'right']; missing "
                              "['right']")
    with pytest.raises(DesignError) as err:
        lqr(m, q={"integral_v": 1.0, **Q3}, integral=["x"])
    assert str(err.value).startswith("unknown LQR weight name(s) ['integral_v']; expected names "
                                     "from ['x', 'v', 'psi', 'psi_dot', 'phi', 'phi_dot', "
                                     "'integral_x']")


def test_lqr_per_wheel_input_weights_are_in_input_order():
    import control

    m = _model()
    d = lqr(m, q=Q3, r={"right": 3.0, "left": 1.0})
    K, _, _ = control.lqr(m.A, m.B, np.diag([1.0, 0, 1, 0, 100, 0]), np.diag([1.0, 3.0]))
    np.testing.assert_allclose(d.K, K, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("integral", [["x", "x"], ["theta"]])
def test_lqr_integral_states_must_be_distinct_state_names(integral):
    with pytest.raises(DesignError) as err:
        lqr(_model(), q=Q3, integral=integral)
    assert str(err.value) == ("integral action takes distinct state names from "
                              f"{list(STATE_NAMES)}; got {integral}")


@pytest.mark.parametrize("dt", [None, 0.01])
def test_lqr_integral_design_is_the_augmented_lqr_by_hand(dt):
    """The integral design is LQR on the model augmented by hand: z' = x - r (continuous)
    or z <- z + dt (x - r) (discrete), integral weights last."""
    import control

    m = _model()
    q = {**Q3, "integral_x": 0.5, "integral_psi": 0.25}
    d = lqr(m, q=q, dt=dt, integral=["x", "psi"])
    Ci = np.zeros((2, 6))
    Ci[0, 0] = Ci[1, 2] = 1.0
    Qa = np.diag([1.0, 0, 1, 0, 100, 0, 0.5, 0.25])
    if dt is None:
        Aa = np.block([[m.A, np.zeros((6, 2))], [Ci, np.zeros((2, 2))]])
        Ba = np.vstack([m.B, np.zeros((2, 2))])
        Ka, _, _ = control.lqr(Aa, Ba, Qa, np.eye(2))
    else:
        Ad, Bd = discretize_zoh(m.A, m.B, dt)
        Aa = np.block([[Ad, np.zeros((6, 2))], [dt * Ci, np.eye(2)]])
        Ba = np.vstack([Bd, np.zeros((2, 2))])
        Ka, _, _ = control.dlqr(Aa, Ba, Qa, np.eye(2))
    # the same solver on the same matrices: round-off only
    np.testing.assert_allclose(d.K, Ka[:, :6], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(d.K_integral, Ka[:, 6:], rtol=1e-9, atol=1e-12)
    assert d.integral_states == ("x", "psi") and d.dt == dt
    assert d.method == ("lqr" if dt is None else "dlqr")
    np.testing.assert_allclose(np.sort_complex(d.closed_loop_poles),
                               np.sort_complex(np.linalg.eigvals(Aa - Ba @ Ka)), atol=1e-9)


def test_lqr_bad_dt_and_model_are_refused_by_name():
    for dt in (0.0, -0.01, float("nan"), "0.01"):
        with pytest.raises(DesignError) as err:
            lqr(_model(), q=Q3, dt=dt)
        assert str(err.value) == ("sample period dt must be a positive number of seconds or "
                                  f"None; got {dt!r}")
    with pytest.raises(DesignError) as err:
        lqr(np.eye(6), q=Q3)
    assert str(err.value) == ("a design needs a twipkit LinearModel (from model.linearize or "
                              "model.sector_model); got ndarray")


def test_sector_design_acts_on_absolute_states_and_jacobian_on_deviations():
    """Muhammad et al. 2013, eq. 13: a sector model's gain acts on x itself (u = -K x + N r);
    a Jacobian model's on the deviation from its operating point
    (u = u_op - K (x - x_op) + N (r - x_op)). At x = x_op with r = 0 the two differ by
    exactly the terms written out here."""
    base = published_model(1)
    N = 2 * K_GIVEN
    x_op = np.array([0.0, 0.0, 0.0, 0.0, 0.2, 0.0])
    for method, expected in (("sector", -K_GIVEN @ x_op),
                             ("jacobian", np.array([0.5, -0.5]) - N @ x_op)):
        m = LinearModel(A=base.A, B=base.B, E=None, operating_point={"phi": 0.2},
                        operating_input=[0.5, -0.5], method=method, robot="test")
        d = design_from_gains(m, K_GIVEN, N=N)
        assert d.form == ("absolute" if method == "sector" else "deviation")
        c = StateFeedbackController(d, dt=0.01)
        u = ControllerSteps(c).step(0.0, x_op[None, :], np.zeros((1, 6)))
        np.testing.assert_allclose(u[0], expected, rtol=1e-15, atol=1e-15)


# ------------------------------------------------------------------------- multiplicity
@pytest.mark.parametrize(("pole", "spread", "refused"), [
    # |p| = 5: the tolerance is 1e-9 * 5 = 5e-9; copies 3e-9 apart are one pole placed
    # three times (refused with two inputs), copies 8e-9 apart are distinct poles
    (-5.0, 3e-9, True), (-5.0, 8e-9, False),
    # |p| = 0.5 < 1: the tolerance is 1e-9 absolute (max(1, |p|)); 1.5e-9 apart is distinct
    (-0.5, 0.5e-9, True), (-0.5, 1.5e-9, False),
])
# poles 1e-8 apart are distinct but ill-conditioned for scipy's YT placement, which warns
@pytest.mark.filterwarnings("ignore:Convergence was not reached")
def test_mimo_pole_multiplicity_is_judged_within_1e_9_relative_to_max_1_and_the_pole(
        pole, spread, refused):
    """A pole may be placed at most as many times as there are inputs (two); copies count as
    the same pole within 1e-9 max(1, |p|) of each other (the docstring's "each may appear at
    most twice")."""
    poles = [pole, pole + spread, pole - spread, -1.0, -2.0, -3.0]
    if refused:
        with pytest.raises(DesignError, match=r"is repeated 3 times but the system has 2 inputs"):
            pole_placement_mimo(_model(), poles=poles)
    else:
        d = pole_placement_mimo(_model(), poles=poles)
        assert d.K.shape == (2, 6)
