"""Mutation score of one group of twipkit's core modules with mutmut (docs/mutation.md).

    python tests/mutation/run_mutmut.py critical --fail-under 90   # the fast subset (CI)
    python tests/mutation/run_mutmut.py metrics --children 2
    python tests/mutation/run_mutmut.py model_generated --sample 300 --seed 16
    python tests/mutation/run_mutmut.py --list

Each group names the source files to mutate and the test files that exercise them, so a
mutant runs only the tests that can see it. The run happens in a scratch copy of the
project (``--work``, default a temporary folder) configured from ``[tool.mutmut]`` in
pyproject.toml with the group's files, so the working tree is never touched. Prints the
per-file score and every surviving mutant (``mutmut show NAME`` in the scratch folder gives
its diff); ``--fail-under`` makes it a check (exit 1 below the score, in per cent).
``--sample N --seed S`` runs a random sample of N of the scored mutants (drawn with
``random.Random(S)`` from the sorted names) and scores those only, with the score's 95 %
Wilson interval: for a group too slow to run whole on the shared machine (docs/mutation.md
states which).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# group: (source files under src/, test files). The compiled kernels (sim/compiled.py) are
# numba functions, which mutmut's trampolines cannot enter; tests/mutation/hand_mutants.py
# covers them by hand.
GROUPS: dict[str, tuple[list[str], list[str]]] = {
    "metrics": (["src/twipkit/analysis/metrics.py"],
                ["tests/test_metrics.py", "tests/test_disturbance_metrics.py",
                 "tests/test_course.py"]),
    "specs": (["src/twipkit/control/specs.py"], ["tests/test_specs.py"]),
    "state_feedback": (["src/twipkit/control/state_feedback.py"],
                       ["tests/test_state_feedback.py", "tests/test_state_feedback_design.py",
                        "tests/test_state_feedback_settings.py",
                        "tests/test_factory.py",
                        "tests/test_oracles.py::test_continuous_reference_gain_gives_zero_"
                        "steady_state_error",
                        "tests/test_oracles.py::test_discrete_reference_gain_gives_zero_"
                        "steady_state_error",
                        "tests/test_oracles.py::test_integral_action_steps_its_state_by_dt_"
                        "times_error"]),
    "actuators": (["src/twipkit/sim/actuators.py"],
                  ["tests/test_actuators.py",
                   "tests/test_oracles.py::test_pwm_duty_rounds_to_the_nearest_level_by_hand"]),
    "sensors": (["src/twipkit/sim/sensors.py"],
                ["tests/test_sensors.py", "tests/test_sensor_settings.py"]),
    "model": (["src/twipkit/params.py", "src/twipkit/model/dynamics.py",
               "src/twipkit/model/linear.py"],
              ["tests/test_model.py", "tests/test_muhammad2013_models.py",
               "tests/test_params.py", "tests/test_model_contracts.py"]),
    # the generated equations of motion (model/generated/, written by model/codegen.py from
    # model/symbolic.py): thousands of arithmetic mutants, scored on a sample (docs/mutation.md).
    # The test that compares the files with the generator's output is left out: mutmut's copy
    # of a mutated file holds its trampolines, so that test fails on every run, clean included.
    "model_generated": (["src/twipkit/model/generated/torque.py",
                         "src/twipkit/model/generated/voltage.py"],
                        ["tests/test_model.py", "tests/test_model_generated.py",
                         "tests/test_muhammad2013_models.py",
                         "tests/test_model_contracts.py", "--deselect",
                         "tests/test_model.py::test_generated_code_is_what_the_generator_writes"]),
    "estimation": (["src/twipkit/estimation/complementary.py",
                    "src/twipkit/estimation/kalman.py", "src/twipkit/estimation/direct.py",
                    "src/twipkit/estimation/base.py"],
                   ["tests/test_estimators.py", "tests/test_estimation_settings.py"]),
    "pid": (["src/twipkit/control/pid.py"], ["tests/test_pid.py", "tests/test_pid_settings.py"]),
    "scheduled": (["src/twipkit/control/scheduled.py"], ["tests/test_scheduled.py"]),
    "youla": (["src/twipkit/control/youla.py"],
              ["tests/test_youla.py", "tests/test_youla_settings.py", "tests/test_factory.py"]),
    # the rest of control/: the controller interface, command playback, and the factory that
    # builds every controller from its file table
    "control": (["src/twipkit/control/base.py", "src/twipkit/control/playback.py",
                 "src/twipkit/control/factory.py"],
                ["tests/test_factory.py", "tests/test_factory_settings.py",
                 "tests/test_stepper.py", "tests/test_config.py"]),
    # the engine's Python: set-up and validation, dispatch, the stepping session, the
    # offline steppers, the law codes, the disturbances (its compiled laws are the hand
    # mutants'); against the engine's fast tests (the conformance matrix would take minutes
    # per mutant): the sensors', estimators' and actuators' tests drive SensorSteps,
    # EstimatorSteps and ActuatorSteps (offline.py), and the two Q-parameterisation tests
    # run the LTI controller's set-up against an independent closed loop
    "engine": (["src/twipkit/sim/engine/setup.py", "src/twipkit/sim/engine/run.py",
                "src/twipkit/sim/engine/loop.py", "src/twipkit/sim/engine/offline.py",
                "src/twipkit/sim/engine/codes.py", "src/twipkit/sim/disturbances.py"],
               ["tests/test_sim_engine.py", "tests/test_engine_laws.py", "tests/test_stepper.py",
                "tests/test_offline.py", "tests/test_engine_jit.py",
                "tests/test_engine_setup.py", "tests/test_sensors.py",
                "tests/test_estimators.py", "tests/test_actuators.py",
                "tests/test_youla.py::test_disturbance_response_matches_an_independent_"
                "closed_loop",
                "tests/test_youla.py::test_the_yaw_loop_opposes_a_yaw_error"]),
    "sweep_statistics": (["src/twipkit/analysis/sweeps/statistics.py"],
                         ["tests/test_sweep_statistics.py",
                          "tests/test_robustness.py::test_wilson_interval_against_hand_"
                          "computation",
                          "tests/test_oracles.py::test_wilson_bounds_are_where_the_score_test_"
                          "stops_rejecting"]),
}
# Per-tick step methods: issue 9 moved every built-in law's tick into compiled code (the
# numba functions of sim/engine/, checked by tests/mutation/hand_mutants.py), so the law
# classes have no per-tick Python left and every mutant mutmut makes is scored (the option
# --tick and the per-tick names that scores before session 5 set apart are gone).
# the critical files, fast enough for CI (.ci/run; docs/mutation.md gives the times): the
# design-spec formulas, the sweep statistics and the actuators' settings
CRITICAL = ("specs", "sweep_statistics", "actuators")
GROUPS["critical"] = ([f for g in CRITICAL for f in GROUPS[g][0]],
                      [t for g in CRITICAL for t in GROUPS[g][1]])

COPY = ("src", "tests", "examples", "docs", "pyproject.toml", "README.md")


def _scratch(work: Path, files: list[str], tests: list[str]) -> None:
    """A copy of the project whose [tool.mutmut] names the group's files and tests."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "mutants")
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, work / name, ignore=ignore)
        else:
            shutil.copy2(src, work / name)
    text = (work / "pyproject.toml").read_text()
    block = re.search(r"^\[tool\.mutmut\]\n(?:(?!^\[).*\n?)*", text, flags=re.M)
    config = ("[tool.mutmut]\n"
              f"only_mutate = {json.dumps(files)}\n"
              'source_paths = ["src/twipkit"]\n'
              f"pytest_add_cli_args_test_selection = {json.dumps(tests)}\n"
              'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
              'also_copy = ["examples", "tests", "docs"]\n')
    text = text.replace(block.group(0), config) if block else text + "\n" + config
    (work / "pyproject.toml").write_text(text)


