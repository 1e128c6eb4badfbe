"""Published claims against our numbers, with a verdict for each.

A :class:`Claim` is one row of a study's table: what the paper says, what twipkit computes,
and a verdict -- ``reproduced`` (within the stated tolerance), ``differs by X`` (a number
outside it), or ``not reproduced`` (a qualitative claim that does not hold, or a number we
cannot obtain, e.g. a settling time of a response that never settles).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from twipkit.errors import ConfigError

__all__ = ["NOT_REPRODUCED", "REPRODUCED", "Claim", "compare_bool", "compare_number", "tally"]

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"


@dataclass(frozen=True)
class Claim:
    """One published claim beside our value.

    Attributes
    ----------
    claim : str
        What is claimed ("tilt settling time, scheduled controller, tracking").
    paper, ours : float or str or bool or None
        The published value and ours (None: we have no value, e.g. never settled).
    unit : str
        Unit of both values ("s", "%", "" ...).
    verdict : str
        ``reproduced``, ``differs by ...`` or ``not reproduced``.
    reason : str
        One line: the tolerance used, or why it differs.
    source : str
        Where the paper states it (seed file, table, figure or section).
    section : str
        Heading the claim is listed under in the report.
    """

    claim: str
    paper: Any
    ours: Any
    unit: str
    verdict: str
    reason: str
    source: str = ""
    section: str = ""

    @property
    def reproduced(self) -> bool:
        """Whether the verdict is ``reproduced``."""
        return self.verdict == REPRODUCED

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready row."""
        return asdict(self)


def _is_missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def compare_number(claim: str, paper: float, ours: float | None, *, unit: str = "",
                   rel_tol: float | None = None, abs_tol: float | None = None,
                   reason: str = "", source: str = "", section: str = "") -> Claim:
    """Compare a published number with ours under an explicit tolerance.

    ``reproduced`` if ``|ours - paper| <= max(rel_tol |paper|, abs_tol)``; ``differs by``
    the relative (or, for a zero paper value, absolute) difference otherwise;
    ``not reproduced`` if we have no finite value.

    Parameters
    ----------
    rel_tol, abs_tol : float
        At least one is required: a tolerance must be stated, never implied.
    """
    if rel_tol is None and abs_tol is None:
        raise ConfigError(f"claim {claim!r}: a tolerance (rel_tol or abs_tol) must be given")
    if _is_missing(paper):
        raise ConfigError(f"claim {claim!r}: the paper value must be a finite number")
    tol = max((rel_tol or 0.0) * abs(paper), abs_tol or 0.0)
    tol_text = (f"rel {rel_tol:g}" if rel_tol is not None else "") + (
        (", " if rel_tol is not None and abs_tol is not None else "")
        + (f"abs {abs_tol:g}{(' ' + unit) if unit else ''}" if abs_tol is not None else ""))
    if _is_missing(ours):
        return Claim(claim, paper, None, unit, NOT_REPRODUCED,
                     reason or "no value: the response does not reach it", source, section)
    diff = ours - paper
    if abs(diff) <= tol:
        return Claim(claim, paper, ours, unit, REPRODUCED,
                     reason or f"within tolerance ({tol_text})", source, section)
    if paper != 0:
        verdict = f"differs by {diff / abs(paper):+.1%}"
    else:
        verdict = f"differs by {diff:+.3g}{(' ' + unit) if unit else ''}"
    return Claim(claim, paper, ours, unit, verdict,
                 reason or f"outside tolerance ({tol_text})", source, section)


def compare_bool(claim: str, paper: bool, ours: bool | None, *, reason: str = "",
                 source: str = "", section: str = "") -> Claim:
    """Compare a yes/no claim ("the conventional controller falls") with what we observe."""
    if ours is None:
        return Claim(claim, paper, None, "", NOT_REPRODUCED, reason or "not measured", source,
                     section)
    verdict = REPRODUCED if bool(ours) == bool(paper) else NOT_REPRODUCED
    return Claim(claim, bool(paper), bool(ours), "", verdict, reason, source, section)


def tally(claims: list[Claim]) -> str:
    """Counts of verdicts, e.g. ``'2 differs, 1 not reproduced, 5 reproduced'``."""
    counts: dict[str, int] = {}
    for c in claims:
        key = "differs" if c.verdict.startswith("differs") else c.verdict
        counts[key] = counts.get(key, 0) + 1
    return ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
