"""The study registry and the runner behind ``twip reproduce``."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twipkit.errors import ConfigError
from twipkit.io import atomic_directory

__all__ = ["STUDIES", "StudyOutcome", "run_studies", "run_study"]

# name -> (module, paper) ; each module defines TITLE, CITATION, compute(quick, progress)
# and plot(outcome, folder) -> list of (file name, caption).
STUDIES: dict[str, tuple[str, str]] = {
    "muhammad2013": ("twipkit.studies.muhammad2013", "Muhammad et al. 2013"),
    "qparam2016": ("twipkit.studies.qparam2016", "the Q-parameterisation paper (2016)"),
    "lee_kaist": ("twipkit.studies.lee_kaist", "Lee, Kim and Kwak (KAIST)"),
    "adaptive_pd": ("twipkit.studies.adaptive_pd", "the Arduino adaptive-PD robot"),
}


@dataclass(frozen=True)
class StudyOutcome:
    """What a study computed: its claims, the data behind its figures, its assumptions."""

    summary: str
    claims: list
    data: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    findings: list[str] = field(default_factory=list)
    tables: list[dict[str, Any]] = field(default_factory=list)


def _module(name: str):
    if name not in STUDIES:
        raise ConfigError(f"unknown study {name!r}; expected one of {', '.join(STUDIES)} "
                          "or 'all'")
    return importlib.import_module(STUDIES[name][0])


def run_study(name: str, out: str | Path, *, quick: bool = False,
              progress: Callable[[str], None] | None = None) -> tuple[StudyOutcome, Path]:
    """Compute one study and write its folder ``out/name`` atomically."""
    from twipkit.report.document import write_report

    module = _module(name)
    outcome: StudyOutcome = module.compute(quick=quick, progress=progress)
    target = Path(out) / name
    with atomic_directory(target) as folder:
        figures = module.plot(outcome, folder)
        write_report(folder, title=module.TITLE, citation=module.CITATION,
                     summary=outcome.summary, claims=outcome.claims, figures=figures,
                     notes=outcome.notes, data=outcome.data, findings=outcome.findings,
                     tables=outcome.tables)
    return outcome, target


def run_studies(names: list[str], out: str | Path, *, quick: bool = False,
                progress: Callable[[str], None] | None = None) -> list[tuple[str, StudyOutcome]]:
    """Run several studies and write ``out/index.html`` linking them."""
    for name in names:
        _module(name)  # fail on an unknown name before any work
    done = [(name, run_study(name, out, quick=quick, progress=progress)[0]) for name in names]
    write_studies_index(out, done)
    return done


def write_studies_index(out: str | Path, done: list[tuple[str, StudyOutcome]]) -> None:
    """Write ``out/index.html``, the dashboard of the studies whose folders ``out/name``
    :func:`run_study` wrote (one card each: verdict counts, first finding, thumbnail)."""
    import json

    from twipkit.report.document import StudyCard, write_index
    from twipkit.studies.claims import tally

    cards = []
    for name, outcome in done:
        module = _module(name)
        results = Path(out) / name / "results.json"
        figures = json.loads(results.read_text(encoding="utf-8"))["figures"]
        cards.append(StudyCard(
            name=name, title=module.TITLE, authors=getattr(module, "AUTHORS", STUDIES[name][1]),
            paper=getattr(module, "PAPER", module.TITLE), counts=tally(outcome.claims),
            finding=outcome.findings[0] if outcome.findings else outcome.summary,
            thumbnail=getattr(module, "THUMBNAIL", figures[0] if figures else None)))
    write_index(Path(out), cards)
