"""Checks for numbers given by users (files, options, arguments): one definition, one wording."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from twipkit.errors import ConfigError, TwipError

__all__ = ["check_number"]


def check_number(value: Any, what: str, *, positive: bool = False, non_negative: bool = False,
                 integer: bool = False, error: type[TwipError] = ConfigError,
                 where: str | None = None) -> Any:
    """``value`` as a float (an int with ``integer``), or ``error`` saying what was expected
    and what was given.

    The one number check of the Python API (files are checked by their schemas,
    :mod:`twipkit.config.fields`, with the same rules: never a boolean, always finite).

    Parameters
    ----------
    what : str
        What the number is, with its unit ("torque limit (N m)").
    positive, non_negative : bool
        Require > 0 or >= 0.
    integer : bool
        Require a whole number (an int, or a float with no fractional part).
    error : type
        The :class:`~twipkit.errors.TwipError` subclass raised.
    where : str, optional
        What the message starts with (a file: ``"run.toml: gyro lsb must be ..."``).
    """
    head = f"{where}: " if where else ""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise error(f"{head}{what} must be a number; got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise error(f"{head}{what} must be finite; got {value!r}")
    if integer and number != int(number):
        raise error(f"{head}{what} must be a whole number; got {value!r}")
    if positive and number <= 0:
        raise error(f"{head}{what} must be positive; got {value!r}")
    if non_negative and number < 0:
        raise error(f"{head}{what} must not be negative; got {value!r}")
    return int(number) if integer else number