def _module(name: str) -> str:
    """``twipkit.analysis.metrics.x_iae__mutmut_5`` -> ``twipkit.analysis.metrics``."""
    m = re.match(r"(.+?)\.x[_\u01c1]", name)
    return m.group(1) if m else name


_STRING = re.compile(r"(?:[rbfu]{0,2})(\"[^\"]*\"|'[^']*')")


_DIFFS = """
import json, sys
from mutmut.mutation.diff_apply import find_mutant, get_diff_for_mutant
out = {}
for name in json.load(sys.stdin):
    out[name] = get_diff_for_mutant(name, path=find_mutant(name).path)
json.dump(out, sys.stdout)
"""


def _diffs(work: Path, names: list[str]) -> dict[str, list[str]]:
    """The changed lines (``-old`` / ``+new``) of each mutant, as ``mutmut show`` prints
    them, read in one process (one ``mutmut show`` per survivor took minutes)."""
    if not names:
        return {}
    proc = subprocess.run([sys.executable, "-c", _DIFFS], cwd=work, input=json.dumps(names),
                          capture_output=True, text=True, check=True)
    return {name: [line for line in diff.splitlines()
                   if line[:1] in "-+" and not line.startswith(("---", "+++"))]
            for name, diff in json.loads(proc.stdout).items()}


