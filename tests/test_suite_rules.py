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


def _pytest(folder: Path, ci: bool) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        env["CI"] = "1"
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(folder)], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=300)


def test_skips_fail_in_ci_unless_allow_listed_and_pass_elsewhere(tmp_path):
    (tmp_path / "test_demo.py").write_text(SKIPPING)
    (tmp_path / "conftest.py").write_text(CONFTEST.read_text())
    local = _pytest(tmp_path, ci=False)
    assert local.returncode == 0, local.stdout
    assert "1 passed, 2 skipped" in local.stdout
    ci = _pytest(tmp_path, ci=True)
    assert ci.returncode == 1, ci.stdout
    # both kinds of skip are reported as problems, with the reason and the remedy
    assert "1 failed, 1 passed, 1 error" in ci.stdout
    assert ci.stdout.count("skipped in CI") >= 2 and "a dependency is missing" in ci.stdout
    assert "ALLOWED_SKIPS" in ci.stdout
    # an allow-listed skip stays a skip in CI
    allowed = CONFTEST.read_text().replace(
        "ALLOWED_SKIPS: dict[str, str] = {}",
        'ALLOWED_SKIPS: dict[str, str] = {"test_demo.py::test_skips": "demo"}')
    (tmp_path / "conftest.py").write_text(allowed)
    ok = _pytest(tmp_path, ci=True)
    assert ok.returncode == 0, ok.stdout
    assert "1 passed, 2 skipped" in ok.stdout
