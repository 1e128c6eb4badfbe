"""Reference laws: references that depend on the robots' state, evaluated every tick.

A plain reference (an array, or a callable of ``t``) is fixed before the run. A
:class:`ReferenceLaw` -- a path follower such as :class:`~twipkit.sim.course.CourseFollower`
-- is a per-tick law like a controller: the engine calls it at each tick, before the
controller, with the true state and position of every robot (the navigation layer sees an
ideal pose), and hands its output to the controller as the reference.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

__all__ = ["ReferenceLaw"]


class ReferenceLaw(ABC):
    """A reference computed each tick from the robots' state (module docstring)."""

    @abstractmethod
    def reset(self, batch: int) -> None:
        """Start a run of ``batch`` robots (clear any progress)."""

    @abstractmethod
    def __call__(self, t: float, x: np.ndarray, XY: np.ndarray) -> np.ndarray:
        """The reference (N, 6) at tick time ``t`` (s) for states ``x`` (N, 6) and positions
        ``XY`` (N, 2, m)."""
