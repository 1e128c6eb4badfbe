"""Fixtures shared by the test modules, and the no-silent-skips rule for CI.

With the environment variable ``CI`` set (``.ci/run`` sets it), a skipped test is a failure
unless its node id starts with an entry of :data:`ALLOWED_SKIPS`, each with its reason: the
test extra installs everything the suite needs, so a skip in CI means a missing dependency
or a broken fixture, not an optional feature.
"""

from __future__ import annotations

import os

import pytest

from twipkit.model import load_model

# node id prefix -> why skipping it in CI is fine (keep this empty unless a test truly cannot
# run on the CI machine; say why)
ALLOWED_SKIPS: dict[str, str] = {}


@pytest.fixture(scope="module")
def model():
    """Muhammad et al. (2013)'s robot (muhammad2013), the nonlinear model most tests run on."""
    return load_model("muhammad2013")


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory):
    """``twip reproduce NAME --quick``, run on first use and kept for the test session: a
    function ``name -> (report folder, StudyOutcome)``, the study's pages in
    ``folder / name``. A study test file runs only its own study. Read only."""
    from twipkit.studies.base import run_study

    out = tmp_path_factory.mktemp("quick-reports")
    done: dict = {}

    def get(name: str):
        if name not in done:
            done[name] = run_study(name, out, quick=True)[0]
        return out, done[name]

    return get


@pytest.fixture(scope="session")
def quick_reports(quick_study):
    """``twip reproduce all --quick`` (every study and the index page), shared by the
    browser and PDF tests: (report folder, {study name: StudyOutcome}). Read only."""
    from twipkit.studies.base import STUDIES, write_studies_index

    outcomes = {name: quick_study(name)[1] for name in STUDIES}
    out = quick_study(next(iter(STUDIES)))[0]
    write_studies_index(out, list(outcomes.items()))
    return out, outcomes


def skip_allowed(nodeid: str) -> bool:
    """True if a skip of ``nodeid`` is on the allow-list."""
    return any(nodeid.startswith(prefix) for prefix in ALLOWED_SKIPS)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if not (os.environ.get("CI") and report.skipped) or hasattr(report, "wasxfail"):
        return
    if skip_allowed(item.nodeid):
        return
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
    report.outcome = "failed"
    report.longrepr = (f"skipped in CI, which installs every test dependency: {reason}. "
                       "Fix the cause, or add the test to ALLOWED_SKIPS in tests/conftest.py "
                       "with the reason")
