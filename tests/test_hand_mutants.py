"""The deliberate bugs of tests/mutation/hand_mutants.py stay applicable as the engine moves.

Each hand mutant is a text pattern replaced in the present source; the script reports a
pattern that is not found exactly once as NOT APPLIED, but it runs only by hand (minutes per
compiled mutant), so a refactor of the compiled laws could leave a mutant stale unnoticed
(session 9 found ``ref-gain-compiled-sign`` pointing at a line the block kernel's move to
``_sf_output`` had removed). This checks every pattern against the source on every run.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("hand_mutants",
                                               ROOT / "tests" / "mutation" / "hand_mutants.py")
hand_mutants = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hand_mutants)

LIVE = sorted(set(hand_mutants.MUTANTS) - hand_mutants.NUMPY_COPIES)


@pytest.mark.parametrize("name", LIVE)
def test_a_hand_mutants_pattern_occurs_exactly_once_and_changes_the_source(name):
    rel, old, new, _ = hand_mutants.MUTANTS[name]
    text = (ROOT / "src" / "twipkit" / rel).read_text()
    assert text.count(old) == 1, f"{name}: {old!r} found {text.count(old)} times in {rel}"
    assert new != old


@pytest.mark.parametrize("name", LIVE)
def test_a_hand_mutants_tests_exist(name):
    # the pytest arguments: test files (optionally ::node) and -k expressions
    args = hand_mutants.MUTANTS[name][3]
    files = [a.split("::")[0] for a in args if a.startswith("tests/")]
    assert files, f"{name} names no test file"
    for f in files:
        assert (ROOT / f).is_file(), f"{name}: {f} does not exist"
