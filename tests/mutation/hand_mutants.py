"""Put the deliberate bugs of issue 16 (and others like them) into the code one at a time and
check that a named test fails. Works on a scratch copy of the project (``--work``, default
a temporary folder), so the working tree is never touched.

    python tests/mutation/hand_mutants.py            # all mutants
    python tests/mutation/hand_mutants.py fall-compiled-scalar pwm-round-compiled

Prints one line per mutant: name, file:line, KILLED/SURVIVED, the failing tests. The table
in docs/mutation.md is this script's output. Each mutant runs only the tests named in its
``selection`` (a pytest -k expression on tests/test_oracles.py and friends) to keep it
quick; a mutant recompiles the numba kernels in a fresh cache (tens of seconds).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORK = Path(tempfile.gettempdir()) / "twipkit-hand-mutants"
SRC = WORK / "src" / "twipkit"

# name: (file under src/twipkit, original text, mutated text, pytest arguments)
ORACLES = "tests/test_oracles.py"
MUTANTS: dict[str, tuple[str, str, str, list[str]]] = {
    "fall-compiled-scalar": ("sim/engine/kernel.py", "if abs(ynew[L.PHI]) > limit:",
                             "if ynew[L.PHI] > limit:", [ORACLES, "-k", "falls_forwards"]),
    "fall-compiled-block": ("sim/engine/compiled.py", "fell = ok & (abs(n4) > limit)",
                            "fell = ok & (n4 > limit)", [ORACLES, "-k", "falls_forwards"]),
    "fall-compiled-start": ("sim/engine/compiled.py", "fallen0 = np.abs(x[:, PHI]) > limit",
                            "fallen0 = x[:, PHI] > limit",
                            [ORACLES, "-k", "beyond_the_limit"]),
    "ref-gain-discrete": ("control/state_feedback.py", "A_ss, B_ss = Ad - np.eye(A.shape[0]), Bd",
                          "A_ss, B_ss = Ad, Bd", [ORACLES, "-k", "reference_gain or tracks"]),
    "ref-gain-eq21-sign": ("control/state_feedback.py", "B_ss.T @ (B_ss @ K - A_ss))",
                           "B_ss.T @ (B_ss @ K + A_ss))", [ORACLES, "-k", "reference_gain"]),
    "ref-gain-steady-state": ("control/state_feedback.py", "= Nu + K @ Nx", "= Nu - K @ Nx",
                              [ORACLES, "-k", "reference_gain"]),
    "integral-sign-compiled": ("sim/engine/compiled.py", "uc = uc - kz", "uc = uc + kz",
                               [ORACLES, "-k", "integral"]),
    "integral-update-compiled": ("sim/engine/compiled.py", "st[m] = st[m] + dt * (x[j] - r[j])",
                                 "st[m] = st[m] - dt * (x[j] - r[j])",
                                 [ORACLES, "-k", "integral"]),
    "pwm-round-numpy": ("sim/actuators.py", "np.floor(np.abs(duty) * self.levels + 0.5)",
                        "np.floor(np.abs(duty) * self.levels)", [ORACLES, "-k", "pwm"]),
    "pwm-round-compiled": ("sim/engine/compiled.py", "np.floor(abs(duty) * levels + 0.5)",
                           "np.floor(abs(duty) * levels)", [ORACLES, "-k", "pwm"]),
    "roa-inverted": ("analysis/sweeps/roa.py", "weights=ok[sel]", "weights=~ok[sel]",
                     [ORACLES, "-k", "roa_map"]),
    "wilson-centre": ("analysis/sweeps/statistics.py", "centre = (p + z2 / (2 * n)) / (1 + z2 / n)",
                      "centre = (p + z2 / n) / (1 + z2 / n)",
                      [ORACLES, "tests/test_sweep_statistics.py", "-k",
                       "wilson or success_rates"]),
    "success-rate": ("analysis/sweeps/statistics.py",
                     '"balanced": k, "success_rate": k / n if n else None',
                     '"balanced": k, "success_rate": k / (n + 1) if n else None',
                     [ORACLES, "-k", "success_rates"]),
    "delay-compiled": ("sim/engine/kernel.py", "pend_pos[i] = (pos + 1) % delay",
                       "pend_pos[i] = pos", [ORACLES, "-k", "hand_written"]),
    "rk4-stage-engine": ("sim/engine/plant.py", "k2 = f(y + (0.5 * h) * k1)", "k2 = f(y + h * k1)",
                         [ORACLES, "-k", "hand_written"]),
    "rk4-stage-compiled": ("sim/engine/kernel.py", "tmp[j] = y[j] + h * k3v[j]",
                           "tmp[j] = y[j] + h * k2v[j]", [ORACLES, "-k", "hand_written"]),
    "sensor-sample-late": ("sim/sensors.py", "if t >= self._next_due - 1e-9 * self.period:",
                           "if t > self._next_due + 1e-9 * self.period:",
                           [ORACLES, "-k", "sensors_are_read"]),
}


def line_of(text: str, needle: str) -> int:
    return text[: text.index(needle)].count("\n") + 1


def run(name: str) -> str:
    rel, old, new, args = MUTANTS[name]
    path = SRC / rel
    original = path.read_text()
    count = original.count(old)
    if count != 1:
        return f"| {name} | src/twipkit/{rel} | NOT APPLIED (found {count} times) | |"
    line = line_of(original, old)
    try:
        path.write_text(original.replace(old, new))
        # a fresh numba cache per mutant: numba keys a cached kernel on the file holding the
        # jitted entry function, so a mutant in a file it calls (compiled.py from kernel.py)
        # would otherwise run the unmutated cached code and survive falsely
        cache = WORK / f".numba-cache-{name}"
        shutil.rmtree(cache, ignore_errors=True)
        env = {**os.environ, "PYTHONPATH": str(WORK / "src"), "NUMBA_CACHE_DIR": str(cache)}
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p",
                               "no:cacheprovider", *args], cwd=WORK, env=env,
                              capture_output=True, text=True)
    finally:
        path.write_text(original)
    failed = re.findall(r"^FAILED (\S+)", proc.stdout, flags=re.M)
    verdict = "killed" if proc.returncode != 0 and failed else (
        "ERROR" if proc.returncode not in (0, 1) else "SURVIVED")
    tests = ", ".join(f"`{f.split('::', 1)[1]}`" for f in failed) or "-"
    return f"| {name} | src/twipkit/{rel}:{line} | `{old}` -> `{new}` | {verdict} | {tests} |"


def scratch() -> None:
    """A fresh copy of the project's sources and tests in WORK."""
    if WORK.exists():
        shutil.rmtree(WORK)
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    for name in ("src", "tests", "examples"):
        shutil.copytree(ROOT / name, WORK / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, WORK / name)


if __name__ == "__main__":
    names = sys.argv[1:] or list(MUTANTS)
    scratch()
    print("| mutant | file:line | change | result | killed by |")
    print("|---|---|---|---|---|")
    for n in names:
        print(run(n), flush=True)
