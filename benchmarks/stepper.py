"""Stepper throughput (issue 9): the vector environment and the raw per-call cost.

    python benchmarks/stepper.py            # about a minute on 2 cores
    python benchmarks/stepper.py --quick

* ``TwipVectorEnv`` (task balance, the default Balance-v0 scenario: muhammad2013 at
  100 Hz, RK4 at 5 ms), N = 1,000 and 10,000 robots, one ``Stepper.advance`` per step,
  random actions, autoreset: env-steps/s (one env-step = one 10 ms tick of one robot);
* ``Stepper.advance`` alone for one robot and one tick with given commands (the per-call
  cost: argument dispatch, one kernel call), and with the Stepper's own LQR over 100 ticks
  in one call.

Prints the table (median of three repeats) and writes ``benchmarks/stepper.json``. To
compare two versions, run this file under each (``PYTHONPATH=.../src``) on the same machine
one after the other; the figures only compare within one machine and load.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np


def _median(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def vector_env(n: int, steps: int) -> float:
    from twipkit.envs import TwipVectorEnv

    venv = TwipVectorEnv(n, task="balance")
    venv.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, (steps, n, 2))
    venv.step(actions[0])                               # warm-up (compiles once)

    def run() -> None:
        for j in range(steps):
            venv.step(actions[j])

    return steps * n / _median(run)


def per_call(calls: int) -> tuple[float, float]:
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim.engine import Stepper

    model = load_model("muhammad2013")
    s = Stepper(model, dt=0.01, x0=np.zeros(6))
    u = np.zeros((1, 2))
    s.advance(u)

    def given() -> None:
        for _ in range(calls):
            s.advance(u)

    lqr = build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}}, 0.01)
    c = Stepper(model, lqr, x0=[0, 0, 0, 0, 0.05, 0])
    c.advance(ticks=100)

    def own() -> None:
        for _ in range(max(1, calls // 100)):
            c.advance(ticks=100)

    return _median(given) / calls, _median(own) / max(1, calls // 100)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    steps = 10 if args.quick else 50
    rows = {}
    for n in (1000, 10000):
        rows[f"vector_env_{n}"] = vector_env(n, steps if n == 1000 else max(2, steps // 5))
    call_s, own_s = per_call(200 if args.quick else 2000)
    print(f"{'case':52s} {'figure':>14s}")
    for n in (1000, 10000):
        print(f"{'TwipVectorEnv balance, N = ' + format(n, ','):52s} "
              f"{rows[f'vector_env_{n}']:10.3g} env-steps/s")
    print(f"{'Stepper.advance(commands), 1 robot, 1 tick':52s} {call_s * 1e6:10.1f} us/call")
    print(f"{'Stepper.advance(ticks=100), own LQR, 1 robot':52s} {own_s * 1e6:10.1f} us/call")
    out = {"machine": platform.platform(), "quick": args.quick, **rows,
           "advance_commands_s_per_call": call_s, "advance_100_own_s_per_call": own_s,
           "target_env_steps_per_s": 1e6}
    Path(__file__).with_name("stepper.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
