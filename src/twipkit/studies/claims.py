"""Published claims against our numbers, with a verdict for each.

A :class:`Claim` is one statement of the paper: what the paper says, what twipkit computes,
and one of four verdicts, always with a reason:

``reproduced``
    within the stated tolerance, or the yes/no statement holds;
``differs``
    a number outside the tolerance (``difference`` says by how much: ``+3.2 %`` or, past
    1000 %, a ratio such as ``1.3e6x``);
``not reproduced``
    a qualitative statement that does not hold, or a number we cannot obtain (a settling time
    of a response that never settles);
``not applicable``
    the comparison cannot be made or would say nothing: the loop it rests on diverged, fell
    or left the model's range of validity, or the statement is true of every controller
    tried.

What counts as one claim is what a reader would count: a printed matrix is one claim
(:func:`matrix_claim`, its worst entry shown, every entry kept in ``entries``); entries
equal by construction (printed zeros that are structurally zero, entries of one matrix that
equal another's by the paper's own equations) are kept for inspection but not counted again.
Statements that are true by construction ("the clipped value stays within its clip") and
"-" against "-" are not claims and are not emitted.

A stochastic statement ("P balances", "a push topples it") is decided from a Monte Carlo of
at least :data:`MIN_SEEDS` noise realisations with a 95 % Wilson interval
(:func:`compare_rate`), never from one to three runs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

from twipkit.errors import ConfigError

__all__ = ["DIFFERS", "MIN_SEEDS", "NEGLIGIBLE", "NOT_APPLICABLE", "NOT_REPRODUCED",
           "REPRODUCED", "VERDICTS", "Claim", "compare_bool", "compare_number", "compare_rate",
           "format_difference", "format_number", "matrix_claim", "not_applicable", "tally",
           "tally_text", "wilson_interval"]

REPRODUCED = "reproduced"
DIFFERS = "differs"
NOT_REPRODUCED = "not reproduced"
NOT_APPLICABLE = "not applicable"
#: The four verdicts, best first (the order of the report's badges).
VERDICTS = (REPRODUCED, DIFFERS, NOT_REPRODUCED, NOT_APPLICABLE)
#: Fewest Monte Carlo runs a stochastic verdict may rest on.
MIN_SEEDS = 30
_WORST_FIRST = (NOT_REPRODUCED, DIFFERS, NOT_APPLICABLE, REPRODUCED)


@dataclass(frozen=True)
class Claim:
    """One published claim beside our value.

    Attributes
    ----------
    claim : str
        What is claimed ("tilt settling time, scheduled controller, tracking").
    paper, ours : float or str or bool or None
        The published value and ours (None: we have no value, e.g. never settled). For a
        matrix claim, those of its worst entry.
    unit : str
        Unit of both values ("s", "%", "" ...).
    verdict : str
        One of :data:`VERDICTS`.
    reason : str
        One line: the tolerance used, or why it differs / does not apply.
    source : str
        Where the paper states it (table, figure, equation or section).
    section : str
        Heading the claim is listed under in the report.
    difference : str
        For ``differs``: by how much, e.g. ``+3.2 %``, ``1.3e6x`` or ``+0.41 s``.
    entries : tuple of Claim
        The entries of a matrix claim (each with its own verdict); empty otherwise.
    uncounted : int
        How many of ``entries`` are equal by construction and not counted (listed last).
    interval : tuple of float or None
        For a Monte Carlo rate: the 95 % Wilson interval of the rate, (low, high), in [0, 1].
    printed : str
        The paper's value as it is printed, where the number alone would mislead (a gain
        printed as ``0.0000 x 1e10`` is a bound, not zero); ``""`` otherwise.
    """

    claim: str
    paper: Any
    ours: Any
    unit: str
    verdict: str
    reason: str
    source: str = ""
    section: str = ""
    difference: str = ""
    entries: tuple[Claim, ...] = ()
    uncounted: int = 0
    interval: tuple[float, float] | None = None
    printed: str = ""

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ConfigError(f"claim {self.claim!r}: verdict must be one of "
                              f"{', '.join(VERDICTS)}; got {self.verdict!r}")

    @property
    def reproduced(self) -> bool:
        """Whether the verdict is ``reproduced``."""
        return self.verdict == REPRODUCED

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready row (entries nested)."""
        out = asdict(self)
        out["entries"] = [e.to_dict() for e in self.entries]
        return out


