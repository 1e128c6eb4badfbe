"""What the rest of twipkit needs from a robot model: the :class:`Plant` protocol.

The engine integrates ``state_derivative``; the designs linearise (``linearize``,
``sector_model``); sensors, actuators and sweeps read the name, the input unit and the
physical parameters (``params``, ``param_vector``). Two classes implement it:
:class:`~twipkit.model.dynamics.TwipModel` (the nonlinear model of a robot with physical
parameters) and :class:`~twipkit.model.dynamics.LinearPlant` (a published linear model, no
parameters). Public functions that take "a model" are typed with :class:`Plant`.

>>> from twipkit.model import Plant, load_model
>>> isinstance(load_model("muhammad2013"), Plant), isinstance(load_model("lee_kaist"), Plant)
(True, True)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, Union, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from twipkit.model.linear import LinearModel
    from twipkit.params import RobotParams

__all__ = ["OperatingPoint", "Plant", "RobotSource"]

#: A state by name (``{"phi": 0.1}``, others 0), as a (6,) array, or None (upright at rest).
OperatingPoint = Mapping[str, float] | np.ndarray | Sequence[float] | None
#: What :func:`twipkit.load_model` accepts: a preset name, a robot TOML path, parameters,
#: a published linear model, or a model (returned as it is).
RobotSource = Union[str, Path, "RobotParams", "LinearModel", "Plant"]


@runtime_checkable
class Plant(Protocol):
    """A robot model the engine can simulate and the designs can linearise.

    All arrays are batch-first: ``x`` has shape ``(..., 6)`` (the state, SI units, in
    :data:`twipkit.names.STATE_NAMES` order), ``u`` ``(..., 2)`` (left, right; N m or V, see
    :attr:`input_unit`), ``d`` ``(..., 3)`` (f_body, f_left, f_right, N) and ``p`` the
    parameter vector, one row per robot or shared.
    """

    @property
    def name(self) -> str:
        """The robot's name."""
        ...

    @property
    def params(self) -> RobotParams | None:
        """The physical parameters, or None for a published linear model."""
        ...

    @property
    def input_unit(self) -> str:
        """``"N m"`` (wheel torques) or ``"V"`` (motor voltages)."""
        ...

    def param_vector(self) -> np.ndarray:
        """Parameters in :data:`twipkit.params.PARAM_NAMES` order (empty without any)."""
        ...

    def state_derivative(self, x: np.ndarray, u: np.ndarray, d: np.ndarray | None = None,
                         p: np.ndarray | None = None) -> np.ndarray:
        """``dx/dt``, shape ``(..., 6)``."""
        ...

    def motor_current(self, x: np.ndarray, u: np.ndarray,
                      p: np.ndarray | None = None) -> np.ndarray:
        """Armature currents (left, right), A; zeros without a motor model."""
        ...

    def linearize(self, x_op: OperatingPoint = None,
                  u_op: np.ndarray | Sequence[float] | None = None) -> LinearModel:
        """The linear model about an operating point."""
        ...

    def sector_model(self, phi: float, phi_dot: float = 0.0) -> LinearModel:
        """Muhammad et al. (2013)'s multiple-operating-point (sector) model at a point."""
        ...