def _message_only(diff: list[str]) -> bool:
    """True if the mutant changes nothing but string literals (or a raise's message): the
    wording of an error message or a label, which the behaviour tests do not pin."""
    old = [line[1:] for line in diff if line.startswith("-")]
    new = [line[1:] for line in diff if line.startswith("+")]
    if not old or not new:
        return False

    def bare(lines: list[str]) -> str:
        text = " ".join(s.strip() for s in lines)
        text = _STRING.sub("S", text)
        return re.sub(r"Error\((?:S\s*)+\)|Error\(None\)", "Error(S)", text)

    return bare(old) == bare(new)


def _results(work: Path) -> list[tuple[str, str]]:
    """(mutant name, status) for every mutant mutmut has made in ``work``."""
    out = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"],
                         cwd=work, capture_output=True, text=True, check=True).stdout
    return [m.groups() for line in out.splitlines()
            if (m := re.match(r"\s*(\S+): (.+)$", line))]


def _sample(work: Path, env: dict, n: int, seed: int) -> list[str]:
    """Make the mutants (and mutmut's per-test coverage) without running them, then draw n
    of the scored ones. mutmut has no "generate only" command: a run filtered on a name
    that matches nothing generates the mutants and collects the test statistics, then
    stops at its "nothing matches" check (a non-zero exit, expected here)."""
    subprocess.run([sys.executable, "-m", "mutmut", "run", "no-such-mutant"], cwd=work,
                   env=env, capture_output=True, text=True)
    names = sorted(name for name, _ in _results(work))
    if not names:
        raise SystemExit(f"no mutants made in {work}")
    return sorted(random.Random(seed).sample(names, min(n, len(names))))


def _scores(work: Path, only: set[str] | None = None
            ) -> tuple[dict[str, Counter], dict[str, list[str]]]:
    """Per source module: Counter of statuses, and the surviving mutants (their names, with
    ``[message]`` for those that only change string literals, and their changed lines).
    ``only`` (a sample's names) leaves every other mutant out."""
    results = [(name, status) for name, status in _results(work)
               if only is None or name in only]
    diffs = _diffs(work, [name for name, status in results if status != "killed"])
    counts: dict[str, Counter] = defaultdict(Counter)
    survivors: dict[str, list[str]] = defaultdict(list)
    for name, status in results:
        module = _module(name)
        if status != "killed" and _message_only(diffs[name]):
            status = f"{status} [message]"
        counts[module][status] += 1
        if not status.startswith("killed"):
            survivors[module].append(f"{name}: {status}")
            survivors[module] += [f"        {line[:150]}" for line in diffs[name]]
    return counts, survivors


