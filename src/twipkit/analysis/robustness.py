"""Monte Carlo robustness sweeps: moved to :mod:`twipkit.analysis.sweeps` (one module per
concept); these names stay importable from here."""

from twipkit.analysis.sweeps import *  # noqa: F403
from twipkit.analysis.sweeps import __all__  # noqa: F401
from twipkit.analysis.sweeps.sampling import _sensors as _build_sensors  # noqa: F401
