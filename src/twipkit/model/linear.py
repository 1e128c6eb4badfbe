"""Linear models: the result of linearising a TWIP about an operating point, or a published one."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.errors import DesignError
from twipkit.names import DISTURBANCE_NAMES, INPUT_NAMES, STATE_INDEX, STATE_NAMES

if TYPE_CHECKING:
    import control

__all__ = ["LinearModel", "RankReport", "discretize_zoh", "observability_report"]


def discretize_zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of ``dx/dt = A x + B u`` for the sample period ``dt``.

    ``A_d = e^(A dt)`` and ``B_d = (int_0^dt e^(A s) ds) B``, both from one matrix exponential
    of the block matrix ``[[A, B], [0, 0]] dt`` (Van Loan), which is exact for an input held
    constant over each period and needs no inverse of A (the TWIP's A is singular).

    Parameters
    ----------
    A : array, shape (n, n)
        State matrix, 1/s.
    B : array, shape (n, m)
        Input matrix (any input unit per second).
    dt : float
        Sample period, s.

    Returns
    -------
    (A_d, B_d) : tuple of numpy.ndarray, shapes (n, n) and (n, m)

    Examples
    --------
    A double integrator (position, velocity) driven by a held acceleration:

    >>> import numpy as np
    >>> Ad, Bd = discretize_zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), 0.1)
    >>> Ad.round(6).tolist(), Bd.round(6).ravel().tolist()
    ([[1.0, 0.1], [0.0, 1.0]], [0.005, 0.1])
    """
    from scipy.linalg import expm

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class RankReport:
    """Rank of a controllability or observability matrix, with a conditioning figure.

    Attributes
    ----------
    rank : int
        Numerical rank (singular values above ``tolerance``).
    full : bool
        ``rank == n_states``.
    singular_values : numpy.ndarray
        Singular values of the (column-scaled) test matrix, largest first.
    condition : float
        Ratio of the largest to the smallest singular value (``inf`` if rank deficient); a
        large figure warns that the property holds only on paper.
    tolerance : float
        Threshold used for the rank.
    """

    rank: int
    full: bool
    singular_values: np.ndarray
    condition: float
    tolerance: float


