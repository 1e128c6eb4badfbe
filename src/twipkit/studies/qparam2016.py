"""The Q-parameterisation paper (2016): Q-parameterisation against LQR (J. Adv. Res. Appl. Mech.,
2016).

Robot: ``muhammad2013`` (Muhammad et al. (2013)'s robot). The Q-parameterisation paper prints no
numeric parameters for its plant (Grasser's JOE); muhammad2013 is the physical robot we have with
the same inputs -- two wheel torques plus horizontal forces on the pendulum and at the wheels (the
2016 Q-parameterisation paper's T_L, T_R, f_p, f_dL, f_dR are our left, right, f_body, f_left,
f_right) -- and the same model structure (a rigid pendulum on two wheels, linearised upright).

What is reproduced:

1. Section 4's design numbers (zeta, omega_n, poles, F1, F2, Q, K(s)) for our robot, with the
   plant-independent ones checked exactly and the printed K(s) checked for consistency with
   the printed Q.
2. Section 5's three tests -- a 20 % step force on the pendulum at t = 5 s, an impulse on the
   pendulum at t = 2 s, a step reference on position -- with the paper's design as specified,
   on the *linear* model in continuous time with unconstrained effort (what the paper
   simulates), against LQR; then the same design on the nonlinear robot.
3. The same tests on the nonlinear robot at 1 kHz with a realisable Q-parameterised design
   (tilt measured too, 20 times slower poles), and with the paper's suggested extension, a
   dynamic Q(s) optimised under an effort limit (``youla.optimize_q``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.analysis.metrics import step_metrics
from twipkit.analysis.sampled import lti_response
from twipkit.control import youla
from twipkit.control.specs import QPARAM2016_EXTRA_FACTORS, design_spec
from twipkit.control.state_feedback import (
    DRIVE_INDEX,
    StateFeedbackController,
    lqr,
)
from twipkit.model import load_model
from twipkit.sim.disturbances import force_impulse, force_step
from twipkit.sim.engine import simulate
from twipkit.studies.base import StudyOutcome
from twipkit.studies.claims import (
    DIFFERS,
    NOT_APPLICABLE,
    NOT_REPRODUCED,
    Claim,
    compare_bool,
    compare_number,
    format_number,
    matrix_claim,
    with_verdict,
)
from twipkit.studies.claims import format_number as fmt
from twipkit.studies.published import qparam2016 as pub

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

TITLE = "Q-parameterisation control of a TWIP, against LQR (2016)"
AUTHORS = "the Q-parameterisation paper (2016)"
PAPER = "Q-parameterization control method for a class of two wheel mobile robot"
CITATION = ("'Q-parameterization control method for a class of two wheel mobile robot', "
            "J. Adv. Res. Appl. Mech., 2016")

ROBOT = "muhammad2013"
DT = 1e-3                 # s: 1 kHz controller (as the Muhammad et al. 2013 study)
# The tests (section 5). "20 %" is not defined by the paper; we read it as a horizontal force
# on the pendulum (at its centre of mass) of 20 % of the pendulum's weight: its moment about
# the axle, F d, equals the weight's moment m g d sin(phi) at a lean of asin(0.2) = 11.5 deg
# -- a large but survivable push. ASSUMED.
STEP_FRACTION = 0.2
STEP_START = 5.0          # s (Fig. 2, 6)
IMPULSE = 1.0             # N s: the paper's "impulse" is Simulink's unit impulse; ASSUMED
IMPULSE_START = 2.0       # s (Fig. 7-10)
IMPULSE_WIDTH = 0.01      # s: the nonlinear run delivers it as a 10 ms pulse (10 ticks)
REF_LINEAR = 1.0          # m: unit step reference on position (Fig. 3), linear model
REF_NONLINEAR = 0.1       # m: on the robot (the scalar Q's spike is Q * step; see notes)
REF_START = 0.0           # s
DURATION = 10.0           # s per test
# LQR weights (the paper gives none): Bryson's rule, Q_ii = 1 / x_i,max^2, R = 1 / u_max^2,
# with the largest deviations we accept for this 15 kg robot.
BRYSON_MAX = {"x": 0.1, "v": 0.5, "psi": 0.2, "psi_dot": 1.0, "phi": 0.1, "phi_dot": 1.0}
BRYSON_U_MAX = 10.0       # N m per wheel
LQR_RHO = (0.1, 1.0, 10.0)  # sensitivity: R multiplied by rho
# Realisable Q-parameterised design (the paper's procedure, slower): 10 % overshoot, 2 s
# settling (poles -2 +/- 2.67j, -12, -20), observer poles -30 .. -60, position AND tilt
# measured (see notes: position alone cannot hold the 20 % push on this robot).
REAL_SETTLING = 2.0
REAL_OBSERVER = (-30.0, -40.0, -50.0, -60.0)
REAL_OUTPUTS = ("x", "phi")
# Optimised dynamic Q(s): a first-order Q with its pole at -20 rad/s, numerator minimising the
# ISE of x after a unit impulse on the pendulum, under |h21| <= H21_LIMIT -- the torque per
# metre of reference that a 40 N m motor can give on the 0.1 m step.
TORQUE_LIMIT = 40.0       # N m: the example scenario's actuator
H21_LIMIT = TORQUE_LIMIT / REF_NONLINEAR
Q_POLES = (-20.0,)

DEG = 180.0 / math.pi
LINEAR_VALIDITY = math.radians(30.0)   # rad: a linearised TWIP is a model for tilts below this
SOURCE_DESIGN = "the Q-parameterisation paper (2016), section 4"
SOURCE_SIM = "the Q-parameterisation paper (2016), section 5 (Fig. 2-3, 5-10)"
# Tolerances. zeta and omega_n: the paper rounds zeta to 1 decimal (0.5912 -> 0.6) and
# prints omega_n to 2 decimals: half a unit of the printed digit. Poles: printed to 2
# decimals. Gains: half a unit of the last digit of the MATLAB printout (1e7 * 4 decimals
# for F1: 5e2; 1e10 * 4 decimals for F2: 5e5). Plant-dependent numbers (F1, F2[2:], Q, K(s)
# but its s^3 coefficient) cannot be expected to agree: the paper's plant is unknown.
ZETA_ATOL = 0.05
OMEGA_ATOL = 0.005
POLE_ATOL = 0.005
F1_ATOL = 0.5e-4 * pub.F1_SCALE
F2_ATOL = 0.5e-4 * pub.F2_SCALE


# ------------------------------------------------------------------------------ helpers
def _step_force(model: Plant) -> float:
    return STEP_FRACTION * model.params.body_mass * model.params.gravity


def _bryson_lqr(lin: Any, rho: float = 1.0, dt: float | None = None):
    q = {k: 1.0 / v**2 for k, v in BRYSON_MAX.items()}
    return lqr(lin, q=q, r=rho / BRYSON_U_MAX**2, dt=dt)


def _window_metrics(t: np.ndarray, x: np.ndarray, phi: np.ndarray, phi_dot: np.ndarray,
                    u: np.ndarray, start: float) -> dict[str, float]:
    """Deviation measures after ``start``: peaks, ISE (m^2 s, rad^2 s), tilt smoothness."""
    w = t >= start - 1e-12
    tt, xx, pp, rr, uu = t[w], x[w], phi[w], phi_dot[w], u[w]
    dt = np.diff(tt, prepend=tt[0])
    return {"peak_x": float(np.max(np.abs(xx))), "peak_phi": float(np.max(np.abs(pp))),
            "ise_x": float(np.sum(xx**2 * dt)), "ise_phi": float(np.sum(pp**2 * dt)),
            "tv_phi": float(np.sum(np.abs(np.diff(pp)))),
            "peak_phi_dot": float(np.max(np.abs(rr))), "peak_u": float(np.max(np.abs(uu)))}


def _reference_metrics(t: np.ndarray, x: np.ndarray, u: np.ndarray, ref: float,
                       phi: np.ndarray | None = None) -> dict[str, Any]:
    w = t >= REF_START - 1e-12
    m = step_metrics(t[w] - REF_START, x[w], target=ref, initial=0.0)
    early = w & (t < REF_START + 0.05)
    return {"rise_time": m.rise_time, "settling_time_2": m.settling_time_2,
            "overshoot": m.overshoot, "peak_x": float(np.max(np.abs(x[w]))),
            "peak_phi": float(np.max(np.abs(phi[w]))) if phi is not None else None,
            "peak_u": float(np.max(np.abs(u[w]))),
            "peak_u_first_50ms": float(np.max(np.abs(u[early]))),
            "peak_u_after_50ms": float(np.max(np.abs(u[w & ~early]))) if np.any(w & ~early)
            else 0.0}


# ------------------------------------------------------------------------------ linear model
def _linear_tests(lin: Any, *, design: youla.QParamDesign | None, lqr_design: Any,
                  force: float, h: float, duration: float) -> dict[str, Any]:
    """The three tests on the linear model in continuous time, unconstrained effort.

    Q-parameterised loop (SISO or (x, phi) measured) in the coordinates ``(x~, kappa eps,
    x_Q)`` with ``x~ = x - r e_x`` and ``eps = x~ - xhat`` (observer error): block
    triangular, so the paper's Q ~ 1e16 N m/m stays computable (``u = -F xhat - Q eta``,
    ``eta = C eps``; kappa scales eps so that the coupling is O(1)). A step reference is a
    jump of ``-r e_x`` in both ``x~`` and ``eps``; an impulse J a jump of ``E J``.
    """
    n = round(duration / h)
    t = np.arange(n + 1) * h
    e_body = lin.E[:, 0]
    tests = {"impulse": {}, "step": {}, "reference": {}}
    k_imp, k_step = round(IMPULSE_START / h), round(STEP_START / h)
    if design is not None:
        f, Qp = design.factorization, design.Q
        A, B, C, F, L = f.A, f.B, f.C, f.F, f.L
        Aq, Bq, Cq, Dq = Qp.A, Qp.B, Qp.C, Qp.D
        nq = Aq.shape[0]
        coupling = F - Dq @ C
        kappa = max(1.0, float(np.max(np.abs(coupling))))
        A0, At0 = A - B @ F, A - L @ C
        M = np.zeros((8 + nq, 8 + nq))
        M[:4, :4], M[:4, 4:8], M[4:8, 4:8] = A0, B @ coupling / kappa, At0
        if nq:
            M[:4, 8:] = -B @ Cq
            M[8:, 4:8] = Bq @ C / kappa
            M[8:, 8:] = Aq
        Ed = e_body[DRIVE_INDEX]
        G = np.concatenate([Ed, kappa * Ed, np.zeros(nq)])[:, None]
        Cu = np.concatenate([-F[0], coupling[0] / kappa, -Cq[0] if nq else np.zeros(0)])
        ex = np.zeros(8 + nq)
        ex[0], ex[4] = 1.0, kappa
        # block triangular: eig(M) = eig(A0) u eig(At0) u poles(Q), computed without the
        # cancellation that eig of the closed loop in (x, xhat) coordinates suffers
        tests["stable"] = bool(np.all(np.concatenate([np.linalg.eigvals(A0),
                                                      np.linalg.eigvals(At0),
                                                      Qp.poles]).real < 0))
        runs = {
            "impulse": dict(z0=np.zeros(8 + nq), jumps={k_imp: G[:, 0] * IMPULSE},
                            d=lambda k: np.zeros(1), r=0.0),
            "step": dict(z0=np.zeros(8 + nq), jumps={},
                         d=lambda k: np.array([force if k >= k_step else 0.0]), r=0.0),
            "reference": dict(z0=-REF_LINEAR * ex, jumps={}, d=lambda k: np.zeros(1),
                              r=REF_LINEAR),
        }
        for name, run in runs.items():
            z = lti_response(M, G, run["z0"], dt=h, steps=n, input_of_step=run["d"],
                             jumps=run["jumps"])
            tests[name]["qparam"] = {"x": z[:, 0] + run["r"], "phi": z[:, 2],
                                     "phi_dot": z[:, 3], "u": z @ Cu}
    # LQR on the 6-state model: u = -K x + N r (both wheels), exact sampled response
    K, N = lqr_design.K, lqr_design.N
    Acl = lin.A - lin.B @ K
    r_vec = np.zeros(6)
    r_vec[0] = REF_LINEAR
    G6 = np.column_stack([e_body, lin.B @ N @ r_vec])
    runs6 = {
        "impulse": ({k_imp: e_body * IMPULSE}, lambda k: np.zeros(2), 0.0),
        "step": ({}, lambda k: np.array([force if k >= k_step else 0.0, 0.0]), 0.0),
        "reference": ({}, lambda k: np.array([0.0, 1.0]), 1.0),
    }
    for name, (jumps, d, on) in runs6.items():
        z = lti_response(Acl, G6, np.zeros(6), dt=h, steps=n, input_of_step=d, jumps=jumps)
        u = -z @ K[0] + on * (N @ r_vec)[0]
        tests[name]["lqr"] = {"x": z[:, 0], "phi": z[:, 4], "phi_dot": z[:, 5], "u": u}
    stable = tests.pop("stable", None)
    return {"t": t, "tests": tests, "stable": stable}


# ------------------------------------------------------------------------------ nonlinear
def _nonlinear_tests(model: Plant, controller: Any, *, force: float, duration: float
                     ) -> dict[str, Any]:
    """The three tests as one batch of three robots on the nonlinear model (ideal sensing,
    unlimited torque, 1 kHz): robot 0 impulse, robot 1 step force, robot 2 reference."""
    def reference(t: float) -> np.ndarray:
        r = np.zeros((3, 6))
        if t >= REF_START:
            r[2, 0] = REF_NONLINEAR
        return r

    dist = (force_impulse(start=IMPULSE_START, impulse=np.array([IMPULSE, 0.0, 0.0]),
                          duration=IMPULSE_WIDTH, on="body"),
            force_step(start=STEP_START, force=np.array([0.0, force, 0.0]), on="body"))
    res = simulate(model, controller, duration=duration, x0=np.zeros((3, 6)),
                   reference=reference, disturbances=dist)
    out: dict[str, Any] = {"t": res.t, "tests": {}}
    for i, name in enumerate(("impulse", "step", "reference")):
        end = int(res.end_index[i]) + 1
        s = res.states[i, :end]
        out["tests"][name] = {"x": s[:, 0], "phi": s[:, 4], "phi_dot": s[:, 5],
                              "u": res.commands[i, :end, 0],  # left = right here
                              "status": res.status[i], "end_time": float(res.end_time[i])}
    return out


def _all_metrics(run: dict[str, Any], ref: float) -> dict[str, Any]:
    """Metrics of the three tests of one controller: {test: metrics or None if it fell}."""
    t = run["t"]
    out: dict[str, Any] = {}
    for test, start in (("impulse", IMPULSE_START), ("step", STEP_START)):
        s = run["tests"][test]
        tt = t[: len(s["x"])]
        ok = s.get("status", "ok") == "ok"
        out[test] = (_window_metrics(tt, s["x"], s["phi"], s["phi_dot"], s["u"], start)
                     if ok else None)
    s = run["tests"]["reference"]
    tt = t[: len(s["x"])]
    out["reference"] = (_reference_metrics(tt, s["x"], s["u"], ref, s["phi"])
                        if s.get("status", "ok") == "ok" else None)
    out["status"] = {k: run["tests"][k].get("status", "ok") for k in run["tests"]}
    out["end_time"] = {k: run["tests"][k].get("end_time") for k in run["tests"]}
    out["peak_u"] = {k: float(np.max(np.abs(run["tests"][k]["u"]))) for k in run["tests"]}
    return out


def _series(run: dict[str, Any], test: str, every: int) -> dict[str, list[float]]:
    s = run["tests"][test]
    n = len(s["x"])
    return {"t": run["t"][:n:every].tolist(), "x": np.asarray(s["x"])[::every].tolist(),
            "phi": np.asarray(s["phi"])[::every].tolist(),
            "u": np.asarray(s["u"])[::every].tolist()}


# ------------------------------------------------------------------------------ claims
def _comparison_claims(qp: dict[str, Any], lq: dict[str, Any], *, label: str, section: str,
                       spike_factor: float = 5.0, valid_tilt: float | None = None
                       ) -> list[Claim]:
    """The four claims of section 5, Q-param (``qp``) against LQR (``lq``) metrics.

    ``valid_tilt`` (rad): on a linear model, a response whose tilt exceeds it has left the
    range the model describes; every comparison on it is then ``not applicable`` (an
    inequality between a 1e6-degree response and LQR's says nothing about the paper).
    """
    claims = _comparison_rows(qp, lq, label=label, section=section, spike_factor=spike_factor)
    peaks = [qp[t]["peak_phi"] for t in ("step", "impulse", "reference")
             if qp.get(t) and qp[t].get("peak_phi") is not None]
    if valid_tilt is not None and peaks and max(peaks) > valid_tilt:
        peak = format_number(max(peaks) * DEG, "deg", sig=2)
        why = (f"not applicable: the Q-param loop's tilt reaches {peak} "
               f"(the linear model holds for a few degrees; limit {valid_tilt * DEG:.0f} deg), "
               "so its response says nothing about the paper's figures; measured: ")
        claims = [with_verdict(c, NOT_APPLICABLE, why + c.reason) for c in claims]
    return claims


#: % overshoot beyond which a step's 10-90 % rise time is not read as its speed of response
OVERSHOOT_RISE_LIMIT = 100.0


def _comparison_rows(qp: dict[str, Any], lq: dict[str, Any], *, label: str, section: str,
                     spike_factor: float) -> list[Claim]:
    claims: list[Claim] = []

    def row(name: str, paper: bool, ours: bool | None, reason: str) -> None:
        claims.append(compare_bool(f"{name} ({label})", paper, ours, reason=reason,
                                   source=SOURCE_SIM, section=section))

    def fell(m: dict[str, Any], test: str) -> str:
        return f"{test}: Q-param {m['status'][test]} at {m['end_time'][test]:.3f} s"

    for test, what in (("step", "20 % step force"), ("impulse", "impulse")):
        a, b = qp[test], lq[test]
        for key, unit, nice in (("peak_phi", "rad", "peak tilt"), ("ise_x", "m^2 s",
                                                                    "position ISE")):
            if a is None or b is None:
                row(f"Q-param rejects the {what} better: {nice}", True,
                    False if a is None and b is not None else None,
                    fell(qp, test) if a is None else "LQR fell")
                continue
            row(f"Q-param rejects the {what} better: {nice}", True, a[key] < b[key],
                f"Q-param {fmt(a[key], sig=3)} vs LQR {fmt(b[key], sig=3)} {unit}")
    a, b = qp["reference"], lq["reference"]
    if a is None or b is None:
        row("Q-param responds faster: position step settling (2 %)", True, None,
            fell(qp, "reference") if a is None else "LQR fell")
    else:
        ta, tb = a["settling_time_2"], b["settling_time_2"]
        never = "never settles"
        row("Q-param responds faster: position step settling (2 %)", True,
            None if ta is None or tb is None else ta < tb,
            f"Q-param {never if ta is None else fmt(ta, 's')} vs LQR "
            f"{never if tb is None else fmt(tb, 's')} (overshoot {fmt(a['overshoot'], '%')} "
            f"vs {fmt(b['overshoot'], '%')})")
        ra, rb = a["rise_time"], b["rise_time"]
        text = (f"Q-param {'never' if ra is None else fmt(ra, 's')} vs LQR "
                f"{'never' if rb is None else fmt(rb, 's')}")
        if a["overshoot"] > OVERSHOOT_RISE_LIMIT:
            # a response that shoots past its target by more than the step itself crosses
            # 10 % and 90 % on the way up of that spike: its rise time measures the spike,
            # not how fast it gets there (settling, above, does)
            row("Q-param responds faster: position step rise time (10-90 %)", True, None,
                f"the Q-param response overshoots by {fmt(a['overshoot'], '%')} (over "
                f"{OVERSHOOT_RISE_LIMIT:g} %): its 10-90 % rise is the overshoot's spike, not "
                f"a speed of response; measured: {text}")
        else:
            row("Q-param responds faster: position step rise time (10-90 %)", True,
                None if ra is None or rb is None else ra < rb, text)
    a, b = qp["impulse"], lq["impulse"]
    if a is None or b is None:
        row("LQR's tilt response is smoother (impulse): total variation", True, None,
            fell(qp, "impulse") if a is None else "LQR fell")
    else:
        row("LQR's tilt response is smoother (impulse): total variation", True,
            b["tv_phi"] < a["tv_phi"], f"LQR {fmt(b['tv_phi'], sig=3)} vs Q-param "
                                       f"{fmt(a['tv_phi'], sig=3)} rad")
        row("LQR's tilt response is smoother (impulse): peak tilt rate", True,
            b["peak_phi_dot"] < a["peak_phi_dot"],
            f"LQR {fmt(b['peak_phi_dot'], sig=3)} vs Q-param {fmt(a['peak_phi_dot'], sig=3)} rad/s")
    ua, ub = qp["peak_u"]["reference"], lq["peak_u"]["reference"]
    spike = None
    if qp["reference"] is not None:
        spike = (qp["reference"]["peak_u_first_50ms"] > spike_factor * ub
                 and qp["reference"]["peak_u_first_50ms"]
                 > spike_factor * qp["reference"]["peak_u_after_50ms"])
    else:
        spike = ua > spike_factor * ub
    row("Q-param shows an initial control spike on the position step", True, spike,
        f"peak command Q-param {fmt(ua, sig=3)} vs LQR {fmt(ub, sig=3)} N m (spike: > "
        f"{spike_factor:g} x "
        f"LQR's peak and x its own later peak, within 50 ms)")
    return claims


def _design_claims(model: Plant, lin: Any) -> tuple[list[Claim], dict[str, Any]]:
    """Section 4's numbers: what any plant of eq. 4's structure must give (claims), what
    depends on the paper's unprinted plant (one claim, not applicable), and whether the
    printed K(s) and Q agree with each other.

    Checks that hold by construction of our own design (the poles we placed are where we
    placed them; Q = Y(0)/Nt(0) puts an integrator in K(s)) are kept in the data, not claimed.
    """
    section = "Design numbers (section 4), paper's specification on our robot"
    sp = pub.SPEC
    spec_exact = design_spec(overshoot=sp["overshoot_percent"], settling_time=sp["settling_s"])
    spec = design_spec(overshoot=sp["overshoot_percent"], settling_time=sp["settling_s"],
                       zeta_decimals=1)
    poles = spec.poles(QPARAM2016_EXTRA_FACTORS)
    claims = [
        compare_number("damping ratio zeta for 10 % overshoot", sp["zeta"], spec_exact.zeta,
                       rel_tol=None, abs_tol=ZETA_ATOL, source=SOURCE_DESIGN, section=section,
                       reason=f"exact {spec_exact.zeta:.4f}; the paper rounds to 1 decimal"),
        compare_number("natural frequency omega_n (0.1 s, zeta 0.6)", sp["omega_n"],
                       spec.omega_n, unit="rad/s", abs_tol=OMEGA_ATOL, source=SOURCE_DESIGN,
                       section=section),
    ]
    ours = np.asarray(poles, dtype=complex)
    matched = [complex(ours[np.argmin(np.abs(ours - pp))]) for pp in pub.POLES]
    pole_entries = []
    for k, (paper, mine) in enumerate(zip(pub.POLES, matched)):
        for part, pv, ov in (("real", paper.real, mine.real), ("imag", paper.imag, mine.imag)):
            if part == "imag" and pv == 0:
                continue
            pole_entries.append(compare_number(f"state-feedback pole {k + 1} ({part})", pv, ov,
                                               unit="rad/s", abs_tol=POLE_ATOL,
                                               source=SOURCE_DESIGN, section=section))
    claims.append(matrix_claim("state-feedback poles s1 from the specification", pole_entries,
                               source=SOURCE_DESIGN, section=section,
                               reason="printed to 2 decimals: tolerance 0.005 rad/s"))
    d = youla.qparam_design(lin, dt=None, q="scalar")
    f = d.factorization
    placed_f = np.sort_complex(np.linalg.eigvals(f.A0))
    placed_l = np.sort(np.linalg.eigvals(f.At0).real)
    plant = "plant-dependent: the paper's plant (JOE) has no printed parameters; magnitude"
    names = ("X", "v", "theta", "omega")
    independent, dependent = [], []
    for name, paper, mine in zip(names, pub.F1, f.F[0]):
        dependent.append(compare_number(
            f"F1 gain on {name}", abs(paper) * pub.F1_SCALE, abs(float(mine)),
            rel_tol=None, abs_tol=F1_ATOL, source=SOURCE_DESIGN, section=section,
            reason=plant + " (same order, 1e5-1e7: the poles set the scale)",
            printed=f"{abs(paper):.4f} x 1e7"))
    for k, (paper, mine) in enumerate(zip(pub.F2, f.L[:, 0])):
        # F2[0] = sum of the observer poles (3600) and F2[1] = their pairwise products plus
        # A43 hold for any plant of eq. 4's structure: the printout's precision (5e5) covers
        # them; F2[2], F2[3] depend on A23, A43.
        c = compare_number(
            f"F2 gain on {names[k]}", paper * pub.F2_SCALE, abs(float(mine)),
            abs_tol=F2_ATOL, source=SOURCE_DESIGN, section=section,
            reason=(f"plant-independent to the printed precision (printed as {paper:.4f} x "
                    f"1e10: anything within {fmt(F2_ATOL)} prints so; the sum and pairwise "
                    "products of the observer poles)" if k < 2 else plant),
            printed=f"{paper:.4f} x 1e10")
        (independent if k < 2 else dependent).append(c)
    q_ours = float(d.Q.D[0, 0])
    dependent.append(compare_number(
        "scalar Q = Y(0) / Nt(0)", pub.Q, q_ours, unit="N m/m", rel_tol=0.01,
        source=SOURCE_DESIGN, section=section,
        reason="plant-dependent: Q scales as 1/b (b = torque-to-acceleration gain) and about "
               "as (pole speed)^7; see notes"))
    # K(s) (u = -K e), exact polynomials. Its denominator det(sI - Ak) with Ak = A - L C -
    # B F + B Dq C: the s^3 coefficient is -trace(Ak) = the sum of the 8 closed-loop pole
    # magnitudes + trace(A) (B Dq C adds Dq C B = 0): 4320 for any plant with trace(A) = 0,
    # as eq. 4's (no friction terms).
    num, den, q_exact = _k_polynomials(f)
    den_s3 = float(den[1])
    independent.append(compare_number(
        "K(s) denominator s^3 coefficient", pub.K_DEN[1], den_s3, rel_tol=1e-6,
        source=SOURCE_DESIGN, section=section,
        reason="= sum of the closed-loop poles (720 + 3600) when trace(A) = 0: "
               "plant-independent"))
    claims.append(matrix_claim(
        "design numbers any plant of eq. 4's structure shares (F2 on X and v, K(s)'s s^3 "
        "coefficient)", independent, source=SOURCE_DESIGN, section=section))
    k_inf_paper = pub.K_NUM[0] / pub.K_DEN[0]
    k_inf_ours = -float(d.Dk[0, 0])
    claims.append(compare_bool(
        "printed K(s) is consistent with the printed Q (K(inf) = Q)", True,
        bool(math.isclose(abs(k_inf_paper), pub.Q, rel_tol=0.01)),
        source=SOURCE_DESIGN, section=section,
        reason=f"K(inf) = (Y - Q Nt)^-1 (X + Q Dt) at s = inf = Q for a strictly proper plant; "
               f"the printed K(inf) = {fmt(k_inf_paper, sig=4)} vs Q = {fmt(pub.Q, sig=4)} (ours: "
               f"K(inf) = {fmt(k_inf_ours, sig=4)} = Q)"))
    coeffs = {"num": num.tolist(), "den": den.tolist(), "Q_exact": q_exact}
    for k, (paper, mine) in enumerate(zip(pub.K_NUM, num)):
        dependent.append(compare_number(
            f"K(s) numerator s^{4 - k} coefficient", abs(paper), abs(float(mine)),
            rel_tol=0.01, source=SOURCE_DESIGN, section=section, reason=plant))
    for k in (2, 3):
        dependent.append(compare_number(
            f"K(s) denominator s^{4 - k} coefficient", abs(pub.K_DEN[k]),
            abs(float(den[k])), rel_tol=0.01, source=SOURCE_DESIGN, section=section,
            reason=plant))
    plant_claim = matrix_claim(
        "plant-dependent design numbers (F1, F2 on theta and omega, Q, K(s))", dependent,
        source=SOURCE_DESIGN, section=section)
    claims.append(with_verdict(
        plant_claim, NOT_APPLICABLE,
        "not applicable: they depend on the paper's plant, whose parameters it does not print "
        f"(ours shown for scale, {len(dependent)} entries); " + plant_claim.reason))
    data = {"zeta_exact": spec_exact.zeta, "omega_n": spec.omega_n,
            "poles": [[p.real, p.imag] for p in poles],
            "F1": f.F[0].tolist(), "F2": f.L[:, 0].tolist(), "Q": q_ours,
            "b": f.B[:, 0].tolist(), "K_coefficients": coeffs,
            "K_den_s3": den_s3, "K_inf_paper": k_inf_paper,
            "self_checks": {
                "observer_poles_placed_error": float(np.max(np.abs(
                    placed_l - np.sort(pub.OBSERVER_POLES)))),
                "state_feedback_poles_placed_error": float(np.max(np.abs(
                    placed_f - np.sort_complex(np.asarray(pub.POLES))))),
                "K_has_integrator": bool(den[-1] == 0.0)}}
    return claims, data


def _k_polynomials(f: youla.CoprimeFactorization) -> tuple[np.ndarray, np.ndarray, float]:
    """K(s) = (X + Q Dt) / (Y - Q Nt) as exact polynomials (highest power first).

    The four factors share the denominator det(sI - At0); with Q ~ 1e16 the floating-point
    numerators cancel 16 digits, so they are formed in exact rational arithmetic from the
    (floating-point) A, B, C, F, L, with Q = nY(0) / nNt(0) exact too. Returns (numerator,
    denominator normalised to a leading 1, Q).
    """
    import sympy as sp

    s = sp.symbols("s")

    def mat(a: np.ndarray) -> sp.Matrix:
        return sp.Matrix(np.atleast_2d(a).shape[0], np.atleast_2d(a).shape[1],
                         [sp.Rational(float(v)) for v in np.atleast_2d(a).ravel()])

    def numerator(name: str) -> sp.Poly:
        a, b, c, dd = (mat(m) for m in f.realization(name))
        sI = s * sp.eye(a.shape[0]) - a
        expr = (c * sI.adjugate() * b)[0, 0] + dd[0, 0] * sI.det()
        return sp.Poly(sp.expand(expr), s)

    nX, nDt, nY, nNt = (numerator(n) for n in ("X", "Dt", "Y", "Nt"))
    q = nY.eval(0) / nNt.eval(0)
    num, den = nX + q * nDt, nY - q * nNt
    lead = den.LC()
    coeffs = [np.array([float(c / lead) for c in p.all_coeffs()]) for p in (num, den)]
    n = max(len(c) for c in coeffs)
    num_a, den_a = (np.pad(c, (n - len(c), 0)) for c in coeffs)
    return num_a, den_a, float(q)


def _q_scaling(lin: Any) -> dict[str, float]:
    """How the scalar Q moves with the plant's input gain and with the pole speed."""
    A, b, C = youla.drive_channel(lin)
    out = {}
    base = youla.qparam_design(lin, dt=None, q="scalar").Q.D[0, 0]
    f2 = youla.coprime_factorization(A, 2 * b, C, F=youla.qparam2016_gains(A, 2 * b, C)[0],
                                     L=youla.qparam2016_gains(A, 2 * b, C)[1])
    out["Q_paper_poles"] = float(base)
    out["Q_input_gain_doubled"] = youla.scalar_q(f2)
    for factor in (0.5, 0.25):
        Fk, Lk = youla.qparam2016_gains(A, b, C, poles=youla.QPARAM2016_DRIVE_POLES * factor,
                                     observer_poles=youla.QPARAM2016_OBSERVER_POLES * factor)
        out[f"Q_poles_x{factor}"] = youla.scalar_q(
            youla.coprime_factorization(A, b, C, F=Fk, L=Lk))
    return out


# ------------------------------------------------------------------------------ compute
def compute(*, quick: bool = False,
            progress: Callable[[str], None] | None = None) -> StudyOutcome:
    """Run the study; ``quick`` shortens the nonlinear runs and drops the LQR sweep."""
    progress = progress or (lambda _msg: None)
    model = load_model(ROBOT)
    lin = model.linearize()
    force = _step_force(model)
    duration = 8.0 if quick else DURATION
    every = 10
    claims: list[Claim] = []
    data: dict[str, Any] = {"robot": ROBOT, "step_force_N": force,
                            "assumptions": {"step": f"{fmt(100 * STEP_FRACTION, '%')} of the "
                                                    f"pendulum's "
                                            f"weight at its centre of mass, from {STEP_START} s",
                                            "impulse_Ns": IMPULSE, "impulse_start_s":
                                            IMPULSE_START, "reference_linear_m": REF_LINEAR,
                                            "reference_nonlinear_m": REF_NONLINEAR,
                                            "lqr": {"bryson_max": BRYSON_MAX,
                                                    "u_max_Nm": BRYSON_U_MAX}}}

    progress("the Q-parameterisation paper (2016): design numbers")
    design_claims, data["design"] = _design_claims(model, lin)
    claims += design_claims
    data["q_scaling"] = _q_scaling(lin)

    # --- the paper's design on the linear model (continuous time, unconstrained)
    progress("the Q-parameterisation paper (2016): paper's design on the linear model")
    section = "Paper's design on the linear model (continuous time, unconstrained effort)"
    paper_design = youla.qparam_design(lin, dt=None, q="scalar")
    lqr_c = _bryson_lqr(lin)
    lin_run = _linear_tests(lin, design=paper_design, lqr_design=lqr_c, force=force,
                            h=2e-4, duration=duration)
    qp_runs = {"qparam": {"t": lin_run["t"], "tests": {k: v["qparam"]
                                                       for k, v in lin_run["tests"].items()}},
               "lqr": {"t": lin_run["t"], "tests": {k: v["lqr"]
                                                    for k, v in lin_run["tests"].items()}}}
    lin_m = {k: _all_metrics(v, REF_LINEAR) for k, v in qp_runs.items()}
    stable = lin_run["stable"]
    claims.append(compare_bool("the designed controller stabilises the TWIP (linear model)",
                               pub.CLAIMS["stabilises"], stable, source=SOURCE_SIM,
                               section=section, reason="closed-loop poles = union of F1's, "
                               "F2's (and Q's), all in the left half-plane: a property of the "
                               "linear model, however large its excursions"))
    claims += _comparison_claims(lin_m["qparam"], lin_m["lqr"], label="paper's design, "
                                 "linear", section=section, valid_tilt=LINEAR_VALIDITY)
    data["linear"] = {"metrics": _strip(lin_m),
                      "series": {c: {t: _series(qp_runs[c], t, 50) for t in qp_runs[c]["tests"]}
                                 for c in qp_runs}}

    # --- the paper's design on the nonlinear robot
    progress("the Q-parameterisation paper (2016): paper's design on the nonlinear robot")
    section_nl = "Paper's design on the nonlinear robot (1 kHz, ideal sensing, unlimited torque)"
    paper_ctrl = youla.QParamController(youla.qparam_design(lin, dt=DT, q="scalar"), dt=DT)
    nl_paper = _nonlinear_tests(model, paper_ctrl, force=force,
                                duration=STEP_START + 0.5)
    fell_paper = {k: (v["status"], v["end_time"]) for k, v in nl_paper["tests"].items()}
    demanded = {k: float(np.max(np.abs(lin_run["tests"][k]["qparam"]["u"])))
                for k in lin_run["tests"]}
    survives = all(s == "ok" for s, _ in fell_paper.values())
    claims.append(compare_bool(
        "the designed controller stabilises the TWIP (nonlinear robot)",
        pub.CLAIMS["stabilises"], survives, source=SOURCE_SIM, section=section_nl,
        reason="; ".join(f"{k}: {s} at {t:.3f} s" for k, (s, t) in fell_paper.items())
        + f"; the linear loop demands {fmt(demanded['impulse'], sig=2)} (impulse), "
          f"{fmt(demanded['step'], sig=2)} (step), {fmt(demanded['reference'], sig=2)} (1 m "
          f"reference) N m"))
    data["nonlinear_paper"] = {"outcome": {k: {"status": s, "end_time": t}
                                           for k, (s, t) in fell_paper.items()},
                               "torque_demanded_linear_Nm": demanded}

    # --- realisable designs on the nonlinear robot
    real_kw = {"drive_poles": design_spec(overshoot=10, settling_time=REAL_SETTLING,
                                          zeta_decimals=1).poles(QPARAM2016_EXTRA_FACTORS),
               "observer_poles": REAL_OBSERVER, "outputs": REAL_OUTPUTS}
    progress("the Q-parameterisation paper (2016): optimising a dynamic Q(s)")
    opt = youla.optimize_q(lin, dt=DT, h21_limit=H21_LIMIT, q_poles=Q_POLES, **real_kw)
    designs = {"qparam": youla.qparam_design(lin, dt=DT, q="scalar", **real_kw),
               "qparam_optimised": opt}
    nl_runs: dict[str, dict[str, Any]] = {}
    for name, d in designs.items():
        progress(f"the Q-parameterisation paper (2016): nonlinear tests, {name}")
        nl_runs[name] = _nonlinear_tests(model, youla.QParamController(d, dt=DT), force=force,
                                         duration=duration)
    rhos = (1.0,) if quick else LQR_RHO
    for rho in rhos:
        progress(f"the Q-parameterisation paper (2016): nonlinear tests, LQR (rho = {rho:g})")
        ctrl = StateFeedbackController(_bryson_lqr(lin, rho, dt=DT), dt=DT)
        nl_runs[_lqr_name(rho)] = _nonlinear_tests(model, ctrl, force=force,
                                                    duration=duration)
    nl_m = {k: _all_metrics(v, REF_NONLINEAR) for k, v in nl_runs.items()}
    section_r = (f"Realisable design on the nonlinear robot: {REAL_SETTLING:g} s settling, "
                 f"observer {REAL_OBSERVER[0]:g}..{REAL_OBSERVER[-1]:g}, x and phi measured")
    claims += _comparison_claims(nl_m["qparam"], nl_m[_lqr_name(1.0)],
                                 label="realisable, nonlinear", section=section_r)
    section_o = (f"Optimised dynamic Q(s) (the paper's future work), |h21| <= {H21_LIMIT:g} "
                 "N m/m")
    claims += _comparison_claims(nl_m["qparam_optimised"], nl_m[_lqr_name(1.0)],
                                 label="optimised Q(s), nonlinear", section=section_o)
    o = opt.optimization
    claims.append(compare_bool(
        "optimised Q(s) keeps the position-step command within the effort limit", True,
        nl_m["qparam_optimised"]["peak_u"]["reference"] <= TORQUE_LIMIT,
        source="the Q-parameterisation paper (2016), section 6 (future work)", section=section_o,
        reason=f"peak {fmt(nl_m['qparam_optimised']['peak_u']['reference'], sig=3)} N m for the "
               f"{REF_NONLINEAR} m step (limit {TORQUE_LIMIT:g} N m); h21 peak "
               f"{fmt(o.h21_peak, sig=4)} "
               f"vs {fmt(o.h21_nominal, sig=4)} N m/m for Q = 0; scalar Q: "
               f"{fmt(nl_m['qparam']['peak_u']['reference'], sig=3)} N m"))
    # sensitivity of the verdicts to the LQR weights
    sens: dict[str, dict[str, Any]] = {}
    for rho in rhos:
        rows = _comparison_claims(nl_m["qparam"], nl_m[_lqr_name(rho)], label="x",
                                  section="")
        sens[f"rho={rho:g}"] = {c.claim.removesuffix(" (x)"): c.verdict for c in rows}
    data["lqr_sensitivity"] = sens
    data["nonlinear"] = {
        "metrics": _strip(nl_m),
        "series": {c: {t: _series(nl_runs[c], t, every) for t in nl_runs[c]["tests"]}
                   for c in nl_runs},
        "optimised_q": {"A": opt.Q.A.tolist(), "B": opt.Q.B.tolist(), "C": opt.Q.C.tolist(),
                        "D": opt.Q.D.tolist(), "cost": o.cost, "cost_q0": o.cost_nominal,
                        "h21_peak": o.h21_peak, "h21_q0": o.h21_nominal,
                        "feasible": o.feasible},
        "scalar_q": float(designs["qparam"].Q.D[0, 0]),
        "position_only": _position_only(lin, force),
    }
    notes = _notes(data, force, quick)
    summary = ("The Q-parameterisation paper's (2016) method against LQR on muhammad2013. "
               "The paper's 0.1 s design works on the linear model only with gains of ~1e7 "
               "N m/m and a scalar Q of ~1e16 N m/m (torques of 1e8-1e16 N m); on the "
               "nonlinear robot it falls at once. A realisable design (x and tilt measured, "
               "20x slower) is compared with LQR on the nonlinear robot, with and without an "
               "optimised Q(s).")
    return StudyOutcome(summary=summary, claims=claims, data=data, notes=notes,
                        findings=_findings(claims, data, section_r))


def _findings(claims: list[Claim], data: dict[str, Any], section_r: str) -> list[str]:
    """The findings that matter, in words, from the computed claims and runs."""
    by = {c.claim: c for c in claims}
    design = [c for c in claims if c.section.startswith("Design numbers")]
    indep = [c for c in design if c.verdict != NOT_APPLICABLE
             and not c.claim.startswith("printed K(s)")]
    held = sum(c.reproduced for c in indep)
    lin = data["linear"]["metrics"]["qparam"]
    peak_tilt = max(lin[t]["peak_phi"] for t in ("step", "impulse", "reference")
                    if lin.get(t) and lin[t].get("peak_phi") is not None)
    demanded = data["nonlinear_paper"]["torque_demanded_linear_Nm"]
    fell = data["nonlinear_paper"]["outcome"]
    real = [c for c in claims if c.section == section_r and "(realisable" in c.claim]
    short = {"rejects the 20 % step force better: peak tilt": "a smaller peak tilt under the "
             "step force", "rejects the 20 % step force better: position ISE": "a smaller "
             "position error under the step force", "rejects the impulse better: peak tilt":
             "a smaller peak tilt after the impulse", "rejects the impulse better: position "
             "ISE": "a smaller position error after the impulse", "responds faster: position "
             "step settling (2 %)": "faster settling", "responds faster: position step rise "
             "time (10-90 %)": "a faster rise", "tilt response is smoother (impulse): total "
             "variation": "LQR's smoother tilt (total variation)", "tilt response is smoother "
             "(impulse): peak tilt rate": "LQR's smoother tilt (peak rate)",
             "shows an initial control spike on the position step": "the initial command "
             "spike"}

    def word(c: Claim) -> str:
        text = c.claim.split(" (realisable")[0].removeprefix("Q-param ").removeprefix("LQR's ")
        return short.get(text, text)

    good = [word(c) for c in real if c.reproduced]
    bad = [word(c) for c in real if c.verdict in (DIFFERS, NOT_REPRODUCED)]
    moot = [word(c) for c in real if c.verdict == NOT_APPLICABLE]
    consistent = by["printed K(s) is consistent with the printed Q (K(inf) = Q)"]
    return [
        f"The plant-independent design numbers reproduce ({held} of {len(indep)} claims: "
        "zeta, omega_n, the poles, F2's first two entries, K(s)'s s^3 coefficient); the "
        "plant-dependent ones cannot be compared, the paper prints no plant parameters.",
        "Inconsistency found: the printed K(s) has K(inf) = "
        f"{format_number(abs(data['design']['K_inf_paper']), sig=2)}, which must equal Q, but "
        f"the printed Q is {format_number(pub.Q, sig=5)}"
        + (" (not reproduced)." if not consistent.reproduced else "."),
        "The paper's 0.1 s design is stable on the linear model only with tilts of "
        f"{format_number(peak_tilt * DEG, 'deg', sig=2)} and torques up to "
        f"{format_number(max(demanded.values()), 'N m', sig=2)}: its comparison with LQR there "
        "is not applicable; on the nonlinear robot it falls at once ("
        + ", ".join(f"{k} at {format_number(v['end_time'], 's', sig=2)}"
                    for k, v in fell.items()) + ").",
        "A realisable version (x and tilt measured, 20x slower poles) on the nonlinear robot: "
        + (("as claimed, " + ", ".join(good)) if good else "none of the claims holds")
        + (("; not as claimed, " + ", ".join(bad)) if bad else "")
        + (("; not measurable, " + ", ".join(moot) + " (the position step overshoots by "
            + fmt(data["nonlinear"]["metrics"]["qparam"]["reference"]["overshoot"], "%", sig=2)
            + ")") if moot else "") + ".",
    ]


def _lqr_name(rho: float) -> str:
    return "lqr" if rho == 1.0 else f"lqr_rho{rho:g}"


def _strip(metrics: dict[str, Any]) -> dict[str, Any]:
    return {c: {k: v for k, v in m.items()} for c, m in metrics.items()}


def _position_only(lin: Any, force: float) -> dict[str, Any]:
    """Why position alone cannot work: channel zeros and peak tilt under the 20 % step."""
    import control

    A, b, C = youla.drive_channel(lin)
    zeros = np.sort(np.real(control.zeros(control.ss(A, b, C, 0))))
    poles = np.sort(np.real(np.linalg.eigvals(A)))
    z = float(np.max(zeros))
    p = float(np.max(poles))
    out: dict[str, Any] = {"zeros": zeros.tolist(), "poles": poles.tolist(),
                           "sensitivity_peak_lower_bound": abs(z + p) / abs(z - p),
                           "peak_tilt_linear_rad": {}}
    for ts in (1.0, 2.0, 4.0):
        kw = {"drive_poles": design_spec(overshoot=10, settling_time=ts,
                                         zeta_decimals=1).poles(QPARAM2016_EXTRA_FACTORS),
              "observer_poles": tuple(np.array(REAL_OBSERVER) * 2.0 / ts)}
        for q in (0.0, "scalar"):
            d = youla.qparam_design(lin, dt=None, q=q, **kw)
            run = _linear_tests(lin, design=d, lqr_design=_bryson_lqr(lin), force=force,
                                h=2e-3, duration=STEP_START + 3.0)
            peak = float(np.max(np.abs(run["tests"]["step"]["qparam"]["phi"])))
            out["peak_tilt_linear_rad"][f"ts={ts:g} s, Q={q}"] = peak
    return out


def _notes(data: dict[str, Any], force: float, quick: bool) -> list[str]:
    po = data["nonlinear"]["position_only"]
    qs = data["q_scaling"]
    return [
        "Robot: muhammad2013 (Muhammad et al. 2013's robot, 15 kg body, wheel torques as "
        "inputs, pendulum and wheel disturbance forces as the Q-parameterisation paper's f_p, "
        "f_dL, f_dR). The Q-parameterisation paper (2016) prints no plant "
        "parameters, so every plant-dependent number differs by construction; the "
        "plant-independent ones are checked exactly.",
        f"'20 % step disturbance on the pendulum' is read as a horizontal force of 20 % of the "
        f"pendulum's weight ({force:.1f} N) at its centre of mass from t = {STEP_START} s: its "
        "moment about the axle equals that of gravity at an 11.5 deg lean. The impulse is a "
        f"unit impulse ({IMPULSE} N s) at the centre of mass at t = {IMPULSE_START} s (exact on "
        f"the linear model, a {IMPULSE_WIDTH * 1e3:.0f} ms pulse on the robot). The position "
        f"step is {REF_LINEAR} m on the linear model and {REF_NONLINEAR} m on the robot (the "
        "scalar Q's first command is Q times the step).",
        "LQR weights (the paper gives none): Bryson's rule, Q_ii = 1/x_max^2 with x_max = "
        + ", ".join(f"{k} {v:g}" for k, v in BRYSON_MAX.items())
        + f" (SI), R = 1/u_max^2 with u_max = {BRYSON_U_MAX:g} N m per wheel; its slowest "
        "poles (-2 +/- 1.2j) match the realisable Q-param design's (-2 +/- 2.7j). Verdict "
        "sensitivity to R x {0.1, 1, 10}: results.json lqr_sensitivity"
        + (" (full run only)" if quick else "") + ".",
        "The paper's design on the linear model is simulated exactly in continuous time "
        "(matrix exponential, 0.2 ms samples) in observer-error coordinates, where the "
        "Q ~ 1e16 loop stays computable; the discrete 1 kHz realisation of the same design "
        "cannot even be evaluated in double precision (Y - Q Nt cancels 16 digits).",
        "Why the paper's numbers are what they are: Q = Y(0)/Nt(0) scales as 1/b (b, the "
        f"torque-to-acceleration gain: doubling b takes our Q from "
        f"{fmt(qs['Q_paper_poles'], sig=3)} "
        f"to {fmt(qs['Q_input_gain_doubled'], sig=3)}) and steeply with the pole speed (all "
        f"poles x0.5: "
        f"{fmt(qs['Q_poles_x0.5'], sig=3)}; x0.25: {fmt(qs['Q_poles_x0.25'], sig=3)}). The "
        f"paper's printed "
        "A0 = A - B F1 and F1 give its b = (0.0815, 0.2456), 26 times smaller than ours in v, "
        "so for the same poles its Q should exceed ours, not be 1e6 times smaller. Its printed "
        "K(s) has the structure ours has (s^4 + 4320 s^3 + ... + 0, coefficients 1e16-1e19) "
        "and K(inf) = -1.6e18, which must equal Q: the printed Q = 3.4459e10 is inconsistent "
        "with the printed K(s), which implies |Q| = 1.6e18 (ours: 4.6e16).",
        "Position alone (the paper's measurement) cannot hold the 20 % push on this robot with "
        f"any design we tried: u -> x has zeros at {', '.join(f'{z:.2f}' for z in po['zeros'])} "
        f"rad/s and poles at {', '.join(f'{p:.2f}' for p in po['poles'])}; the right-half-"
        "plane zero below the unstable pole makes every stabilising controller unstable itself "
        "(parity interlacing) and bounds the sensitivity peak below by "
        f"{po['sensitivity_peak_lower_bound']:.2f}. Peak tilt of the linear loop under the "
        "push, position-only designs: "
        + "; ".join(f"{k}: {v:.2f} rad" for k, v in po["peak_tilt_linear_rad"].items())
        + ". The realisable design therefore measures the tilt as well (a tilt sensor, as every "
        "real TWIP has), with Q acting on the position innovation.",
        f"Realisable design: the Q-parameterisation paper's procedure with {REAL_SETTLING:g} s "
        "settling (zeta 0.6, "
        "poles -2 +/- 2.67j, -12, -20), observer poles -30, -40, -50, -60, x and phi measured, "
        f"scalar Q = Y(1)/Nt(1) = {fmt(data['nonlinear']['scalar_q'], sig=4)} N m/m, discrete at "
        f"1 kHz "
        "on the ZOH plant; run on the nonlinear robot with ideal sensing and unlimited torque "
        "(as the paper). Optimised Q(s): first order, pole -20 rad/s, numerator minimising the "
        f"ISE of x after a unit pendulum impulse subject to |h21| <= {H21_LIMIT:g} N m/m "
        f"({TORQUE_LIMIT:g} N m for the {REF_NONLINEAR} m step).",
        "Verdict rules: 'rejects better' = smaller peak tilt / position ISE (after the "
        "disturbance's onset) than LQR; 'faster' = shorter 2 % settling and 10-90 % rise time "
        "of the position step; 'smoother' = LQR's tilt has the smaller total variation and "
        "peak rate after the impulse; 'spike' = Q-param's peak command within 50 ms of the "
        "step exceeds 5 x LQR's peak and 5 x its own later peak.",
    ]


# ------------------------------------------------------------------------------ plot
def plot(outcome: StudyOutcome, folder: Path) -> list[tuple[str, str]]:
    """Position and tilt responses of the three tests, linear and nonlinear, and effort.

    The paper prints no number for its section 5 figures, so there is no paper value to
    draw; the linear-model figure uses a symmetric log scale so that LQR's centimetres and
    the paper's design's 1e5-1e11 excursions are both visible.
    """
    from twipkit.report.study_plots import metric_panels_figure, panels_figure

    figures = []
    names = {"qparam": "Q-param (paper's design)", "lqr": "LQR (Bryson)"}

    def lines(series: dict[str, Any], test: str, key: str, labels: dict[str, str],
              scale: float = 1.0):
        return [(series[c][test]["t"], np.asarray(series[c][test][key]) * scale, label)
                for c, label in labels.items() if c in series]

    nl = outcome.data["nonlinear"]["series"]
    labels = {"qparam": "Q-param, scalar Q", "qparam_optimised": "Q-param, optimised Q(s)",
              "lqr": "LQR (Bryson)"}
    for test, title, fname in (
            ("step", "20 % step force on the pendulum at t = 5 s", "nonlinear_step.png"),
            ("impulse", "1 N s impulse on the pendulum at t = 2 s", "nonlinear_impulse.png"),
            ("reference", f"{REF_NONLINEAR} m position step", "nonlinear_reference.png")):
        panels_figure(folder / fname, title=f"Nonlinear robot: {title}", panels=[
            {"ylabel": "position x (m)", "lines": lines(nl, test, "x", labels)},
            {"ylabel": "tilt phi (deg)", "lines": lines(nl, test, "phi", labels, DEG)},
            {"ylabel": "wheel torque (N m, symlog)", "lines": lines(nl, test, "u", labels),
             "yscale": "symlog", "linthresh": 1.0},
        ], columns=3)
        figures.append((fname, f"Nonlinear robot, realisable designs: {title} (the paper "
                        "prints no number for these responses)"))
    lin = outcome.data["linear"]["series"]
    panels = []
    for test, title in (("step", "20 % step on the pendulum at 5 s"),
                        ("impulse", "impulse on the pendulum at 2 s"),
                        ("reference", "1 m position step at 0 s")):
        panels.append({"title": title, "ylabel": "position x (m, symlog)",
                       "lines": lines(lin, test, "x", names), "yscale": "symlog",
                       "linthresh": 0.01})
        panels.append({"title": title, "ylabel": "tilt phi (deg, symlog)",
                       "lines": lines(lin, test, "phi", names, DEG), "yscale": "symlog",
                       "linthresh": 1.0, "paper_hlines": ()})
    panels_figure(folder / "linear_paper_design.png",
                  title="The paper's 0.1 s design vs LQR on the linear model (unconstrained "
                        "effort)",
                  note="symmetric log scale: linear within +/-1 cm and +/-1 deg, logarithmic "
                       "beyond; the linear model is meaningless past ~30 deg",
                  panels=panels)
    figures.append(("linear_paper_design.png",
                    "The paper's tests on the linear model (cf. its Fig. 2-3, 5-10): its 0.1 s "
                    "Q-param design reaches 1e5-1e11 deg of tilt, so its comparison with LQR "
                    "is not applicable"))
    m = outcome.data["nonlinear"]["metrics"]
    groups = [c for c in m]

    def vals(test: str, key: str, scale: float = 1.0) -> list[float]:
        out = []
        for c in groups:
            v = m[c][test][key] if m[c].get(test) else None
            out.append(np.nan if v is None else v * scale)
        return out

    metric_panels_figure(
        folder / "comparison.png", title="Nonlinear robot: the measures behind the verdicts",
        groups=[labels.get(c, c.replace("lqr_rho", "LQR rho=")) for c in groups],
        metrics=[
            {"title": "step: peak tilt", "unit": "deg", "values": vals("step", "peak_phi", DEG)},
            {"title": "step: position ISE", "unit": "m^2 s", "values": vals("step", "ise_x")},
            {"title": "impulse: peak tilt", "unit": "deg",
             "values": vals("impulse", "peak_phi", DEG)},
            {"title": "impulse: tilt total variation", "unit": "deg",
             "values": vals("impulse", "tv_phi", DEG)},
            {"title": "position step: 2 % settling", "unit": "s",
             "values": vals("reference", "settling_time_2")},
            {"title": "position step: peak torque (log)", "unit": "N m",
             "values": vals("reference", "peak_u"), "yscale": "log"},
        ])
    figures.append(("comparison.png", "The measures behind the verdicts, one unit per panel, "
                    "for every controller (LQR at three input weights in the full run)"))
    return figures
