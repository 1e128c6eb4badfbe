"""State feedback: pole placement (decoupled as Muhammad et al. 2013, or MIMO), LQR, given gains,
reference scaling.

Every design returns a :class:`StateFeedbackDesign` with ``u = -K x + N r`` (K and N of shape
(2, 6), rows ``left``, ``right``, columns in :data:`twipkit.STATE_NAMES` order), which a
:class:`StateFeedbackController` runs at a fixed rate.

Decoupled pole placement (Muhammad et al. 2013, section IV)
----------------------------------------------
The drive subsystem (``x, v, phi, phi_dot``) and the yaw subsystem (``psi, psi_dot``) are
designed separately, each with one input:

* common-mode torque ``u_c``: both wheels get ``u_c`` (``left = right = u_c``), so the drive
  subsystem's input column is ``B_left + B_right`` (twice one wheel's column);
* differential torque ``u_d``: ``left = -u_d``, ``right = +u_d``, yaw input column
  ``B_right - B_left``.

That is, ``u = T w`` with ``T = [[1, -1], [1, 1]]`` and ``w = (u_c, u_d)``. With this convention the
gains on each wheel equal the printed K_i of Muhammad et al. 2013 to the printed digits: drive
columns identical for both wheels, yaw columns of opposite sign (the paper's "per wheel" gains).
Equivalently, the paper designs for the summed torque ``tau = tau_1 + tau_2`` and gives each wheel
half of it.

Reference scaling
-----------------
``"eq21"``: Muhammad et al. 2013, eq. 21, ``N = (B^T B)^-1 B^T (B K - A)``, the least-squares
solution of ``(A - B K) r + B N r = 0`` (the closed loop at rest at ``x = r``); exact only for
references that are equilibria (position and heading), a least-squares compromise otherwise.
``"steady-state"``: the exact alternative for the tracked states (default ``x`` and ``psi``): solve
``[A B; C 0] [Nx; Nu] = [0; I]`` and set ``N = Nu + K Nx`` on those columns, so that a constant
reference of the tracked states is reached exactly and the other reference entries are ignored.
Discrete designs use ``A_d - I`` in place of ``A``.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from twipkit.control.base import BuiltinController
from twipkit.errors import ConfigError, DesignError
from twipkit.model.linear import LinearModel, _rank_report, discretize_zoh
from twipkit.names import INPUT_NAMES, N_INPUTS, N_STATES, STATE_INDEX, STATE_NAMES

__all__ = [
    "DRIVE_STATES",
    "MUHAMMAD2013_DRIVE_POLES",
    "MUHAMMAD2013_YAW_POLES",
    "WHEEL_TRANSFORM",
    "YAW_STATES",
    "StateFeedbackController",
    "StateFeedbackDesign",
    "design_from_gains",
    "lqr",
    "pole_placement",
    "pole_placement_decoupled",
    "pole_placement_mimo",
    "reference_gain",
    "split_poles",
]

DRIVE_STATES: tuple[str, ...] = ("x", "v", "phi", "phi_dot")
"""States of the tilt/drive subsystem (common-mode input)."""
YAW_STATES: tuple[str, ...] = ("psi", "psi_dot")
"""States of the yaw subsystem (differential input)."""
DRIVE_INDEX = [STATE_INDEX[name] for name in DRIVE_STATES]
YAW_INDEX = [STATE_INDEX[name] for name in YAW_STATES]

WHEEL_TRANSFORM = np.array([[1.0, -1.0], [1.0, 1.0]])
"""``(left, right) = T (u_c, u_d)``: common-mode and differential torque to wheel torques."""

MUHAMMAD2013_DRIVE_POLES = np.array([-0.4 + 0.5458j, -0.4 - 0.5458j, -4.0, -8.0])
"""Muhammad et al. 2013, section IV: drive poles (dominant pair for 10 % / 10 s, then -4 and -8)."""
MUHAMMAD2013_YAW_POLES = np.array([-4.0, -8.0])
"""Muhammad et al. 2013, section IV: yaw poles."""

_CONJ_TOL = 1e-9


# ---------------------------------------------------------------------------- result type
@dataclass(frozen=True)
class StateFeedbackDesign:
    """A static state-feedback design ``u = -K x - K_i z + N r``.

    Attributes
    ----------
    K : numpy.ndarray, shape (2, 6)
        State gain, input unit per state unit (N m per m, per rad, ...); rows ``left``,
        ``right``.
    N : numpy.ndarray, shape (2, 6)
        Reference gain (``reference_scaling`` says how it was chosen).
    closed_loop_poles : numpy.ndarray
        Eigenvalues of the closed loop on the design model: ``A - B K`` in rad/s for a
        continuous design, ``A_d - B_d K`` (z-plane) for a discrete one; the integral states
        are included when there are any.
    model : LinearModel
        The continuous-time model the design was made on.
    method : str
        ``"pole-placement-decoupled"``, ``"pole-placement-mimo"``, ``"lqr"``, ``"dlqr"`` or
        ``"given"`` (:func:`design_from_gains`).
    dt : float or None
        Sample period (s) a discrete design was made for; None for a continuous design.
    reference_scaling : str
        ``"eq21"``, ``"steady-state"`` or ``"given"`` (N given with the gains).
    tracked : tuple of str
        States the ``"steady-state"`` scaling tracks exactly (empty for ``"eq21"``).
    integral_states : tuple of str
        States whose error ``x_i - r_i`` is integrated (LQR with integral action).
    K_integral : numpy.ndarray, shape (2, len(integral_states))
        Gain on the integral states ``z``, input unit per (state unit * s).
    requested_poles : numpy.ndarray or None
        The poles asked for (pole placement), rad/s.
    """

    K: np.ndarray
    N: np.ndarray
    closed_loop_poles: np.ndarray
    model: LinearModel
    method: str
    dt: float | None = None
    reference_scaling: str = "eq21"
    tracked: tuple[str, ...] = ()
    integral_states: tuple[str, ...] = ()
    K_integral: np.ndarray = field(default_factory=lambda: np.zeros((N_INPUTS, 0)))
    requested_poles: np.ndarray | None = None

    @property
    def form(self) -> str:
        """``"absolute"`` for a sector model (``u = -K x + N r``), else ``"deviation"``.

        A sector model holds in absolute variables (Muhammad et al. 2013, eq. 10-13), so its gain
        acts on ``x`` itself. A Jacobian (or published) model holds for deviations from its
        operating point, so the controller applies ``u = u_op - K (x - x_op) + N (r - x_op)``, which
        is ``-K x + N r`` about the upright rest point.
        """
        return "absolute" if self.model.method == "sector" else "deviation"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (states, inputs, K, N, closed-loop poles as [re, im])."""
        return {
            "method": self.method,
            "robot": self.model.robot,
            "model_method": self.model.method,
            "operating_point": {k: float(v) for k, v in self.model.operating_point.items()},
            "states": list(STATE_NAMES),
            "inputs": list(INPUT_NAMES),
            "dt": self.dt,
            "form": self.form,
            "K": self.K.tolist(),
            "N": self.N.tolist(),
            "reference_scaling": self.reference_scaling,
            "tracked": list(self.tracked),
            "integral_states": list(self.integral_states),
            "K_integral": self.K_integral.tolist(),
            "closed_loop_poles": [[float(p.real), float(p.imag)]
                                  for p in _sorted(self.closed_loop_poles)],
        }


