"""The engine's array layout, in one place.

Every array the engine's loop and laws share is laid out by the constants here:

* the integrated vector ``y`` of one robot, length :data:`N_Y`: the six states in
  ``STATE_NAMES`` order (indices :data:`X` .. :data:`PHI_DOT`), then the world position
  ``X``, ``Y`` (:data:`WORLD_X`, :data:`WORLD_Y`);
* status codes (:data:`OK`, :data:`FALLEN`, :data:`DIVERGED`), index into :data:`STATUS`;
* :data:`MAX_SUBSTEP`, the default RK4 substep bound.
"""

from __future__ import annotations

from twipkit.names import N_INPUTS, N_STATES, STATE_INDEX

__all__ = [
           "DIVERGED",
           "FALLEN",
           "MAX_SUBSTEP",
           "N_INPUTS",
           "N_STATES",
           "N_Y",
           "OK",
           "PHI",
           "PHI_DOT",
           "PSI",
           "PSI_DOT",
           "STATUS",
           "WORLD_X",
           "WORLD_Y",
           "V",
           "X",
]

X = STATE_INDEX["x"]
V = STATE_INDEX["v"]
PSI = STATE_INDEX["psi"]
PSI_DOT = STATE_INDEX["psi_dot"]
PHI = STATE_INDEX["phi"]
PHI_DOT = STATE_INDEX["phi_dot"]
WORLD_X = N_STATES           # X' = v cos psi
WORLD_Y = N_STATES + 1       # Y' = v sin psi
N_Y = N_STATES + 2           # the integrated vector: the six states, then X, Y

OK, FALLEN, DIVERGED = 0, 1, 2
STATUS: tuple[str, ...] = ("ok", "fallen", "diverged")
"""Status names by code (the same strings as :data:`twipkit.sim.result.STATUSES`)."""

MAX_SUBSTEP = 1e-3           # s: default RK4 substep bound (DESIGN.md: <= 1 ms)
