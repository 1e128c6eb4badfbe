"""The one controller interface every twipkit controller implements.

A controller is a discrete-time system that runs at a fixed rate, as firmware would::

    ctrl.reset(batch=N)                       # clear internal state for N robots
    u = ctrl.step(t, observation, reference)  # once per tick, shapes below

* ``observation``: shape (N, 6), the state as the controller sees it, in
  :data:`twipkit.STATE_NAMES` order: the true state (ideal sensing) or an estimator's output.
* ``reference``: shape (N, 6), the desired state in the same order (entries a controller does
  not use are ignored; e.g. a PID balance loop reads ``phi``, its speed loop ``v``).
* returns: shape (N, 2), the command for (left, right) in the robot's input unit (N m for a
  torque-input robot, V for a motor robot), before actuator limits.

Continuous-time designs are discretised explicitly by each controller (its docstring says how).

The built-in controllers (:class:`BuiltinController`: state feedback, scheduling, the PID
family, Q-parameterised, playback) describe their law and the arrays it needs; the law itself
exists once, compiled, in :mod:`twipkit.sim.engine` (``simulate`` and the ``Stepper`` run
it). To step one on observations of one's own (another simulator, a plant of one's own), use
``twipkit.sim.engine.ControllerSteps(controller, batch=N).step(t, observation, reference)``:
the same compiled code. A controller of one's own subclasses :class:`Controller` and
implements ``step``; the engine calls it once per tick.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from twipkit.batch import row_product
from twipkit.errors import ConfigError, SimulationError
from twipkit.names import N_STATES

__all__ = ["BuiltinController", "Controller", "check_step_arrays", "row_product"]


class Controller(ABC):
    """Base class of discrete-time controllers.

    Attributes
    ----------
    dt : float
        Sample period, s. The controller is called once every ``dt``.
    kind : str
        Short name of the controller kind (``"pole-placement"``, ``"lqr"``, ...).
    batch : int
        Robots of the last :meth:`reset` (one by default); 0 before the first, when
        :func:`check_step_arrays` checks no number of robots.
    """

    kind: str = "controller"

    def __init__(self, *, dt: float) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigError(f"controller sample period dt must be a positive number of "
                              f"seconds; got {dt!r}")
        self.dt = float(dt)
        self.batch = 0

    def reset(self, batch: int = 1) -> None:
        """Clear internal state (integrators, filters, memory) for ``batch`` robots."""
        if batch < 1:
            raise ConfigError(f"batch must be a positive number of robots; got {batch}")
        self.batch = int(batch)

    @abstractmethod
    def step(self, t: float, observation: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """One controller tick at time ``t`` (s); returns the (N, 2) command."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready description of the design (gains, matrices, poles)."""
        return {"kind": self.kind, "dt": self.dt}


class BuiltinController(Controller):
    """Base class of the built-in controllers: a validated description of a law that the
    engine runs compiled (module docstring); it has no per-tick code of its own."""

    def step(self, t: float, observation: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Not here: the law runs compiled (module docstring).

        Raises
        ------
        SimulationError
            Always, naming ``twipkit.sim.engine.ControllerSteps``, which steps this
            controller's compiled law.
        """
        raise SimulationError(f"{type(self).__name__} describes a compiled law and has no "
                              f"step of its own: run it with twipkit.sim.engine.simulate or "
                              f"Stepper, or step it on observations of your own with "
                              f"twipkit.sim.engine.ControllerSteps(controller, batch=N)"
                              f".step(t, observation, reference)")


def check_step_arrays(observation: np.ndarray, reference: np.ndarray,
                      batch: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate and broadcast the arrays given to :meth:`Controller.step`.

    Returns both as float arrays of shape (batch, 6).
    """
    obs = np.asarray(observation, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if obs.ndim == 1:
        obs = obs[None, :]
    if ref.ndim == 1:
        ref = np.broadcast_to(ref, (obs.shape[0], ref.shape[0]))
    if obs.shape[-1] != N_STATES or ref.shape[-1] != N_STATES:
        raise ConfigError(f"observation and reference must have {N_STATES} entries per robot "
                          f"(states x, v, psi, psi_dot, phi, phi_dot); got {obs.shape} and "
                          f"{ref.shape}")
    if batch and obs.shape[0] != batch:
        raise ConfigError(f"controller was reset for {batch} robots but got an observation "
                          f"for {obs.shape[0]}")
    return obs, ref