# ---------------------------------------------------------------------------- helpers
def _sorted(poles: np.ndarray) -> np.ndarray:
    poles = np.asarray(poles, dtype=complex)
    return poles[np.lexsort((poles.imag, poles.real))]


def _as_poles(poles: Any, n: int, what: str) -> np.ndarray:
    try:
        arr = np.asarray(poles, dtype=complex).ravel()
    except (TypeError, ValueError) as exc:
        raise DesignError(f"{what} poles must be numbers; got {poles!r}") from exc
    if arr.size != n:
        raise DesignError(f"{what} needs exactly {n} poles; got {arr.size}: {arr.tolist()}")
    if not np.all(np.isfinite(arr)):
        raise DesignError(f"{what} poles must be finite; got {arr.tolist()}")
    # Complex poles must come in conjugate pairs, or K would be complex.
    real = np.abs(arr.imag) <= _CONJ_TOL * np.maximum(1.0, np.abs(arr))
    rest = [p for p, is_real in zip(arr, real) if not is_real]
    while rest:
        p = rest.pop(0)
        match = [i for i, q in enumerate(rest) if abs(q - np.conj(p)) <= 1e-6 * max(1.0, abs(p))]
        if not match:
            raise DesignError(f"{what} poles: complex pole {p} has no conjugate in the list "
                              f"{arr.tolist()}")
        rest.pop(match[0])
    # a pole within the tolerance of the real axis is real: passed on with its rounding-size
    # imaginary part, scipy's place_poles would refuse it for want of a conjugate
    return np.where(real, arr.real, arr).astype(complex)


def _check_multiplicity(poles: np.ndarray, n_inputs: int, what: str) -> None:
    for p in poles:
        count = int(np.sum(np.abs(poles - p) <= 1e-9 * max(1.0, abs(p))))
        if count > n_inputs:
            raise DesignError(f"{what}: pole {p} is repeated {count} times but the system has "
                              f"{n_inputs} inputs; a pole can be placed at most {n_inputs} "
                              f"times (give distinct poles, e.g. perturb the copies)")


