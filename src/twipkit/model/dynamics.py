"""Numeric TWIP dynamics, batch-first, evaluated by the generated code.

:class:`TwipModel` wraps a robot's parameters and the generated module of its input kind
(wheel torques, or motor voltages when the robot has motors). Every function takes a leading
batch shape: ``x.shape == (..., 6)``; the parameter vector may carry one row per robot, so a
batch can mix robots (Monte Carlo). :class:`LinearPlant` offers the same interface for a
published linear model (Lee, Kim and Kwak (KAIST)), ``dx/dt = A x + B u``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import numpy as np

from twipkit.errors import DesignError, ParameterError, SimulationError
from twipkit.model.generated import torque as _torque
from twipkit.model.generated import voltage as _voltage
from twipkit.model.linear import LinearModel
from twipkit.model.plant import OperatingPoint, RobotSource
from twipkit.names import N_DISTURBANCES, N_INPUTS, N_STATES, STATE_INDEX, STATE_NAMES
from twipkit.params import (
    PARAM_NAMES,
    RobotParams,
    is_linear_robot,
    params_from_dict,
    read_robot_file,
)

__all__ = ["LinearPlant", "TwipModel", "load_model", "parse_operating_point"]

_N_PARAMS = len(PARAM_NAMES)


def _module(params: RobotParams) -> ModuleType:
    return _voltage if params.motor is not None else _torque


def parse_operating_point(point: dict[str, float] | np.ndarray | None) -> np.ndarray:
    """A (6,) state vector from a dict of state names (others 0), an array, or None (zero)."""
    if point is None:
        return np.zeros(N_STATES)
    if isinstance(point, dict):
        x = np.zeros(N_STATES)
        for name, value in point.items():
            if name not in STATE_INDEX:
                raise ParameterError(f"unknown state {name!r} in operating point; expected "
                                     f"names from {', '.join(STATE_NAMES)}")
            x[STATE_INDEX[name]] = float(value)
    else:
        x = np.asarray(point, dtype=float).reshape(-1)
        if x.shape != (N_STATES,):
            raise ParameterError(f"an operating point has {N_STATES} states; got shape "
                                 f"{np.shape(point)}")
    if not np.all(np.isfinite(x)):
        raise ParameterError(f"operating point must be finite; got {x.tolist()}")
    return x


@dataclass(frozen=True)
class TwipModel:
    """The nonlinear model of one physical robot (see :mod:`twipkit.model.symbolic`).

    Attributes
    ----------
    params : RobotParams
        The robot.
    """

    params: RobotParams
    _gen: ModuleType = field(init=False, repr=False, compare=False)
    _p: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_gen", _module(self.params))
        object.__setattr__(self, "_p", np.asarray(self.params.vector(), dtype=float))

    # --------------------------------------------------------------- basic facts
    @property
    def name(self) -> str:
        """The robot's name."""
        return self.params.name

    @property
    def input_unit(self) -> str:
        """``"N m"`` or ``"V"``."""
        return self.params.input_unit

    @property
    def generated(self) -> ModuleType:
        """The generated module used (for compiled back ends)."""
        return self._gen

    def param_vector(self) -> np.ndarray:
        """Parameters in :data:`twipkit.params.PARAM_NAMES` order, shape (19,)."""
        return self._p.copy()

    def _params(self, p: np.ndarray | None) -> tuple:
        if p is None:
            return tuple(self._p)
        p = np.asarray(p, dtype=float)
        if p.shape[-1] != _N_PARAMS:
            raise SimulationError(f"parameter array needs {_N_PARAMS} entries per robot "
                                  f"(PARAM_NAMES); got shape {p.shape}")
        return tuple(np.moveaxis(p, -1, 0))

    # --------------------------------------------------------------- dynamics
    def state_derivative(self, x: np.ndarray, u: np.ndarray, d: np.ndarray | None = None,
                         p: np.ndarray | None = None) -> np.ndarray:
        """dx/dt of the nonlinear model.

        Parameters
        ----------
        x : array, shape (..., 6)
            State (x m, v m/s, psi rad, psi_dot rad/s, phi rad, phi_dot rad/s).
        u : array, shape (..., 2)
            Inputs (left, right): N m, or V with motors.
        d : array, shape (..., 3), optional
            Disturbance forces (f_body, f_left, f_right), N.
        p : array, shape (..., 19), optional
            Per-robot parameters; the model's own by default.

        Returns
        -------
        array, shape broadcast(...) + (6,)
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        d = np.zeros(N_DISTURBANCES) if d is None else np.asarray(d, dtype=float)
        _, v, psi, w, phi, pd = np.moveaxis(x, -1, 0)
        acc = self._gen.accelerations(psi, phi, v, w, pd, *np.moveaxis(u, -1, 0),
                                      *np.moveaxis(d, -1, 0), *self._params(p))
        shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1], d.shape[:-1])
        out = np.empty((*shape, N_STATES))
        out[..., 0] = v
        out[..., 1] = acc[0]
        out[..., 2] = w
        out[..., 3] = acc[1]
        out[..., 4] = pd
        out[..., 5] = acc[2]
        return out

    def mass_matrix(self, phi: float | np.ndarray) -> np.ndarray:
        """Mass matrix of the speeds (v, psi_dot, phi_dot), shape (..., 3, 3)."""
        phi = np.asarray(phi, dtype=float)
        entries = self._gen.mass_matrix(phi, *self._p)
        return np.stack(np.broadcast_arrays(*entries), axis=-1).reshape(*phi.shape, 3, 3)

    def energy(self, x: np.ndarray, X: float | np.ndarray = 0.0) -> np.ndarray:
        """Kinetic plus gravitational energy, J; ``X`` (m) matters only on a slope."""
        x = np.asarray(x, dtype=float)
        _, v, psi, w, phi, pd = np.moveaxis(x, -1, 0)
        (e,) = self._gen.energy(X, psi, phi, v, w, pd, *self._p)
        return np.asarray(e)

    def motor_current(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None
                      ) -> np.ndarray:
        """Armature currents (left, right), A, shape (..., 2); zeros without motors."""
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        _, v, _, w, _, pd = np.moveaxis(x, -1, 0)
        cur = self._gen.motor_current(v, w, pd, *np.moveaxis(u, -1, 0), *self._params(p))
        shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        return np.stack([np.broadcast_to(c, shape) for c in cur], axis=-1)

    def wheel_rates(self, x: np.ndarray) -> np.ndarray:
        """Wheel spin rates relative to the body (left, right), rad/s, shape (..., 2)."""
        x = np.asarray(x, dtype=float)
        R, L = self.params.wheel_radius, self.params.half_track
        v, w, pd = x[..., 1], x[..., 3], x[..., 5]
        return np.stack([(v - L * w) / R - pd, (v + L * w) / R - pd], axis=-1)

    # --------------------------------------------------------------- linear models
    def linearize(self, x_op: dict[str, float] | np.ndarray | None = None,
                  u_op: np.ndarray | None = None) -> LinearModel:
        """Exact Jacobian linearisation about any operating point, equilibrium or not.

        Parameters
        ----------
        x_op : dict or array (6,), optional
            Operating state (dict of state names, others 0); upright at rest by default.
        u_op : array (2,), optional
            Operating input (N m or V); zero by default.

        Returns
        -------
        LinearModel
            ``A``, ``B`` and the disturbance matrix ``E`` of
            ``d(dx)/dt = A dx + B du + E dd``.
        """
        x0 = parse_operating_point(x_op)
        u0 = np.zeros(N_INPUTS) if u_op is None else np.asarray(u_op, dtype=float).reshape(-1)
        if u0.shape != (N_INPUTS,) or not np.all(np.isfinite(u0)):
            raise ParameterError(f"operating input must be 2 finite numbers (left, right); "
                                 f"got {u_op!r}")
        _, v, psi, w, phi, pd = x0
        jac = np.asarray(self._gen.jacobian(psi, phi, v, w, pd, *u0, 0.0, 0.0, 0.0, *self._p),
                         dtype=float)
        d_state = jac[:15].reshape(3, 5)
        d_input = jac[15:21].reshape(3, 2)
        d_dist = jac[21:30].reshape(3, 3)
        A = np.zeros((N_STATES, N_STATES))
        A[0, 1] = A[2, 3] = A[4, 5] = 1.0
        # columns of d_state: psi, phi, v, psi_dot, phi_dot -> state indices 2, 4, 1, 3, 5
        for k, row in enumerate((1, 3, 5)):
            A[row, [2, 4, 1, 3, 5]] = d_state[k]
        B = np.zeros((N_STATES, N_INPUTS))
        B[[1, 3, 5]] = d_input
        E = np.zeros((N_STATES, N_DISTURBANCES))
        E[[1, 3, 5]] = d_dist
        return LinearModel(A=A, B=B, E=E, operating_point=dict(zip(STATE_NAMES, x0.tolist())),
                           operating_input=u0, method="jacobian", robot=self.name,
                           input_unit=self.input_unit,
                           source="exact Jacobian of the Kane's-method model")

    def sector_model(self, phi: float, phi_dot: float = 0.0, *, v: float = 0.0,
                     psi_dot: float = 0.0) -> LinearModel:
        """Muhammad et al. (2013)'s multiple-operating-point (sector) model ``dx/dt = A x + B u``.

        Each nonlinear term is a coefficient frozen at the premise point times one state
        (Muhammad et al. 2013, eq. 10-11; the rule is spelled out in
        :func:`twipkit.model.codegen.sector_columns`). Unlike a Jacobian it holds in absolute
        variables and passes through the origin.

        Parameters
        ----------
        phi, phi_dot : float
            Premise tilt (rad) and tilt rate (rad/s).
        v, psi_dot : float
            Operating speed (m/s) and yaw rate (rad/s) for the speed-product terms; 0 as in
            the paper.
        """
        if self.params.slope != 0.0:
            raise ParameterError(f"a sector model needs level ground; robot {self.name!r} has "
                                 f"slope {self.params.slope} rad")
        op = parse_operating_point({"phi": phi, "phi_dot": phi_dot, "v": v,
                                    "psi_dot": psi_dot})
        fn = self._gen.sector if phi != 0.0 else self._gen.sector_at_zero
        vals = np.asarray(fn(float(phi), float(v), float(psi_dot), float(phi_dot), *self._p),
                          dtype=float)
        forcing_cols = vals[:18].reshape(3, 6)
        input_cols = vals[18:24].reshape(3, 2)
        M = self.mass_matrix(phi)
        A = np.zeros((N_STATES, N_STATES))
        A[0, 1] = A[2, 3] = A[4, 5] = 1.0
        A[[1, 3, 5]] = np.linalg.solve(M, forcing_cols)
        B = np.zeros((N_STATES, N_INPUTS))
        B[[1, 3, 5]] = np.linalg.solve(M, input_cols)
        return LinearModel(A=A, B=B, E=None, operating_point=dict(zip(STATE_NAMES, op.tolist())),
                           operating_input=np.zeros(N_INPUTS), method="sector", robot=self.name,
                           input_unit=self.input_unit,
                           source="Muhammad et al. 2013, eq. 10-11 sector form of the "
                                  "Kane's-method model")


@dataclass(frozen=True)
class LinearPlant:
    """A published linear model used as a plant: ``dx/dt = A x + B u + E d``."""

    linear: LinearModel

    @property
    def name(self) -> str:
        """The robot's name."""
        return self.linear.robot

    @property
    def params(self) -> None:
        """No physical parameters."""
        return None

    @property
    def input_unit(self) -> str:
        """Unit of the inputs."""
        return self.linear.input_unit

    def param_vector(self) -> np.ndarray:
        """Empty: a linear plant has no physical parameter vector."""
        return np.zeros(0)

    def state_derivative(self, x: np.ndarray, u: np.ndarray, d: np.ndarray | None = None,
                         p: np.ndarray | None = None) -> np.ndarray:
        """``A x + B u`` (+ ``E d`` when the model has E), batch-first."""
        out = np.asarray(x, dtype=float) @ self.linear.A.T + np.asarray(u, dtype=float
                                                                         ) @ self.linear.B.T
        if d is not None and self.linear.E is not None:
            out = out + np.asarray(d, dtype=float) @ self.linear.E.T
        return out

    def motor_current(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None
                      ) -> np.ndarray:
        """Zeros: no motor model."""
        return np.zeros((*np.broadcast_shapes(np.shape(x)[:-1], np.shape(u)[:-1]), N_INPUTS))

    def linearize(self, x_op: OperatingPoint = None,
                  u_op: np.ndarray | Sequence[float] | None = None) -> LinearModel:
        """The published model; only its own (upright, at rest) operating point exists."""
        x0 = parse_operating_point(x_op)
        if np.any(x0 != 0) or (u_op is not None and np.any(np.asarray(u_op) != 0)):
            raise DesignError(f"robot {self.name!r} is a published linear model, valid only "
                              "about upright at rest; it cannot be linearised elsewhere")
        return self.linear

    def sector_model(self, phi: float, phi_dot: float = 0.0, **_: float) -> LinearModel:
        """Not available for a published linear model (no nonlinear equations)."""
        raise DesignError(f"robot {self.name!r} is a published linear model; sector models "
                          "need the nonlinear equations of a physical robot")


