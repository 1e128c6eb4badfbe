"""Environment throughput (issue 14), side by side in one run:

    python benchmarks/envs.py            # about a minute on 2 cores
    python benchmarks/envs.py --quick    # fewer steps

* twipkit's native vector environment (``twipkit.envs.TwipVectorEnv``, task balance, the
  default Balance-v0 scenario: muhammad2013 at 100 Hz, RK4 at 5 ms), N robots in one engine
  ``Stepper`` call per step: random actions with autoreset (fallen robots stay frozen until
  the next step resets them, and each autoreset is one more engine call); driven by its LQR
  design (every robot up: the realistic load, and the target's row); and that env's
  ``Stepper`` alone given the same commands (the env's own overhead is the difference);
* Gymnasium's ``SyncVectorEnv`` of the single ``twipkit/Balance-v0`` (N Python envs);
* MuJoCo stepping the exported model of the same robot (``twip export mjcf``), one
  ``MjData`` per robot stepped in a Python loop (10 ms of simulated time per env-step: 100
  steps of the default 0.1 ms timestep, and 10 steps of 1 ms, MuJoCo's usual, less accurate
  setting).

One env-step = one 10 ms control tick of one robot. Writes ``benchmarks/envs.json`` and
prints the table (median of three repeats; ratios within one run), with the rate per second
of wall time and per second of this process's CPU time (on a shared machine the second is
what a quiet one would show). Target: >= 1e6
env-steps/s for the vector environment at N = 1,024.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

CPU_RATES: dict[int, float] = {}
"""Per row (by call order): env-steps per second of this process's CPU time (all its
threads), the rate a quiet machine would show where the wall clock is shared."""


def _median_rate(fn, steps: int, n: int, repeats: int = 3) -> float:
    rates, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(steps)
        rates.append(steps * n / (time.perf_counter() - t0))
        cpu.append(steps * n / max(time.process_time() - c0, 1e-9))
    CPU_RATES[len(CPU_RATES)] = statistics.median(cpu)
    return statistics.median(rates)


def vector_env(n: int, steps: int) -> float:
    from twipkit.envs import TwipVectorEnv

    venv = TwipVectorEnv(n, task="balance")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.1, 0.1, (steps, n, 2))
    venv.step(actions[0])                               # warm-up

    def run(k: int) -> None:
        for j in range(k):
            venv.step(actions[j])

    return _median_rate(run, steps, n)


def _lqr_gain(core) -> np.ndarray:
    """The scenario's LQR design as an action gain: action = clip(-K x)."""
    from twipkit.config.assembly import build_model
    from twipkit.control.factory import build_controller

    lqr = build_controller(build_model(core.scenario),
                           {"kind": "lqr", **core.scenario.controller["options"]},
                           core.scenario.dt)
    return lqr.design.K / core.max_command


def vector_env_upright(n: int, steps: int) -> float:
    """The vector env driven by its LQR design: every robot stays up (no autoresets, none
    frozen), the realistic load."""
    from twipkit.envs import TwipVectorEnv

    venv = TwipVectorEnv(n, task="balance")
    K = _lqr_gain(venv.core)
    state = {"obs": venv.reset(seed=0)[0]}

    def run(k: int) -> None:
        for _ in range(k):
            state["obs"], *_ = venv.step(np.clip(-(state["obs"] @ K.T), -1.0, 1.0))

    return _median_rate(run, steps, n)


def stepper_upright(n: int, steps: int) -> float:
    """The engine's part of the row above: the env's own Stepper given the same LQR
    commands, with no observation, reward or autoreset work."""
    from twipkit.envs import TwipVectorEnv

    venv = TwipVectorEnv(n, task="balance")
    venv.reset(seed=0)
    core = venv.core
    K, stepper = _lqr_gain(core) * core.max_command, core.stepper

    def run(k: int) -> None:
        for _ in range(k):
            stepper.advance(np.clip(-(stepper.state @ K.T), -core.max_command,
                                    core.max_command))

    return _median_rate(run, steps, n)


def sync_vector_env(n: int, steps: int) -> float:
    import gymnasium as gym

    import twipkit.envs  # noqa: F401

    venv = gym.vector.SyncVectorEnv([lambda: gym.make("twipkit/Balance-v0")
                                     for _ in range(n)])
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.1, 0.1, (steps, n, 2)).astype(np.float32)

    def run(k: int) -> None:
        for j in range(k):
            venv.step(actions[j])

    return _median_rate(run, steps, n)


def mujoco_export(n: int, steps: int, timestep: float) -> float:
    import mujoco

    from twipkit.export.mjcf import MjcfOptions, mjcf_xml, set_twip_state

    model = mujoco.MjModel.from_xml_string(mjcf_xml(
        "muhammad2013", options=MjcfOptions(timestep=timestep, solref=(2 * timestep, 1.0))))
    datas = [mujoco.MjData(model) for _ in range(n)]
    for d in datas:
        set_twip_state(model, d, np.array([0, 0, 0, 0, 0.05, 0]))
    per_tick = round(0.01 / timestep)
    rng = np.random.default_rng(0)

    def run(k: int) -> None:
        for _ in range(k):
            u = rng.uniform(-1.0, 1.0, (n, 2))
            for d, ui in zip(datas, u):
                d.ctrl[:] = ui
                mujoco.mj_step(model, d, nstep=per_tick)

    return _median_rate(run, steps, n)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 1024
    steps = 20 if args.quick else 100
    rows = [
        ("twipkit TwipVectorEnv, random actions", n, vector_env(n, steps)),
        ("twipkit TwipVectorEnv, LQR actions (all up)", n, vector_env_upright(n, steps)),
        ("  its Stepper alone, same commands", n, stepper_upright(n, steps)),
        ("gymnasium SyncVectorEnv of Balance-v0", n, sync_vector_env(n, max(2, steps // 20))),
        ("MuJoCo, exported model, 0.1 ms steps", 64, mujoco_export(64, max(2, steps // 10),
                                                                   1e-4)),
        ("MuJoCo, exported model, 1 ms steps", 64, mujoco_export(64, max(2, steps // 10),
                                                                 1e-3)),
    ]
    base = rows[1][2]
    print(f"{'simulator':45s} {'N':>6s} {'env-steps/s':>12s} {'per CPU-s':>10s} "
          f"{'LQR row / this':>15s}")
    for i, (name, count, rate) in enumerate(rows):
        print(f"{name:45s} {count:6d} {rate:12.3g} {CPU_RATES[i]:10.3g} "
              f"{base / rate:15.2f}")
    verdict = "met" if base >= 1e6 else "NOT met"
    print(f"target >= 1e6 env-steps/s at N = 1,024: {verdict} ({base:.3g})")
    out = {"machine": platform.platform(), "processor": platform.processor(),
           "quick": args.quick,
           "load_average": list(os.getloadavg()),
           "rows": [{"simulator": a, "n": b, "env_steps_per_s": c,
                     "env_steps_per_cpu_s": CPU_RATES[i]}
                    for i, (a, b, c) in enumerate(rows)],
           "target_env_steps_per_s": 1e6, "target_met": base >= 1e6}
    Path(__file__).with_name("envs.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
