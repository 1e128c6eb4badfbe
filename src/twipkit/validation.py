"""Checks for numbers given by users (files, options, arguments): one definition, one wording."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from twipkit.errors import ConfigError, TwipError

__all__ = ["check_number"]


def check_number(value: Any, what: str, *, positive: bool = False, non_negative: bool = False,
                 error: type[TwipError] = ConfigError) -> float:
    """``value`` as a float, or ``error`` saying what was expected and what was given.

    Parameters
    ----------
    what : str
        What the number is, with its unit ("torque limit (N m)").
    positive, non_negative : bool
        Require > 0 or >= 0.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise error(f"{what} must be a number; got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise error(f"{what} must be finite; got {value!r}")
    if positive and number <= 0:
        raise error(f"{what} must be positive; got {value!r}")
    if non_negative and number < 0:
        raise error(f"{what} must not be negative; got {value!r}")
    return number
