"""Environment throughput (issue 14), side by side in one run:

    python benchmarks/envs.py            # about a minute on 2 cores
    python benchmarks/envs.py --quick    # fewer steps

* twipkit's native vector environment (``twipkit.envs.TwipVectorEnv``, task balance, the
  default Balance-v0 scenario: muhammad2013 at 100 Hz, RK4 at 5 ms), N robots in one engine
  ``Stepper`` call per step, random actions, autoreset (a robot falls most steps: each
  autoreset is one more engine call); the same driven by its LQR design (no falls); and
  its ``Stepper`` alone with the same commands (the env's own overhead is the rest);
* Gymnasium's ``SyncVectorEnv`` of the single ``twipkit/Balance-v0`` (N Python envs);
* MuJoCo stepping the exported model of the same robot (``twip export mjcf``), one
  ``MjData`` per robot stepped in a Python loop (10 ms of simulated time per env-step: 100
  steps of the default 0.1 ms timestep, and 10 steps of 1 ms, MuJoCo's usual, less accurate
  setting).

One env-step = one 10 ms control tick of one robot. Writes ``benchmarks/envs.json`` and
prints the table (median of three repeats; ratios within one run). Target: >= 1e6
env-steps/s for the vector environment at N = 1,024.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np


def _median_rate(fn, steps: int, n: int, repeats: int = 3) -> float:
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        rates.append(steps * n / (time.perf_counter() - t0))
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


def stepper_alone(n: int, steps: int) -> float:
    """The engine's part of a vector-env step: the same Stepper, commands given, no
    observation, reward or autoreset (the env-side overhead is the difference)."""
    from twipkit.envs import TwipVectorEnv

    venv = TwipVectorEnv(n, task="balance")
    venv.reset(seed=0)
    stepper, scale = venv.core.stepper, venv.core.max_command
    rng = np.random.default_rng(0)
    commands = rng.uniform(-0.1, 0.1, (steps, n, 2)) * scale
    stepper.advance(commands[0])

    def run(k: int) -> None:
        for j in range(k):
            stepper.advance(commands[j])

    return _median_rate(run, steps, n)


def vector_env_upright(n: int, steps: int) -> float:
    """The vector env driven by its LQR design (robots stay up: no autoresets)."""
    from twipkit.config.assembly import build_model
    from twipkit.control.factory import build_controller
    from twipkit.envs import TwipVectorEnv

    venv = TwipVectorEnv(n, task="balance")
    core = venv.core
    lqr = build_controller(build_model(core.scenario), {"kind": "lqr", **core.scenario.
                                                        controller["options"]},
                           core.scenario.dt)
    K = lqr.design.K / core.max_command          # u = -K x, as actions in [-1, 1]
    obs, _ = venv.reset(seed=0)

    def policy(o: np.ndarray) -> np.ndarray:
        return np.clip(-(o @ K.T), -1.0, 1.0)

    state = {"obs": obs}

    def run(k: int) -> None:
        for _ in range(k):
            state["obs"], *_ = venv.step(policy(state["obs"]))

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
        ("twipkit TwipVectorEnv (one Stepper call)", n, vector_env(n, steps)),
        ("  the same, LQR actions (no autoresets)", n, vector_env_upright(n, steps)),
        ("  its Stepper alone (no env-side work)", n, stepper_alone(n, steps)),
        ("gymnasium SyncVectorEnv of Balance-v0", n, sync_vector_env(n, max(2, steps // 20))),
        ("MuJoCo, exported model, 0.1 ms steps", 64, mujoco_export(64, max(2, steps // 10),
                                                                   1e-4)),
        ("MuJoCo, exported model, 1 ms steps", 64, mujoco_export(64, max(2, steps // 10),
                                                                 1e-3)),
    ]
    base = rows[0][2]
    print(f"{'simulator':45s} {'N':>6s} {'env-steps/s':>12s} {'vector env / this':>18s}")
    for name, count, rate in rows:
        print(f"{name:45s} {count:6d} {rate:12.3g} {base / rate:18.2f}")
    verdict = "met" if base >= 1e6 else "NOT met"
    print(f"target >= 1e6 env-steps/s at N = 1,024: {verdict} ({base:.3g})")
    out = {"machine": platform.platform(), "processor": platform.processor(),
           "quick": args.quick,
           "rows": [{"simulator": a, "n": b, "env_steps_per_s": c} for a, b, c in rows],
           "target_env_steps_per_s": 1e6, "target_met": base >= 1e6}
    Path(__file__).with_name("envs.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
