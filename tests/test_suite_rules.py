"""The suite's own rules: in CI a skip is a failure unless allow-listed (tests/conftest.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

CONFTEST = Path(__file__).with_name("conftest.py")

SKIPPING = '''
import pytest

def test_skips_at_run_time():
    pytest.skip("a dependency is missing")

@pytest.mark.skipif(True, reason="a condition")
def test_skips_by_mark():
    pass

def test_runs():
    pass
'''


def _pytest_all(*runs: tuple[Path, bool]) -> list[subprocess.CompletedProcess]:
    """``pytest -q`` in each folder (with ``CI=1`` where asked), the runs side by side (each
    is a fresh interpreter: seconds apiece)."""
    procs = []
    for folder, ci in runs:
        env = {k: v for k, v in os.environ.items() if k != "CI"}
        if ci:
            env["CI"] = "1"
        procs.append(subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p",
                                       "no:cacheprovider", str(folder)], cwd=folder, env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True))
    out = []
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=300)
        out.append(subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr))
    return out


def test_skips_fail_in_ci_unless_allow_listed_and_pass_elsewhere(tmp_path):
    here, ci_run, listed = tmp_path / "here", tmp_path / "ci", tmp_path / "listed"
    for folder in (here, ci_run, listed):
        folder.mkdir()
        (folder / "test_demo.py").write_text(SKIPPING)
    for folder in (here, ci_run):
        (folder / "conftest.py").write_text(CONFTEST.read_text())
    # an allow-listed skip stays a skip in CI
    allowed = CONFTEST.read_text().replace(
        "ALLOWED_SKIPS: dict[str, str] = {}",
        'ALLOWED_SKIPS: dict[str, str] = {"test_demo.py::test_skips": "demo"}')
    assert allowed != CONFTEST.read_text()
    (listed / "conftest.py").write_text(allowed)
    local, ci, ok = _pytest_all((here, False), (ci_run, True), (listed, True))
    assert local.returncode == 0, local.stdout
    assert "1 passed, 2 skipped" in local.stdout
    assert ci.returncode == 1, ci.stdout
    # both kinds of skip are reported as problems, with the reason and the remedy
    assert "1 failed, 1 passed, 1 error" in ci.stdout
    assert ci.stdout.count("skipped in CI") >= 2 and "a dependency is missing" in ci.stdout
    assert "ALLOWED_SKIPS" in ci.stdout
    assert ok.returncode == 0, ok.stdout
    assert "1 passed, 2 skipped" in ok.stdout