def load_robot(robot: str | Path | RobotParams) -> RobotParams | LinearModel:
    """Load a robot: its :class:`~twipkit.params.RobotParams`, or, for a published linear
    model (a paper's A and B), a :class:`~twipkit.model.linear.LinearModel`.

    Parameters
    ----------
    robot : str or Path or RobotParams
        A preset name (``twip robots``), a path to a robot TOML file, or parameters.

    Raises
    ------
    ParameterError
        An unknown preset, a missing or invalid file (the message names the file and key).

    Examples
    --------
    >>> from twipkit import load_robot
    >>> load_robot("muhammad2013").body_mass, type(load_robot("lee_kaist")).__name__
    (15.0, 'LinearModel')
    """
    if isinstance(robot, RobotParams):
        return robot
    data, where = read_robot_file(robot)
    if is_linear_robot(data):
        return linear_model_from_dict(data, where)
    return params_from_dict(data, where)


def linear_model_from_dict(data: dict, where: str = "<dict>") -> LinearModel:
    """A published linear model from a parsed robot file with [linear_model], validated
    against the robot file's schema (:class:`twipkit.config.robot.LinearRobotFile`)."""
    from twipkit.config.messages import validate
    from twipkit.config.robot import LinearRobotFile

    doc = validate(LinearRobotFile, data, where, ParameterError)
    lin = doc.linear_model
    return LinearModel(A=np.array(lin.A, dtype=float), B=np.array(lin.B, dtype=float), E=None,
                       operating_point={}, operating_input=np.zeros(2), method="published",
                       robot=doc.robot.name, input_unit=lin.input_unit,
                       source=doc.robot.source)


def load_model(robot: RobotSource) -> TwipModel | LinearPlant:
    """A model from a preset name, a TOML path, :class:`RobotParams` or a ``LinearModel``.

    A robot with physical parameters gives a :class:`TwipModel` (nonlinear); a published
    linear model (a preset or a ``LinearModel``) a :class:`LinearPlant`. Both are a
    :class:`~twipkit.model.plant.Plant`; a model passed in is returned as it is.

    Examples
    --------
    >>> from twipkit import load_model
    >>> model = load_model("muhammad2013")
    >>> model.name, model.input_unit, model.linearize({"phi": 0.1}).A.shape
    ('muhammad2013', 'N m', (6, 6))
    >>> type(load_model("lee_kaist")).__name__
    'LinearPlant'
    """
    if isinstance(robot, (TwipModel, LinearPlant)):
        return robot
    if isinstance(robot, LinearModel):
        return LinearPlant(robot)
    loaded = load_robot(robot)
    if isinstance(loaded, LinearModel):
        return LinearPlant(loaded)
    return TwipModel(loaded)
