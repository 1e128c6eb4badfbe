"""Q-parameterisation (the 2016 paper) on the muhammad2013 robot: factorisation, Q, controller."""

from __future__ import annotations

import numpy as np
import pytest

from tests.closed_loop import balance
from twipkit.control.specs import design_spec
from twipkit.control.youla import (
    QPARAM2016_DRIVE_POLES,
    QPARAM2016_OBSERVER_POLES,
    QParamController,
    QParameter,
    coprime_factorization,
    drive_channel,
    optimize_q,
    qparam_design,
    scalar_q,
)
from twipkit.errors import ConfigError, DesignError

DT = 1e-3
# A moderate design for the numerical and nonlinear checks: the 2016 Q-parameterisation paper's
# procedure with a 2 s settling time (poles -2 +/- 2.73j, -12, -20) and observer poles -30 .. -60.
# The 2016 Q-parameterisation paper's own 0.1 s specification gives gains of order 1e7 N m/m (as the
# paper's printed F1 is), which double precision cannot close into a loop accurately (checked below
# where it can be).
MODERATE = {"drive_poles": design_spec(overshoot=10, settling_time=2.0).poles((6, 10)),
            "observer_poles": [-30.0, -40.0, -50.0, -60.0]}


@pytest.fixture(scope="module")
def upright(model):
    return model.linearize()


def _points(dt):
    pts = np.array([0.3 + 0.7j, 2 + 1j, -0.5 + 0.2j, 0.9j])
    return pts if dt is not None else 100 * pts


def _rel(a, b, c, d):
    """|a b + c d - I| relative to |a||b| + |c||d| (entries are O(1e7) and cancel)."""
    eye = np.eye((a @ b).shape[1])[None]
    return np.max(np.abs(a @ b + c @ d - eye) / (np.abs(a) @ np.abs(b) + np.abs(c) @ np.abs(d)))


@pytest.mark.parametrize("dt", [None, DT])
def test_qparam2016_bezout_identities(upright, dt):
    # the Q-parameterisation paper (2016), section 4: YD + XN = I and Nt Xt + Dt Yt = I; also Y Xt =
    # X Yt, Dt N = Nt D. The terms are of order 1e7 and cancel to 1, so the residual is judged
    # relative to the terms' sizes: 1e-10 leaves two orders above what we see (1e-12).
    f = qparam_design(upright, dt=dt, q=0.0).factorization
    z = _points(dt)
    Y, D, X, N, Nt, Xt, Dt, Yt = (f.evaluate(n, z) for n in
                                  ("Y", "D", "X", "N", "Nt", "Xt", "Dt", "Yt"))
    assert _rel(Y, D, X, N) < 1e-10
    assert _rel(Nt, Xt, Dt, Yt) < 1e-10
    assert np.max(np.abs(Y @ Xt - X @ Yt) / (np.abs(Y) @ np.abs(Xt))) < 1e-10
    assert np.max(np.abs(Dt @ N - Nt @ D) / (np.abs(Dt) @ np.abs(N))) < 1e-10
    # both factorisations are the plant
    A, B, C = f.A, f.B, f.C
    P = np.array([C @ np.linalg.solve(w * np.eye(4) - A, B) for w in z])
    np.testing.assert_allclose(N @ np.linalg.inv(D), P, rtol=1e-6)
    np.testing.assert_allclose(np.linalg.inv(Dt) @ Nt, P, rtol=1e-6)
    # F and L place the 2016 Q-parameterisation paper's poles (mapped by z = exp(s dt) for the
    # discrete design)
    fp, lp = QPARAM2016_DRIVE_POLES, QPARAM2016_OBSERVER_POLES
    if dt is not None:
        fp, lp = np.exp(fp * dt), np.exp(lp * dt)
    # eigenvalues of 4 x 4 matrices with distinct, well-separated poles: measured within
    # 2e-9 relative (continuous and discrete); 1e-8 is five times that
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(f.A0)), np.sort_complex(fp),
                               rtol=1e-8)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(f.At0).real), np.sort(lp.real),
                               rtol=1e-8)