def _wilson(killed: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval of a sample's kill fraction: twipkit's own (the sweep statistics),
    imported from this tree's source."""
    sys.path.insert(0, str(ROOT / "src"))
    from twipkit.analysis.sweeps.statistics import wilson_interval
    return wilson_interval(killed, n)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("group", nargs="?", default="critical")
    parser.add_argument("--list", action="store_true", help="list the groups and exit")
    parser.add_argument("--children", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--work", type=Path, default=None, help="scratch folder")
    parser.add_argument("--fail-under", type=float, default=None, help="per cent")
    parser.add_argument("--sample", type=int, default=None,
                        help="run and score a random sample of this many mutants")
    parser.add_argument("--seed", type=int, default=16, help="the sample's seed")
    parser.add_argument("--names", type=Path, default=None,
                        help="run and score only the mutants named in this file (one a line, "
                             "e.g. a run's survivors, re-checked after new tests)")
    args = parser.parse_args(argv)
    if args.list:
        for name, (files, tests) in GROUPS.items():
            print(f"{name}: {' '.join(files)}  <- {' '.join(tests)}")
        return 0
    files, tests = GROUPS[args.group]
    if args.names and args.sample:
        parser.error("--names and --sample exclude each other")
    # a re-check (--names) gets a folder of its own: the full run's stays for mutmut show
    work = args.work or Path(tempfile.gettempdir()) / (
        f"twipkit-mutation-{args.group}" + ("-names" if args.names else ""))
    _scratch(work, files, tests)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["NUMBA_CACHE_DIR"] = str(work / ".numba-cache")
    chosen = _sample(work, env, args.sample, args.seed) if args.sample else []
    if args.names:
        # the names of a run's survivor listing ("    name: status"; diff lines skipped)
        wanted = {m.group(1) for line in args.names.read_text().splitlines()
                  if (m := re.match(r"\s*(twipkit\.\S+?)(?::|$)", line))}
        made = set(_sample(work, env, 10**9, args.seed))
        missing = sorted(wanted - made)
        if missing:
            # the source changed since the names were taken: a stale list would score
            # other code
            raise SystemExit(f"{len(missing)} named mutants are not made from this source, "
                             f"e.g. {missing[0]}")
        chosen = sorted(wanted)
    run = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children",
                          str(args.children), *chosen], cwd=work, env=env)
    if run.returncode != 0:
        print(f"mutmut run failed (exit {run.returncode}); see {work}", file=sys.stderr)
        return 2
    counts, survivors = _scores(work, set(chosen) if chosen else None)
    total_killed = total = 0
    for module in sorted(counts):
        c = counts[module]
        n = sum(c.values())
        total += n
        total_killed += c["killed"]
        detail = ", ".join(f"{v} {k}" for k, v in sorted(c.items()))
        messages = sum(v for k, v in c.items() if k.endswith("[message]"))
        print(f"{module}: {100 * c['killed'] / n:.1f} % killed ({detail}); "
              f"{100 * c['killed'] / max(n - messages, 1):.1f} % of the mutants that change "
              "more than a message's wording")
        for s in survivors[module]:
            print(f"    {s}")
    score = 100 * total_killed / total if total else 0.0
    sampled = ""
    if args.sample and total:
        lo, hi = _wilson(total_killed, total)
        sampled = (f" (a random sample, seed {args.seed}, of {len(_results(work))} made; "
                   f"the group's score is in [{100 * lo:.1f}, {100 * hi:.1f}] % at 95 %, "
                   "Wilson)")
    print(f"{args.group}: {score:.1f} % of {total} mutants killed{sampled} (scratch: {work})")
    if args.fail_under is not None and score < args.fail_under:
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
