"""Former home of the compiled kernels; they live in :mod:`twipkit.sim.engine.compiled`.

Kept so that ``from twipkit.sim.compiled import RampReference, why_not`` goes on working.
"""

from __future__ import annotations

from twipkit.sim.engine.compiled import NUMBA_AVAILABLE, RampReference, run, why_not

__all__ = ["NUMBA_AVAILABLE", "RampReference", "run", "why_not"]