def test_qparam2016_scalar_q_puts_an_integrator_in_k(upright):
    # Q = Y(0)/Nt(0) (the Q-parameterisation paper (2016); paper: 3.4459e10 for its plant). For this
    # robot at 1 kHz it is ~6e15 N m/m, K's high-frequency gain: so large that K cannot even be
    # evaluated accurately in double precision (Y - Q Nt cancels 16 digits). On the moderate design
    # (Q ~ 7e6) the effect is visible: Y - Q Nt vanishes at z = 1, so K has a pole there (an
    # integrator) and |K| grows like 1/|z - 1| towards DC.
    d = qparam_design(upright, dt=DT, q="scalar")
    f = d.factorization
    q = d.Q.D[0, 0]
    assert 1e15 < q < 1e16
    y1, nt1 = f.evaluate("Y", 1.0)[0, 0, 0], f.evaluate("Nt", 1.0)[0, 0, 0]
    assert abs(y1 - q * nt1) < 1e-6 * abs(y1)
    m = qparam_design(upright, dt=DT, q="scalar", **MODERATE)
    near = 1 + np.array([1e-5, 1e-6, 1e-7])
    k = np.abs(m.controller_response(near)[:, 0, 0])
    # |K| = c / |z - 1| + O(1): the ratio is 10 up to the O(1) term's share, which shrinks
    # with |z - 1| (measured 0.27 % at 1e-5 -> 1e-6); 1 % still refuses a 1/|z - 1|^2 or a
    # finite K(1) (ratios 100 and 1)
    np.testing.assert_allclose(k[1:] / k[:-1], 10.0, rtol=0.01)
    k0 = np.abs(qparam_design(upright, dt=DT, q=0.0, **MODERATE).controller_response(near))
    assert np.ptp(k0) < 0.01 * k0.max()  # Q = 0: no integrator, K(1) finite
    assert np.min(np.abs(np.linalg.eigvals(m.Ak) - 1.0)) < 1e-9


@pytest.mark.parametrize("q", [0.0, "scalar"])
def test_h11_unit_dc_gain_for_any_q(upright, q):
    # The position has a double pole at s = 0 (z = 1), so h11(DC) = 1 for every stable Q;
    # the paper's Q condition is about K's integrator, not about h11.
    d = qparam_design(upright, dt=DT, q=q, **MODERATE)
    assert d.h11(np.array([1.0]))[0] == pytest.approx(1.0, abs=1e-6)


def test_controller_realisation_is_the_youla_formula(upright):
    Q = QParameter.fixed_poles([2000.0, -1500.0], [-20.0], dt=DT)
    d = qparam_design(upright, dt=DT, q=Q, **MODERATE)
    f = d.factorization
    z = _points(DT)
    Qz = Q.evaluate(z)
    K = np.linalg.solve(f.evaluate("Y", z) - Qz @ f.evaluate("Nt", z),
                        f.evaluate("X", z) + Qz @ f.evaluate("Dt", z))
    np.testing.assert_allclose(d.controller_response(z), K, rtol=1e-8)


@pytest.mark.parametrize("q", [0.0, "scalar", "dynamic", "second-order"])
def test_closed_loop_poles_are_the_union(upright, q):
    # Closed loop of the ZOH plant with the realised K: eig(A - BF), eig(A - LC), poles of Q.
    if q == "dynamic":
        q = QParameter.fixed_poles([2000.0, -1500.0], [-20.0], dt=DT)
    elif q == "second-order":
        q = QParameter.fixed_poles([100.0, -50.0, 10.0], [-20.0, -35.0], dt=DT)
    d = qparam_design(upright, dt=DT, q=q, **MODERATE)
    f = d.factorization
    expected = np.concatenate([np.linalg.eigvals(f.A0), np.linalg.eigvals(f.At0), d.Q.poles])
    got = d.closed_loop_poles
    assert got.size == expected.size
    for p in expected:  # each expected pole found (poles near z = 1 are sensitive: 1e-6)
        assert np.min(np.abs(got - p)) < 1e-6


