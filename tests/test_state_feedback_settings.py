"""The state-feedback designs' checks and settings: every check refuses what it names with
its whole message (the messages a user sees for bad input), the controller takes the form,
operating point and kind its design says, and the repeated-pole check uses its stated
relative distance (1e-9 of max(1, |p|)).

The designs' numbers are checked against their defining properties in
tests/test_state_feedback_design.py and tests/test_oracles.py; this file covers the
validation and the settings around them.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from twipkit.control.state_feedback import (
    StateFeedbackController,
    design_from_gains,
    lqr,
    pole_placement_decoupled,
    pole_placement_mimo,
)
from twipkit.errors import ConfigError, DesignError

Q = {"phi": 1.0, "x": 1.0, "psi": 1.0}
COLUMNS = "x, v, psi, psi_dot, phi, phi_dot"
STATES = "['x', 'v', 'psi', 'psi_dot', 'phi', 'phi_dot']"


@pytest.fixture(scope="module")
def jacobian(model):
    return model.linearize()


def _raises(message: str, error: type[Exception] = DesignError):
    """pytest.raises matching the whole message (not a part of it)."""
    return pytest.raises(error, match="^" + re.escape(message) + "$")


CASES = [
    (lambda J: lqr(J, q=[1.0]),
     "LQR state weights must be a dict of state name -> weight; got list"),
    (lambda J: lqr(J, q={"theta": 1.0}),
     f"unknown LQR weight name(s) ['theta']; expected names from {STATES}"),
    (lambda J: lqr(J, q={**Q, "phi": -1.0}),
     "LQR weights must be non-negative numbers; got {'phi': -1.0}"),
    (lambda J: lqr(J, q={**Q, "phi": True}),
     "LQR weights must be non-negative numbers; got {'phi': True}"),
    (lambda J: lqr(J, q=Q, r={"middle": 1.0}),
     "unknown LQR input weight name(s) ['middle']; expected ['left', 'right']"),
    (lambda J: lqr(J, q=Q, r={"left": 1.0}),
     "LQR input weights need every input ['left', 'right']; missing ['right']"),
    (lambda J: lqr(J, q=Q, r=0.0),
     "LQR input weights must be positive numbers; got {'left': 0.0, 'right': 0.0}"),
    (lambda J: lqr(J, q=Q, r={"left": 1.0, "right": -1.0}),
     "LQR input weights must be positive numbers; got {'right': -1.0}"),
    (lambda J: lqr(J, q=Q, integral=("theta",)),
     f"integral action takes distinct state names from {STATES}; got ['theta']"),
    (lambda J: lqr(J, q=Q, integral=("x", "x")),
     f"integral action takes distinct state names from {STATES}; got ['x', 'x']"),
    (lambda J: lqr(J, q=Q, dt=0.0),
     "sample period dt must be a positive number of seconds or None; got 0.0"),
    (lambda J: lqr(J, q=Q, dt=True),
     "sample period dt must be a positive number of seconds or None; got True"),
    (lambda J: design_from_gains(J, "K"),
     f"the gain K must be a (2, 6) matrix of numbers (rows left, right; columns {COLUMNS}); "
     f"got 'K'"),
    (lambda J: design_from_gains(J, np.zeros((2, 5))),
     f"the gain K must be a (2, 6) matrix (rows left, right; columns {COLUMNS}); got shape "
     f"(2, 5)"),
    (lambda J: design_from_gains(J, np.full((2, 6), np.inf)),
     f"the gain K must be finite; got {np.full((2, 6), np.inf).tolist()}"),
    (lambda J: design_from_gains(J, np.zeros((2, 6)), N=np.zeros(6)),
     f"the reference gain N must be a (2, 6) matrix (rows left, right; columns {COLUMNS}); "
     f"got shape (6,)"),
    (lambda J: design_from_gains({}, np.zeros((2, 6))),
     "a design needs a twipkit LinearModel (from model.linearize or model.sector_model); "
     "got dict"),
    (lambda J: pole_placement_mimo(J, poles=["a"] * 6),
     "MIMO pole placement poles must be numbers; got ['a', 'a', 'a', 'a', 'a', 'a']"),
    (lambda J: pole_placement_mimo(J, poles=[np.nan, -1, -2, -3, -4, -5]),
     "MIMO pole placement poles must be finite; got [(nan+0j), (-1+0j), (-2+0j), (-3+0j), "
     "(-4+0j), (-5+0j)]"),
    (lambda J: pole_placement_mimo(J, poles=[-1, -2]),
     "MIMO pole placement needs exactly 6 poles; got 2: [(-1+0j), (-2+0j)]"),
]


@pytest.mark.parametrize("call, message", CASES, ids=[str(i) for i in range(len(CASES))])
def test_every_design_check_refuses_bad_input_with_its_whole_message(jacobian, call, message):
    with _raises(message):
        call(jacobian)


def test_an_unweighted_integrator_has_no_lqr_solution_and_says_which_weights(jacobian):
    with pytest.raises(DesignError, match=r"^LQR has no stabilising solution for weights "
                                          r"q=\{'phi': 1\}, r=1\.0: .*\. Weight every state "
                                          r"that is an integrator \(x, psi\) or a marginal "
                                          r"mode$"):
        lqr(jacobian, q={"phi": 1})


def test_repeated_poles_are_counted_within_1e_9_of_max_1_and_the_pole(jacobian):
    """Three poles within 9e-9 of -10 are one pole three times (the distance allowed is
    1e-9 x max(1, |p|) = 1e-8), which two inputs cannot place; three within 1.2e-9 of -0.5
    are distinct (allowed 1e-9 x max(1, 0.5) = 1e-9: relative to max(1, |p|), not to |p|
    or 2), so the placement is attempted (it converges poorly, hence the warning)."""
    with _raises("MIMO pole placement: pole (-10+0j) is repeated 3 times but the system has "
                 "2 inputs; a pole can be placed at most 2 times (give distinct poles, e.g. "
                 "perturb the copies)"):
        pole_placement_mimo(jacobian, poles=[-10.0, -10.0 - 5e-9, -10.0 - 9e-9, -3, -4, -5])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)      # scipy's place_poles convergence
        d = pole_placement_mimo(jacobian, poles=[-0.5, -0.5 - 1.2e-9, -0.5 + 1.2e-9, -3, -4,
                                                 -5])
    assert np.all(np.isfinite(d.K))


def test_the_controller_takes_its_designs_kind_form_and_operating_point(model, jacobian):
    """The kind names the design method (LQR continuous or discrete, pole placement, given
    gains); a Jacobian design acts on deviations from its operating point (the model's state
    vector and operating input), a sector design on absolute states; the description adds
    the rate and, for a continuous design, its fastest pole times dt."""
    lq = lqr(jacobian, q=Q)
    c = StateFeedbackController(lq, dt=0.002)
    assert c.kind == "lqr"
    assert c.describe()["max_pole_times_dt"] == pytest.approx(
        float(np.max(np.abs(lq.closed_loop_poles))) * 0.002, rel=1e-15)
    assert c.describe()["dt"] == 0.002 and c.describe()["kind"] == "lqr"
    np.testing.assert_array_equal(c._x_op, jacobian.state_vector())
    np.testing.assert_array_equal(c._u_op, np.asarray(jacobian.operating_input, dtype=float))
    d = StateFeedbackController(lqr(jacobian, q=Q, dt=0.01), dt=0.01)
    assert d.kind == "lqr" and d.describe()["max_pole_times_dt"] is None
    p = StateFeedbackController(pole_placement_decoupled(jacobian), dt=0.01)
    assert p.kind == "pole-placement"
    g = StateFeedbackController(design_from_gains(jacobian, lq.K), dt=0.01)
    assert g.kind == "state-feedback"
    sector = model.sector_model(0.2, 0.0)
    s = StateFeedbackController(pole_placement_decoupled(sector), dt=0.01)
    np.testing.assert_array_equal(s._x_op, np.zeros(6))
    np.testing.assert_array_equal(s._u_op, np.zeros(2))
    li = StateFeedbackController(lqr(jacobian, q={**Q, "integral_x": 1.0}, integral=("x",)),
                                 dt=0.01)
    assert li._int_index == [0] and li.batch == 1
    with _raises("StateFeedbackController needs a StateFeedbackDesign; got dict", ConfigError):
        StateFeedbackController({}, dt=0.01)


def test_mimo_and_lqr_name_an_uncontrollable_model_and_mimo_keeps_its_poles(jacobian):
    """With no torque reaching the tilt (B's phi_dot row zero) both full-state designs say
    which model is not controllable and its rank; a MIMO placement records the poles asked
    for."""
    from twipkit.model.linear import LinearModel

    B = jacobian.B.copy()
    B[5] = 0.0
    bad = LinearModel(A=jacobian.A, B=B, E=None, operating_point={},
                      operating_input=np.zeros(2), method="jacobian", robot="test")
    message = ("the jacobian model of 'test' at {} is not controllable: its controllability "
               "matrix has rank 4, expected 6 (smallest singular values [0.0, 0.0])")
    with _raises(message):
        pole_placement_mimo(bad, poles=[-1, -2, -3, -4, -5, -6])
    with _raises(message):
        lqr(bad, q=Q)
    d = pole_placement_mimo(jacobian, poles=[-6, -5, -4, -3, -2, -1])
    np.testing.assert_array_equal(np.sort(d.requested_poles.real), [-6, -5, -4, -3, -2, -1])


# ------------------------------------------------------------------ tolerances at their edges
def test_a_pole_is_real_up_to_1e_9_of_max_1_and_its_size(jacobian):
    """A pole is taken as real (it needs no conjugate) while its imaginary part is at most
    1e-9 x max(1, |p|): exactly 1e-9 at |p| = 0.5 is real; 5e-9 at |p| = 10 (allowed 1e-8) is
    real; 1.5e-9 at |p| = 0.5 (allowed 1e-9, not 2e-9) is complex and has no conjugate."""
    drive = "drive subsystem (x, v, phi, phi_dot)"
    d = pole_placement_decoupled(jacobian, drive_poles=[-0.5 + 1e-9j, -1, -2, -10 + 5e-9j],
                                 yaw_poles=[-3, -4])
    assert np.all(np.isfinite(d.K)) and np.isrealobj(d.K)
    # such a pole is passed on as real: scipy's place_poles refuses a complex pole without
    # its conjugate, however small its imaginary part
    m = pole_placement_mimo(jacobian, poles=[-0.5 + 1e-9j, -1, -2, -3, -4, -10 + 5e-9j])
    assert np.all(m.requested_poles.imag == 0.0)
    np.testing.assert_allclose(np.sort(m.closed_loop_poles.real), [-10, -4, -3, -2, -1, -0.5],
                               rtol=1e-6)     # place_poles' accuracy on distinct real poles
    assert np.all(d.requested_poles.imag == 0.0)
    with _raises(f"{drive} poles: complex pole (-0.5+1.5e-09j) has no conjugate in the list "
                 "[(-0.5+1.5e-09j), (-1+0j), (-2+0j), (-10+0j)]"):
        pole_placement_decoupled(jacobian, drive_poles=[-0.5 + 1.5e-9j, -1, -2, -10],
                                 yaw_poles=[-3, -4])


def test_a_conjugate_matches_within_1e_6_of_max_1_and_the_pole(jacobian):
    """Two complex poles pair as conjugates when they are within 1e-6 x max(1, |p|) of
    conjugate: 5e-6 apart at |p| = 14 (allowed 1.4e-5) pair, and so do 0.5j and 1e-6 - 0.5j,
    exactly 1e-6 apart at |p| = 0.5 (the limit is inclusive); 1.5e-6 apart at |p| = 0.71
    (allowed 1e-6, not 2e-6) and 1e-3 apart do not."""
    from twipkit.control.state_feedback import _as_poles

    p = _as_poles([-10 + 10j, -10 - 10j + 5e-6, -1, -2, -3, -4], 6, "test")
    assert p.shape == (6,)
    p = _as_poles([0.5j, 1e-6 - 0.5j, -1, -2, -3, -4], 6, "test")
    assert p.shape == (6,)
    for off in (1.5e-6, 1e-3):
        q = -0.5 - 0.5j + off
        with _raises(f"test poles: complex pole (-0.5+0.5j) has no conjugate in the list "
                     f"{[(-0.5 + 0.5j), q, (-1 + 0j), (-2 + 0j), (-3 + 0j), (-4 + 0j)]}"):
            _as_poles([-0.5 + 0.5j, q, -1, -2, -3, -4], 6, "test")


def test_poles_exactly_1e_9_apart_count_as_repeated():
    """The repeated-pole distance is inclusive: 0, 1e-9 and -1e-9 are within 1e-9 x max(1, 0)
    of 0, one pole three times, which two inputs cannot place."""
    from twipkit.control.state_feedback import _check_multiplicity

    with _raises("test: pole 0.0 is repeated 3 times but the system has 2 inputs; a pole can "
                 "be placed at most 2 times (give distinct poles, e.g. perturb the copies)"):
        _check_multiplicity(np.array([0.0, 1e-9, -1e-9, -1.0, -2.0, -3.0]), 2, "test")


def test_the_drive_set_may_sum_to_exactly_1e_9_imaginary(jacobian):
    """split_poles refuses drive or yaw sets whose imaginary parts sum to more than 1e-9 (not
    conjugate-closed); -0.5 + 2.5e-9j and -0.5 - 1.5e-9j pair as conjugates (1e-9 apart) and
    sum to exactly 1e-9 (in floating point too), which is accepted; 2e-7 apart they sum to
    2e-7 and are refused."""
    from twipkit.control.state_feedback import split_poles

    drive, yaw = split_poles([-0.5 + 2.5e-9j, -0.5 - 1.5e-9j, -1, -2, -3, -4])
    assert np.sum(drive.imag) == 1e-9 and np.all(yaw.imag == 0)
    with _raises("cannot split [(-0.5+0.5j), (-0.5-0.4999998j), (-1+0j), (-2+0j), (-3+0j), "
                 "(-4+0j)] into conjugate-closed drive and yaw sets; give drive_poles and "
                 "yaw_poles explicitly"):
        split_poles([-0.5 + 0.5j, -0.5 - 0.4999998j, -1, -2, -3, -4])


def test_a_coupling_entry_at_the_tolerance_is_accepted(jacobian):
    """The decoupling check refuses entries above coupling_tolerance x scale, not at it: the
    upright Jacobian of a symmetric robot has cross-coupling entries exactly 0, so a
    tolerance of 0 still passes; a coupled model is refused by name."""
    d = pole_placement_decoupled(jacobian, coupling_tolerance=0.0)
    assert np.all(np.isfinite(d.K))
    from twipkit.model.linear import LinearModel

    A = jacobian.A.copy()
    A[3, 4] = 1e-3                       # tilt driving the yaw acceleration
    coupled = LinearModel(A=A, B=jacobian.B, E=None, operating_point={},
                          operating_input=np.zeros(2), method="jacobian", robot="test")
    scale = max(np.max(np.abs(A)), np.max(np.abs(jacobian.B)))
    with _raises(f"the model does not decouple into drive and yaw subsystems: A[yaw, drive] "
                 f"has an entry of 0.001 (tolerance {1e-9 * scale:.3g}); use "
                 f"pole_placement_mimo"):
        pole_placement_decoupled(coupled)


# ------------------------------------------------------------------ the remaining messages
def test_a_model_with_other_states_or_inputs_is_refused_with_both_lists(jacobian):
    """The standard states and the standard inputs are each required (either one wrong is
    refused); the message lists both, expected and given."""
    from twipkit.model.linear import LinearModel

    for states, inputs in ((("a", "b", "c", "d", "e", "f"), ("left", "right")),
                           (("x", "v", "psi", "psi_dot", "phi", "phi_dot"), ("u1", "u2"))):
        other = LinearModel(A=jacobian.A, B=jacobian.B, E=None, operating_point={},
                            operating_input=np.zeros(2), method="jacobian", robot="test",
                            states=states, inputs=inputs)
        with _raises(f"a design needs the standard states {STATES} and inputs "
                     f"['left', 'right']; got {list(states)} and {list(inputs)}"):
            lqr(other, q=Q)


def test_reference_gain_refuses_dependent_inputs_and_bad_tracked_states(jacobian):
    """eq. 21 needs independent input columns; steady-state scaling tracks exactly as many
    known states as there are inputs (an unknown name or a wrong count is refused before any
    algebra), and states that can rest at any value; the designs pass ``tracked`` on."""
    from twipkit.control.state_feedback import reference_gain

    K = lqr(jacobian, q=Q).K
    B = np.column_stack([jacobian.B[:, 0], jacobian.B[:, 0]])
    with _raises("eq. 21 needs B^T B invertible (independent input columns); the model's "
                 "input columns are dependent"):
        reference_gain(jacobian.A, B, K)
    for tracked in (("x", "theta"), ("x",), ("x", "psi", "v")):
        with _raises(f"steady-state scaling tracks exactly 2 states (one per input) named "
                     f"from {STATES}; got {list(tracked)}"):
            reference_gain(jacobian.A, jacobian.B, K, scaling="steady-state", tracked=tracked)
    singular = ("no equilibrium holds the tracked states ['x', 'phi'] at an arbitrary value "
                "(the matrix [A B; C 0] is singular); track states that can rest anywhere, "
                "such as x and psi")
    with _raises(singular):
        lqr(jacobian, q=Q, reference_scaling="steady-state", tracked=("x", "phi"))
    with _raises(singular):
        pole_placement_decoupled(jacobian, reference_scaling="steady-state",
                                 tracked=("x", "phi"))


def test_mimo_placement_names_the_poles_when_scipy_fails(jacobian, monkeypatch):
    """A failure inside scipy's place_poles (after twipkit's own checks pass) is reported as
    a DesignError naming the poles and scipy's reason."""
    import scipy.signal

    def fail(*args, **kwargs):
        raise ValueError("did not converge")

    monkeypatch.setattr(scipy.signal, "place_poles", fail)
    with _raises("MIMO pole placement failed for poles [(-1+0j), (-2+0j), (-3+0j), (-4+0j), "
                 "(-5+0j), (-6+0j)]: did not converge"):
        pole_placement_mimo(jacobian, poles=[-1, -2, -3, -4, -5, -6])


@pytest.mark.parametrize("dt", [None, 0.01], ids=["continuous", "discrete"])
def test_lqr_refuses_a_riccati_gain_that_leaves_marginal_modes(jacobian, monkeypatch, dt):
    """The stability guard after the Riccati solver: a gain whose closed loop keeps the
    position and heading integrators (poles at exactly 0, or on the unit circle for a
    discrete design) is refused, not returned. The solver is replaced by one returning such
    a gain: a real LQR gain with its x and psi columns zeroed."""
    from twipkit.control import state_feedback

    good = lqr(jacobian, q=Q, dt=dt).K.copy()
    good[:, [0, 2]] = 0.0
    monkeypatch.setattr(state_feedback, "_riccati_gain", lambda *a, **k: good)
    with pytest.raises(DesignError) as info:
        lqr(jacobian, q=Q, dt=dt)
    text = str(info.value)
    assert text.startswith("LQR with weights q={'phi': 1.0, 'x': 1.0, 'psi': 1.0} leaves "
                           "closed-loop poles [")
    assert text.endswith("] not asymptotically stable; weight the states with marginal modes "
                         "(x, psi) or their integrals")
