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
