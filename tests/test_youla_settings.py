"""The Q-parameterised design's checks, messages, factors and optimiser settings, each against
what its docstring states (control/youla.py; the mutation group ``youla``)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

# the moderate design (2 s settling, observer poles -30 .. -60 rad/s) and rate of test_youla.py
from tests.test_youla import DT, MODERATE
from twipkit.control.state_feedback import DRIVE_STATES
from twipkit.control.youla import (
    CoprimeFactorization,
    QParamController,
    QParameter,
    coprime_factorization,
    drive_channel,
    optimize_q,
    qparam2016_gains,
    qparam_design,
    scalar_q,
)
from twipkit.errors import ConfigError, DesignError
from twipkit.model.linear import discretize_zoh

# a few optimiser steps are enough for what these tests check (the settings, not the optimum)
FEW = 30


@pytest.fixture(scope="module")
def upright(model):
    return model.linearize()


# ------------------------------------------------------------------ the factorisation's checks
def _two_states():
    """A - B F = diag(-1, 1.23456789 - 5) stable, A = diag(-1, 1.23456789) unstable."""
    A = np.diag([-1.0, 1.23456789])
    return A, np.array([[0.0], [1.0]]), np.array([[1.0, 1.0]]), np.array([[0.0, 5.0]])


@pytest.mark.parametrize("wrong, shapes", [
    ({"A": np.zeros((2, 3))}, "A (2, 3), B (2, 1), C (1, 2), F (1, 2), L (2, 1)"),
    ({"B": np.zeros((3, 1))}, "A (2, 2), B (3, 1), C (1, 2), F (1, 2), L (2, 1)"),
    ({"C": np.zeros((1, 3))}, "A (2, 2), B (2, 1), C (1, 3), F (1, 2), L (2, 1)"),
    ({"F": np.zeros((1, 3))}, "A (2, 2), B (2, 1), C (1, 2), F (1, 3), L (2, 1)"),
    ({"L": np.zeros((3, 1))}, "A (2, 2), B (2, 1), C (1, 2), F (1, 2), L (3, 1)"),
])
def test_each_wrong_shape_alone_is_refused_with_every_shape_named(wrong, shapes):
    A, B, C, F = _two_states()
    kw = {"A": A, "B": B, "C": C, "F": F, "L": np.zeros((2, 1))} | wrong
    with pytest.raises(DesignError) as exc:
        CoprimeFactorization(**kw)
    assert str(exc.value) == ("coprime factorisation needs A (n, n), B (n, m), C (p, n), "
                              f"F (m, n), L (n, p); got {shapes}")


@pytest.mark.parametrize("dt, A_diag, region", [
    (None, [-1.0, 1.23456789], "the open left half-plane"),
    (0.01, [0.5, 1.23456789], "the unit disc"),
])
def test_an_unstable_observer_is_named_with_its_region_and_eigenvalues(dt, A_diag, region):
    A = np.diag(A_diag)
    B, C = np.array([[0.0], [1.0]]), np.array([[1.0, 1.0]])
    F = np.array([[0.0, 5.0]]) if dt is None else np.array([[0.0, 1.0]])   # A - B F stable
    with pytest.raises(DesignError) as exc:
        coprime_factorization(A, B, C, F=F, L=np.zeros((2, 1)), dt=dt)
    # the eigenvalues rounded to 6 decimals: 1.23456789 -> 1.234568
    assert str(exc.value) == (f"A - L C must have every eigenvalue in {region} for a coprime "
                              f"factorisation; got [{A_diag[0]}, 1.234568]")


def test_a_factor_outside_the_eight_is_refused_by_name(upright):
    f = qparam_design(upright, dt=DT, q=0.0, **MODERATE).factorization
    with pytest.raises(DesignError) as exc:
        f.realization("Q")
    assert str(exc.value) == ("factor name must be one of ['N', 'D', 'Nt', 'Dt', 'X', 'Y', "
                              "'Xt', 'Yt']; got 'Q'")


@pytest.mark.parametrize("dt", [None, DT])
def test_to_control_gives_the_eight_factors_in_their_time_base(upright, dt):
    import control

    f = qparam_design(upright, dt=dt, q=0.0, **MODERATE).factorization
    systems = f.to_control()
    assert list(systems) == ["N", "D", "Nt", "Dt", "X", "Y", "Xt", "Yt"]
    z = np.array([0.3 + 0.7j, 2.0 + 1.0j]) if dt is not None else np.array([3 + 7j, 20 + 1j])
    for name, sys in systems.items():
        assert control.isctime(sys, strict=True) if dt is None else sys.dt == dt
        # python-control's own evaluation of C (zI - A)^-1 B + D at each point
        got = np.stack([np.atleast_2d(sys(p)) for p in z])
        np.testing.assert_allclose(got, f.evaluate(name, z), rtol=1e-9, atol=1e-12)


def test_the_drive_channel_must_be_controllable_from_the_common_mode_input(upright):
    A, b, C = drive_channel(upright)
    with pytest.raises(DesignError, match=r"^the drive channel \(x, v, phi, phi_dot\) with the "
                                          r"common-mode input is not controllable"):
        qparam2016_gains(A, np.zeros_like(b), C)


def test_yaw_poles_are_counted_for_the_yaw_subsystem(upright):
    with pytest.raises(DesignError) as exc:
        qparam_design(upright, dt=DT, q=0.0, yaw_poles=[-1.0, -2.0, -3.0], **MODERATE)
    assert str(exc.value) == ("yaw subsystem (psi, psi_dot) needs exactly 2 poles; got 3: "
                              "[(-1+0j), (-2+0j), (-3+0j)]")


# ------------------------------------------------------------------ Q
@pytest.mark.parametrize("dt", [None, 0.01])
def test_fixed_poles_q_is_the_stated_transfer_function(dt):
    """Q = (c0 w^n + ... + cn) / prod(w - w_i), w_i = -P_i (s) or exp(-P_i dt) (z)."""
    num, poles = [2.0, -3.0, 5.0], [-4.0, -9.0]
    Q = QParameter.fixed_poles(num, poles, dt=dt)
    w_i = np.asarray(poles) if dt is None else np.exp(np.asarray(poles) * dt)
    pts = np.array([0.5 + 0.8j, -0.3 + 1.7j, 2.0 + 0.0j])
    want = np.polyval(num, pts) / np.prod(pts[:, None] - w_i[None, :], axis=1)
    np.testing.assert_allclose(Q.evaluate(pts)[:, 0, 0], want, rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(Q.poles), np.sort_complex(w_i.astype(complex)),
                               rtol=1e-12)
    assert Q.kind == "fixed-poles" and Q.dt == dt


@pytest.mark.parametrize("poles", [[0.0], [0.5], [-1.0, 2.0], [], [-np.inf]])
def test_fixed_poles_must_be_negative_finite_and_some(poles):
    with pytest.raises(DesignError) as exc:
        QParameter.fixed_poles(np.ones(len(poles) + 1), poles)
    assert str(exc.value) == ("fixed poles of Q must be negative real numbers (rad/s); got "
                              f"{[float(p) for p in poles]}")


def test_fixed_poles_count_the_numerator_against_the_order():
    with pytest.raises(DesignError) as exc:
        QParameter.fixed_poles([1.0, 2.0, 3.0], [-5.0])
    assert str(exc.value) == "a Q of order 1 takes 2 numerator coefficients; got 3"


def test_scalar_q_does_not_depend_on_the_output_units(upright):
    """Q = Y(0) / Nt(0): measuring the position in units 1e14 times larger (C / 1e14, L x
    1e14, so L C and Y are unchanged) divides Nt by 1e14 and multiplies Q by 1e14; a tiny
    Nt is no zero at DC (the test is relative to Nt's own size)."""
    f = qparam_design(upright, dt=DT, q=0.0, **MODERATE).factorization
    k = 1e-14
    g = coprime_factorization(f.A, f.B, f.C * k, F=f.F, L=f.L / k, dt=DT)
    assert scalar_q(g) == pytest.approx(scalar_q(f) / k, rel=1e-9)


# ------------------------------------------------------------------ the design
def test_the_closed_loop_position_output_and_disturbance_column(upright):
    d = qparam_design(upright, dt=DT, q="scalar", outputs=("phi", "x"), **MODERATE)
    n, nk = d.factorization.A.shape[0], d.Ak.shape[0]
    lp = d.loop(disturbance=[1, 2, 3, 4])
    # Cx reads the plant's x out of (plant states, controller states), nothing else
    want = np.zeros((1, n + nk))
    want[0, DRIVE_STATES.index("x")] = 1.0
    np.testing.assert_array_equal(lp["Cx"], want)
    np.testing.assert_array_equal(lp["Bd"][:, 0], np.r_[1.0, 2.0, 3.0, 4.0, np.zeros(nk)])
    assert lp["Bd"].dtype == float and lp["Acl"].shape == (n + nk, n + nk)


def test_the_design_summary_names_every_part(upright):
    d = qparam_design(upright, dt=DT, q="scalar", **MODERATE)
    out = d.to_dict()
    assert list(out) == ["kind", "dt", "outputs", "F", "L", "Q", "controller", "yaw_gain",
                         "closed_loop_poles"]
    assert out["L"] == d.factorization.L.tolist() and out["F"] == d.factorization.F.tolist()
    assert out["yaw_gain"] == d.yaw_gain.tolist()
    assert out["closed_loop_poles"] == [[p.real, p.imag] for p in d.closed_loop_poles]
    assert out["Q"]["kind"] == "scalar" and out["controller"]["D"] == d.Dk.tolist()


@pytest.mark.parametrize("dt", [None, DT])
def test_y_minus_q_nt_tends_to_the_identity_for_any_proper_q(upright, dt):
    """Why no design is ill-posed (youla.py's _assemble): the channel is strictly proper, so
    Y - Q Nt -> I at infinity for every proper Q, here a static and a dynamic one."""
    f = qparam_design(upright, dt=dt, q=0.0, **MODERATE).factorization
    far = np.array([1e9 + 1e9j, -3e9j])
    for Q in (QParameter.static(1e6, dt=dt),
              QParameter.fixed_poles([1e4, -2e3], [-20.0], dt=dt)):
        M = f.evaluate("Y", far) - Q.evaluate(far) @ f.evaluate("Nt", far)
        # |Nt| ~ |C B| / |s| ~ 1e-9 per unit of Q at |s| = 1e9 (z likewise): a 1e6 Q moves
        # Y - Q Nt from I by ~1e-3 at most
        np.testing.assert_allclose(M[:, 0, 0], 1.0, atol=2e-3)


def test_the_controller_needs_a_design_object():
    with pytest.raises(ConfigError) as exc:
        QParamController("a design", dt=DT)
    assert str(exc.value) == "QParamController needs a QParamDesign; got str"


# ------------------------------------------------------------------ the optimiser
def _hand_ise(d, column, *, impulse, steps):
    """dt sum_k x_k^2 of the closed loop, by iteration: from x0 = the disturbance column
    (a 1 N s impulse), or under a 1 N step held on the ZOH column."""
    lp = d.loop(disturbance=column)
    Acl, Bd, Cx = lp["Acl"], lp["Bd"][:, 0], lp["Cx"][0]
    x = np.zeros(Acl.shape[0])
    total = 0.0
    if impulse:
        x[:column.size] = column
        total += (Cx @ x) ** 2
    for _ in range(steps):
        x = Acl @ x + (0.0 if impulse else Bd)
        total += (Cx @ x) ** 2
    return total * DT


def test_the_nominal_costs_are_the_stated_ise_of_the_impulse_and_the_step(upright, model):
    from twipkit.control.state_feedback import DRIVE_INDEX
    from twipkit.names import DISTURBANCE_NAMES

    e_col = upright.E[:, DISTURBANCE_NAMES.index("f_body")][DRIVE_INDEX]
    A_c, _, _ = drive_channel(upright)
    _, Ed = discretize_zoh(A_c, e_col[:, None], DT)
    nominal = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    # impulse: the infinite-horizon sum from x0 = the column (a discrete Lyapunov equation)
    # against 20 s of iteration from k = 0, where the slowest pole (-2 rad/s) has decayed by
    # e^-40: the tail is far below the 1e-8 asked (the Lyapunov solve's own round-off)
    imp = optimize_q(upright, dt=DT, h21_limit=1e6, q_poles=[-20.0], max_evaluations=FEW,
                     **MODERATE).optimization
    want = _hand_ise(nominal, e_col, impulse=True, steps=20000)
    assert imp.cost_nominal == pytest.approx(want, rel=1e-8)
    assert imp.disturbance == "impulse in f_body"
    step = optimize_q(upright, dt=DT, h21_limit=1e6, q_poles=[-20.0], max_evaluations=FEW,
                      disturbance_kind="step", horizon=0.5, **MODERATE).optimization
    want = _hand_ise(nominal, Ed[:, 0], impulse=False, steps=500)
    # the same sum in the same order (k = 1 .. 500): equal up to round-off
    assert step.cost_nominal == pytest.approx(want, rel=1e-12, abs=0.0)
    assert step.disturbance == "step in f_body"


def test_a_given_disturbance_column_is_reported_as_given(upright):
    col = upright.E[:, 0]
    o = optimize_q(upright, dt=DT, h21_limit=1e6, q_poles=[-20.0], disturbance=col,
                   max_evaluations=FEW, **MODERATE).optimization
    assert o.disturbance == "impulse in given"


def test_q_acts_on_the_position_innovation_only(upright):
    d = optimize_q(upright, dt=DT, h21_limit=1e5, q_poles=[-20.0], outputs=("phi", "x"),
                   max_evaluations=FEW, **MODERATE)
    # the phi innovation (column 0) reaches neither Q's state nor its output
    assert np.all(d.Q.B[:, 0] == 0.0) and d.Q.D[0, 0] == 0.0
    assert np.any(d.Q.B[:, 1] != 0.0)


def test_the_peaks_are_taken_on_400_frequencies_up_to_nyquist(upright):
    import control

    d = optimize_q(upright, dt=DT, h21_limit=1e5, h22_limit=1e9, q_poles=[-20.0],
                   max_evaluations=FEW, **MODERATE)
    lp = d.loop()
    # python-control's frequency response of reference -> u_c on the documented grid
    w = np.logspace(np.log10(1e-3 * np.pi), np.log10(np.pi), 400) / DT
    sys = control.ss(lp["Acl"], lp["Br"], lp["Cu"], lp["Du_r"], DT)
    mag = np.abs(sys(np.exp(1j * w * DT))).ravel()
    assert d.optimization.h21_peak == pytest.approx(float(np.max(mag)), rel=1e-9)


def test_an_effort_limit_on_the_disturbance_channel_is_met(upright):
    """h22 (disturbance -> u_c) limited to 0.9 of an optimum without that limit: the new
    optimum meets it."""
    free = optimize_q(upright, dt=DT, h21_limit=1e6, q_poles=[-20.0], max_evaluations=FEW,
                      **MODERATE).optimization
    limit = 0.9 * free.h22_peak
    o = optimize_q(upright, dt=DT, h21_limit=1e6, h22_limit=limit, q_poles=[-20.0],
                   max_evaluations=200, **MODERATE).optimization
    assert o.h22_limit == limit and o.feasible and o.h22_peak <= limit * (1 + 1e-3)
    assert o.h22_peak < 0.95 * free.h22_peak        # the limit, not the start, decided it


def test_the_h22_limit_must_be_positive(upright):
    with pytest.raises(DesignError) as exc:
        optimize_q(upright, dt=DT, h21_limit=1e5, h22_limit=-1.0)
    assert str(exc.value) == "h22_limit must be a positive number; got -1.0"


def test_the_optimiser_runs_with_its_stated_settings_without_warnings(upright):
    # scipy warns about an option it does not know (a misspelt initial simplex or tolerance
    # would be ignored in silence otherwise)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = optimize_q(upright, dt=DT, h21_limit=1e5, q_poles=[-20.0], max_evaluations=FEW,
                       **MODERATE)
    assert d.optimization.evaluations <= FEW + 2      # Nelder-Mead may finish its step