def _check_controllable(A: np.ndarray, B: np.ndarray, what: str) -> None:
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    report = _rank_report(np.hstack(blocks), n, None)
    if not report.full:
        raise DesignError(f"{what} is not controllable: its controllability matrix has rank "
                          f"{report.rank}, expected {n} (smallest singular values "
                          f"{np.round(report.singular_values[-2:], 12).tolist()})")


def _check_model(model: Any) -> LinearModel:
    if not isinstance(model, LinearModel):
        raise DesignError(f"a design needs a twipkit LinearModel (from model.linearize or "
                          f"model.sector_model); got {type(model).__name__}")
    if model.states != STATE_NAMES or model.inputs != INPUT_NAMES:
        raise DesignError(f"a design needs the standard states {list(STATE_NAMES)} and inputs "
                          f"{list(INPUT_NAMES)}; got {list(model.states)} and "
                          f"{list(model.inputs)}")
    return model


def _real(value: object) -> bool:
    """A finite real number; a bool is not one (``True`` is an int to Python, never a weight
    or a period)."""
    return (isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
            and bool(np.isfinite(value)))


def _check_dt(dt: float | None) -> float | None:
    if dt is None:
        return None
    if not (_real(dt) and dt > 0):
        raise DesignError(f"sample period dt must be a positive number of seconds or None; "
                          f"got {dt!r}")
    return float(dt)