# ------------------------------------------------------------------------------ formatting
def _sig_digits(value: float) -> int:
    """Significant digits of a number as a person printed it (from the float's repr)."""
    mantissa = repr(float(value)).lower().split("e")[0].lstrip("-")
    if mantissa.endswith(".0"):
        mantissa = mantissa[:-2].rstrip("0") or "0"
    digits = mantissa.replace(".", "").lstrip("0")
    return max(1, len(digits))


#: Below these magnitudes a value in that unit is negligible for a reader and prints as
#: ``< 0.001 %``: an overshoot of 4e-6 % is "none", not a number to read.
NEGLIGIBLE = {"%": 1e-3, "s": 1e-3, "ms": 1e-2, "deg": 1e-3, "deg/s": 1e-3, "cm": 1e-2,
              "m/s": 1e-4, "rad/s": 1e-4}


def format_number(value: Any, unit: str = "", *, sig: int = 3,
                  floor: float | None = None) -> str:
    """A number as a reader wants it -- the one number format of the reports.

    ``sig`` significant figures, no ``-0``, scientific notation (``4.6e16``) outside
    1e-3..1e5, the unit after a space; a magnitude below ``floor`` (default: the unit's
    entry in :data:`NEGLIGIBLE`, none for other units) as ``< 0.001 %``; booleans as yes/no,
    None as an em dash, infinities as the symbol.

    Examples
    --------
    >>> format_number(13.928371486058882, "s"), format_number(4.01e-6, "%")
    ('13.9 s', '< 0.001 %')
    >>> format_number(-0.0), format_number(4.6e16, "N m"), format_number(2.5e-5)
    ('0', '4.6e16 N m', '2.5e-5')
    """
    if value is None:
        return "\u2014"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = float(value)
        limit = NEGLIGIBLE.get(unit) if floor is None else floor
        if not math.isfinite(v):
            text = "\u221e" if v > 0 else ("-\u221e" if v < 0 else "NaN")
        elif v == 0.0:
            text = "0"
        elif limit is not None and abs(v) < limit:
            text = (f"< {limit:g}" if v > 0 else f"> -{limit:g}")
        elif abs(v) >= 1e5 or abs(v) < 1e-3:
            mant, exp = f"{v:.{max(0, sig - 1)}e}".split("e")
            mant = mant.rstrip("0").rstrip(".") if "." in mant else mant
            text = f"{mant}e{int(exp)}"
        else:
            text = f"{v:.{sig}g}"
            if "e" in text:         # %g switched to exponent (e.g. 1e+03): print plainly
                text = f"{v:.0f}"
            text = "0" if float(text) == 0.0 else text
    else:
        text = str(value)
    return f"{text} {unit}".strip() if unit and text not in ("\u2014",) else text


def value_text(value: Any, unit: str, paper: Any = None) -> str:
    """``format_number`` with as many figures as the paper printed (3 to 6), so that
    ``5.02`` is set beside ``5.02``, not ``5.019``."""
    sig = 3
    if isinstance(paper, (int, float)) and not isinstance(paper, bool) and paper:
        sig = min(6, max(3, _sig_digits(paper)))
    return format_number(value, unit, sig=sig)


def paper_text(c: Claim) -> str:
    """The paper's value of a claim as the report shows it: as printed where that was
    recorded (:attr:`Claim.printed`), else :func:`value_text`."""
    return c.printed or value_text(c.paper, c.unit, c.paper)


def format_difference(paper: float, ours: float, unit: str = "") -> str:
    """How far ours is from the paper: ``+3.2 %`` up to 1000 %, then a ratio ``1.3e6x``
    (``-2.1x`` when the sign flips); absolute (``+0.41 s``) when the paper's value is 0."""
    if paper == 0:
        return ("+" if ours > 0 else "") + format_number(ours, unit, sig=2) if ours else "0"
    rel = (ours - paper) / abs(paper)
    if abs(rel) < 10.0:
        pct = rel * 100.0
        if abs(pct) < NEGLIGIBLE["%"]:
            return format_number(abs(pct), "%")         # "< 0.001 %": a magnitude
        text = format_number(abs(pct), sig=2)
        return f"{'+' if pct >= 0 else '-'}{text} %"
    ratio = ours / paper
    return f"{format_number(ratio, sig=2)}x"