# ------------------------------------------------------------------ second round (seed 19)
def test_a_pole_on_the_stability_boundary_is_not_stable():
    A, B, C, _ = _two_states()
    # A - B F = diag(-1, 0): a pole at s = 0, on the boundary of the open left half-plane
    with pytest.raises(DesignError, match=r"^A - B F must have every eigenvalue in the open "
                                          r"left half-plane"):
        CoprimeFactorization(A=A, B=B, C=C, F=np.array([[0.0, 1.23456789]]),
                             L=np.array([[0.0], [10.0]]))


def test_the_factorisation_and_q_keep_their_matrices_as_float_arrays_of_the_stated_shapes():
    # lists in, (L given as a flat list: a column), float arrays out
    f = CoprimeFactorization(A=[[-1, 0], [0, 2]], B=[[0], [1]], C=[[1, 1]], F=[0, 5],
                             L=[0, 3])
    for name, shape in (("A", (2, 2)), ("B", (2, 1)), ("C", (1, 2)), ("F", (1, 2)),
                        ("L", (2, 1))):
        value = getattr(f, name)
        assert isinstance(value, np.ndarray) and value.dtype == float, name
        assert value.shape == shape, name
    Q = QParameter(A=[[-1.0]], B=[1.0], C=[2.0], D=[[0.5]])
    for name, shape in (("A", (1, 1)), ("B", (1, 1)), ("C", (1, 1)), ("D", (1, 1))):
        value = getattr(Q, name)
        assert isinstance(value, np.ndarray) and value.shape == shape, name


