"""Seed 000's published values for the tests: re-exported from the one place they live,
:mod:`twipkit.studies.published` (the reports need them at run time too)."""

from twipkit.studies.published import (
    SEED000_A_TABLE as A_TABLE,
)
from twipkit.studies.published import (
    SEED000_B_TABLE as B_TABLE,
)
from twipkit.studies.published import (
    SEED000_MISPRINTED_B as MISPRINTED_B,
)

__all__ = ["A_TABLE", "B_TABLE", "MISPRINTED_B"]
