"""Where the realistic batch's tick goes (issue 9): the tick kernel on one thread.

    python benchmarks/realistic_profile.py [--robots 4096] [--rounds 9]

Runs ``run.py``'s realistic batch (Muhammad et al. (2013)'s robot under LQR, an IMU with
per-robot noise streams, 1024-count encoders, a complementary filter; 200 ticks) through
the compiled tick kernel (``kernel.tick_range``) on this thread, as ``simulate`` calls it,
and again with parts of the scenario switched off in the kernel's own arrays: the sensors'
noise (no normals drawn), the sensors, the sensors and the estimator, and each sensor alone
(the accelerometer with the derivative it senses). Each variant's CPU
time (``time.thread_time``) per robot-tick is the best of ``--rounds`` interleaved rounds
(benchmarks/README.md, "How the ratios are measured"); the differences are the parts'
costs. Without noise the robots' runs differ only by the noise; without sensors the
estimator reads held zeros, so the robots' runs differ (the costs of the remaining laws do
not depend on the states). A profile, not a target: nothing here is asserted.
"""

from __future__ import annotations

import argparse
import copy
import inspect
import os
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

import run as bench  # noqa: E402  (benchmarks/run.py)

TICKS = 200


def _kernel_args(n: int) -> tuple[Any, list[str]]:
    """The tick kernel's arguments of the realistic batch's run (its longest call), copied
    before the call, and their names."""
    from twipkit.sim.engine import kernel, simulate

    cfg = bench._realistic_setup(n)
    calls: list[tuple[Any, ...]] = []
    original = kernel.tick_kernel

    def record(*args: Any, **kw: Any) -> None:
        calls.append(copy.deepcopy(args))
        original(*args, **kw)

    kernel.tick_kernel = record
    try:
        simulate(cfg["model"], cfg["ctrl"], sensors=cfg["sensors"](), estimator=cfg["est"],
                 duration=TICKS * bench.DT, x0=cfg["x0"], record_every=TICKS)
    finally:
        kernel.tick_kernel = original
    names = list(inspect.signature(kernel.tick_range.py_func).parameters)[2:]
    return max(calls, key=lambda a: a[1] - a[0]), names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, default=4096)
    ap.add_argument("--rounds", type=int, default=9)
    opts = ap.parse_args()
    from twipkit.sim.engine import kernel
    from twipkit.sim.engine import layout as L

    n = opts.robots
    args, names = _kernel_args(n)
    at = {name: i for i, name in enumerate(names)}

    def noise_off(a: list[Any]) -> None:
        a[at["SC"]][:, L.SC_NOISY] = 0.0

    def sensors_off(a: list[Any]) -> None:
        a[at["ints"]][7] = 0            # tick_range's ``sensors`` switch

    def estimator_off(a: list[Any]) -> None:
        sensors_off(a)
        a[at["ints"]][6] = L.EST_GIVEN  # the estimate left as it is (XH)

    def sensor_off(kind: int) -> Any:
        def off(a: list[Any]) -> None:
            a[at["SC"]][kind, L.SC_PRESENT] = 0.0
            if kind == L.S_ACC:
                a[at["ints"]][8] = 0    # ``need_xdot``: nor the derivative it senses
        return off

    variants = {"realistic": None, "without noise": noise_off, "without sensors": sensors_off,
                "without sensors and estimator": estimator_off,
                "without the accelerometer": sensor_off(L.S_ACC),
                "without the gyro": sensor_off(L.S_GYRO),
                "without the encoders": sensor_off(L.S_ENC)}
    best = dict.fromkeys(variants, float("inf"))
    names_v = list(variants)
    load0 = os.getloadavg()
    for r in range(opts.rounds):
        for name in (names_v if r % 2 == 0 else names_v[::-1]):
            a = list(copy.deepcopy(args))
            if variants[name] is not None:
                variants[name](a)
            t0 = time.thread_time()
            kernel.tick_range(0, n, *a, *kernel.work_arrays(),
                              kernel.complete_build(a[7]))
            best[name] = min(best[name], time.thread_time() - t0)
    per = {k: v * 1e9 / (n * (args[1] - args[0])) for k, v in best.items()}
    print(f"realistic batch, {n} robots, {TICKS} ticks, tick kernel on one thread: CPU ns per "
          f"robot-tick, best of {opts.rounds} interleaved rounds")
    for k, v in per.items():
        print(f"  {k:32s} {v:7.1f}")
    r = per["realistic"]
    print(f"  noise {r - per['without noise']:.1f}, sensors (their noise and the "
          f"accelerometer's derivative included) "
          f"{r - per['without sensors']:.1f}, estimator "
          f"{per['without sensors'] - per['without sensors and estimator']:.1f}, the rest "
          f"(reference, controller, actuator, plant, record) "
          f"{per['without sensors and estimator']:.1f}")
    print("  each sensor with its noise: " + ", ".join(
        f"{k.removeprefix('without the ')} {r - per[k]:.1f}" for k in per
        if k.startswith("without the ")) + " (the accelerometer's with its derivative)")
    print(f"load average {[round(v, 2) for v in load0]} -> "
          f"{[round(v, 2) for v in os.getloadavg()]}")


if __name__ == "__main__":
    main()