@pytest.mark.parametrize("key, label", [("poles", "Q-parameterisation state feedback"),
                                        ("observer_poles", "Q-parameterisation observer")])
def test_the_papers_pole_sets_are_counted_by_name(upright, key, label):
    A, b, C = drive_channel(upright)
    with pytest.raises(DesignError) as exc:
        qparam2016_gains(A, b, C, **{key: [-1.0, -2.0, -3.0]})
    assert str(exc.value) == (f"{label} needs exactly 4 poles; got 3: "
                              "[(-1+0j), (-2+0j), (-3+0j)]")


def test_the_reference_enters_through_one_column(upright):
    d = qparam_design(upright, dt=DT, q="scalar", outputs=("x", "phi"), **MODERATE)
    lp = d.loop()
    n = d.factorization.A.shape[0] + d.Ak.shape[0]
    assert lp["Br"].shape == (n, 1) and lp["Du_r"].shape == (1, 1)
    assert lp["Cu"].shape == (1, n)


def test_the_summary_names_q_and_the_controller_rate(upright):
    d = qparam_design(upright, dt=DT, q="scalar", **MODERATE)
    assert list(d.to_dict()["Q"]) == ["kind", "A", "B", "C", "D"]
    assert d.to_dict()["Q"]["D"] == d.Q.D.tolist()
    out = QParamController(d, dt=DT).describe()
    assert out["dt"] == DT and set(out) == set(d.to_dict())


def test_a_q_of_the_wrong_size_is_named_with_both_sizes(upright):
    with pytest.raises(DesignError) as exc:
        qparam_design(upright, dt=DT, q=QParameter.static(np.ones((1, 2)), dt=DT), **MODERATE)
    assert str(exc.value) == "Q must be 1 x 1 (inputs x outputs); got (1, 2)"


def test_the_yaw_subsystem_must_be_controllable_from_the_differential_input(upright):
    import dataclasses

    # both wheels act alike: the common-mode channel is intact, the differential one gone
    B = upright.B.copy()
    B[:, 1] = B[:, 0]
    same = dataclasses.replace(upright, B=B)
    with pytest.raises(DesignError, match=r"^the yaw subsystem \(psi, psi_dot\) with the "
                                          r"differential input is not controllable"):
        qparam_design(same, dt=DT, q=0.0, **MODERATE)


def test_a_named_disturbance_needs_the_models_disturbance_matrix(upright):
    import dataclasses

    bare = dataclasses.replace(upright, E=None)
    with pytest.raises(DesignError) as exc:
        optimize_q(bare, dt=DT, h21_limit=1e5, max_evaluations=FEW, **MODERATE)
    assert str(exc.value) == ("the jacobian model has no disturbance matrix E; use "
                              "model.linearize() or give the disturbance column as a 6-vector")


# ------------------------------------------------------------------ third round (seed 20)
def test_the_summary_names_its_kind_and_the_controller_matrices(upright):
    out = qparam_design(upright, dt=DT, q=0.0, **MODERATE).to_dict()
    assert out["kind"] == "qparam"
    assert list(out["controller"]) == ["A", "B", "C", "D"]