def _place_siso(A: np.ndarray, b: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Ackermann's formula ``k = e_n^T C^-1 p(A)`` for one input (repeated poles allowed)."""
    n = A.shape[0]
    C = np.hstack([np.linalg.matrix_power(A, i) @ b for i in range(n)])
    coeffs = np.real(np.poly(poles))
    pA = sum(c * np.linalg.matrix_power(A, n - i) for i, c in enumerate(coeffs))
    e = np.zeros((1, n))
    e[0, -1] = 1.0
    return e @ np.linalg.solve(C, pA)


def split_poles(poles: Sequence[complex]) -> tuple[np.ndarray, np.ndarray]:
    """Split six poles into four drive poles and two yaw poles, as Muhammad et al. 2013 assigns
    them.

    Complex pairs go first (they are the tilt specification), then each distinct real pole
    once, then the second copies of repeated real poles; the first four are the drive poles
    and the last two the yaw poles. Muhammad et al. (2013)'s list
    ``-0.4 +/- 0.5458j, -4, -4, -8, -8`` gives drive ``{-0.4 +/- 0.5458j, -4, -8}`` and yaw
    ``{-4, -8}``.
    """
    arr = _as_poles(poles, N_STATES, "decoupled pole placement")
    complex_part = [p for p in arr if abs(p.imag) > _CONJ_TOL * max(1.0, abs(p))]
    real_part = [p.real for p in arr if abs(p.imag) <= _CONJ_TOL * max(1.0, abs(p))]
    firsts: list[float] = []
    seconds: list[float] = []
    for r in real_part:
        (seconds if any(np.isclose(r, f) for f in firsts) else firsts).append(r)
    ordered = np.array(complex_part + firsts + seconds, dtype=complex)
    if len(complex_part) > 4:
        raise DesignError(f"the yaw subsystem (psi, psi_dot) takes the last two poles; with "
                          f"{len(complex_part)} complex poles give drive_poles and yaw_poles "
                          f"explicitly; got {arr.tolist()}")
    drive, yaw = ordered[:4], ordered[4:]
    if abs(np.sum(yaw.imag)) > 1e-9 or abs(np.sum(drive.imag)) > 1e-9:
        raise DesignError(f"cannot split {arr.tolist()} into conjugate-closed drive and yaw "
                          f"sets; give drive_poles and yaw_poles explicitly")
    return drive, yaw


# ---------------------------------------------------------------------------- N
def reference_gain(A: np.ndarray, B: np.ndarray, K: np.ndarray, *, scaling: str = "eq21",
                   tracked: Sequence[str] = ("x", "psi"), dt: float | None = None) -> np.ndarray:
    """Reference gain N (2 x 6) for ``u = -K x + N r``.

    Parameters
    ----------
    A, B : numpy.ndarray
        Continuous-time model (shapes (6, 6), (6, 2)).
    K : numpy.ndarray, shape (2, 6)
        State gain (for a discrete design, the gain on the ZOH model).
    scaling : {"eq21", "steady-state"}
        ``"eq21"``: Muhammad et al. 2013, eq. 21, ``N = (B^T B)^-1 B^T (B K - A)``.
        ``"steady-state"``: exact steady state for the ``tracked`` states.
    tracked : sequence of str
        Two state names (as many as inputs) tracked exactly by ``"steady-state"``.
    dt : float, optional
        For a discrete design: the equilibrium condition becomes ``x = A_d x + B_d u``, so
        ``A`` is replaced by ``A_d - I`` and ``B`` by ``B_d``.
    """
    if dt is not None:
        Ad, Bd = discretize_zoh(A, B, dt)
        A_ss, B_ss = Ad - np.eye(A.shape[0]), Bd
    else:
        A_ss, B_ss = A, B
    if scaling == "eq21":
        # Muhammad et al. 2013, eq. 18-21: (A - B K) x_ss + B N x_ss = 0 with x_ss = r, solved in
        # the least-squares sense by pre-multiplying with (B^T B)^-1 B^T.
        BtB = B_ss.T @ B_ss
        if np.linalg.matrix_rank(BtB) < B_ss.shape[1]:
            raise DesignError("eq. 21 needs B^T B invertible (independent input columns); the "
                              "model's input columns are dependent")
        return np.linalg.solve(BtB, B_ss.T @ (B_ss @ K - A_ss))
    if scaling == "steady-state":
        names = list(tracked)
        unknown = [s for s in names if s not in STATE_INDEX]
        if unknown or len(names) != B.shape[1]:
            raise DesignError(f"steady-state scaling tracks exactly {B.shape[1]} states (one "
                              f"per input) named from {list(STATE_NAMES)}; got {names}")
        C = np.zeros((len(names), A.shape[0]))
        for row, name in enumerate(names):
            C[row, STATE_INDEX[name]] = 1.0
        n, m = B.shape
        M = np.block([[A_ss, B_ss], [C, np.zeros((m, m))]])
        if np.linalg.matrix_rank(M) < n + m:
            raise DesignError(f"no equilibrium holds the tracked states {names} at an arbitrary "
                              f"value (the matrix [A B; C 0] is singular); track states that can "
                              f"rest anywhere, such as x and psi")
        rhs = np.vstack([np.zeros((n, m)), np.eye(m)])
        sol = np.linalg.solve(M, rhs)
        Nx, Nu = sol[:n], sol[n:]
        N = np.zeros((m, n))
        N[:, [STATE_INDEX[s] for s in names]] = Nu + K @ Nx
        return N
    raise DesignError(f"reference scaling must be 'eq21' or 'steady-state'; got {scaling!r}")


def _finish(model: LinearModel, K: np.ndarray, *, method: str, dt: float | None,
            scaling: str, tracked: Sequence[str], requested: np.ndarray | None,
            integral_states: tuple[str, ...] = (), K_integral: np.ndarray | None = None,
            closed_loop_poles: np.ndarray | None = None) -> StateFeedbackDesign:
    N = reference_gain(model.A, model.B, K, scaling=scaling, tracked=tracked, dt=dt)
    if closed_loop_poles is None:
        # a continuous design's s-plane poles: the one discrete design (lqr with dt) always
        # passes its own z-plane poles, those of its augmented loop
        closed_loop_poles = np.linalg.eigvals(model.A - model.B @ K)
    return StateFeedbackDesign(
        K=K, N=N, closed_loop_poles=_sorted(closed_loop_poles), model=model, method=method,
        dt=dt, reference_scaling=scaling,
        tracked=tuple(tracked) if scaling == "steady-state" else (),
        integral_states=integral_states,
        K_integral=K_integral if K_integral is not None else np.zeros((N_INPUTS, 0)),
        requested_poles=requested)


# ---------------------------------------------------------------------------- pole placement
def pole_placement_decoupled(model: LinearModel, *,
                             drive_poles: Sequence[complex] = tuple(MUHAMMAD2013_DRIVE_POLES),
                             yaw_poles: Sequence[complex] = tuple(MUHAMMAD2013_YAW_POLES),
                             reference_scaling: str = "eq21",
                             tracked: Sequence[str] = ("x", "psi"),
                             coupling_tolerance: float = 1e-9) -> StateFeedbackDesign:
    """Pole placement on the drive and yaw subsystems separately (Muhammad et al. 2013, section IV).

    Parameters
    ----------
    model : LinearModel
        Design model; it must decouple into drive (``x, v, phi, phi_dot``, common-mode input)
        and yaw (``psi, psi_dot``, differential input), as every upright or sector model of a
        symmetric robot does.
    drive_poles : sequence of 4 complex
        Closed-loop poles of the drive subsystem, rad/s (Muhammad et al. 2013: -0.4 +/- 0.5458j, -4,
        -8).
    yaw_poles : sequence of 2 complex
        Closed-loop poles of the yaw subsystem, rad/s (Muhammad et al. 2013: -4, -8).
    reference_scaling : {"eq21", "steady-state"}
        How N is chosen (module docstring).
    tracked : sequence of str
        States tracked exactly by ``"steady-state"`` scaling.
    coupling_tolerance : float
        Largest cross-coupling entry (relative to the largest entry of A and B) tolerated
        between the subsystems; beyond it the decoupled design would not place the poles.

    Returns
    -------
    StateFeedbackDesign
        Per-wheel gains: ``K_left = k_c (drive) - k_d (yaw)``, ``K_right = k_c + k_d``
        (module docstring).

    Raises
    ------
    DesignError
        If a subsystem is uncontrollable, the model couples the subsystems, or the poles are
        malformed.
    """
    model = _check_model(model)
    dp = _as_poles(drive_poles, 4, "drive subsystem (x, v, phi, phi_dot)")
    yp = _as_poles(yaw_poles, 2, "yaw subsystem (psi, psi_dot)")
    A, B = model.A, model.B
    W = B @ WHEEL_TRANSFORM  # columns: common-mode, differential
    scale = max(np.max(np.abs(A)), np.max(np.abs(B)), 1e-300)
    cross = [
        ("A[drive, yaw]", np.max(np.abs(A[np.ix_(DRIVE_INDEX, YAW_INDEX)]))),
        ("A[yaw, drive]", np.max(np.abs(A[np.ix_(YAW_INDEX, DRIVE_INDEX)]))),
        ("B[drive rows] (differential input)", np.max(np.abs(W[DRIVE_INDEX, 1]))),
        ("B[yaw rows] (common-mode input)", np.max(np.abs(W[YAW_INDEX, 0]))),
    ]
    for name, value in cross:
        if value > coupling_tolerance * scale:
            raise DesignError(f"the model does not decouple into drive and yaw subsystems: "
                              f"{name} has an entry of {value:.3g} (tolerance "
                              f"{coupling_tolerance * scale:.3g}); use pole_placement_mimo")
    A_d = A[np.ix_(DRIVE_INDEX, DRIVE_INDEX)]
    b_c = W[DRIVE_INDEX, :1]
    A_y = A[np.ix_(YAW_INDEX, YAW_INDEX)]
    b_d = W[YAW_INDEX, 1:]
    _check_controllable(A_d, b_c, "the drive subsystem (x, v, phi, phi_dot) with the "
                        "common-mode input")
    _check_controllable(A_y, b_d, "the yaw subsystem (psi, psi_dot) with the differential "
                        "input")
    k_c = _place_siso(A_d, b_c, dp)
    k_d = _place_siso(A_y, b_d, yp)
    K_w = np.zeros((N_INPUTS, N_STATES))
    K_w[0, DRIVE_INDEX] = k_c[0]
    K_w[1, YAW_INDEX] = k_d[0]
    K = WHEEL_TRANSFORM @ K_w  # u = T w = -T K_w x
    return _finish(model, K, method="pole-placement-decoupled", dt=None,
                   scaling=reference_scaling, tracked=tracked,
                   requested=np.concatenate([dp, yp]))


def pole_placement_mimo(model: LinearModel, *, poles: Sequence[complex],
                        reference_scaling: str = "eq21",
                        tracked: Sequence[str] = ("x", "psi")) -> StateFeedbackDesign:
    """Pole placement on the full 6-state, 2-input model (``scipy.signal.place_poles``).

    The gain is not unique for two inputs; SciPy's robust (Kautz-Nichols-Van Dooren) choice
    is used, so K differs from the decoupled design even for the same poles.

    Parameters
    ----------
    model : LinearModel
        Design model.
    poles : sequence of 6 complex
        Closed-loop poles, rad/s; each may appear at most twice (the number of inputs).

    Raises
    ------
    DesignError
        If the model is uncontrollable, a pole's multiplicity exceeds the input count, or the
        poles are malformed.
    """
    from scipy.signal import place_poles

    model = _check_model(model)
    p = _as_poles(poles, N_STATES, "MIMO pole placement")
    _check_multiplicity(p, np.linalg.matrix_rank(model.B), "MIMO pole placement")
    _check_controllable(model.A, model.B, f"the {model.method} model of {model.robot!r} at "
                        f"{model.operating_point}")
    try:
        result = place_poles(model.A, model.B, p, method="YT", maxiter=100)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(f"MIMO pole placement failed for poles {p.tolist()}: {exc}") from exc
    K = np.real(result.gain_matrix)
    return _finish(model, K, method="pole-placement-mimo", dt=None, scaling=reference_scaling,
                   tracked=tracked, requested=p)


def pole_placement(model: LinearModel, *, poles: Sequence[complex],
                   structure: str = "decoupled", reference_scaling: str = "eq21",
                   tracked: Sequence[str] = ("x", "psi")) -> StateFeedbackDesign:
    """Pole placement from six poles, decoupled (Muhammad et al. 2013) or MIMO.

    ``structure="decoupled"`` splits the poles with :func:`split_poles` and calls
    :func:`pole_placement_decoupled`; ``"mimo"`` calls :func:`pole_placement_mimo`.

    Examples
    --------
    Muhammad et al. (2013)'s poles on the upright model:

    >>> import numpy as np
    >>> from twipkit import load_model, pole_placement
    >>> lin = load_model("muhammad2013").linearize()
    >>> d = pole_placement(lin, poles=[-0.4 + 0.5458j, -0.4 - 0.5458j, -4, -4, -8, -8])
    >>> d.K.shape, np.sort(d.closed_loop_poles.real).round(4).tolist()
    ((2, 6), [-8.0, -8.0, -4.0, -4.0, -0.4, -0.4])
    """
    if structure == "decoupled":
        drive, yaw = split_poles(poles)
        return pole_placement_decoupled(model, drive_poles=drive, yaw_poles=yaw,
                                        reference_scaling=reference_scaling, tracked=tracked)
    if structure == "mimo":
        return pole_placement_mimo(model, poles=poles, reference_scaling=reference_scaling,
                                   tracked=tracked)
    raise DesignError(f"pole placement structure must be 'decoupled' or 'mimo'; got "
                      f"{structure!r}")


# ---------------------------------------------------------------------------- LQR
def _weights(q: Mapping[str, float], integral_states: tuple[str, ...]) -> np.ndarray:
    if not isinstance(q, Mapping):
        raise DesignError(f"LQR state weights must be a dict of state name -> weight; got "
                          f"{type(q).__name__}")
    names = list(STATE_NAMES) + [f"integral_{s}" for s in integral_states]
    unknown = [k for k in q if k not in names]
    if unknown:
        raise DesignError(f"unknown LQR weight name(s) {unknown}; expected names from {names}")
    bad = {k: v for k, v in q.items()
           if not (_real(v) and v >= 0)}
    if bad:
        raise DesignError(f"LQR weights must be non-negative numbers; got {bad}")
    return np.diag([float(q.get(name, 0.0)) for name in names])


def _input_weights(r: float | Mapping[str, float]) -> np.ndarray:
    if isinstance(r, Mapping):
        unknown = [k for k in r if k not in INPUT_NAMES]
        if unknown:
            raise DesignError(f"unknown LQR input weight name(s) {unknown}; expected "
                              f"{list(INPUT_NAMES)}")
        values = {name: r.get(name, None) for name in INPUT_NAMES}
        missing = [k for k, v in values.items() if v is None]
        if missing:
            raise DesignError(f"LQR input weights need every input {list(INPUT_NAMES)}; "
                              f"missing {missing}")
    else:
        values = dict.fromkeys(INPUT_NAMES, r)
    bad = {k: v for k, v in values.items()
           if not (_real(v) and v > 0)}
    if bad:
        raise DesignError(f"LQR input weights must be positive numbers; got {bad}")
    return np.diag([float(values[name]) for name in INPUT_NAMES])


def _riccati_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, *,
                  discrete: bool) -> np.ndarray:
    """The LQR gain of ``x' = A x + B u`` (or ``x[k+1] = A x[k] + B u[k]``) for the weights
    ``Q``, ``R``, from the stabilising solution of the algebraic Riccati equation.

    python-control's ``lqr`` and ``dlqr`` (without Slycot: SciPy's solvers) step for step,
    so the same gain to the last bit, without importing python-control, which imports
    scipy.signal and matplotlib (about 2 s of a process that designs an LQR). Raises
    SciPy's ValueError or LinAlgError where there is no stabilising solution.
    """
    from scipy.linalg import solve, solve_continuous_are, solve_discrete_are

    Q, R = np.array(Q, ndmin=2, dtype=float), np.array(R, ndmin=2, dtype=float)
    if not discrete:
        return np.linalg.solve(R, B.T @ solve_continuous_are(A, B, Q, R))
    S = np.zeros((A.shape[0], B.shape[1]))      # (no cross weight: dlqr's zero N)
    X = solve_discrete_are(A, B, Q, R, s=S)
    return solve(B.T @ X @ B + R, B.T @ X @ A + S.T)


