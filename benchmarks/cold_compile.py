"""Cold compile of the engine's tick kernel: the first `simulate` in a fresh process with an
empty numba cache, repeated, in wall and CPU time, for this tree and others side by side.

```
python benchmarks/cold_compile.py [--repeats 3] [--src PATH ...] [--label NAME] [--out FILE]
```

Each run is a fresh process on its own empty ``NUMBA_CACHE_DIR`` running
``benchmarks/run.py``'s ``ENGINE_START`` (Muhammad et al. (2013)'s robot under LQR with an
IMU, encoders and a complementary filter), as ``run.py``'s empty-cache case does, the
background compile on (``twipkit.sim.engine.warm``: started at the engine's import, it
compiles the tick kernel's laws from the end of their compile order while the run works
forward). After each run the script waits for the background process (its CPU from its log,
``twipkit-precompile.log``). On the last round each tree also runs the same scenario on the
filled cache (``cached``) and another combination of laws (PID, Kalman filter, a 500 Hz gyro,
tilt sensor, encoders: ``cached_new_combo``).

``--src`` adds another source tree (its ``src`` folder on ``PYTHONPATH``: a checkout of
another commit, for a before/after); the trees run in turn in each round (A B, then B A), so
that a change of the machine's load falls on both. CPU time (user + system of the run's
process) is the steadier figure on a shared machine: the compile runs on one thread, and
wall time grows with the load. The result goes to ``benchmarks/cold_compile.json``
(``--out``) under ``--label`` (the entries of earlier sessions stay), one row per tree.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from run import ENGINE_START  # noqa: E402  (the script run.py times)

# appended to the script: numba's account of the tick kernel (cache hits, misses)
_STATS = r"""
import json as _json
from twipkit.sim.engine import kernel as _k
print("STATS", _json.dumps([sum(_k.tick_range.stats.cache_hits.values()),
                            sum(_k.tick_range.stats.cache_misses.values())]))
"""

# wait for a background compile on this cache; print its log
_WAIT = r"""
from twipkit.sim.engine import warm
warm.wait_background(900.0)
import pathlib
d = warm.cache_dir()
log = pathlib.Path(d, "twipkit-precompile.log") if d else None
if log is not None and log.exists():
    print("BACKGROUND", log.read_text().replace("\n", " | "))
"""


def _child(script: str, env: dict[str, str]) -> dict[str, Any]:
    """The first simulate's seconds, the process's CPU seconds, the kernel that ran and
    numba's cache hits / misses of the tick kernel."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", script + _STATS], capture_output=True,
                          text=True, check=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    lines = proc.stdout.splitlines()
    first, _, kernel = lines[0].split()
    stats = json.loads(next(ln for ln in lines if ln.startswith("STATS "))[6:])
    return {"first_simulate_s": float(first), "process_cpu_s": cpu, "kernel": kernel,
            "tick_hits_misses": stats, "load": os.getloadavg()[0]}


def _background(env: dict[str, str]) -> float | None:
    """Wait for the background compile on ``env``'s cache; its CPU seconds (its log)."""
    proc = subprocess.run([sys.executable, "-c", _WAIT], capture_output=True, text=True,
                          check=True, env=env)
    total = None
    for line in proc.stdout.splitlines():
        if line.startswith("BACKGROUND"):
            for part in line.split("|"):
                if "done, process CPU" in part:
                    total = (total or 0.0) + float(part.split("CPU")[1].split()[0])
    return total


def _show(label: str, row: dict[str, Any]) -> None:
    bg = row.get("background_cpu_s")
    print(f"  {label}: first simulate {row['first_simulate_s']:.2f} s, process CPU "
          f"{row['process_cpu_s']:.2f} s" + ("" if bg is None else f", background {bg:.2f} s")
          + f" ({row['kernel']}; tick kernel hits/misses {row['tick_hits_misses']}; load "
          f"{row['load']:.1f})", flush=True)


def measure(repeats: int, trees: list[Path]) -> dict[str, Any]:
    """The cold runs of every tree, ``repeats`` rounds (a fresh empty cache each run, the
    trees in turn), and the cached ones on each tree's last cache (module docstring)."""
    out: dict[str, Any] = {str(t): {"cold": []} for t in trees}
    for r in range(repeats):
        last = r == repeats - 1
        for tree in trees if r % 2 == 0 else trees[::-1]:
            env = {**os.environ, "PYTHONPATH": str(tree / "src")}
            for key in ("TWIPKIT_PRECOMPILE", "TWIPKIT_PRECOMPILE_WORKER"):
                env.pop(key, None)
            res = out[str(tree)]
            with tempfile.TemporaryDirectory() as cache:
                env["NUMBA_CACHE_DIR"] = cache
                row = _child(ENGINE_START.format(kind="a"), env)
                row["background_cpu_s"] = _background(env)   # (before its cache goes)
                res["cold"].append(row)
                _show(f"{tree.name} cold #{r + 1}", row)
                if last:
                    for label, kind in (("cached", "a"), ("cached_new_combo", "b")):
                        res[label] = _child(ENGINE_START.format(kind=kind), env)
                        _show(f"{tree.name} {label}", res[label])
    for res in out.values():
        for key in ("first_simulate_s", "process_cpu_s", "background_cpu_s"):
            vals = [row[key] for row in res["cold"] if row[key] is not None]
            if vals:
                res[f"{key}_range"] = [min(vals), max(vals)]
                res[f"{key}_median"] = statistics.median(vals)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--src", action="append", default=[],
                    help="another source tree (its src/ is used); may be given again")
    ap.add_argument("--label", default="this tree")
    ap.add_argument("--out", default=str(HERE / "cold_compile.json"))
    args = ap.parse_args()
    trees = [ROOT] + [Path(s).resolve() for s in args.src]
    load = os.getloadavg()
    res = measure(args.repeats, trees)
    path = Path(args.out)
    data = json.loads(path.read_text()) if path.exists() else {}
    data[args.label] = {"load_average_at_start": load, "load_average_at_end": os.getloadavg(),
                        "trees": res}
    path.write_text(json.dumps(data, indent=2))
    for tree, r in res.items():
        lo, hi = r["process_cpu_s_range"]
        wlo, whi = r["first_simulate_s_range"]
        bg = r.get("background_cpu_s_range")
        print(f"{tree}: cold CPU {lo:.1f}-{hi:.1f} s (median {r['process_cpu_s_median']:.1f})"
              + ("" if bg is None else f", background {bg[0]:.1f}-{bg[1]:.1f} s")
              + f", first simulate {wlo:.1f}-{whi:.1f} s wall; cached "
              f"{r['cached']['first_simulate_s']:.2f} s, new combination "
              f"{r['cached_new_combo']['first_simulate_s']:.2f} s (load {load[0]:.1f} at "
              f"the start)")


if __name__ == "__main__":
    main()
