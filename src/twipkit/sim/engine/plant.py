"""The plant part of the engine: the right-hand side and the RK4 step over plain arrays.

:func:`plant_rhs` evaluates the model's generated state derivative (or a published linear
plant's ``A x + B u + E d``) for a batch and appends ``X' = v cos psi``, ``Y' = v sin psi``;
:func:`rk4_step` is one classical fourth-order Runge-Kutta step with the inputs held. The
compiled loop (:mod:`twipkit.sim.engine.compiled`) runs the same generated equations.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from twipkit.model.plant import Plant
from twipkit.sim.engine.layout import MAX_SUBSTEP, N_STATES, PSI, V

__all__ = ["default_substeps", "plant_rhs", "rk4_step"]


def default_substeps(dt: float) -> int:
    """RK4 substeps per tick so that the substep is at most 1 ms."""
    return max(1, math.ceil(dt / MAX_SUBSTEP - 1e-9))


def plant_rhs(model: Plant, y: np.ndarray, u: np.ndarray, d: np.ndarray | None,
              params: np.ndarray | None) -> np.ndarray:
    """Time derivative of the integrated vector ``y = (x, v, psi, psi_dot, phi, phi_dot, X,
    Y)``, shape (N, 8), for the input ``u`` (N, 2) and disturbance ``d`` (N, 3) or None,
    both held. The plant is time-invariant given its inputs, so there is no ``t``."""
    x = y[:, :N_STATES]
    out = np.empty_like(y)
    out[:, :N_STATES] = model.state_derivative(x, u, d, params)
    v, psi = x[:, V], x[:, PSI]
    out[:, N_STATES] = v * np.cos(psi)
    out[:, N_STATES + 1] = v * np.sin(psi)
    return out


def rk4_step(f: Callable[[np.ndarray], np.ndarray], y: np.ndarray, h: float) -> np.ndarray:
    """One classical fourth-order Runge-Kutta step of ``y' = f(y)`` (inputs held)."""
    k1 = f(y)
    k2 = f(y + (0.5 * h) * k1)
    k3 = f(y + (0.5 * h) * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
