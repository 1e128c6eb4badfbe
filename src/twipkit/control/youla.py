"""Q-parameterisation (Youla-Kucera) control of the drive subsystem (the 2016 paper).

Channel
-------
The design plant is the tilt/drive subsystem ``(x, v, phi, phi_dot)`` driven by the common-mode
wheel torque ``u_c`` (each wheel gets ``u_c``; input column ``B_left + B_right``, the convention of
:mod:`twipkit.control.state_feedback`), measured at ``outputs`` (default ``("x",)``: the position
alone, as the Q-parameterisation paper (2016) does, which makes the loop SISO and ``K(s)`` the
scalar fourth-order controller the paper prints). ``("x", "phi")`` (encoders and a tilt sensor) is
accepted too; the free parameter Q then acts on the position innovation only. The reference enters
as the error ``e = y - r_y`` (unity feedback, the Q-parameterisation paper (2016) fig. 4), so the
reference-to-position map is ``h11 = P K / (1 + P K)``. Yaw is held by a separate static state
feedback on ``(psi, psi_dot)`` with the differential input (the Q-parameterisation paper (2016)
leaves yaw out; default poles Muhammad et al. (2013)'s -4, -8 rad/s).

Factorisation (state-space formulas, the paper's eq. 5, negative-feedback convention)
-------------------------------------------------------------------------------------
With ``A0 = A - B F`` and ``At0 = A - L C`` both stable (F: state feedback, L: observer)::

    N  = C (sI - A0)^-1 B            D  = I - F (sI - A0)^-1 B        P = N D^-1
    Nt = C (sI - At0)^-1 B           Dt = I - C (sI - At0)^-1 L       P = Dt^-1 Nt
    X  = F (sI - At0)^-1 L           Y  = I + F (sI - At0)^-1 B
    Xt = F (sI - A0)^-1 L            Yt = I + C (sI - A0)^-1 L

satisfying the Bezout identities ``Y D + X N = I`` and ``Nt Xt + Dt Yt = I`` (and
``Y Xt = X Yt``, ``Dt N = Nt D``). Every stabilising controller (``u = -K y``) is
``K = (Y - Q Nt)^-1 (X + Q Dt)`` for a stable Q; its realisation is the observer-based
controller with Q driven by the innovation ``eta = e - C xhat``::

    xhat+ = A xhat + B u + L eta,    u = -F xhat - Q eta

The closed-loop poles are ``eig(A - B F)``, ``eig(A - L C)`` and the poles of Q.

Scalar Q and DC gain
--------------------
The Q-parameterisation paper (2016) picks ``Q = Y(0) / Nt(0)`` "for unit DC gain of h11". For a TWIP
the position has a double pole at s = 0, so ``D(0) = 0`` and ``h11(0) = 1`` for *every* stable Q;
what the paper's choice does is make ``Y - Q Nt`` vanish at DC, which puts an integrator into K (the
printed K(s) has a factor s in its denominator) and rejects a constant pendulum force without a
position offset. This is therefore not an error, and it cannot make the loop ill-posed: the plant
channel is strictly proper, so ``Y(inf) = I`` and ``Nt(inf) = 0``, ``Y - Q Nt`` tends to ``I`` at
infinity for every proper Q, and K is proper. ``Nt(0) = 0`` (no finite scalar Q) is a DesignError.

Position alone, and disturbances
--------------------------------
Measuring ``("x",)`` only is what the Q-parameterisation paper (2016) does, and it is legitimate but
hard: for a TWIP the torque -> position channel has zeros at +/- z with z below the unstable pole p
(muhammad2013: z = 3.83, p = 5.16 rad/s). A real right-half-plane zero below a real unstable pole
makes every stabilising K itself unstable (parity interlacing) and bounds the sensitivity peak by (z
+ p)/(z - p) (6.7 here). The observer reconstructs the tilt from the position through that channel,
and an unmeasured force on the body or wheels reaches the tilt long before the position shows it:
with a 2 s design and observer poles -30..-60 the *linear* loop already leans 0.06 rad per newton on
the wheels (1.2 rad for 20 N, 3.9 rad with the scalar Q). That, not a sign or reference convention,
is why such a design falls under a 20 N push on the nonlinear robot (checked in tests/test_youla.py
against python-control's closed loop). With ``outputs=("x", "phi")`` the same design leans 0.004 rad
per newton. With a tilt output the scalar Q's integrator acts on a mix of the position and tilt
errors, so a constant force (which the robot must lean against) leaves a position offset.

Discrete time
-------------
The controller runs at 1/dt. At 1 kHz the 2016 Q-parameterisation paper's observer pole -1200 rad/s
gives ``|s| dt = 1.2``: emulating a continuous K(s) (Tustin, or a ZOH on its output) adds about half
a sample of delay at frequencies where the loop has most of its gain, and the design's poles are
lost: the tests show the Tustin-emulated loop unstable at 1 kHz both for the paper's specification
and for a twenty times slower one. K itself is fast and unstable (an unstable pole near +312 rad/s
even for the slow design, +3.4e5 rad/s for the 2016 Q-parameterisation paper's, since the observer
reconstructs the tilt from the position alone). Instead the whole design is done on the
ZOH-discretised plant: F and L by pole placement at ``z = exp(s dt)`` of the specified s-plane
poles, the factorisation in z, Q a discrete-time system, and the scalar Q from ``Y(1) / Nt(1)``. The
identities and the pole union then hold exactly for the sampled loop. The controller uses the
current measurement (no computation delay: ``u_k`` depends on ``y_k``); a simulator that adds a
one-sample delay should be matched by a design with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from twipkit.control.base import BuiltinController
from twipkit.control.state_feedback import (
    DRIVE_INDEX,
    DRIVE_STATES,
    MUHAMMAD2013_YAW_POLES,
    WHEEL_TRANSFORM,
    YAW_INDEX,
    _as_poles,
    _check_controllable,
    _check_dt,
    _check_model,
    _place_siso,
)
from twipkit.errors import ConfigError, DesignError
from twipkit.model.linear import LinearModel, discretize_zoh
from twipkit.names import DISTURBANCE_NAMES, STATE_INDEX

__all__ = [
    "QPARAM2016_DRIVE_POLES",
    "QPARAM2016_OBSERVER_POLES",
    "CoprimeFactorization",
    "QOptimization",
    "QParamController",
    "QParamDesign",
    "QParameter",
    "coprime_factorization",
    "drive_channel",
    "optimize_q",
    "qparam2016_gains",
    "qparam_design",
    "scalar_q",
]

QPARAM2016_DRIVE_POLES = np.array([-40 + 53.33j, -40 - 53.33j, -240.0, -400.0])
"""The Q-parameterisation paper (2016), section 4: state-feedback poles (10 % overshoot, 0.1 s,
zeta rounded to 0.6)."""
QPARAM2016_OBSERVER_POLES = np.array([-600.0, -800.0, -1000.0, -1200.0])
"""The Q-parameterisation paper (2016), section 4: observer poles."""

_FACTOR_NAMES = ("N", "D", "Nt", "Dt", "X", "Y", "Xt", "Yt")


def _stable(poles: np.ndarray, dt: float | None) -> bool:
    poles = np.asarray(poles)
    return bool(np.all(poles.real < 0)) if dt is None else bool(np.all(np.abs(poles) < 1.0))


def _freqresp(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
              points: np.ndarray) -> np.ndarray:
    """``C (pI - A)^-1 B + D`` at each complex point; shape (len(points), rows, cols)."""
    points = np.atleast_1d(np.asarray(points, dtype=complex))
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (points.size, *D.shape)).copy()
    M = points[:, None, None] * np.eye(n) - A
    return C @ np.linalg.solve(M, np.broadcast_to(B, (points.size, *B.shape))) + D


# ---------------------------------------------------------------------------- factorisation
@dataclass(frozen=True)
class CoprimeFactorization:
    """Doubly coprime factorisation of ``P = C (sI - A)^-1 B`` from gains F and L.

    Attributes
    ----------
    A, B, C : numpy.ndarray
        Plant, shapes (n, n), (n, m), (p, n): continuous, or the ZOH-discretised plant when
        ``dt`` is given.
    F : numpy.ndarray, shape (m, n)
        State-feedback gain, ``A - B F`` stable (the 2016 Q-parameterisation paper's F1).
    L : numpy.ndarray, shape (n, p)
        Observer gain, ``A - L C`` stable (the 2016 Q-parameterisation paper's F2).
    dt : float or None
        None: continuous time (factors in s); else the sample period (factors in z).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    F: np.ndarray
    L: np.ndarray
    dt: float | None = None

    def __post_init__(self) -> None:
        A, B, C = (np.asarray(a, dtype=float) for a in (self.A, self.B, self.C))
        F, L = np.atleast_2d(np.asarray(self.F, dtype=float)), np.asarray(self.L, dtype=float)
        if L.ndim == 1:
            L = L[:, None]
        n, m, p = A.shape[0], B.shape[1], C.shape[0]
        if (A.shape != (n, n) or B.shape != (n, m) or C.shape != (p, n) or F.shape != (m, n)
                or L.shape != (n, p)):
            raise DesignError(f"coprime factorisation needs A (n, n), B (n, m), C (p, n), "
                              f"F (m, n), L (n, p); got A {A.shape}, B {B.shape}, C {C.shape}, "
                              f"F {F.shape}, L {L.shape}")
        for name, mat in (("A - B F", A - B @ F), ("A - L C", A - L @ C)):
            ev = np.linalg.eigvals(mat)
            if not _stable(ev, self.dt):
                region = "the open left half-plane" if self.dt is None else "the unit disc"
                raise DesignError(f"{name} must have every eigenvalue in {region} for a coprime "
                                  f"factorisation; got {np.round(ev, 6).tolist()}")
        for name, val in (("A", A), ("B", B), ("C", C), ("F", F), ("L", L)):
            object.__setattr__(self, name, val)

    @property
    def A0(self) -> np.ndarray:
        """``A - B F``."""
        return self.A - self.B @ self.F

    @property
    def At0(self) -> np.ndarray:
        """``A - L C``."""
        return self.A - self.L @ self.C

    def realization(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(a, b, c, d)`` of one factor: ``"N"``, ``"D"``, ``"Nt"``, ``"Dt"``, ``"X"``,
        ``"Y"``, ``"Xt"``, ``"Yt"`` (formulas in the module docstring)."""
        A0, At0, B, C, F, L = self.A0, self.At0, self.B, self.C, self.F, self.L
        m, p = B.shape[1], C.shape[0]
        table = {
            "N": (A0, B, C, np.zeros((p, m))),
            "D": (A0, B, -F, np.eye(m)),
            "Nt": (At0, B, C, np.zeros((p, m))),
            "Dt": (At0, L, -C, np.eye(p)),
            "X": (At0, L, F, np.zeros((m, p))),
            "Y": (At0, B, F, np.eye(m)),
            "Xt": (A0, L, F, np.zeros((m, p))),
            "Yt": (A0, L, C, np.eye(p)),
        }
        if name not in table:
            raise DesignError(f"factor name must be one of {list(_FACTOR_NAMES)}; got {name!r}")
        return table[name]

    def evaluate(self, name: str, points: ArrayLike) -> np.ndarray:
        """A factor's frequency response at complex points (s, or z for a discrete design);
        shape (len(points), rows, cols)."""
        return _freqresp(*self.realization(name), points)

    def to_control(self) -> dict[str, Any]:
        """The eight factors as python-control ``StateSpace`` objects (discrete if dt)."""
        import control

        return {name: control.ss(*self.realization(name), dt=self.dt if self.dt else 0)
                for name in _FACTOR_NAMES}

    @property
    def dc_point(self) -> complex:
        """s = 0 (continuous) or z = 1 (discrete)."""
        return 0j if self.dt is None else 1.0 + 0j


def coprime_factorization(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, F: np.ndarray,
                          L: np.ndarray, dt: float | None = None) -> CoprimeFactorization:
    """Build a :class:`CoprimeFactorization` (validates shapes and stability)."""
    return CoprimeFactorization(A=A, B=B, C=C, F=F, L=L, dt=_check_dt(dt))


# ---------------------------------------------------------------------------- Q
@dataclass(frozen=True)
class QParameter:
    """The free parameter Q (m x p, stable), a state-space system ``(A, B, C, D)``.

    Its input is the innovation (p entries), its output enters the command (m entries).

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        Realisation; ``A`` may be (0, 0) for a static Q.
    dt : float or None
        Sample period (discrete Q) or None (continuous).
    kind : str
        ``"scalar"``, ``"fixed-poles"`` or ``"custom"``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None = None
    kind: str = "custom"

    def __post_init__(self) -> None:
        A = np.atleast_2d(np.asarray(self.A, dtype=float)) if np.size(self.A) else np.zeros(
            (0, 0))
        D = np.atleast_2d(np.asarray(self.D, dtype=float))
        nq = A.shape[0]
        if (A.shape[1] != nq or np.size(self.B) != nq * D.shape[1]
                or np.size(self.C) != D.shape[0] * nq):
            raise DesignError(f"Q's realisation needs A (n, n), B (n, p) and C (m, n) for D "
                              f"(m, p); got A {A.shape}, B {np.shape(self.B)}, C "
                              f"{np.shape(self.C)}, D {D.shape}")
        B = np.asarray(self.B, dtype=float).reshape(nq, D.shape[1])
        C = np.asarray(self.C, dtype=float).reshape(D.shape[0], nq)
        # finite first: the eigenvalues of a matrix with NaN or inf cannot be computed
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))
                and np.all(np.isfinite(D))):
            raise DesignError("Q's realisation must be finite; got NaN or inf")
        if nq and not _stable(np.linalg.eigvals(A), self.dt):
            raise DesignError(f"Q must be stable (the closed loop inherits its poles); got poles "
                              f"{np.round(np.linalg.eigvals(A), 6).tolist()}")
        for name, val in (("A", A), ("B", B), ("C", C), ("D", D)):
            object.__setattr__(self, name, val)

    @classmethod
    def static(cls, value: float | np.ndarray, *, dt: float | None = None) -> QParameter:
        """A constant Q (the Q-parameterisation paper's choice); ``value`` scalar or (m, p)."""
        D = np.atleast_2d(np.asarray(value, dtype=float))
        return cls(A=np.zeros((0, 0)), B=np.zeros((0, D.shape[1])), C=np.zeros((D.shape[0], 0)),
                   D=D, dt=dt, kind="scalar")

    @classmethod
    def fixed_poles(cls, numerator: Sequence[float], poles: Sequence[float], *,
                    dt: float | None = None) -> QParameter:
        """SISO ``Q = (c0 w^n + ... + cn) / prod(w - w_i)`` with fixed poles (the Q-parameterisation
        paper (2016) form c).

        Parameters
        ----------
        numerator : sequence of float
            Coefficients ``c0 .. cn`` (n + 1 of them, highest power first) in s, or in z for
            a discrete Q.
        poles : sequence of float
            The s-plane poles ``-P_i`` (each < 0), rad/s. A discrete Q has its poles at ``w_i =
            exp(-P_i dt)``. Order 1 is the 2016 Q-parameterisation paper's form b, ``a (s + b) / (s
            + P)`` (``c0 = a``, ``c1 = a b``; in z the zero is wherever ``c1 / c0`` puts it).
        """
        s_poles = np.asarray(poles, dtype=float).ravel()
        num = np.asarray(numerator, dtype=float).ravel()
        if s_poles.size == 0 or np.any(s_poles >= 0) or not np.all(np.isfinite(s_poles)):
            raise DesignError(f"fixed poles of Q must be negative real numbers (rad/s); got "
                              f"{s_poles.tolist()}")
        if num.size != s_poles.size + 1:
            raise DesignError(f"a Q of order {s_poles.size} takes {s_poles.size + 1} numerator "
                              f"coefficients; got {num.size}")
        w = s_poles if dt is None else np.exp(s_poles * dt)
        den = np.real(np.poly(w))  # monic, degree n
        n = s_poles.size
        # Controllable canonical form: Q = c0 + (rest) / den with rest = num - c0 den.
        rest = num[1:] - num[0] * den[1:]
        a = np.zeros((n, n))
        a[0, :] = -den[1:]
        a[1:, :-1] = np.eye(n - 1)
        b = np.zeros((n, 1))
        b[0, 0] = 1.0
        return cls(A=a, B=b, C=rest[None, :], D=np.array([[num[0]]]), dt=dt,
                   kind="fixed-poles")

    def on_output(self, index: int, n_outputs: int) -> QParameter:
        """This SISO Q acting on innovation ``index`` of ``n_outputs`` (others ignored)."""
        if self.D.shape != (1, 1):
            raise DesignError(f"on_output needs a SISO Q; got {self.D.shape}")
        sel = np.zeros((1, n_outputs))
        sel[0, index] = 1.0
        return QParameter(A=self.A, B=self.B @ sel, C=self.C, D=self.D @ sel, dt=self.dt,
                          kind=self.kind)

    @property
    def poles(self) -> np.ndarray:
        """Poles of Q (s- or z-plane)."""
        return np.linalg.eigvals(self.A) if self.A.size else np.zeros(0, dtype=complex)

    def evaluate(self, points: ArrayLike) -> np.ndarray:
        """Frequency response at complex points, shape (len(points), m, p)."""
        return _freqresp(self.A, self.B, self.C, self.D, points)