def test_an_unobservable_drive_channel_is_named_with_its_outputs(upright):
    A, b, C = drive_channel(upright)
    with pytest.raises(DesignError, match=r"^the observer of the drive channel from 1 "
                                          r"output\(s\) \(observability\) is not controllable"):
        qparam2016_gains(A, b, np.zeros_like(C))


@pytest.mark.parametrize("kw, message", [
    ({"h21_limit": -1.0}, "h21_limit must be a positive number; got -1.0"),
    ({"h21_limit": 1e5, "disturbance_kind": "ramp"},
     "disturbance_kind must be 'impulse' or 'step'; got 'ramp'"),
])
def test_the_optimisers_settings_are_refused_by_name(upright, kw, message):
    with pytest.raises(DesignError) as exc:
        optimize_q(upright, dt=DT, **kw)
    assert str(exc.value) == message


def test_the_optimiser_counts_every_evaluation(upright):
    o = optimize_q(upright, dt=DT, h21_limit=1e5, q_poles=[-20.0], max_evaluations=FEW,
                   **MODERATE).optimization
    # Nelder-Mead spends its whole budget here (it has not converged in 30), and may finish
    # the step it is in
    assert FEW <= o.evaluations <= FEW + 2


def test_the_controllers_initial_estimate_is_one_of_two(upright):
    d = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    with pytest.raises(ConfigError) as exc:
        QParamController(d, dt=DT, initial_estimate="guess")
    assert str(exc.value) == "initial_estimate must be 'observation' or 'zero'; got 'guess'"


# ------------------------------------------------------------------ fourth round (seed 21)
@pytest.mark.parametrize("part", ["A", "B", "C", "D"])
def test_a_q_with_a_non_finite_entry_anywhere_is_refused(part):
    kw = {"A": [[-1.0]], "B": [[1.0]], "C": [[1.0]], "D": [[0.0]]}
    kw[part] = [[math.nan]] if part != "A" else [[-math.inf]]
    # (an infinite A was a raw numpy LinAlgError from the stability check before)
    with pytest.raises(DesignError) as exc:
        QParameter(**kw)
    assert str(exc.value) == "Q's realisation must be finite; got NaN or inf"


def test_scalar_q_needs_a_single_input_channel():
    f = CoprimeFactorization(A=[[-1.0, 0.0], [0.0, -2.0]], B=np.eye(2), C=[[1.0, 1.0]],
                             F=np.zeros((2, 2)), L=np.zeros((2, 1)))
    with pytest.raises(DesignError) as exc:
        scalar_q(f)
    assert str(exc.value) == "scalar_q needs a single-input channel; got 2 inputs"


def test_given_gains_make_the_same_design_as_the_poles_they_come_from(upright):
    A, b, C = drive_channel(upright)
    F, L = qparam2016_gains(A, b, C, dt=DT, poles=MODERATE["drive_poles"],
                            observer_poles=MODERATE["observer_poles"])
    placed = qparam_design(upright, dt=DT, q="scalar", **MODERATE)
    given = qparam_design(upright, dt=DT, q="scalar", F=F, L=L)
    for name in ("Ak", "Bk", "Ck", "Dk"):
        np.testing.assert_array_equal(getattr(given, name), getattr(placed, name))


def test_a_numeric_q_acts_on_the_position_innovation_only(upright):
    d = qparam_design(upright, dt=DT, q=5.0, outputs=("phi", "x"), **MODERATE)
    np.testing.assert_array_equal(d.Q.D, [[0.0, 5.0]])


@pytest.mark.parametrize("disturbance, message", [
    ("f_wind", "disturbance must be one of ['f_body', 'f_left', 'f_right'] or a 6-vector; "
               "got 'f_wind'"),
    (np.ones(5), "a disturbance column must be 6 finite numbers; got array([1., 1., 1., 1., "
                 "1.])"),
    (np.r_[1.0, np.nan, 0, 0, 0, 0], "a disturbance column must be 6 finite numbers; got "
                                     "array([ 1., nan,  0.,  0.,  0.,  0.])"),
    # six Nones are six missing numbers (NaN as floats): refused by name, not a numpy TypeError
    ([None] * 6, "a disturbance column must be 6 finite numbers; got [None, None, None, None, "
                 "None, None]"),
])
def test_a_disturbance_is_a_named_input_or_six_finite_numbers(upright, disturbance, message):
    with pytest.raises(DesignError) as exc:
        optimize_q(upright, dt=DT, h21_limit=1e5, disturbance=disturbance, **MODERATE)
    assert str(exc.value) == message


# ------------------------------------------------------------------ fifth round
@pytest.mark.parametrize("q_dt, f_dt", [(2e-3, DT), (None, DT), (DT, None)])
def test_q_and_the_factorisation_must_share_their_time_base(upright, q_dt, f_dt):
    # two sample periods, or one discrete and one continuous: either is refused
    q = QParameter.static(1.0, dt=q_dt)
    with pytest.raises(DesignError) as exc:
        qparam_design(upright, dt=f_dt, q=q, **MODERATE)
    assert str(exc.value) == (f"Q (dt={q_dt}) and the factorisation (dt={f_dt}) must share "
                              "their time base")


@pytest.mark.parametrize("given", ["F", "L"])
def test_given_gains_come_as_a_pair(upright, given):
    with pytest.raises(DesignError) as exc:
        qparam_design(upright, dt=DT, **{given: np.zeros((1, 4)) if given == "F"
                                         else np.zeros((4, 1))})
    assert str(exc.value) == ("give both F and L, or neither (then they are placed from the "
                              "poles)")


def _slow_zero_channel(dc_gain):
    """A stable two-state channel with F = L = 0 (so Nt = P and Y = 1) whose transfer
    function ``(s + e) / ((s + 1)(s + 2))`` has a zero near DC (``e = 2 dc_gain``, so
    ``Nt(0) = dc_gain``) and its peak gain, about 0.33, near 1.4 rad/s. Returns the
    factorisation and the peak of ``|Nt|`` over scalar_q's stated 30 frequencies, computed
    from the polynomials."""
    num, den = np.array([1.0, 2.0 * dc_gain]), np.poly([-1.0, -2.0])
    A = np.array([[0.0, 1.0], [-den[2], -den[1]]])     # controllable canonical form
    f = CoprimeFactorization(A=A, B=[[0.0], [1.0]], C=[[num[1], num[0]]], F=np.zeros((1, 2)),
                             L=np.zeros((2, 1)))
    s = 1j * np.logspace(-2, 3, 30)
    return f, float(np.max(np.abs(np.polyval(num, s) / np.polyval(den, s))))