@dataclass(frozen=True)
class LinearModel:
    """Continuous-time linear model ``dx/dt = A dx + B du + E dd`` about an operating point.

    ``dx = x - x_op``, ``du = u - u_op``; for a sector ("multiple operating point") model,
    ``dx/dt = A x + B u`` holds in the absolute variables instead (Muhammad et al. 2013, eq. 10-11).

    Attributes
    ----------
    A : numpy.ndarray, shape (6, 6)
        State matrix, 1/s (rows and columns in :data:`twipkit.STATE_NAMES` order).
    B : numpy.ndarray, shape (6, 2)
        Input matrix, per ``input_unit`` (columns ``left``, ``right``).
    E : numpy.ndarray, shape (6, 3) or None
        Disturbance input matrix, per newton (columns ``f_body``, ``f_left``, ``f_right``);
        None for a published model that does not give it.
    operating_point : dict[str, float]
        The state about which the model holds, SI units.
    operating_input : numpy.ndarray, shape (2,)
        The input at the operating point.
    method : str
        ``"jacobian"``, ``"sector"`` or ``"published"``.
    robot : str
        Name of the robot it describes.
    input_unit : str
        ``"N m"`` (wheel torques) or ``"V"`` (motor voltages).
    source : str
        Where the numbers come from (a derivation, or a paper's table).
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray | None
    operating_point: dict[str, float]
    operating_input: np.ndarray
    method: str
    robot: str
    input_unit: str = "N m"
    source: str = ""
    states: tuple[str, ...] = field(default=STATE_NAMES)
    inputs: tuple[str, ...] = field(default=INPUT_NAMES)
    disturbances: tuple[str, ...] = field(default=DISTURBANCE_NAMES)

    def __post_init__(self) -> None:
        # "+ 0.0" turns -0.0 into 0.0, so printed matrices show no negative zeros
        A = np.asarray(self.A, dtype=float) + 0.0
        B = np.asarray(self.B, dtype=float) + 0.0
        n, m = len(self.states), len(self.inputs)
        if A.shape != (n, n) or B.shape != (n, m):
            raise DesignError(
                f"a linear model needs A of shape ({n}, {n}) and B of shape ({n}, {m}); "
                f"got A {A.shape} and B {B.shape}"
            )
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise DesignError("a linear model's A and B must be finite; got NaN or inf entries")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        if self.E is not None:
            object.__setattr__(self, "E", np.asarray(self.E, dtype=float))
        object.__setattr__(self, "operating_input", np.asarray(self.operating_input, dtype=float))

    # ------------------------------------------------------------------ structure
    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.states)

    def state_vector(self) -> np.ndarray:
        """The operating point as a state vector, shape (6,)."""
        x = np.zeros(self.n_states)
        for name, value in self.operating_point.items():
            x[STATE_INDEX[name]] = value
        return x

    def eigenvalues(self) -> np.ndarray:
        """Open-loop eigenvalues of ``A`` (complex, sorted by real part)."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.imag, ev.real))]

    def controllability(self, *, tolerance: float | None = None) -> RankReport:
        """Rank of ``[B, AB, ..., A^(n-1) B]`` with its conditioning.

        Parameters
        ----------
        tolerance : float, optional
            Singular values strictly above it count towards the rank. Default:
            ``max(rows, columns) * eps * sigma_max * 1000`` of the column-scaled matrix
            (numpy's ``matrix_rank`` default, loosened 1000 times: the entries come from
            measured parameters through several products, not from exact data).
        """
        blocks = [self.B]
        for _ in range(self.n_states - 1):
            blocks.append(self.A @ blocks[-1])
        return _rank_report(np.hstack(blocks), self.n_states, tolerance)

    def observability(
        self, outputs: tuple[str, ...] | list[str], *, tolerance: float | None = None
    ) -> RankReport:
        """Rank of ``[C; CA; ...; C A^(n-1)]`` for measuring the named states.

        Parameters
        ----------
        outputs : sequence of str
            State names that are measured, e.g. ``("x", "psi", "phi")``.
        tolerance : float, optional
            As in :meth:`controllability`.
        """
        return observability_report(self.A, self.output_matrix(outputs), tolerance=tolerance)

    def output_matrix(self, outputs: tuple[str, ...] | list[str]) -> np.ndarray:
        """Selection matrix C (len(outputs) x 6) that measures the named states."""
        unknown = [name for name in outputs if name not in STATE_INDEX]
        if unknown or not outputs:
            raise DesignError(
                f"outputs must be a non-empty list of state names {list(STATE_NAMES)}; "
                f"got {list(outputs)}"
            )
        C = np.zeros((len(outputs), self.n_states))
        for row, name in enumerate(outputs):
            C[row, STATE_INDEX[name]] = 1.0
        return C

    def to_control(self, outputs: tuple[str, ...] | list[str] | None = None
                   ) -> control.StateSpace:
        """A python-control ``StateSpace`` with named states, inputs and outputs.

        Parameters
        ----------
        outputs : sequence of str, optional
            Measured states; all six by default.
        """
        import control

        outputs = tuple(outputs) if outputs is not None else self.states
        C = self.output_matrix(outputs)
        D = np.zeros((len(outputs), len(self.inputs)))
        return control.ss(
            self.A,
            self.B,
            C,
            D,
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(outputs),
            name=f"{self.robot}_{self.method}",
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (the ``twip linearize --format json`` contract)."""
        ev = self.eigenvalues()
        return {
            "robot": self.robot,
            "method": self.method,
            "operating_point": {name: float(self.operating_point.get(name, 0.0))
                                for name in self.states},
            "states": list(self.states),
            "inputs": list(self.inputs),
            "input_unit": self.input_unit,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
            "controllable": bool(self.controllability().full),
        }


def observability_report(A: np.ndarray, C: np.ndarray, *, tolerance: float | None = None
                         ) -> RankReport:
    """Rank of ``[C; CA; ...; C A^(n-1)]`` for any output matrix, continuous or discrete.

    :meth:`LinearModel.observability` runs it on ``(A, selection matrix)``; an observer
    runs it on its own sampled pair ``(Ad, C)``, whose rows may mix states.

    Parameters
    ----------
    A : numpy.ndarray (n, n)
        State matrix (continuous ``A`` or discrete ``Ad``).
    C : numpy.ndarray (p, n)
        Output matrix.
    tolerance : float, optional
        As in :meth:`LinearModel.controllability`.
    """
    blocks = [C]
    for _ in range(A.shape[0] - 1):
        blocks.append(blocks[-1] @ A)
    return _rank_report(np.vstack(blocks).T, A.shape[0], tolerance)


def _rank_report(matrix: np.ndarray, n: int, tolerance: float | None) -> RankReport:
    # Scale columns to unit norm first: states and inputs have different units, and an
    # unscaled SVD would call a model uncontrollable just because metres meet radians.
    norms = np.linalg.norm(matrix, axis=0)
    scaled = matrix[:, norms > 0] / norms[norms > 0]
    if scaled.size == 0:
        sv = np.zeros(n)
    else:
        sv = np.linalg.svd(scaled, compute_uv=False)
    sv = np.concatenate([sv, np.zeros(max(0, n - sv.size))])[:n]
    tol = tolerance if tolerance is not None else max(matrix.shape) * np.finfo(float).eps * (
        sv[0] if sv.size and sv[0] > 0 else 1.0) * 1e3
    rank = int(np.sum(sv > tol))
    condition = float(sv[0] / sv[n - 1]) if rank == n else float("inf")
    return RankReport(rank=rank, full=rank == n, singular_values=sv, condition=condition,
                      tolerance=float(tol))