def test_continuous_design_union(upright):
    Q = QParameter.fixed_poles([5.0, 100.0], [-20.0])
    d = qparam_design(upright, dt=None, q=Q, **MODERATE)
    f = d.factorization
    expected = np.concatenate([np.linalg.eigvals(f.A0), np.linalg.eigvals(f.At0), d.Q.poles])
    for p in expected:
        assert np.min(np.abs(d.closed_loop_poles - p)) < 1e-6 * max(1.0, abs(p))


@pytest.mark.parametrize("kw", [{}, MODERATE])
def test_tustin_emulation_fails_discrete_design_holds(upright, kw):
    # The choice in youla.py: at 1 kHz, a continuous K emulated by Tustin loses stability on the ZOH
    # plant (the 2016 Q-parameterisation paper's specification, and even the moderate one: K itself
    # has fast poles), while the design on the ZOH plant keeps every pole inside the unit circle.
    import control

    from twipkit.model.linear import discretize_zoh

    dc = qparam_design(upright, dt=None, q=0.0, **kw)
    Kt = control.c2d(control.ss(dc.Ak, dc.Bk, dc.Ck, dc.Dk), DT, "tustin")
    A, B = discretize_zoh(dc.factorization.A, dc.factorization.B, DT)
    C = dc.factorization.C
    Acl = np.block([[A + B @ Kt.D @ C, B @ Kt.C], [Kt.B @ C, Kt.A]])
    assert np.max(np.abs(np.linalg.eigvals(Acl))) > 1.0
    dd = qparam_design(upright, dt=DT, q=0.0, **kw)
    assert np.max(np.abs(dd.closed_loop_poles)) < 1.0


def test_qparam2016_specification_is_beyond_the_robot(upright):
    # The 2016 Q-parameterisation paper's poles on this robot ask for ~1e6 N m from a 0.2 rad tilt
    # (F ~ 1e7, like the paper's printed F1): the linear design holds, a 15 kg robot cannot follow.
    d = qparam_design(upright, dt=DT, q=0.0)
    c = QParamController(d, dt=DT)
    x = np.zeros((1, 6))
    x[0, 4] = 0.2
    from twipkit.sim.engine import ControllerSteps

    assert np.max(np.abs(ControllerSteps(c).step(0.0, x, np.zeros(6)))) > 1e5


def test_optimised_q_trades_ise_against_effort(upright):
    # Impulse of 1 N s on the body (f_body); J = ISE of x. With a loose limit the optimiser
    # improves on Q = 0; with a tight one it lowers the h21 peak below Q = 0's.
    loose = optimize_q(upright, dt=DT, h21_limit=1e6, q_poles=[-20.0], **MODERATE)
    o = loose.optimization
    assert o.feasible and o.cost < 0.9 * o.cost_nominal and o.h21_peak <= 1e6 * 1.001
    tight = optimize_q(upright, dt=DT, h21_limit=2e4, q_poles=[-20.0], **MODERATE)
    assert tight.optimization.h21_peak < 0.5 * tight.optimization.h21_nominal
    assert np.max(np.abs(tight.closed_loop_poles)) < 1.0