def test_a_dc_gain_below_1e_12_of_the_peak_gain_is_a_zero_at_dc():
    """scalar_q's "Nt(0) is zero": ``|Nt(0)| <= 1e-12`` times Nt's peak gain over 30
    frequencies from 0.01 to 1000 rad/s. This Nt peaks near 1.4 rad/s, 33 times above its
    gain anywhere from 100 rad/s up, so the whole band matters."""
    _, peak = _slow_zero_channel(0.0)                  # the peak with the zero at DC exactly
    f, _ = _slow_zero_channel(0.5e-12 * peak)
    with pytest.raises(DesignError, match=r"^Nt\(0\) = .*: the plant has a transmission zero "
                                          r"at DC from the input to output 0, so no finite "
                                          r"scalar Q = Y\(0\)/Nt\(0\) exists$"):
        scalar_q(f)
    # twice the tolerance is a gain, not a zero: Q = Y(0) / Nt(0) = 1 / Nt(0) (Y = 1, F = 0)
    f, _ = _slow_zero_channel(2e-12 * peak)
    # Nt(0) = C (-A)^-1 B = e / 2 + 0 in two exact steps: 1e-6 leaves room for round-off
    assert scalar_q(f) == pytest.approx(1.0 / (2e-12 * peak), rel=1e-6)


def test_the_optimum_records_its_limits_as_given(upright):
    o = optimize_q(upright, dt=DT, h21_limit=100000, h22_limit=10**9, q_poles=[-20.0],
                   max_evaluations=FEW, **MODERATE).optimization
    assert o.h21_limit == 1e5 and type(o.h21_limit) is float
    assert o.h22_limit == 1e9 and type(o.h22_limit) is float


def test_an_h22_limit_missed_by_half_is_not_feasible(upright):
    """``feasible``: the limits hold at the optimum (to 0.1 %). An h22 limit below what any
    Q of the search reaches: the optimum misses it by about half, and says so."""
    least = optimize_q(upright, dt=DT, h21_limit=1e6, h22_limit=1e-9, q_poles=[-20.0],
                       max_evaluations=FEW, **MODERATE).optimization.h22_peak
    limit = least / 1.5
    o = optimize_q(upright, dt=DT, h21_limit=1e6, h22_limit=limit, q_poles=[-20.0],
                   max_evaluations=FEW, **MODERATE).optimization
    assert 1.4 < o.h22_peak / limit < 1.6     # the premise: missed by far more than 0.1 %
    assert o.h21_peak <= 1e6 and not o.feasible


