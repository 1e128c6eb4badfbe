"""Put the deliberate bugs of issue 16 (and others like them) into the code one at a time and
check that a named test fails. Works on a scratch copy of the project (a temporary folder),
so the working tree is never touched.

    python tests/mutation/hand_mutants.py            # all mutants
    python tests/mutation/hand_mutants.py fall-engine pwm-round-compiled

Prints one markdown row per mutant: name, file:line, the change, killed/SURVIVED, the first
failing test; the table in docs/mutation.md is this script's output. Each mutant runs only
the tests named in its entry (pytest arguments), with ``-x``. A mutant is text replaced by
pattern in the present source: a pattern not found exactly once is reported as NOT APPLIED
and the script exits 1 (as it does for a survivor), so a mutant never goes stale in
silence. A mutant in compiled code recompiles the tick kernel (a minute or more on a
loaded machine): run it ``nice -n 19``, a few mutants at a time when the machine is busy.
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
BASE_CACHE = WORK / ".numba-cache-base"

# name: (file under src/twipkit, original text, mutated text, pytest arguments). The original
# text must occur exactly once in the file; otherwise the script says so and exits non-zero
# (the engine's files change under other work: a mutant that no longer applies is reported,
# never skipped in silence). Mutants of the numpy law copies that issue 9 removes are in
# NUMPY_COPIES: once their code is gone they are reported as such, not as a failure.
ORACLES = "tests/test_oracles.py"
# the tests that can see the compiled laws: the oracles, the engine conformance tests and the
# Stepper's (-x stops at the first failure, which is the row's "killed by")
ENGINE = [ORACLES, "tests/test_engine_conformance.py", "tests/test_stepper.py",
          "tests/test_engine_laws.py"]
# the sensor and estimator laws: their own tests (read through SensorSteps and
# EstimatorSteps, the same compiled laws) first, then the engine's
SENSING = ["tests/test_sensors.py", "tests/test_estimators.py", "tests/test_offline.py",
           *ENGINE]
MUTANTS: dict[str, tuple[str, str, str, list[str]]] = {
    # ------------------------------------------------------------------ falls, every path
    "fall-linear-plant": ("sim/engine/kernel.py", "if abs(tmp[L.PHI]) > limit:",
                          "if tmp[L.PHI] > limit:", ENGINE),
    "fall-compiled-block": ("sim/engine/compiled.py", "fell = ok & (abs(n4) > limit)",
                            "fell = ok & (n4 > limit)", [ORACLES, "-k", "falls_forwards"]),
    "fall-session-start": ("sim/engine/run.py", "fallen = np.abs(x[:, L.PHI]) > self.limit",
                           "fallen = x[:, L.PHI] > self.limit", ENGINE),
    "fall-session-accept": ("sim/engine/run.py",
                            "fell = run_ & ~bad & (np.abs(y_new[:, L.PHI]) > self.limit)",
                            "fell = run_ & ~bad & (y_new[:, L.PHI] > self.limit)", ENGINE),
    # ------------------------------------------------------------------ reference gain
    "ref-gain-discrete": ("control/state_feedback.py", "A_ss, B_ss = Ad - np.eye(A.shape[0]), Bd",
                          "A_ss, B_ss = Ad, Bd", [ORACLES, "-k", "reference_gain or tracks"]),
    "ref-gain-eq21-sign": ("control/state_feedback.py", "B_ss.T @ (B_ss @ K - A_ss))",
                           "B_ss.T @ (B_ss @ K + A_ss))", [ORACLES, "-k", "reference_gain"]),
    "ref-gain-steady-state": ("control/state_feedback.py", "= Nu + K @ Nx", "= Nu - K @ Nx",
                              [ORACLES, "-k", "reference_gain"]),
    "ref-gain-compiled-sign": ("sim/engine/compiled.py", "return u_op[c] - kx + nr",
                               "return u_op[c] - kx - nr", ENGINE),
    # ------------------------------------------------------------------ integral action
    "integral-sign-compiled": ("sim/engine/compiled.py", "uc = uc - kz", "uc = uc + kz",
                               [ORACLES, "-k", "integral"]),
    "integral-update-compiled": ("sim/engine/compiled.py", "st[m] = st[m] + dt * (x[j] - r[j])",
                                 "st[m] = st[m] - dt * (x[j] - r[j])",
                                 [ORACLES, "-k", "integral"]),
    "integral-error-sign-compiled": ("sim/engine/compiled.py",
                                     "st[m] = st[m] + dt * (x[j] - r[j])",
                                     "st[m] = st[m] + dt * (x[j] + r[j])", ENGINE),
    # ------------------------------------------------------------------ PWM duty
    "pwm-round-numpy": ("sim/actuators.py", "np.floor(np.abs(duty) * self.levels + 0.5)",
                        "np.floor(np.abs(duty) * self.levels)", [ORACLES, "-k", "pwm"]),
    "pwm-round-compiled": ("sim/engine/compiled.py", "np.floor(abs(duty) * levels + 0.5)",
                           "np.floor(abs(duty) * levels)", [ORACLES, "-k", "pwm"]),
    "pwm-duty-clip-compiled": ("sim/engine/compiled.py",
                               "duty = _clip(req[c] / v_nom, -1.0, 1.0)",
                               "duty = req[c] / v_nom", ENGINE),
    "pwm-dead-zone-compiled": ("sim/engine/compiled.py",
                               "if dead > 0.0 and abs(duty * supply) < dead:",
                               "if dead > 0.0 and abs(duty * supply) > dead:", ENGINE),
    # ------------------------------------------------------------------ saturation
    "torque-limit-compiled": ("sim/engine/compiled.py",
                              "target = _clip(req_duty[c], -lim, lim)",
                              "target = req_duty[c]", ENGINE),
    "pid-output-limit-compiled": ("sim/engine/compiled.py",
                                  "    return _clip(u_unsat, -limit, limit)",
                                  "    return u_unsat", ENGINE),
    "pid-anti-windup-compiled": ("sim/engine/compiled.py",
                                 "if conditional and saturated and ki * e * u_unsat > 0.0:",
                                 "if conditional and saturated and ki * e * u_unsat < 0.0:",
                                 ENGINE),
    "accelerometer-range": ("sim/engine/laws.py",
                            "return clip(fwd, -rng, rng), clip(up, -rng, rng)",
                            "return fwd, clip(up, -rng, rng)", SENSING),
    # ------------------------------------------------------------------ computation delay
    "delay-compiled": ("sim/engine/kernel.py", "pend_pos[i] = (pos + 1) % delay",
                       "pend_pos[i] = pos", [ORACLES, "-k", "hand_written"]),
    "delay-compiled-short": ("sim/engine/kernel.py", "pend_pos[i] = (pos + 1) % delay",
                             "pend_pos[i] = (pos + 1) % max(delay - 1, 1)", ENGINE),
    # ------------------------------------------------------------------ RK4
    "rk4-stage-engine": ("sim/engine/plant.py", "k2 = f(y + (0.5 * h) * k1)", "k2 = f(y + h * k1)",
                         ["tests/test_sim_engine.py", *ENGINE]),
    "rk4-stage-compiled": ("sim/engine/kernel.py", "tmp[j] = y[j] + h * k3v[j]",
                           "tmp[j] = y[j] + h * k2v[j]", ENGINE),
    "linear-plant-input-swap": ("sim/engine/laws.py", "acc += ul * B[i, 0] + ur * B[i, 1]",
                                "acc += ul * B[i, 1] + ur * B[i, 0]", ENGINE),
    # ------------------------------------------------------------------ sensor rate, decimation
    "sensor-sample-late": ("sim/sensors.py", "if t >= self._next_due - 1e-9 * self.period:",
                           "if t > self._next_due + 1e-9 * self.period:",
                           [ORACLES, "-k", "sensors_are_read"]),
    "sensor-due-late-compiled": ("sim/engine/laws.py", "if t >= next_due - eps:",
                                 "if t > next_due + eps:", SENSING),
    "sensor-rate-half-compiled": ("sim/engine/laws.py", "        nd += period\n        while",
                                  "        nd += 2.0 * period\n        while", SENSING),
    "sensor-fast-substep-time": ("sim/engine/kernel.py", "t_next = t + (jj + 1) * h",
                                 "t_next = t + jj * h", SENSING),
    "sensor-mean-count": ("sim/engine/kernel.py",
                          "RD[i, m0 + j] = SS[L.SS_SUM + m0 + j, i] / n",
                          "RD[i, m0 + j] = SS[L.SS_SUM + m0 + j, i] / (n + 1.0)", SENSING),
    "sensor-mean-is-latest": ("sim/engine/kernel.py",
                              "mean = c[L.SC_MEAN] != 0.0 and c[L.SC_FAST] != 0.0",
                              "mean = c[L.SC_MEAN] != 0.0 and c[L.SC_FAST] != 0.0 and False",
                              SENSING),
    "encoder-rounding": ("sim/engine/laws.py",
                         "return math.floor(left / q) * q, math.floor(right / q) * q",
                         "return round(left / q) * q, round(right / q) * q", SENSING),
    "lowpass-time-constant": ("sim/engine/laws.py", "a = math.exp(-step / tau)",
                              "a = math.exp(-step * tau)", SENSING),
    # ------------------------------------------------------------------ estimator gains
    "kalman-gain-sign": ("sim/engine/laws.py", "phi = pred + g0 * innovation",
                         "phi = pred - g0 * innovation", SENSING),
    "kalman-bias-gain-sign": ("sim/engine/laws.py", "bias = bias + g1 * innovation",
                              "bias = bias - g1 * innovation", SENSING),
    "complementary-weight": ("sim/engine/laws.py",
                             "phi = a * (st[row, L.ES_PHI] + rate * dt) + (1.0 - a) * angle",
                             "phi = (1.0 - a) * (st[row, L.ES_PHI] + rate * dt) + a * angle",
                             SENSING),
    "observer-gain-sign": ("sim/engine/laws.py", "st[i] = prior[i] + acc",
                           "st[i] = prior[i] - acc", SENSING),
    "odometry-yaw-sign": ("sim/engine/laws.py", "psi = R / (2.0 * half) * (wr - wl)",
                          "psi = R / (2.0 * half) * (wl - wr)", SENSING),
    # ------------------------------------------------------------------ LTI controller
    "lti-yaw-sign": ("sim/engine/laws.py", "w[nc + i] = -acc", "w[nc + i] = acc",
                     ["tests/test_youla.py", *ENGINE]),
    # ------------------------------------------------------------------ sweep statistics
    "roa-inverted": ("analysis/sweeps/roa.py", "weights=ok[sel]", "weights=~ok[sel]",
                     [ORACLES, "-k", "roa_map"]),
    "wilson-centre": ("analysis/sweeps/statistics.py", "centre = (p + z2 / (2 * n)) / (1 + z2 / n)",
                      "centre = (p + z2 / n) / (1 + z2 / n)",
                      [ORACLES, "tests/test_sweep_statistics.py", "-k",
                       "wilson or success_rates"]),
    "success-rate": ("analysis/sweeps/statistics.py",
                     '"balanced": k, "success_rate": k / n,',
                     '"balanced": k, "success_rate": k / (n + 1),',
                     [ORACLES, "-k", "success_rates"]),
}
# a clean run that compiles the engine's code once (the tick kernel, the laws the conformance
# tests call directly) for BASE_CACHE, which the plain Python mutants share
WARM = [ORACLES, "tests/test_engine_conformance.py", "-k",
        "falls_forwards and lqr or law_oracle or readout_latest"]
# the numpy law copies issue 9 removes (the numpy _Loop, the classes' numpy step methods): when
# their text is gone the row says so and the run does not fail
# (the numpy loop's and the state-feedback step's mutants, gone with them, were dropped)
NUMPY_COPIES = {"pwm-round-numpy", "sensor-sample-late"}


def line_of(text: str, needle: str) -> int:
    return text[: text.index(needle)].count("\n") + 1


def _cell(text: str) -> str:
    """Code for a markdown table cell: one line, pipes escaped."""
    return "`" + text.strip().replace("\n", " ").replace("|", "\\|") + "`"


def run(name: str) -> tuple[str, str]:
    """(verdict, table row) of one mutant; verdict is killed, SURVIVED, ERROR, GONE (a
    numpy copy that issue 9 removed) or NOT APPLIED."""
    rel, old, new, args = MUTANTS[name]
    path = SRC / rel
    original = path.read_text() if path.exists() else ""
    count = original.count(old)
    if count != 1:
        if count == 0 and name in NUMPY_COPIES:
            return "GONE", (f"| {name} | src/twipkit/{rel} | {_cell(old)} | gone: the numpy "
                            "copy was removed (issue 9) | - |")
        return "NOT APPLIED", (f"| {name} | src/twipkit/{rel} | {_cell(old)} | NOT APPLIED "
                               f"(found {count} times) | - |")
    line = line_of(original, old)
    compiled = "@njit" in original
    try:
        path.write_text(original.replace(old, new))
        # a mutant in a file with compiled code gets a fresh, empty numba cache: numba
        # validates a cached function by its own file's contents only, so the tick kernel
        # (kernel.py), which inlines the laws of laws.py and compiled.py, would run a
        # mutant's callee from a cache made before the mutation (a false survivor). A
        # plain Python mutant shares the clean run's cache (BASE_CACHE): no compiled code
        # changed.
        cache = WORK / f".numba-cache-{name}" if compiled else BASE_CACHE
        if compiled:
            shutil.rmtree(cache, ignore_errors=True)
        env = {**os.environ, "PYTHONPATH": str(WORK / "src"), "NUMBA_CACHE_DIR": str(cache)}
        if compiled:
            # no background compile of the kernels the mutant's tests do not run: its cache
            # is deleted after them (the engine's TWIPKIT_PRECOMPILE, README)
            env["TWIPKIT_PRECOMPILE"] = "0"
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p",
                               "no:cacheprovider", *args], cwd=WORK, env=env,
                              capture_output=True, text=True)
        if compiled:
            shutil.rmtree(cache, ignore_errors=True)
    finally:
        path.write_text(original)
    failed = re.findall(r"^FAILED (\S+)", proc.stdout, flags=re.M)
    verdict = "killed" if proc.returncode == 1 and failed else (
        "SURVIVED" if proc.returncode == 0 else "ERROR")
    tests = ", ".join(f"`{f.split('::', 1)[1]}`" for f in failed) or "-"
    if verdict == "ERROR":
        last = " ".join(proc.stdout.strip().splitlines()[-1:])
        tests = f"pytest exit {proc.returncode}: {last}"
    return verdict, (f"| {name} | src/twipkit/{rel}:{line} | {_cell(old)} -> {_cell(new)} | "
                     f"{verdict} | {tests} |")


def scratch() -> None:
    """A fresh copy of the project's sources and tests in WORK, and the numba cache of the
    unmutated engine (BASE_CACHE, for the mutants in plain Python files)."""
    if WORK.exists():
        shutil.rmtree(WORK)
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    for name in ("src", "tests", "examples"):
        shutil.copytree(ROOT / name, WORK / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, WORK / name)
    env = {**os.environ, "PYTHONPATH": str(WORK / "src"), "NUMBA_CACHE_DIR": str(BASE_CACHE)}
    subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *WARM],
                   cwd=WORK, env=env, capture_output=True, text=True)


def main(argv: list[str]) -> int:
    """Run the named mutants (all by default); exit 1 if one survived, did not apply, or
    its tests could not run."""
    names = argv or list(MUTANTS)
    unknown = [n for n in names if n not in MUTANTS]
    if unknown:
        print(f"unknown mutant(s): {', '.join(unknown)}", file=sys.stderr)
        return 2
    scratch()
    print("| mutant | file:line | change | result | killed by |")
    print("|---|---|---|---|---|")
    bad = []
    for n in names:
        verdict, row = run(n)
        print(row, flush=True)
        if verdict not in ("killed", "GONE"):
            bad.append(f"{n}: {verdict}")
    if bad:
        print("\nFAILED: " + "; ".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
