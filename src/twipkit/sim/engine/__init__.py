"""The simulation engine: one tick loop, its plant and its laws.

* :mod:`~twipkit.sim.engine.layout` -- array layout constants (state indices, status codes);
* :mod:`~twipkit.sim.engine.plant` -- the right-hand side and the RK4 step;
* :mod:`~twipkit.sim.engine.loop` -- the tick loop (:func:`simulate`,
  :func:`simulate_reference`, :class:`Stepper`);
* :mod:`~twipkit.sim.engine.offline` -- the compiled laws on inputs of one's own: an
  estimator on given readings (:func:`estimate_offline`, or a tick at a time:
  :class:`EstimatorSteps`), a controller stepped on given observations
  (:class:`ControllerSteps`), an actuator's law (:class:`ActuatorSteps`), sensors sampled at
  given times and states (:class:`SensorSteps`);
* :mod:`~twipkit.sim.engine.compiled` -- the compiled kernels (numba).

``from twipkit.sim.engine import simulate, Stepper, CommandPlayback, estimate_offline``.
"""

from __future__ import annotations

# first: the cache stamp over all the engine's sources, before any engine function exists
from twipkit.sim.engine import freshness  # noqa: F401  isort: skip
from twipkit.control.playback import CommandPlayback
from twipkit.sim.engine.compiled import RampReference
from twipkit.sim.engine.layout import MAX_SUBSTEP
from twipkit.sim.engine.loop import Stepper, simulate, simulate_reference
from twipkit.sim.engine.offline import (
    ActuatorSteps,
    ControllerSteps,
    EstimatorSteps,
    SensorSteps,
    estimate_offline,
)
from twipkit.sim.engine.plant import default_substeps, plant_rhs, rk4_step

__all__ = ["MAX_SUBSTEP", "ActuatorSteps", "CommandPlayback", "ControllerSteps", "EstimatorSteps",
           "RampReference", "SensorSteps", "Stepper", "default_substeps",
           "estimate_offline", "plant_rhs", "rk4_step", "simulate", "simulate_reference"]