def test_the_first_command_starts_the_observer_at_zero_or_at_the_observation(upright):
    """``initial_estimate``: "zero" starts xhat at 0, "observation" at the first
    observation's drive states; Q's state starts at zero either way. The first command is
    then ``u_c = Ck xk + Dk e`` with ``xk = (xhat, 0)`` and ``e = y - r_y`` (x measured),
    the same on both wheels (no yaw error; the upright model's operating input is 0)."""
    from twipkit.sim.engine import ControllerSteps

    d = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    obs = np.array([[0.1, 0.2, 0.0, 0.0, 0.05, -0.3]])      # x, v, psi, psi_dot, phi, phi_dot
    e = obs[0, [0]]                                          # y - r_y, r = 0
    for start, xhat in (("zero", np.zeros(4)), ("observation", obs[0, [0, 1, 4, 5]])):
        c = QParamController(d, dt=DT, initial_estimate=start)
        assert c.initial_estimate == start and c.batch == 1   # built ready for one robot
        xk = np.concatenate([xhat, np.zeros(d.Ak.shape[0] - 4)])
        u_c = float((d.Ck @ xk + d.Dk @ e)[0])
        u = ControllerSteps(c, batch=1).step(0.0, obs, np.zeros((1, 6)))
        np.testing.assert_allclose(u, [[u_c, u_c]], rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ sixth round
def test_a_q_keeps_an_integer_realisation_as_floats_and_takes_empty_lists_as_static():
    Q = QParameter(A=[[-1]], B=[[1]], C=[[2]], D=[[0]])
    for name in ("A", "B", "C", "D"):
        assert getattr(Q, name).dtype == float, name
    # "A may be (0, 0) for a static Q": given as empty lists too
    static = QParameter(A=[], B=[], C=[], D=[[2.0]])
    assert static.A.shape == (0, 0) and static.B.shape == (0, 1) and static.C.shape == (1, 0)
    np.testing.assert_array_equal(static.evaluate([0.5j]), [[[2.0]]])


def test_an_unstable_q_is_named_with_its_poles():
    # one pole at s = +0.1234567 (continuous) or z = 1.1234567 (discrete), rounded to 6
    # decimals in the message
    with pytest.raises(DesignError) as exc:
        QParameter(A=[[0.1234567]], B=[[1.0]], C=[[1.0]], D=[[0.0]])
    assert str(exc.value) == ("Q must be stable (the closed loop inherits its poles); got "
                              "poles [0.123457]")
    with pytest.raises(DesignError) as exc:
        QParameter(A=[[1.1234567]], B=[[1.0]], C=[[1.0]], D=[[0.0]], dt=DT)
    assert str(exc.value) == ("Q must be stable (the closed loop inherits its poles); got "
                              "poles [1.123457]")


def test_the_design_takes_the_scalar_q_by_default_on_the_position_output(upright):
    default = qparam_design(upright, dt=DT, **MODERATE)
    assert default.Q.kind == "scalar"
    np.testing.assert_array_equal(default.Dk, qparam_design(upright, dt=DT, q="scalar",
                                                            **MODERATE).Dk)
    # with the tilt measured first, Q = Y(1) / Nt(1) of the position output (row 1), by
    # hand: Nt(1) = C (I - At0)^-1 B and Y(1) = 1 + F (I - At0)^-1 B
    d = qparam_design(upright, dt=DT, outputs=("phi", "x"), **MODERATE)
    f = d.factorization
    col = np.linalg.solve(np.eye(4) - (f.A - f.L @ f.C), f.B)
    q = (1.0 + (f.F @ col)[0, 0]) / (f.C @ col)[1, 0]
    np.testing.assert_allclose(d.Q.D, [[0.0, q]], rtol=1e-9)
    assert abs((f.C @ col)[0, 0]) > 1e-3 * abs((f.C @ col)[1, 0])   # the phi row differs


@pytest.mark.parametrize("name", ["h21_limit", "h22_limit"])
def test_an_effort_limit_of_zero_is_refused(upright, name):
    kw = {"h21_limit": 1e5, name: 0}
    with pytest.raises(DesignError) as exc:
        optimize_q(upright, dt=DT, **kw)
    assert str(exc.value) == f"{name} must be a positive number; got 0"


def test_a_step_horizon_of_one_sample_sums_one_sample(upright):
    from twipkit.control.state_feedback import DRIVE_INDEX
    from twipkit.names import DISTURBANCE_NAMES

    e_col = upright.E[:, DISTURBANCE_NAMES.index("f_body")][DRIVE_INDEX]
    A_c, _, _ = drive_channel(upright)
    _, Ed = discretize_zoh(A_c, e_col[:, None], DT)
    nominal = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    o = optimize_q(upright, dt=DT, h21_limit=1e6, q_poles=[-20.0], max_evaluations=FEW,
                   disturbance_kind="step", horizon=DT, **MODERATE).optimization
    # J = dt x_1^2 (round(horizon / dt) = 1 sample): the same single product, so equal up
    # to round-off; abs=0, as J is about 1e-18 m^2 s here (two samples' would be 17 times it)
    assert o.cost_nominal == pytest.approx(_hand_ise(nominal, Ed[:, 0], impulse=False,
                                                     steps=1), rel=1e-12, abs=0.0)


def test_a_continuous_design_is_refused_by_the_controller_by_name(upright):
    d = qparam_design(upright, dt=None, q=0.0, **MODERATE)
    with pytest.raises(ConfigError) as exc:
        QParamController(d, dt=DT)
    assert str(exc.value) == ("this Q-parameterised design is continuous; design it in "
                              "discrete time for this rate: qparam_design(model, dt=0.001)")


def test_a_discrete_dc_gain_below_1e_12_of_the_peak_gain_is_a_zero_at_dc():
    """The discrete band of scalar_q's tolerance: 30 angles from 0.01 to pi rad per sample.
    ``Nt(z) = 2^-10 / (z - a) - 2^-9 / (z - b) + g / (2 (z - 1/2))`` with ``1 - a = 2^-10``
    and ``1 - b = 2^-9`` (exact in binary, so ``Nt(1) = 1 - 1 + g`` is ``g`` without
    round-off): it peaks below 0.01 rad per sample, so the band's low end decides its
    reference gain (about 0.1 at 0.01 rad; below 0.02 from 0.06 rad up)."""
    a, b = 1.0 - 2.0**-10, 1.0 - 2.0**-9

    def channel(g):
        C = [[2.0**-10, -(2.0**-9), g / 2.0]]
        return CoprimeFactorization(A=np.diag([a, b, 0.5]), B=np.ones((3, 1)), C=C,
                                    F=np.zeros((1, 3)), L=np.zeros((3, 1)), dt=DT)

    z = np.exp(1j * np.linspace(0.01, np.pi, 30))
    peak = float(np.max(np.abs(2.0**-10 / (z - a) - 2.0**-9 / (z - b))))
    assert 0.05 < peak < 0.2
    with pytest.raises(DesignError, match=r"^Nt\(0\) = .*: the plant has a transmission zero"):
        scalar_q(channel(0.5e-12 * peak))
    # twice the tolerance is a gain: Q = Y(1) / Nt(1) = 1 / g (F = 0, so Y = 1); g's own
    # part of Nt(1), g / (2 (1 - 1/2)) = g, is exact, so 1e-9 is room for the solve alone
    assert scalar_q(channel(2e-12 * peak)) == pytest.approx(1.0 / (2e-12 * peak), rel=1e-9)


# ------------------------------------------------------------------ seventh round
@pytest.mark.parametrize("q", [math.nan, math.inf, [1.0]])
def test_a_q_that_is_no_finite_number_is_named(upright, q):
    with pytest.raises(DesignError) as exc:
        qparam_design(upright, dt=DT, q=q, **MODERATE)
    assert str(exc.value) == (f"q must be 'scalar', a finite number or a QParameter; got "
                              f"{q!r}")


# ------------------------------------------------------------------ session 8 (full run)
def test_the_searchs_first_step_in_each_coefficient_scales_with_the_denominators(upright,
                                                                                  monkeypatch):
    """optimize_q's docstring: the search starts at Q = 0 with a first step of ``h21_limit / 2 *
    max(1, |d_i|)`` in numerator coefficient i. A Q of order 2 with slow poles (-1 and -2 rad/s
    at 1 kHz) has ``d = (1, -(exp(-dt) + exp(-2 dt)), exp(-3 dt))``, its middle coefficient
    1.997: the middle step is 1.997 times the others (divided, it would be 0.5 times)."""
    original = QParameter.fixed_poles
    numerators = []

    def spy(cls, numerator, poles, **kw):
        numerators.append(np.array(numerator, dtype=float))
        return original(numerator, poles, **kw)

    monkeypatch.setattr(QParameter, "fixed_poles", classmethod(spy))
    limit = 1e5
    o = optimize_q(upright, dt=DT, h21_limit=limit, q_poles=[-1.0, -2.0], max_evaluations=6,
                   **MODERATE).optimization
    # every evaluation builds one Q; besides them, the validation, the nominal and the final
    # design build one each
    assert o.evaluations == len(numerators) - 3
    d = np.array([1.0, -(math.exp(-DT) + math.exp(-2 * DT)), math.exp(-3 * DT)])
    step = limit / 2 * np.maximum(1.0, np.abs(d))
    assert step[1] == pytest.approx(limit / 2 * 1.997, rel=1e-5)
    # the calls: the poles' validation (ones), the nominal design (zeros), then the simplex's
    # vertices: zeros and each coefficient stepped alone, in order
    assert np.array_equal(numerators[0], np.ones(3))
    assert np.array_equal(numerators[1], np.zeros(3))
    assert np.array_equal(numerators[2], np.zeros(3))
    for i in range(3):
        expected = np.zeros(3)
        expected[i] = step[i]
        # the same product as the code's (theta * scale), so equal up to one rounding
        np.testing.assert_allclose(numerators[3 + i], expected, rtol=1e-15, atol=0)


class _Stop(Exception):
    """Raised by a stand-in for scipy's minimize once it has what a test reads."""


def _objective(upright, monkeypatch, **kw):
    """optimize_q's objective function and Nelder-Mead options, as passed to scipy's minimize
    (the search itself is not run)."""
    import scipy.optimize

    seen = {}

    def stand_in(fun, x0, **options):
        seen.update(fun=fun, x0=x0, **options)
        raise _Stop

    monkeypatch.setattr(scipy.optimize, "minimize", stand_in)
    with pytest.raises(_Stop):
        optimize_q(upright, dt=DT, **MODERATE, **kw)
    return seen


def test_the_searchs_objective_is_the_normalised_cost_plus_the_stated_penalty(upright,
                                                                             monkeypatch):
    """optimize_q's docstring: ``J / J_nominal + 1e4 v^2 + 1e3 v`` with ``v`` the largest
    relative excess over a limit, at most ``max_evaluations`` (400 by default) evaluations.
    At Q = 0 (theta = 0) J is J_nominal, so the cost term is 1 exactly."""
    h21_0 = optimize_q(upright, dt=DT, h21_limit=1e6, max_evaluations=1,
                       **MODERATE).optimization.h21_nominal
    zero = np.zeros(2)
    seen = _objective(upright, monkeypatch, h21_limit=2 * h21_0)
    assert seen["options"]["maxfev"] == 400
    assert seen["fun"](zero) == 1.0                        # within the limit: no penalty
    # limits of a half and a quarter of the peak: v = 1 and v = 3 exactly (halving is exact
    # in binary), so 1 + 1e4 + 1e3 and 1 + 1e4 * 9 + 1e3 * 3, to round-off
    for fraction, value in ((2, 11001.0), (4, 93001.0)):
        seen = _objective(upright, monkeypatch, h21_limit=h21_0 / fraction)
        assert seen["fun"](zero) == pytest.approx(value, rel=1e-12, abs=0)
    # an h22 limit far above every peak adds nothing
    seen = _objective(upright, monkeypatch, h21_limit=2 * h21_0, h22_limit=1e30)
    assert seen["fun"](zero) == 1.0


def test_a_step_costs_three_seconds_by_default(upright):
    """optimize_q's ``horizon`` defaults to 3 s: the step's nominal J is dt sum_k x_k^2 over
    3000 samples at 1 kHz (4000 give a J 35 % larger here)."""
    from twipkit.control.state_feedback import DRIVE_INDEX
    from twipkit.names import DISTURBANCE_NAMES

    e_col = upright.E[:, DISTURBANCE_NAMES.index("f_body")][DRIVE_INDEX]
    A_c, _, _ = drive_channel(upright)
    _, Ed = discretize_zoh(A_c, e_col[:, None], DT)
    nominal = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    o = optimize_q(upright, dt=DT, h21_limit=1e6, max_evaluations=1, disturbance_kind="step",
                   **MODERATE).optimization
    want = _hand_ise(nominal, Ed[:, 0], impulse=False, steps=3000)
    # the same sum in the same order: equal up to round-off
    assert o.cost_nominal == pytest.approx(want, rel=1e-12, abs=0.0)


def test_optimize_q_without_dt_is_refused_by_name(upright):
    with pytest.raises(DesignError) as exc:
        optimize_q(upright, dt=None, h21_limit=1e5, **MODERATE)
    assert str(exc.value) == "optimize_q designs the discrete controller; give dt (s)"


def test_the_optimised_design_places_the_given_yaw_poles(upright):
    given = qparam_design(upright, dt=DT, q=0.0, yaw_poles=[-3.0, -4.0], **MODERATE)
    default = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    assert not np.allclose(given.yaw_gain, default.yaw_gain)
    d = optimize_q(upright, dt=DT, h21_limit=1e6, max_evaluations=1, yaw_poles=[-3.0, -4.0],
                   **MODERATE)
    # the same placement from the same poles
    np.testing.assert_array_equal(d.yaw_gain, given.yaw_gain)


def test_the_search_starts_and_stops_as_stated(upright, monkeypatch):
    """optimize_q's docstring: the start Q = 0 and each (scaled) coefficient stepped alone by
    a half; stop at 1e-6 in the coefficients and 1e-9 in the objective."""
    seen = _objective(upright, monkeypatch, h21_limit=1e5, q_poles=[-20.0, -30.0])
    np.testing.assert_array_equal(seen["x0"], np.zeros(3))
    np.testing.assert_array_equal(seen["options"]["initial_simplex"],
                                  np.vstack([np.zeros(3), 0.5 * np.eye(3)]))
    assert seen["options"]["xatol"] == 1e-6 and seen["options"]["fatol"] == 1e-9


def _just_at(peak):
    """The limit whose ``limit * (1 + 1e-3)`` is ``peak`` to the last bit (a neighbour of
    ``peak / 1.001``)."""
    limit = peak / (1 + 1e-3)
    for _ in range(4):
        if limit * (1 + 1e-3) == peak:
            return limit
        limit = math.nextafter(limit, math.inf if limit * (1 + 1e-3) < peak else -math.inf)
    raise AssertionError(f"no float limit puts {peak} exactly at the tolerance")


def test_a_peak_exactly_at_the_tolerance_is_feasible_and_one_bit_above_is_not(upright):
    """QOptimization.feasible: ``peak <= limit * (1 + 1e-3)``. One evaluation leaves the
    search at its start, Q = 0, so the optimum's peaks are the nominal design's whatever the
    limits (checked)."""
    def run(h21_limit, h22_limit=None):
        return optimize_q(upright, dt=DT, h21_limit=h21_limit, h22_limit=h22_limit,
                          max_evaluations=1, **MODERATE).optimization

    start = run(1e30, 1e30)
    h21, h22 = start.h21_peak, start.h22_peak
    assert h21 == start.h21_nominal and start.cost == start.cost_nominal
    for name, limits in (("h21", lambda lim: (lim, None)), ("h22", lambda lim: (1e30, lim))):
        peak = h21 if name == "h21" else h22
        at = _just_at(peak)
        o = run(*limits(at))
        assert (o.h21_peak, o.h22_peak) == (h21, h22)
        assert o.feasible, name
        assert not run(*limits(math.nextafter(at, 0.0))).feasible, name
        assert not run(*limits(peak / 1.5)).feasible, name     # 50 % above


@pytest.mark.parametrize("numerator, poles, message", [
    ([None, 1.0], [-1.0], "Q's realisation must be finite; got NaN or inf"),
    ([1.0, 1.0], [None], "fixed poles of Q must be negative real numbers (rad/s); got [nan]"),
])
def test_a_missing_coefficient_or_pole_of_a_fixed_poles_q_is_refused_by_name(numerator, poles,
                                                                             message):
    # None is a missing number (NaN as a float): the design's refusal, not a numpy TypeError
    with pytest.raises(DesignError) as exc:
        QParameter.fixed_poles(numerator, poles)
    assert str(exc.value) == message


def _channel_with_dc_term(A, B, C, g, dt):
    """F = L = 0 (so Nt = P and Y = 1): a main channel (A, B, C) with a zero at DC, beside one
    more state whose whole part of Nt(0) is g, exactly: ``g / (s + 1)`` or, discrete,
    ``(g / 2) / (z - 1/2)``."""
    n = len(A)
    A = np.block([[np.asarray(A, float), np.zeros((n, 1))],
                  [np.zeros((1, n)), np.array([[-1.0 if dt is None else 0.5]])]])
    B = np.vstack([np.asarray(B, float), [[1.0]]])
    C = np.hstack([np.asarray(C, float), [[g if dt is None else g / 2]]])
    return CoprimeFactorization(A=A, B=B, C=C, F=np.zeros((1, n + 1)),
                                L=np.zeros((n + 1, 1)), dt=dt)


_W0 = 3000.0
_ZERO_AT_DC_CHANNELS = {
    # s / ((s + 1)(s + 2)): a smooth peak of 1/3 at sqrt(2) rad/s, between two of the 30
    # frequencies, so its peak on a grid depends on where every point falls
    "continuous, a peak inside the band": ([[0.0, 1.0], [-2.0, -3.0]], [[0.0], [1.0]],
                                           [[0.0, 1.0]], None),
    # w0^2 s / ((s + 1)(s^2 + w0 s + w0^2)), w0 = 3000 rad/s: still rising at the band's
    # top, 1000 rad/s, so its peak on a grid depends on where the band ends
    "continuous, rising past the band's top": (
        [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-_W0**2, -(_W0**2 + _W0), -(_W0 + 1.0)]],
        [[0.0], [0.0], [1.0]], [[0.0, _W0**2, 0.0]], None),
    # (z - 1) / (z^2 - 2 r cos(1) z + r^2), r = 0.8: a smooth peak near 1 rad per sample,
    # between two of the 30 angles
    "discrete, a peak inside the band": (
        [[0.0, 1.0], [-0.64, 1.6 * math.cos(1.0)]], [[0.0], [1.0]], [[-1.0, 1.0]], DT),
}