def lqr(model: LinearModel, *, q: Mapping[str, float], r: float | Mapping[str, float] = 1.0,
        dt: float | None = None, integral: Sequence[str] = (),
        reference_scaling: str = "eq21",
        tracked: Sequence[str] = ("x", "psi")) -> StateFeedbackDesign:
    """Linear-quadratic regulator, continuous or discrete, weights given by name.

    Minimises ``integral(x^T Q x + u^T R u) dt`` (continuous) or
    ``sum(x_k^T Q x_k + u_k^T R u_k)`` on the ZOH-discretised model (discrete, ``dt`` given).

    Parameters
    ----------
    model : LinearModel
        Design model.
    q : dict of str -> float
        Diagonal state weights by state name (``{"phi": 100, "x": 1}``); states not named get
        0. With ``integral``, the integral states are named ``"integral_<state>"``.
    r : float or dict of str -> float
        Input weight, the same for both wheels, or by input name (``{"left": 1, "right": 1}``).
    dt : float, optional
        Sample period, s: a discrete LQR (python-control's ``dlqr``, which this computes as
        it does) on the ZOH model for this rate; else the continuous LQR (``lqr``).
    integral : sequence of str
        States to give integral action: ``z' = x_i - r_i`` (continuous) or
        ``z_{k+1} = z_k + dt (x_i - r_i)`` (discrete) is appended to the state and
        ``u = -K x - K_i z + N r``.
    reference_scaling, tracked
        See :func:`reference_gain`.

    Raises
    ------
    DesignError
        Unknown weight names or negative weights (named in the message), an uncontrollable
        model, or a Riccati equation without a stabilising solution (e.g. an integrator mode
        left unweighted).

    Examples
    --------
    >>> from twipkit import load_model, lqr
    >>> d = lqr(load_model("muhammad2013").linearize(), q={"phi": 100, "x": 1, "psi": 1}, r=1)
    >>> d.K.shape, bool((d.closed_loop_poles.real < 0).all())
    ((2, 6), True)
    """
    model = _check_model(model)
    dt = _check_dt(dt)
    int_states = tuple(integral)
    unknown = [s for s in int_states if s not in STATE_INDEX]
    if unknown or len(set(int_states)) != len(int_states):
        raise DesignError(f"integral action takes distinct state names from "
                          f"{list(STATE_NAMES)}; got {list(int_states)}")
    Q = _weights(q, int_states)
    R = _input_weights(r)
    _check_controllable(model.A, model.B, f"the {model.method} model of {model.robot!r} at "
                        f"{model.operating_point}")
    n, m, ni = N_STATES, N_INPUTS, len(int_states)
    Ci = np.zeros((ni, n))
    for row, name in enumerate(int_states):
        Ci[row, STATE_INDEX[name]] = 1.0
    if dt is None:
        Aa = np.block([[model.A, np.zeros((n, ni))], [Ci, np.zeros((ni, ni))]])
        Ba = np.vstack([model.B, np.zeros((ni, m))])
    else:
        Ad, Bd = discretize_zoh(model.A, model.B, dt)
        Aa = np.block([[Ad, np.zeros((n, ni))], [dt * Ci, np.eye(ni)]])
        Ba = np.vstack([Bd, np.zeros((ni, m))])
    try:
        Ka = _riccati_gain(Aa, Ba, Q, R, discrete=dt is not None)
    except (ValueError, np.linalg.LinAlgError) as exc:  # SciPy: no stabilising solution
        raise DesignError(f"LQR has no stabilising solution for weights q={dict(q)}, r={r}: "
                          f"{exc}. Weight every state that is an integrator (x, psi) or a "
                          f"marginal mode") from exc
    Ka = np.asarray(Ka, dtype=float)
    poles = np.linalg.eigvals(Aa - Ba @ Ka)
    stable = np.all(poles.real < 0) if dt is None else np.all(np.abs(poles) < 1.0)
    if not stable:
        raise DesignError(f"LQR with weights q={dict(q)} leaves closed-loop poles "
                          f"{_sorted(poles).tolist()} not asymptotically stable; weight the "
                          f"states with marginal modes (x, psi) or their integrals")
    return _finish(model, Ka[:, :n], method="lqr" if dt is None else "dlqr", dt=dt,
                   scaling=reference_scaling, tracked=tracked, requested=None,
                   integral_states=int_states, K_integral=Ka[:, n:], closed_loop_poles=poles)


