"""Former home of the compiled kernels; they live in :mod:`twipkit.sim.engine`.

Kept so that ``from twipkit.sim.compiled import RampReference, why_not`` goes on working:
``why_not`` is :func:`twipkit.sim.engine.codes.why_not` (whether the compiled engine runs a
configuration, None, or why not).
"""

from __future__ import annotations

from twipkit.sim.engine.codes import why_not
from twipkit.sim.engine.compiled import NUMBA_AVAILABLE, RampReference

__all__ = ["NUMBA_AVAILABLE", "RampReference", "why_not"]