@pytest.mark.parametrize("case", list(_ZERO_AT_DC_CHANNELS))
def test_scalar_qs_zero_at_dc_is_1e_12_of_the_peak_on_exactly_the_stated_grid(case):
    """scalar_q's docstring: Nt(0) is zero when ``|Nt(0)| <= 1e-12`` times the largest |Nt| on
    30 frequencies log-spaced from 0.01 to 1000 rad/s (discrete: 30 angles from 0.01 to pi).
    The threshold is taken here on exactly that grid; a part in a million on either side of
    it decides, and so does the threshold itself (inclusive). Another grid's peak differs by
    more than that on these channels (their peaks fall between grid points or past the top)."""
    A, B, C, dt = _ZERO_AT_DC_CHANNELS[case]
    grid = (1j * np.logspace(-2, 3, 30) if dt is None
            else np.exp(1j * np.linspace(0.01, np.pi, 30)))

    def threshold(g):
        return 1e-12 * float(np.max(np.abs(_channel_with_dc_term(A, B, C, g, dt)
                                           .evaluate("Nt", grid))))

    f = _channel_with_dc_term(A, B, C, 1e-9, dt)
    assert f.evaluate("Nt", f.dc_point)[0, 0, 0] == 1e-9         # the DC term alone, exact
    t = threshold(0.0)
    for g, zero in ((t * (1 - 1e-6), True), (t * (1 + 1e-6), False)):
        f = _channel_with_dc_term(A, B, C, g, dt)
        if zero:
            with pytest.raises(DesignError, match=r"^Nt\(0\) = "):
                scalar_q(f)
        else:
            # Q = Y(0) / Nt(0) = 1 / g (Y = 1): one division
            assert scalar_q(f) == pytest.approx(1.0 / g, rel=1e-12, abs=0)
    # exactly at the threshold (g feeds back into the peak at 1e-12 of it: a fixed point)
    g = t
    for _ in range(5):
        if threshold(g) == g:
            break
        g = threshold(g)
    assert threshold(g) == g
    with pytest.raises(DesignError, match=r"^Nt\(0\) = "):
        scalar_q(_channel_with_dc_term(A, B, C, g, dt))