def test_bad_input(upright):
    A, b, C = drive_channel(upright)
    with pytest.raises(DesignError, match=r"A - B F must have every eigenvalue"):
        coprime_factorization(A, b, C, F=np.zeros((1, 4)), L=np.zeros((4, 1)))
    with pytest.raises(DesignError, match="Q must be stable"):
        QParameter.fixed_poles([1.0, 1.0], [-20.0]).__class__(
            A=[[1.5]], B=[[1.0]], C=[[1.0]], D=[[0.0]], dt=DT)
    with pytest.raises(DesignError, match="fixed poles of Q must be negative"):
        QParameter.fixed_poles([1.0, 1.0], [20.0], dt=DT)
    with pytest.raises(ConfigError, match="outputs must include 'x'"):
        qparam_design(upright, dt=DT, outputs=("phi",))
    with pytest.raises(ConfigError, match="outputs must be distinct drive states"):
        qparam_design(upright, dt=DT, outputs=("x", "psi"))
    # a plant with a transmission zero at DC, P = s / ((s + 1)(s + 2)): Nt(0) = 0
    fz = coprime_factorization(np.array([[0.0, 1.0], [-2.0, -3.0]]), np.array([[0.0], [1.0]]),
                               np.array([[0.0, 1.0]]), F=np.zeros((1, 2)), L=np.zeros((2, 1)))
    with pytest.raises(DesignError, match=r"Nt\(0\) = .*zero at DC"):
        scalar_q(fz)
    with pytest.raises(ConfigError, match="design it in discrete time"):
        QParamController(qparam_design(upright, dt=None, q=0.0, **MODERATE), dt=DT)
    with pytest.raises(ConfigError, match=r"design is for dt = 0\.001 s"):
        QParamController(qparam_design(upright, dt=DT, q=0.0, **MODERATE), dt=0.002)
    with pytest.raises(DesignError, match="q must be"):
        qparam_design(upright, dt=DT, q="optimal")


def test_qparam_balances_nonlinear_model(model, upright):
    # 0.2 rad initial tilt, 1 ms ticks, 10 s, observer started at the first observation: the
    # moderate design with Q = 0, with a first-order Q optimised under h21 <= 1e5 N m/m (position
    # measured) and under h21 <= 2e4 N m/m (position and tilt measured). Slowest poles -2 +/- 2.7j:
    # 0.2 e^-20 is far below 0.01 rad. (A Q optimised under the loose 1e6 limit above does not
    # survive the nonlinear plant: the large Q amplifies the model mismatch, as the 2016
    # Q-parameterisation paper's scalar Q does; the effort limit is what makes it usable.)
    ctrls = [
        QParamController(qparam_design(upright, dt=DT, q=0.0, **MODERATE), dt=DT),
        QParamController(optimize_q(upright, dt=DT, h21_limit=1e5, q_poles=[-20.0],
                                    **MODERATE), dt=DT),
        QParamController(optimize_q(upright, dt=DT, h21_limit=2e4, q_poles=[-20.0],
                                    outputs=("x", "phi"), **MODERATE), dt=DT),
    ]
    phis = balance(model, ctrls, t_end=10.0)
    assert np.all(np.isfinite(phis)) and np.all(np.abs(phis) < 1.0)
    np.testing.assert_array_less(np.abs(phis[:, -1]), 0.01)


