"""The command line's promise for bad input, tested as stated (README, DESIGN.md): in a real
process, each command prints exactly one line on stderr (``error: ...`` naming what was
wrong), exits with code 2, prints nothing on stdout and writes nothing, before any work.

All cases start at once in one fixture (each is a fresh interpreter importing twipkit: a
few seconds apiece, so running them side by side keeps the module short)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
LQR = EXAMPLES / "muhammad2013_lqr.toml"
SMALL_SWEEP = EXAMPLES / "sweep_small.toml"

# name: (arguments, a text the one line must contain); "{tmp}" is the case's folder,
# "{bad_scenario}" / "{no_roa}" files written there first
CASES: dict[str, tuple[list[str], str]] = {
    "robot-show-unknown": (["robot", "show", "nosuchrobot"], "unknown robot 'nosuchrobot'"),
    "robot-show-format": (["robot", "show", "muhammad2013", "--format", "xml"],
                          "expected 'table' or 'json'"),
    "linearize-unknown-state": (["linearize", "muhammad2013", "--at", "theta=1"],
                                "unknown name 'theta'"),
    "linearize-robot-typo": (["linearize", "{tmp}/typo.toml"], "com_hieght"),
    "design-unknown-kind": (["design", "magic", "muhammad2013"],
                            "unknown controller kind 'magic'"),
    "design-unstable-lqr": (["design", "lqr", "muhammad2013", "--q", "phi=100"],
                            "not asymptotically stable"),
    "simulate-key-typo": (["simulate", "{tmp}/bad.toml", "--out", "{tmp}/out"], "duratoin"),
    "simulate-missing-file": (["simulate", "{tmp}/missing.toml", "--out", "{tmp}/out"],
                              "missing.toml"),
    "simulate-bad-duration": (["simulate", str(LQR), "--out", "{tmp}/out", "--duration",
                               "-1"], "--duration"),
    "reproduce-unknown": (["reproduce", "seed999", "--out", "{tmp}/out"],
                          "unknown study 'seed999'"),
    "sweep-missing-file": (["sweep", "{tmp}/missing.toml", "--out", "{tmp}/out"],
                           "missing.toml"),
    "sweep-workers-and-scheduler": (["sweep", str(SMALL_SWEEP), "--out", "{tmp}/out",
                                     "--workers", "2", "--scheduler", "tcp://x:1"],
                                    "not both"),
    "roa-without-roa-table": (["roa", "{tmp}/no_roa.toml", "--out", "{tmp}/out"],
                              "needs a [roa] table"),
    "motor-bad-quantity": (["motor", "--voltage", "twelve", "--no-load-speed", "100rpm",
                            "--stall-torque", "1Nm", "--gear-ratio", "46", "--side", "motor",
                            "--out", "{tmp}/motor.toml"], "--voltage"),
    "assess-unknown-robot": (["assess", "nosuchrobot", "--out", "{tmp}/out"],
                             "unknown robot 'nosuchrobot'"),
}


def _inputs(folder: Path) -> None:
    """The bad files the cases read."""
    from twipkit.params import preset_path

    (folder / "typo.toml").write_text(
        preset_path("muhammad2013").read_text().replace("com_height", "com_hieght"))
    (folder / "bad.toml").write_text(LQR.read_text().replace("duration", "duratoin", 1))
    text = SMALL_SWEEP.read_text()
    no_roa = text[: text.index("[roa]")].replace(
        '"muhammad2013_scheduled.toml"', repr(str(EXAMPLES / "muhammad2013_scheduled.toml"))
        .replace("'", '"'))
    (folder / "no_roa.toml").write_text(no_roa)


def _tree(folder: Path) -> set[tuple[str, int]]:
    """Every path under ``folder`` with its size (a changed file counts as written)."""
    return {(str(p.relative_to(folder)), p.stat().st_size if p.is_file() else -1)
            for p in folder.rglob("*")}


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep +
           os.environ.get("PYTHONPATH", "")}
    running = {}
    for name, (args, _) in CASES.items():
        folder = tmp_path_factory.mktemp(name)
        _inputs(folder)
        before = _tree(folder)
        argv = [a.replace("{tmp}", str(folder)) for a in args]
        proc = subprocess.Popen([sys.executable, "-m", "twipkit.cli", *argv], cwd=folder,
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        running[name] = (proc, folder, before)
    done = {}
    for name, (proc, folder, before) in running.items():
        out, err = proc.communicate(timeout=300)
        done[name] = (proc.returncode, out, err, before, _tree(folder))
    return done


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_prints_one_stderr_line_exits_2_and_writes_nothing(outcomes, name):
    code, out, err, before, after = outcomes[name]
    lines = err.splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and CASES[name][1] in lines[0], lines[0]
    assert "Traceback" not in err
    assert out == ""
    assert after == before, sorted(after ^ before)