def test_only_a_siso_q_acts_on_one_output():
    with pytest.raises(DesignError) as exc:
        QParameter.static(np.ones((1, 2))).on_output(0, 2)
    assert str(exc.value) == "on_output needs a SISO Q; got (1, 2)"


def test_the_controller_refuses_a_design_for_a_rate_a_part_in_a_million_away(upright):
    """QParamController: the design's dt must equal the controller's to 1e-9 (relative)."""
    d = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    QParamController(d, dt=DT * (1 + 1e-10))                 # within 1e-9: the same rate
    with pytest.raises(ConfigError) as exc:
        QParamController(d, dt=DT * (1 + 1e-6))
    assert str(exc.value) == f"the design is for dt = {DT} s; got dt = {DT * (1 + 1e-6)} s"


@pytest.mark.parametrize("dt", [None, DT])
def test_the_yaw_loop_has_the_given_poles_in_its_time_base(upright, dt):
    """The yaw subsystem (psi, psi_dot) with the differential input, closed by
    ``u_d = -yaw_gain (psi, psi_dot)``, has the yaw poles p (continuous), or ``exp(p dt)``
    on its ZOH discretisation (discrete): written out here from the model's matrices."""
    from twipkit.control.state_feedback import WHEEL_TRANSFORM, YAW_INDEX

    d = qparam_design(upright, dt=dt, q=0.0, yaw_poles=[-3.0, -4.0], **MODERATE)
    A = upright.A[np.ix_(YAW_INDEX, YAW_INDEX)]
    b = (upright.B @ WHEEL_TRANSFORM)[YAW_INDEX, 1:]
    want = np.array([-4.0, -3.0])
    if dt is not None:
        A, b = discretize_zoh(A, b, dt)
        want = np.exp(want * dt)
    got = np.sort(np.linalg.eigvals(A - b @ d.yaw_gain).real)
    # pole placement on a 2-state system: exact up to round-off
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)


def test_a_discrete_pole_on_the_unit_circle_is_not_stable():
    # A - B F = diag(0.5, 1.0): a pole at z = 1, on the boundary of the unit disc
    A, B, C = np.diag([0.5, 1.5]), np.array([[0.0], [1.0]]), np.array([[1.0, 1.0]])
    with pytest.raises(DesignError, match=r"^A - B F must have every eigenvalue in the unit "
                                          r"disc"):
        CoprimeFactorization(A=A, B=B, C=C, F=np.array([[0.0, 0.5]]),
                             L=np.zeros((2, 1)), dt=DT)


def test_a_failed_observer_placement_from_two_outputs_is_named(upright):
    A, b, C = drive_channel(upright, outputs=("x", "phi"))
    # a pole three times over from two outputs: more than the output rank allows
    with pytest.raises(DesignError) as exc:
        qparam2016_gains(A, b, C, dt=None, poles=MODERATE["drive_poles"],
                         observer_poles=[-30.0, -30.0, -30.0, -40.0])
    assert str(exc.value) == ("observer pole placement failed: at least one of the requested "
                              "pole is repeated more than rank(B) times")


@pytest.mark.parametrize("A, B, C, shapes", [
    (np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2)), "A (2, 3), B (2, 1), C (1, 2)"),
    # B and C of the sizes A's columns would ask for: A's rows still decide
    (np.zeros((2, 3)), np.zeros((3, 1)), np.zeros((1, 3)), "A (2, 3), B (3, 1), C (1, 3)"),
    (-np.eye(2), np.zeros((3, 1)), np.zeros((1, 2)), "A (2, 2), B (3, 1), C (1, 2)"),
    (-np.eye(2), np.zeros((2, 1)), np.zeros((1, 3)), "A (2, 2), B (2, 1), C (1, 3)"),
])
def test_a_q_realisation_of_the_wrong_shapes_is_refused_with_every_shape_named(A, B, C, shapes):
    with pytest.raises(DesignError) as exc:
        QParameter(A=A, B=B, C=C, D=np.zeros((1, 1)))
    assert str(exc.value) == ("Q's realisation needs A (n, n), B (n, p) and C (m, n) for D "
                              f"(m, p); got {shapes}, D (1, 1)")


def test_a_q_realisation_takes_b_and_c_of_the_right_size_in_any_shape():
    # QParameter reshapes B and C to (n, p) and (m, n): flat lists of the right size do
    q = QParameter(A=[[-1.0, 0.0], [0.0, -2.0]], B=[1.0, 2.0, 3.0, 4.0], C=[5.0, 6.0],
                   D=np.zeros((1, 2)))
    assert q.B.shape == (2, 2) and q.C.shape == (1, 2)
    np.testing.assert_array_equal(q.B, [[1.0, 2.0], [3.0, 4.0]])