def scalar_q(factorization: CoprimeFactorization, *, output: int = 0) -> float:
    """The 2016 Q-parameterisation paper's scalar ``Q = Y(0) / Nt(0)`` (``z = 1`` for a discrete
    design).

    Makes ``Y - Q Nt`` vanish at DC through innovation ``output`` (the position), so K(s)
    gets an integrator. SISO input (m = 1).

    Raises
    ------
    DesignError
        If ``Nt(0)`` is zero (the plant has a zero at DC: no finite scalar Q): at most
        1e-12 times Nt's peak gain over 30 frequencies, log-spaced from 0.01 to 1000 rad/s
        (a discrete design: 30 angles from 0.01 to pi rad per sample on the unit circle).
    """
    f = factorization
    if f.B.shape[1] != 1:
        raise DesignError(f"scalar_q needs a single-input channel; got {f.B.shape[1]} inputs")
    y0 = f.evaluate("Y", f.dc_point)[0, 0, 0]
    nt0 = f.evaluate("Nt", f.dc_point)[0, output, 0]
    scale = np.max(np.abs(f.evaluate("Nt", 1j * np.logspace(-2, 3, 30)
                                     if f.dt is None else np.exp(1j * np.linspace(
                                         0.01, np.pi, 30)))))
    if abs(nt0) <= 1e-12 * max(scale, 1e-300):
        raise DesignError(f"Nt(0) = {nt0:.3g}: the plant has a transmission zero at DC from "
                          f"the input to output {output}, so no finite scalar Q = Y(0)/Nt(0) "
                          f"exists")
    return float(np.real(y0 / nt0))