# ---------------------------------------------------------------------------- given gains
def _gain_matrix(value: Any, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DesignError(f"{what} must be a (2, 6) matrix of numbers (rows left, right; "
                          f"columns {', '.join(STATE_NAMES)}); got {value!r}") from None
    if arr.shape != (N_INPUTS, N_STATES):
        raise DesignError(f"{what} must be a (2, 6) matrix (rows left, right; columns "
                          f"{', '.join(STATE_NAMES)}); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DesignError(f"{what} must be finite; got {arr.tolist()}")
    return arr


def design_from_gains(model: LinearModel, K: ArrayLike, *, N: ArrayLike | None = None,
                      reference_scaling: str = "eq21",
                      tracked: Sequence[str] = ("x", "psi")) -> StateFeedbackDesign:
    """A design from a given gain matrix (a published gain, firmware's constants).

    Nothing is designed: ``K`` (and ``N`` if given) are taken as they are and the closed-loop
    poles ``eig(A - B K)`` are computed on ``model``. A gain that does not stabilise the
    model is accepted (its poles say so).

    Parameters
    ----------
    model : LinearModel
        The linearisation the gain acts on (rad/s poles); its method sets the controller's
        form (:attr:`StateFeedbackDesign.form`): deviation from the operating point for a
        Jacobian or published model, absolute for a sector model.
    K : array_like, shape (2, 6)
        State gain, input unit per state unit, ``u = -K x + N r``; rows ``left``, ``right``,
        columns in :data:`twipkit.STATE_NAMES` order.
    N : array_like, shape (2, 6), optional
        Reference gain, same units and layout. Default: computed from ``K`` on ``model`` by
        :func:`reference_gain` with ``reference_scaling`` and ``tracked`` -- as the
        pole-placement and LQR designs do (default ``"eq21"``, Muhammad et al. 2013, eq. 21).
    reference_scaling, tracked
        How the default N is computed (:func:`reference_gain`); not used with ``N``.

    Raises
    ------
    DesignError
        A gain that is not a finite (2, 6) matrix, or a model that is not a standard
        LinearModel.
    """
    model = _check_model(model)
    K = _gain_matrix(K, "the gain K")
    if N is None:
        return _finish(model, K, method="given", dt=None, scaling=reference_scaling,
                       tracked=tracked, requested=None)
    N = _gain_matrix(N, "the reference gain N")
    return StateFeedbackDesign(
        K=K, N=N, closed_loop_poles=_sorted(np.linalg.eigvals(model.A - model.B @ K)),
        model=model, method="given", reference_scaling="given")


# ---------------------------------------------------------------------------- controller
class StateFeedbackController(BuiltinController):
    """Runs a :class:`StateFeedbackDesign` at a fixed rate (the law runs compiled in the
    engine: :class:`~twipkit.control.base.BuiltinController`).

    Control law, once per tick (``x`` the observation, ``r`` the reference, both (N, 6)):

    * sector design (``design.form == "absolute"``, Muhammad et al. 2013, eq. 13):
      ``u = -K x + N r``;
    * Jacobian / published design (``"deviation"``):
      ``u = u_op - K (x - x_op) + N (r - x_op)`` (equal to the above about upright rest);
    * with integral action: ``- K_i z`` is added, and ``z <- z + dt (x_i - r_i)`` after the
      command is computed (forward Euler, which is exactly the discrete design's augmented
      model).

    A static gain needs no discretisation, but sampling still changes the loop: the zero-order hold
    acts roughly as a delay of ``dt / 2``, so a continuous design keeps its poles only while ``|p|
    dt << 1`` for its fastest closed-loop pole ``p`` (Muhammad et al. (2013)'s -8 rad/s at 1 kHz
    gives 0.008; above ~0.1 expect visible degradation, above ~1 instability). A discrete design
    (``lqr(..., dt=...)``) is exact on the ZOH model and must run at its own ``dt``.

    Parameters
    ----------
    design : StateFeedbackDesign
        The gains.
    dt : float
        Sample period, s.
    """

    kind = "state-feedback"

    def __init__(self, design: StateFeedbackDesign, *, dt: float) -> None:
        super().__init__(dt=dt)
        if not isinstance(design, StateFeedbackDesign):
            raise ConfigError(f"StateFeedbackController needs a StateFeedbackDesign; got "
                              f"{type(design).__name__}")
        if design.dt is not None and not np.isclose(design.dt, self.dt, rtol=1e-9, atol=0):
            raise ConfigError(f"the design was discretised for dt = {design.dt} s and must run "
                              f"at that period; got dt = {self.dt} s")
        self.design = design
        self.kind = {"lqr": "lqr", "dlqr": "lqr", "given": "state-feedback"}.get(
            design.method, "pole-placement")
        if design.form == "absolute":
            self._x_op = np.zeros(N_STATES)
            self._u_op = np.zeros(N_INPUTS)
        else:
            self._x_op = design.model.state_vector()
            self._u_op = np.asarray(design.model.operating_input, dtype=float)
        self._int_index = [STATE_INDEX[s] for s in design.integral_states]
        self.reset(1)

    def describe(self) -> dict[str, Any]:
        """The design's JSON summary plus the controller's rate."""
        out = self.design.to_dict()
        out.update({"kind": self.kind, "dt": self.dt,
                    "max_pole_times_dt": float(np.max(np.abs(self.design.closed_loop_poles))
                                               * self.dt) if self.design.dt is None else None})
        return out
