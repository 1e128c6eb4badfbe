"""Open-loop playback of a recorded command table (replay of a robot log, identification).

:class:`CommandPlayback` is a controller whose output at tick k is row k of a table given
in advance, whatever the observation: the commands a real robot was sent, replayed through
the simulated actuator and plant.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from twipkit.control.base import BuiltinController
from twipkit.errors import ConfigError
from twipkit.names import N_INPUTS

__all__ = ["CommandPlayback"]


class CommandPlayback(BuiltinController):
    """Replay a command table, one row per tick (open loop).

    Parameters
    ----------
    commands : array_like (ticks, 2) or (N, ticks, 2)
        The request at each tick, robot input unit (N m, or V for a motor robot): one table
        shared by every robot, or one per robot. Row k is the command at ``t = k dt``.
    dt : float
        Tick period, s.

    Notes
    -----
    The law runs compiled in the engine (:func:`twipkit.sim.engine.laws.playback`; step it
    on its own with :class:`twipkit.sim.engine.ControllerSteps`, whose tick index is
    ``round(t / dt)``). Past the end of the table the last row is held (a zero-order hold on
    the recording).
    """

    kind = "playback"

    def __init__(self, commands: Any, *, dt: float) -> None:
        super().__init__(dt=dt)
        table = np.asarray(commands, dtype=float)
        if table.ndim == 2:
            table = table[None]
        if table.ndim != 3 or table.shape[2] != N_INPUTS or table.shape[1] < 1:
            raise ConfigError(f"playback commands must have shape (ticks, 2) or (N, ticks, 2) "
                              f"(left, right at each tick); got {np.shape(commands)}")
        if not np.all(np.isfinite(table)):
            raise ConfigError("playback commands must be finite")
        self.table = np.ascontiguousarray(table)

    @property
    def ticks(self) -> int:
        """Number of rows in the table."""
        return int(self.table.shape[1])

    def reset(self, batch: int = 1) -> None:
        """Check the table fits ``batch`` robots (one table or one per robot)."""
        super().reset(batch)
        if self.table.shape[0] not in (1, self.batch):
            raise ConfigError(f"playback has {self.table.shape[0]} per-robot tables but the "
                              f"batch has {self.batch} robots; give one table or one per "
                              "robot")

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (the table's size, not its values)."""
        return {"kind": self.kind, "dt": self.dt, "ticks": self.ticks,
                "per_robot": self.table.shape[0] > 1}