# ---------------------------------------------------------------------------- channel
def drive_channel(model: LinearModel, *, outputs: Sequence[str] = ("x",)
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The common-mode drive channel ``(A, b_c, C)`` of a model (4 states, 1 input).

    ``b_c = B_left + B_right`` rows ``x, v, phi, phi_dot``; ``C`` selects ``outputs`` among
    :data:`twipkit.control.state_feedback.DRIVE_STATES`.
    """
    model = _check_model(model)
    names = list(outputs)
    bad = [s for s in names if s not in DRIVE_STATES]
    if not names or bad or len(set(names)) != len(names):
        raise ConfigError(f"outputs must be distinct drive states from {list(DRIVE_STATES)}; got "
                          f"{names}")
    A = model.A[np.ix_(DRIVE_INDEX, DRIVE_INDEX)]
    b = (model.B @ WHEEL_TRANSFORM)[DRIVE_INDEX, :1]
    C = np.zeros((len(names), len(DRIVE_STATES)))
    for row, s in enumerate(names):
        C[row, DRIVE_STATES.index(s)] = 1.0
    return A, b, C


def qparam2016_gains(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, dt: float | None = None,
                     poles: Sequence[complex] = tuple(QPARAM2016_DRIVE_POLES),
                     observer_poles: Sequence[complex] = tuple(QPARAM2016_OBSERVER_POLES)
                     ) -> tuple[np.ndarray, np.ndarray]:
    """F and L by pole placement (the Q-parameterisation paper (2016): F poles -40 +/- 53.33j, -240,
    -400; observer -600, -800, -1000, -1200 rad/s), continuous or at ``z = exp(s dt)`` on the ZOH
    plant.

    ``(A, B, C)`` is the continuous channel (:func:`drive_channel`); with ``dt`` it is
    discretised here. Returns ``(F (1, n), L (n, p))``. For p > 1 outputs the observer gain
    is SciPy's robust MIMO placement.
    """
    from scipy.signal import place_poles

    dt = _check_dt(dt)
    n = A.shape[0]
    p_f = _as_poles(poles, n, "Q-parameterisation state feedback")
    p_l = _as_poles(observer_poles, n, "Q-parameterisation observer")
    if dt is not None:
        A, B = discretize_zoh(A, B, dt)
        p_f, p_l = np.exp(p_f * dt), np.exp(p_l * dt)
    _check_controllable(A, B, "the drive channel (x, v, phi, phi_dot) with the common-mode "
                        "input")
    _check_controllable(A.T, C.T, f"the observer of the drive channel from {C.shape[0]} "
                        f"output(s) (observability)")
    F = _place_siso(A, B, p_f)
    if C.shape[0] == 1:
        L = _place_siso(A.T, C.T, p_l).T
    else:
        try:
            L = place_poles(A.T, C.T, p_l).gain_matrix.T
        except ValueError as exc:
            raise DesignError(f"observer pole placement failed: {exc}") from exc
    return F, np.real(L)


# ---------------------------------------------------------------------------- design
@dataclass(frozen=True)
class QOptimization:
    """Outcome of :func:`optimize_q`.

    Attributes
    ----------
    cost : float
        ISE of the position, m^2 s, for the stated disturbance.
    cost_nominal : float
        The same cost for Q = 0 (the observer-based controller of F and L, the start).
    h21_nominal : float
        The h21 peak for Q = 0.
    h21_peak, h22_peak : float
        Peak gains of reference -> u_c (N m per m) and disturbance -> u_c (N m per N).
    h21_limit, h22_limit : float or None
        The limits imposed.
    feasible : bool
        Whether the limits hold at the optimum (each peak at most 0.1 % above its limit:
        ``peak <= limit * (1 + 1e-3)``).
    disturbance : str
        ``"impulse"`` or ``"step"``, with its input (e.g. ``f_body``).
    evaluations : int
        Cost evaluations used.
    """

    cost: float
    cost_nominal: float
    h21_nominal: float
    h21_peak: float
    h22_peak: float
    h21_limit: float | None
    h22_limit: float | None
    feasible: bool
    disturbance: str
    evaluations: int


@dataclass(frozen=True)
class QParamDesign:
    """A Q-parameterised controller ``K = (Y - Q Nt)^-1 (X + Q Dt)`` and its realisation.

    Attributes
    ----------
    factorization : CoprimeFactorization
        Plant channel and gains F, L (discrete when ``dt`` is set).
    Q : QParameter
        The free parameter.
    Ak, Bk, Ck, Dk : numpy.ndarray
        Controller realisation from the error ``e = y - r_y`` to the common-mode torque:
        ``xk+ = Ak xk + Bk e``, ``u_c = Ck xk + Dk e`` (so ``u_c = -K e``); ``xk`` is
        ``(xhat, x_Q)``.
    outputs : tuple of str
        Measured drive states.
    model : LinearModel
        The 6-state model designed on.
    yaw_gain : numpy.ndarray, shape (1, 2)
        ``u_d = -yaw_gain (psi - psi_r, psi_dot - psi_dot_r)``.
    dt : float or None
        Sample period of the design (None: continuous, analysis only).
    closed_loop_poles : numpy.ndarray
        Poles of the drive loop (plant channel + K), s- or z-plane.
    optimization : QOptimization or None
        Set by :func:`optimize_q`.
    """

    factorization: CoprimeFactorization
    Q: QParameter
    Ak: np.ndarray
    Bk: np.ndarray
    Ck: np.ndarray
    Dk: np.ndarray
    outputs: tuple[str, ...]
    model: LinearModel
    yaw_gain: np.ndarray
    dt: float | None
    closed_loop_poles: np.ndarray
    optimization: QOptimization | None = field(default=None)

    def controller_response(self, points: ArrayLike) -> np.ndarray:
        """``K`` (``u_c = -K e``) at complex points, shape (len(points), 1, p)."""
        return -_freqresp(self.Ak, self.Bk, self.Ck, self.Dk, points)

    def loop(self, disturbance: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Closed-loop drive system: ``Acl`` and columns for the position reference ``Br``
        and a disturbance ``Bd`` (4-vector in drive coordinates, already discretised for a
        discrete design), with ``u_c = Cu xcl + Du_r r``; position ``Cx xcl``."""
        f = self.factorization
        A, B, C = f.A, f.B, f.C
        n, nk = A.shape[0], self.Ak.shape[0]
        pos = np.zeros((C.shape[0], 1))
        pos[list(self.outputs).index("x"), 0] = 1.0
        Acl = np.block([[A + B @ self.Dk @ C, B @ self.Ck], [self.Bk @ C, self.Ak]])
        Br = np.vstack([-B @ self.Dk @ pos, -self.Bk @ pos])
        Cu = np.hstack([self.Dk @ C, self.Ck])
        Du = -self.Dk @ pos
        Cx = np.zeros((1, n + nk))
        Cx[0, DRIVE_STATES.index("x")] = 1.0
        out = {"Acl": Acl, "Br": Br, "Cu": Cu, "Du_r": Du, "Cx": Cx}
        if disturbance is not None:
            out["Bd"] = np.concatenate([np.asarray(disturbance, float).ravel(),
                                        np.zeros(nk)])[:, None]
        return out

    def h11(self, points: ArrayLike) -> np.ndarray:
        """Reference -> position at complex points, shape (len(points),)."""
        lp = self.loop()
        return _freqresp(lp["Acl"], lp["Br"], lp["Cx"], np.zeros((1, 1)), points)[:, 0, 0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: gains, Q, controller matrices, closed-loop poles."""
        return {
            "kind": "qparam", "dt": self.dt, "outputs": list(self.outputs),
            "F": self.factorization.F.tolist(), "L": self.factorization.L.tolist(),
            "Q": {"kind": self.Q.kind, "A": self.Q.A.tolist(), "B": self.Q.B.tolist(),
                  "C": self.Q.C.tolist(), "D": self.Q.D.tolist()},
            "controller": {"A": self.Ak.tolist(), "B": self.Bk.tolist(), "C": self.Ck.tolist(),
                           "D": self.Dk.tolist()},
            "yaw_gain": self.yaw_gain.tolist(),
            "closed_loop_poles": [[float(p.real), float(p.imag)]
                                  for p in self.closed_loop_poles],
        }


def _controller_realization(f: CoprimeFactorization, Q: QParameter
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    # Observer-based realisation of K = (Y - Q Nt)^-1 (X + Q Dt): with the innovation
    # eta = e - C xhat, v = Q eta, u = -F xhat - v and xhat+ = A xhat + B u + L eta.
    A, B, C, F, L = f.A, f.B, f.C, f.F, f.L
    Aq, Bq, Cq, Dq = Q.A, Q.B, Q.C, Q.D
    Ak = np.block([[A - L @ C - B @ F + B @ Dq @ C, -B @ Cq], [-Bq @ C, Aq]])
    Bk = np.vstack([L - B @ Dq, Bq])
    Ck = np.hstack([-F + Dq @ C, -Cq])
    Dk = -Dq
    return Ak, Bk, Ck, Dk


def _assemble(f: CoprimeFactorization, Q: QParameter, *, model: LinearModel,
              outputs: tuple[str, ...], yaw_gain: np.ndarray,
              optimization: QOptimization | None = None) -> QParamDesign:
    if Q.D.shape != (f.B.shape[1], f.C.shape[0]):
        raise DesignError(f"Q must be {f.B.shape[1]} x {f.C.shape[0]} (inputs x outputs); got "
                          f"{Q.D.shape}")
    if (Q.dt is None) != (f.dt is None) or (Q.dt is not None and not np.isclose(Q.dt, f.dt)):
        raise DesignError(f"Q (dt={Q.dt}) and the factorisation (dt={f.dt}) must share their "
                          f"time base")
    # Well-posed for every proper Q: the plant channel is strictly proper (no feedthrough
    # in the factorisation), so Y(inf) = I and Nt(inf) = 0, and Y - Q Nt -> I at infinity:
    # never singular there, so never identically singular, and K is proper
    Ak, Bk, Ck, Dk = _controller_realization(f, Q)
    design = QParamDesign(factorization=f, Q=Q, Ak=Ak, Bk=Bk, Ck=Ck, Dk=Dk, outputs=outputs,
                          model=model, yaw_gain=yaw_gain, dt=f.dt,
                          closed_loop_poles=np.zeros(0), optimization=optimization)
    poles = np.linalg.eigvals(design.loop()["Acl"])
    object.__setattr__(design, "closed_loop_poles", poles[np.lexsort((poles.imag, poles.real))])
    return design


def _yaw_gain(model: LinearModel, yaw_poles: Sequence[complex], dt: float | None) -> np.ndarray:
    A = model.A[np.ix_(YAW_INDEX, YAW_INDEX)]
    b = (model.B @ WHEEL_TRANSFORM)[YAW_INDEX, 1:]
    poles = _as_poles(yaw_poles, 2, "yaw subsystem (psi, psi_dot)")
    if dt is not None:
        A, b = discretize_zoh(A, b, dt)
        poles = np.exp(poles * dt)
    _check_controllable(A, b, "the yaw subsystem (psi, psi_dot) with the differential input")
    return _place_siso(A, b, poles)


def _base(model: LinearModel, *, dt: float | None, outputs: Sequence[str],
          drive_poles: Sequence[complex], observer_poles: Sequence[complex],
          F: np.ndarray | None, L: np.ndarray | None) -> CoprimeFactorization:
    A, b, C = drive_channel(model, outputs=outputs)
    if (F is None) != (L is None):
        raise DesignError("give both F and L, or neither (then they are placed from the poles)")
    if F is None:
        F, L = qparam2016_gains(A, b, C, dt=dt, poles=drive_poles, observer_poles=observer_poles)
    if dt is not None:
        A, b = discretize_zoh(A, b, dt)
    return coprime_factorization(A, b, C, F=F, L=L, dt=dt)


def qparam_design(model: LinearModel, *, dt: float | None, outputs: Sequence[str] = ("x",),
                  q: str | float | QParameter = "scalar",
                  drive_poles: Sequence[complex] = tuple(QPARAM2016_DRIVE_POLES),
                  observer_poles: Sequence[complex] = tuple(QPARAM2016_OBSERVER_POLES),
                  F: np.ndarray | None = None, L: np.ndarray | None = None,
                  yaw_poles: Sequence[complex] = tuple(MUHAMMAD2013_YAW_POLES)) -> QParamDesign:
    """The 2016 Q-parameterisation paper's design procedure on a TWIP model.

    Parameters
    ----------
    model : LinearModel
        6-state model, e.g. ``load_model("muhammad2013").linearize()``.
    dt : float or None
        Sample period, s: design on the ZOH plant (needed to run it). None: continuous
        design, for analysis.
    outputs : sequence of str
        Measured drive states (module docstring); must include ``"x"``.
    q : "scalar", float or QParameter
        ``"scalar"``: ``Q = Y(0) / Nt(0)`` (the Q-parameterisation paper (2016)); a number: that
        static Q; a QParameter: any stable Q (1 x len(outputs), same time base).
    drive_poles, observer_poles : sequence of complex
        s-plane poles for F and L (the 2016 Q-parameterisation paper's by default); ignored when F
        and L are given.
    F, L : numpy.ndarray, optional
        Gains from any other design (``A - B F``, ``A - L C`` stable on the (discretised)
        channel).
    yaw_poles : sequence of complex
        s-plane poles of the separate yaw state feedback.

    Examples
    --------
    The Q-parameterisation paper's procedure with a realisable 2 s design, at 1 kHz:

    >>> import numpy as np
    >>> from twipkit import load_model, qparam_design
    >>> lin = load_model("muhammad2013").linearize()
    >>> d = qparam_design(lin, dt=1e-3, drive_poles=[-2 + 2.73j, -2 - 2.73j, -12, -20],
    ...                   observer_poles=[-30, -40, -50, -60])
    >>> d.Q.kind, bool(np.abs(d.closed_loop_poles).max() < 1)
    ('scalar', True)
    """
    model = _check_model(model)
    dt = _check_dt(dt)
    outputs = tuple(outputs)
    if "x" not in outputs:
        raise ConfigError(f"the Q-parameterised loop controls position; outputs must include "
                          f"'x'; got {list(outputs)}")
    f = _base(model, dt=dt, outputs=outputs, drive_poles=drive_poles,
              observer_poles=observer_poles, F=F, L=L)
    ix = outputs.index("x")
    if isinstance(q, str):
        if q != "scalar":
            raise DesignError(f"q must be 'scalar', a number or a QParameter; got {q!r}")
        Q = QParameter.static(scalar_q(f, output=ix), dt=dt).on_output(ix, len(outputs))
    elif isinstance(q, QParameter):
        Q = q
    elif isinstance(q, (int, float)) and np.isfinite(q):
        Q = QParameter.static(float(q), dt=dt).on_output(ix, len(outputs))
    else:
        raise DesignError(f"q must be 'scalar', a finite number or a QParameter; got {q!r}")
    return _assemble(f, Q, model=model, outputs=outputs,
                     yaw_gain=_yaw_gain(model, yaw_poles, dt))


# ---------------------------------------------------------------------------- optimisation
def _disturbance_column(model: LinearModel, disturbance: str | np.ndarray) -> np.ndarray:
    if isinstance(disturbance, str):
        if disturbance not in DISTURBANCE_NAMES:
            raise DesignError(f"disturbance must be one of {list(DISTURBANCE_NAMES)} or a "
                              f"6-vector; got {disturbance!r}")
        if model.E is None:
            raise DesignError(f"the {model.method} model has no disturbance matrix E; use "
                              f"model.linearize() or give the disturbance column as a 6-vector")
        col = model.E[:, DISTURBANCE_NAMES.index(disturbance)]
    else:
        col = np.asarray(disturbance, dtype=float).ravel()
        if col.shape != (6,) or not np.all(np.isfinite(col)):
            raise DesignError(f"a disturbance column must be 6 finite numbers; got {disturbance!r}")
    return col[DRIVE_INDEX]


def _peak(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, points: np.ndarray
          ) -> float:
    return float(np.max(np.abs(_freqresp(A, B, C, D, points))))


def optimize_q(model: LinearModel, *, dt: float, h21_limit: float,
               h22_limit: float | None = None, q_poles: Sequence[float] = (-100.0,),
               disturbance: str | np.ndarray = "f_body", disturbance_kind: str = "impulse",
               horizon: float = 3.0, outputs: Sequence[str] = ("x",),
               drive_poles: Sequence[complex] = tuple(QPARAM2016_DRIVE_POLES),
               observer_poles: Sequence[complex] = tuple(QPARAM2016_OBSERVER_POLES),
               yaw_poles: Sequence[complex] = tuple(MUHAMMAD2013_YAW_POLES),
               max_evaluations: int = 400) -> QParamDesign:
    """Dynamic Q with fixed poles, its numerator optimised (the 2016 Q-parameterisation paper's
    suggested extension).

    Q (acting on the position innovation) is ``(c0 z^n + ... + cn) / prod(z - exp(-P_i dt))`` (order
    n = len(q_poles); order 1 is the 2016 Q-parameterisation paper's ``a (s + b) / (s + P)``). The
    numerator minimises

        J = sum_k x_k^2 dt   (ISE of the position, m^2 s)

    after a pendulum disturbance (``disturbance_kind="impulse"``: a unit impulse, 1 N s, in the
    ``disturbance`` input, J over an infinite horizon from a discrete Lyapunov equation; ``"step"``:
    a 1 N step, J over ``horizon`` seconds), subject to the control-effort limits ``max_w |h21| <=
    h21_limit`` (position reference -> common-mode torque, N m per m) and optionally ``max_w |h22|
    <= h22_limit`` (disturbance -> torque, N m per N), the peaks taken on a grid of 400 frequencies
    up to Nyquist. The search (Nelder-Mead on scaled coefficients in units of ``h21_limit``, at
    most ``max_evaluations`` of the objective ``J / J_nominal + 1e4 v^2 + 1e3 v``, where ``v =
    max(0, h21 / h21_limit - 1, h22 / h22_limit - 1)`` is the largest relative excess of a peak
    over its limit and ``J_nominal`` is J at ``Q = 0``; a candidate whose design fails scores
    1e12) starts at ``Q = 0``, the plain observer-based controller, with a first step of
    ``h21_limit / 2 * max(1, |d_i|)`` in coefficient ``c_i`` (``d_i``: the coefficients of Q's
    denominator ``prod(z - exp(-P_i dt))``, which approach the binomial coefficients ``C(n, i)``
    for slow poles; for order 1 every step is ``h21_limit / 2``), and stops when the simplex
    spans at most 1e-6 in the scaled coefficients and 1e-9 in the objective (scipy's ``xatol``
    and ``fatol``) or the evaluations run out.
    (The 2016 Q-parameterisation paper's scalar Q is no start: on a real robot with the 2016
    Q-parameterisation paper's poles it is of order 1e15 N m/m, K's high-frequency gain, which is
    the unconstrained "spike" the paper reports.) Q is stable by construction, so every candidate
    stabilises the loop.

    Returns
    -------
    QParamDesign
        With ``optimization`` filled in (cost, the nominal design's cost, peaks, feasibility).
    """
    from scipy.linalg import solve_discrete_lyapunov
    from scipy.optimize import minimize

    model = _check_model(model)
    dt = _check_dt(dt)
    if dt is None:
        raise DesignError("optimize_q designs the discrete controller; give dt (s)")
    for name, lim in (("h21_limit", h21_limit), ("h22_limit", h22_limit)):
        if lim is not None and not (isinstance(lim, (int, float)) and lim > 0):
            raise DesignError(f"{name} must be a positive number; got {lim!r}")
    if disturbance_kind not in ("impulse", "step"):
        raise DesignError(f"disturbance_kind must be 'impulse' or 'step'; got "
                          f"{disturbance_kind!r}")
    base = qparam_design(model, dt=dt, outputs=outputs, q=0.0, drive_poles=drive_poles,
                         observer_poles=observer_poles, yaw_poles=yaw_poles)
    f = base.factorization
    ix = tuple(outputs).index("x")
    s_poles = np.asarray(q_poles, dtype=float).ravel()
    QParameter.fixed_poles(np.ones(s_poles.size + 1), s_poles, dt=dt)  # validates the poles
    # Coefficients in units of the effort limit: Q is a gain from the position innovation
    # (m) to torque (N m), the same unit as h21.
    scale = h21_limit * np.maximum(1.0, np.abs(np.real(np.poly(np.exp(s_poles * dt)))))
    # Disturbance column in discrete time: ZOH of the force held over one sample.
    A_c, _, _ = drive_channel(model, outputs=outputs)
    e_col = _disturbance_column(model, disturbance)
    _, Ed = discretize_zoh(A_c, e_col[:, None], dt)
    points = np.exp(1j * np.logspace(np.log10(1e-3 * np.pi), np.log10(np.pi), 400))
    n_steps = max(1, round(horizon / dt))
    evaluations = 0

    def design_for(theta: np.ndarray) -> QParamDesign:
        Q = QParameter.fixed_poles(theta * scale, s_poles, dt=dt).on_output(ix, len(outputs))
        return _assemble(f, Q, model=model, outputs=tuple(outputs), yaw_gain=base.yaw_gain)

    def measures(d: QParamDesign) -> tuple[float, float, float]:
        lp = d.loop(disturbance=Ed[:, 0])
        Acl, Bd, Cx = lp["Acl"], lp["Bd"], lp["Cx"]
        if disturbance_kind == "impulse":
            # An impulse of 1 N s sets the plant state to the disturbance column at t = 0+;
            # the sampled ISE is then dt * Cx W Cx^T with W the discrete Gramian from x0.
            x0 = np.concatenate([e_col, np.zeros(Acl.shape[0] - e_col.size)])[:, None]
            # The bilinear method stays accurate with poles near z = 1 (slow modes at a
            # fast rate), where the direct Kronecker solve is ill-conditioned.
            W = solve_discrete_lyapunov(Acl, x0 @ x0.T, method="bilinear")
            cost = float((Cx @ W @ Cx.T)[0, 0] * dt)
        else:
            x = np.zeros(Acl.shape[0])
            total = 0.0
            for _ in range(n_steps):
                x = Acl @ x + Bd[:, 0]
                total += float(x[DRIVE_STATES.index("x")] ** 2)
            cost = total * dt
        h21 = _peak(Acl, lp["Br"], lp["Cu"], lp["Du_r"], points)
        h22 = _peak(Acl, Bd, lp["Cu"], np.zeros((1, 1)), points)
        return cost, h21, h22

    cost0, h21_0, _ = measures(design_for(np.zeros(s_poles.size + 1)))

    def objective(theta: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        try:
            cost, h21, h22 = measures(design_for(theta))
        except (DesignError, np.linalg.LinAlgError):
            return 1e12
        viol = max(0.0, h21 / h21_limit - 1.0)
        if h22_limit is not None:
            viol = max(viol, h22 / h22_limit - 1.0)
        return cost / cost0 + 1e4 * viol**2 + (1e3 * viol if viol > 0 else 0.0)

    k = s_poles.size + 1
    simplex = np.vstack([np.zeros(k), 0.5 * np.eye(k)])
    best = minimize(objective, np.zeros(k), method="Nelder-Mead",
                    options={"maxfev": max_evaluations, "initial_simplex": simplex,
                             "xatol": 1e-6, "fatol": 1e-9})
    final = design_for(best.x)
    cost, h21, h22 = measures(final)
    feasible = h21 <= h21_limit * (1 + 1e-3) and (h22_limit is None
                                                  or h22 <= h22_limit * (1 + 1e-3))
    info = QOptimization(cost=cost, cost_nominal=cost0, h21_nominal=h21_0, h21_peak=h21,
                         h22_peak=h22,
                         h21_limit=float(h21_limit),
                         h22_limit=None if h22_limit is None else float(h22_limit),
                         feasible=bool(feasible),
                         disturbance=f"{disturbance_kind} in "
                                     f"{disturbance if isinstance(disturbance, str) else 'given'}",
                         evaluations=evaluations)
    return _assemble(f, final.Q, model=model, outputs=tuple(outputs), yaw_gain=base.yaw_gain,
                     optimization=info)


# ---------------------------------------------------------------------------- controller
class QParamController(BuiltinController):
    """Runs a discrete :class:`QParamDesign` at its own rate (the law runs compiled in the
    engine, :func:`twipkit.sim.engine.laws.lti_controller`:
    :class:`~twipkit.control.base.BuiltinController`).

    Per tick: ``e = y - r_y`` on the measured drive states, ``u_c = Ck xk + Dk e``, ``xk <- Ak xk +
    Bk e``; yaw ``u_d = -yaw_gain (psi - psi_r, psi_dot - psi_dot_r)``; wheels ``(left, right) =
    (u_c - u_d, u_c + u_d)`` plus the model's operating input. After ``reset``, Q's state starts at
    zero and the observer estimate ``xhat`` at the first observation's drive states
    (``initial_estimate="observation"``, a bumpless start: the observation is already a state
    estimate, and the 2016 Q-parameterisation paper's observer, fed the position alone, would
    otherwise meet a 0.2 rad initial tilt with its 1e7 N m/rad gains on a wrong estimate) or at zero
    (``"zero"``, the textbook observer).

    Parameters
    ----------
    design : QParamDesign
        A discrete design (``qparam_design(..., dt=...)``) for this ``dt``.
    dt : float
        Sample period, s.
    initial_estimate : {"observation", "zero"}
        How ``xhat`` starts after ``reset``.
    """

    kind = "qparam"

    def __init__(self, design: QParamDesign, *, dt: float,
                 initial_estimate: str = "observation") -> None:
        super().__init__(dt=dt)
        if initial_estimate not in ("observation", "zero"):
            raise ConfigError(f"initial_estimate must be 'observation' or 'zero'; got "
                              f"{initial_estimate!r}")
        self.initial_estimate = initial_estimate
        if not isinstance(design, QParamDesign):
            raise ConfigError(f"QParamController needs a QParamDesign; got "
                              f"{type(design).__name__}")
        if design.dt is None:
            raise ConfigError("this Q-parameterised design is continuous; design it in discrete "
                              f"time for this rate: qparam_design(model, dt={self.dt})")
        if not np.isclose(design.dt, self.dt, rtol=1e-9, atol=0):
            raise ConfigError(f"the design is for dt = {design.dt} s; got dt = {self.dt} s")
        self.design = design
        self._out = [STATE_INDEX[s] for s in design.outputs]
        self._x_op = design.model.state_vector()
        self._u_op = np.asarray(design.model.operating_input, dtype=float)
        self.reset(1)

    def describe(self) -> dict[str, Any]:
        """The design's summary plus the rate."""
        out = self.design.to_dict()
        out["dt"] = self.dt
        return out

