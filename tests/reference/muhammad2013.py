"""Muhammad et al. (2013)'s published values for the tests: re-exported from the one place they
live, :mod:`twipkit.studies.published` (the reports need them at run time too)."""

from twipkit.studies.published.muhammad2013 import A_TABLE, B_TABLE, MISPRINTED_B

__all__ = ["A_TABLE", "B_TABLE", "MISPRINTED_B"]