# ------------------------------------------------------------------------------ verdicts
def _is_missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def compare_number(claim: str, paper: float, ours: float | None, *, unit: str = "",
                   rel_tol: float | None = None, abs_tol: float | None = None,
                   reason: str = "", source: str = "", section: str = "",
                   printed: str = "") -> Claim:
    """Compare a published number with ours under an explicit tolerance.

    ``reproduced`` if ``|ours - paper| <= max(rel_tol |paper|, abs_tol)``; ``differs``
    otherwise (``difference`` filled in); ``not reproduced`` if we have no finite value.

    Parameters
    ----------
    rel_tol, abs_tol : float
        At least one is required: a tolerance must be stated, never implied.
    printed : str
        The paper's value as printed, shown in its place where the number would mislead
        (``"0.0000 x 1e10"``: printed as zero to a precision, not zero).
    """
    if rel_tol is None and abs_tol is None:
        raise ConfigError(f"claim {claim!r}: a tolerance (rel_tol or abs_tol) must be given")
    if _is_missing(paper):
        raise ConfigError(f"claim {claim!r}: the paper value must be a finite number")
    tol = max((rel_tol or 0.0) * abs(paper), abs_tol or 0.0)
    parts = []
    if rel_tol is not None:
        parts.append(f"{format_number(rel_tol * 100, sig=2)} %" if rel_tol >= 1e-3
                     else f"rel {format_number(rel_tol, sig=2)}")
    if abs_tol is not None:
        parts.append(format_number(abs_tol, unit, sig=2))
    tol_text = " or ".join(parts)
    if _is_missing(ours):
        return Claim(claim, paper, None, unit, NOT_REPRODUCED,
                     reason or "no value: the response does not reach it", source, section,
                     printed=printed)
    ours = float(ours) + 0.0          # no -0.0
    if abs(ours - paper) <= tol:
        return Claim(claim, paper, ours, unit, REPRODUCED,
                     reason or f"within tolerance ({tol_text})", source, section,
                     printed=printed)
    return Claim(claim, paper, ours, unit, DIFFERS,
                 reason or f"outside tolerance ({tol_text})", source, section,
                 difference=format_difference(paper, ours, unit), printed=printed)


def compare_bool(claim: str, paper: bool, ours: bool | None, *, reason: str = "",
                 source: str = "", section: str = "") -> Claim:
    """Compare a yes/no claim ("the conventional controller falls") with what we observe.

    ``ours=None``: the statement cannot be tested (``not applicable``; give the reason).
    """
    if ours is None:
        return Claim(claim, bool(paper), None, "", NOT_APPLICABLE, reason or "not measured",
                     source, section)
    verdict = REPRODUCED if bool(ours) == bool(paper) else NOT_REPRODUCED
    return Claim(claim, bool(paper), bool(ours), "", verdict, reason, source, section)