def test_disturbance_response_matches_an_independent_closed_loop(model, upright):
    # The controller's conventions (e = y - r, u_c shared by both wheels) checked against
    # python-control's feedback of the ZOH plant with K's realisation: 1 N on each wheel
    # from t = 0, on the linear plant through the simulator. Position alone (the moderate
    # design, scalar Q): the tilt swings by ~0.19 rad per newton of total force -- the reason
    # such a design falls under a 20 N push (youla.py docstring), not a convention error.
    import control

    from twipkit.control.state_feedback import DRIVE_INDEX
    from twipkit.model import LinearPlant
    from twipkit.model.linear import discretize_zoh
    from twipkit.sim.disturbances import force_step
    from twipkit.sim.engine import simulate

    d = qparam_design(upright, dt=DT, q="scalar", **MODERATE)
    A, b, C = drive_channel(upright)
    e = (upright.E[:, 1] + upright.E[:, 2])[DRIVE_INDEX][:, None]   # 1 N on each wheel
    Ad, Bd = discretize_zoh(A, np.hstack([b, e]), DT)
    C2 = np.vstack([C, [[0.0, 0.0, 1.0, 0.0]]])                      # outputs x, phi
    # u_c = Ck xk + Dk x (zero reference), the realisation's own convention
    loop = control.interconnect(
        [control.ss(Ad, Bd, C2, np.zeros((2, 2)), DT, inputs=["u", "d"],
                    outputs=["x", "phi"], name="P"),
         control.ss(d.Ak, d.Bk, d.Ck, d.Dk, DT, inputs=["x"], outputs=["u"], name="K")],
        inplist=["d"], outlist=["x", "phi"], dt=DT)
    n = 3000
    ref = control.forced_response(loop, T=np.arange(n) * DT, U=np.ones((1, n)))
    res = simulate(LinearPlant(upright), QParamController(d, dt=DT), duration=(n - 1) * DT,
                   x0=np.zeros(6), disturbances=(force_step(start=0.0, force=2.0, on="wheels"),),
                   fall_limit=np.pi)
    phi_ref = ref.outputs[1]
    phi_sim = res.states[0, :n, 4]
    # the controller is discrete in both; the plant is ZOH-exact in python-control and RK4
    # at 1 kHz in the simulator, whose global error on this plant (open-loop |lambda| ~ 5
    # rad/s) is O((|lambda| dt)^4) ~ 1e-9 of the response (measured 1.8e-9 rad); a
    # convention error (a sign, a shared input) would be of the response's own size
    np.testing.assert_allclose(phi_sim, phi_ref, atol=1e-7 * np.max(np.abs(phi_ref)))
    assert 0.15 < np.max(np.abs(phi_ref)) / 2.0 < 0.25


def test_tilt_measured_design_holds_a_20n_wheel_push(model, upright):
    # The example scenario's design (moderate, x and phi measured, scalar Q) on the nonlinear
    # robot at 1 kHz with a 20 N step on the wheels: it balances and leans < 0.15 rad.
    from twipkit.sim.disturbances import force_step
    from twipkit.sim.engine import simulate

    d = qparam_design(upright, dt=DT, q="scalar", outputs=("x", "phi"), **MODERATE)
    res = simulate(model, QParamController(d, dt=DT), duration=4.0, x0=np.zeros(6),
                   disturbances=(force_step(start=0.5, force=20.0, on="wheels"),))
    assert res.status == ("ok",)
    assert np.max(np.abs(res.states[0, :, 4])) < 0.15


def test_the_yaw_loop_opposes_a_yaw_error(upright):
    """The Q-parameterised controller's yaw part, stepped through the compiled law: a yaw
    error e = (psi - psi_r, psi_dot - psi_dot_r) alone gives u_d = -yaw_gain e, added to
    the right wheel and taken from the left (u = (-u_d, u_d)), and so a yaw acceleration
    B_psi_dot u against the error (negative feedback; the drive states are 0, so the drive
    part is 0)."""
    from twipkit.sim.engine import ControllerSteps

    d = qparam_design(upright, dt=DT, q=0.0, **MODERATE)
    c = QParamController(d, dt=DT)
    for psi, rate, psi_ref in ((0.1, 0.0, 0.0), (0.0, 0.2, 0.0), (0.0, 0.0, 0.1)):
        x = np.zeros((1, 6))
        x[0, 2], x[0, 3] = psi, rate
        r = np.zeros(6)
        r[2] = psi_ref
        u = ControllerSteps(c).step(0.0, x, r)[0]
        u_d = -float(d.yaw_gain[0] @ np.array([psi - psi_ref, rate]))
        np.testing.assert_allclose(u, [-u_d, u_d], rtol=1e-12, atol=1e-15)
        yaw_acceleration = float(upright.B[3] @ u)
        assert yaw_acceleration * ((psi - psi_ref) + rate) < 0
