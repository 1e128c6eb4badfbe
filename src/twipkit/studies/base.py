"""The study registry and the runner behind ``twip reproduce``."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twipkit.errors import ConfigError
from twipkit.io import atomic_directory
from twipkit.studies.claims import tally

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
                     notes=outcome.notes, data=outcome.data)
    return outcome, target


def run_studies(names: list[str], out: str | Path, *, quick: bool = False,
                progress: Callable[[str], None] | None = None) -> list[tuple[str, StudyOutcome]]:
    """Run several studies and write ``out/index.html`` linking them."""
    from twipkit.report.document import write_index

    for name in names:
        _module(name)  # fail on an unknown name before any work
    done = []
    for name in names:
        outcome, _ = run_study(name, out, quick=quick, progress=progress)
        done.append((name, outcome))
    write_index(Path(out), [(n, _module(n).TITLE, tally(o.claims)) for n, o in done])
    return done