def not_applicable(claim: str, paper: Any, reason: str, *, ours: Any = None,
                   source: str = "", section: str = "") -> Claim:
    """A claim that cannot be judged here, with why (a diverged loop, nothing balances)."""
    return Claim(claim, paper, ours, "", NOT_APPLICABLE, reason, source, section)


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate (95 % for the default z).

    Better than the normal approximation near 0 and 1, where balancing rates live: 30 of 30
    gives (0.886, 1), not (1, 1).
    """
    if trials <= 0 or not 0 <= successes <= trials:
        raise ConfigError(f"wilson_interval needs 0 <= successes <= trials, trials > 0; got "
                          f"{successes} of {trials}")
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def compare_rate(claim: str, paper: bool, successes: int, trials: int, *, what: str,
                 reason: str = "", source: str = "", section: str = "") -> Claim:
    """A stochastic yes/no claim decided from a Monte Carlo of ``trials`` runs.

    ``paper`` says the event happens (True) or not (False). With the 95 % Wilson interval
    (lo, hi) of the observed rate: the event happens if lo > 0.5, does not if hi < 0.5; an
    interval containing 0.5 -- "sometimes" -- is ``differs`` (the paper states a definite
    outcome, we see a coin flip).

    Parameters
    ----------
    what : str
        The event in words, for the value column ("balanced", "survived").
    """
    if trials < MIN_SEEDS:
        raise ConfigError(f"claim {claim!r}: a stochastic verdict needs at least {MIN_SEEDS} "
                          f"runs; got {trials}")
    lo, hi = wilson_interval(successes, trials)
    ours_text = f"{what} {successes}/{trials}"
    interval_text = (f"rate {format_number(100 * successes / trials, sig=2)} %, 95 % interval "
                     f"{format_number(100 * lo, sig=2)}-{format_number(100 * hi, sig=2)} %")
    if lo > 0.5:
        happens: bool | None = True
    elif hi < 0.5:
        happens = False
    else:
        happens = None
    if happens is None:
        verdict, diff = DIFFERS, "sometimes"
    else:
        verdict, diff = (REPRODUCED if happens == bool(paper) else NOT_REPRODUCED), ""
    text = interval_text + (f"; {reason}" if reason else "")
    return Claim(claim, bool(paper), ours_text, "", verdict, text, source, section,
                 difference=diff, interval=(lo, hi))


def _severity(c: Claim) -> tuple[int, float]:
    """Sort key, worst first: verdict rank, then relative distance from the paper.

    A printed zero has no relative distance: within its tolerance it ranks as the closest
    entry (the printout's precision covers it), outside it as the farthest.
    """
    dist = 0.0
    if isinstance(c.paper, (int, float)) and isinstance(c.ours, (int, float)) \
            and not isinstance(c.paper, bool):
        if c.paper:
            dist = abs(c.ours - c.paper) / abs(c.paper)
        elif c.ours and c.verdict != REPRODUCED:
            dist = math.inf
    return (_WORST_FIRST.index(c.verdict), -dist)


def matrix_claim(claim: str, entries: list[Claim], *, source: str = "", section: str = "",
                 structural_zero: float | None = 1e-9,
                 by_construction: list[Claim] | None = None, reason: str = "",
                 unit: str = "") -> Claim:
    """One claim for a printed matrix or table of numbers: its worst entry decides.

    Parameters
    ----------
    entries : list of Claim
        One per printed entry (from :func:`compare_number`).
    structural_zero : float or None
        Entries printed as 0 whose value is within this of 0 are zero by the model's
        structure: kept, not counted (None: count them).
    by_construction : list of Claim, optional
        Entries equal by construction to entries counted elsewhere (e.g. reference-scaling
        entries that are the gain's by the paper's own equation): kept, not counted.
    reason : str
        Prepended to the generated reason (what the matrix is, how the tolerance was chosen).
    """
    if not entries:
        raise ConfigError(f"matrix claim {claim!r} has no entries")
    counted, zeros = [], []
    for e in entries:
        if (structural_zero is not None and e.paper == 0 and isinstance(e.ours, (int, float))
                and abs(e.ours) <= structural_zero):
            zeros.append(e)
        else:
            counted.append(e)
    skipped = zeros + list(by_construction or [])
    if not counted:
        raise ConfigError(f"matrix claim {claim!r}: every entry is zero by construction")
    worst = sorted(counted, key=_severity)[0]
    counts = {v: sum(e.verdict == v for e in counted) for v in VERDICTS}
    summary = ", ".join(f"{n} {'differ' if v == DIFFERS and n > 1 else v}"
                        for v, n in counts.items() if n)
    text = f"{len(counted)} entries: {summary}; worst {worst.claim}"
    if worst.verdict == REPRODUCED and worst.difference == "" \
            and isinstance(worst.ours, (int, float)) and worst.paper:
        text += f" ({format_difference(worst.paper, worst.ours)})"
    elif worst.difference:
        text += f" ({worst.difference})"
    if zeros:
        text += f"; {len(zeros)} printed zeros, zero by the model's structure, not counted"
    if by_construction:
        text += f"; {len(by_construction)} equal by construction to entries counted elsewhere"
    if worst.reason and worst.verdict != REPRODUCED:
        text += f" -- {worst.reason}"
    return Claim(claim, worst.paper, worst.ours, unit or worst.unit, worst.verdict,
                 (reason + "; " if reason else "") + text, source or worst.source,
                 section or worst.section, difference=worst.difference,
                 entries=tuple(counted + skipped), uncounted=len(skipped),
                 printed=worst.printed)


def tally(claims: list[Claim]) -> dict[str, int]:
    """Counts per verdict, in :data:`VERDICTS` order (zeros included)."""
    return {v: sum(c.verdict == v for c in claims) for v in VERDICTS}


def tally_text(claims: list[Claim]) -> str:
    """E.g. ``'5 reproduced, 2 differ, 1 not reproduced'`` (verdicts with no claim left out)."""
    names = {DIFFERS: "differ"}
    return ", ".join(f"{n} {names.get(v, v)}" for v, n in tally(claims).items() if n)


def with_verdict(claim: Claim, verdict: str, reason: str) -> Claim:
    """The same claim with another verdict and reason (e.g. not applicable on a fallen loop)."""
    return replace(claim, verdict=verdict, reason=reason, difference="")
