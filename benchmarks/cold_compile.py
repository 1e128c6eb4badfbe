"""Cold compile of the engine's kernels: the first `simulate` in a fresh process with an
empty numba cache, repeated, in wall and CPU time; and the first run of the *other* kernel
after it (cross-kernel).

```
python benchmarks/cold_compile.py [--repeats 3] [--src PATH] [--label NAME] [--out FILE]
                                  [--no-cross]
```

Two first runs, each in a fresh process with its own empty ``NUMBA_CACHE_DIR``:

* ``tick``: Muhammad et al. (2013)'s robot under LQR with an IMU, encoders and a
  complementary filter (the tick kernel, ``benchmarks/run.py``'s ``ENGINE_START``);
* ``block``: the conventional controller with ideal sensing (the block kernel,
  ``benchmarks/run.py``'s ``JIT``);

then, on the tick run's filled cache, the same scenario again (``cached``) and another
combination of laws (PID, Kalman filter, a 500 Hz gyro, tilt sensor, encoders:
``cached_new_combo``). The cross-kernel cases (last repeat; ``--no-cross`` leaves them
out), each a fresh process on the cache the first run left:

* ``block_after_tick`` and ``batch_after_tick`` (40 robots: the parallel block kernel)
  after the tick run;
* ``tick_after_block`` (the new combination above) after the block run, and
  ``tick_right_after_block``, the same started at once on another fresh cache (it waits
  for the background compile rather than compiling its own).

A tree with the background compile (``twipkit.sim.engine.warm``) compiles the other
kernels in a detached background process from the first run on: the cross-kernel runs wait
for it first (``warm.wait_background``), except ``tick_right_after_block``; its CPU time,
from its log, is ``background_cpu_s``. Each row has numba's own account of the entry
points (``stats``: cache hits and misses per kernel; a miss is a compile in that process).
CPU time (user + system of the child process) is the steadier figure on a shared machine:
the compile runs on one thread, and wall time grows with the load. ``--src`` measures
another source tree (its ``src`` folder on ``PYTHONPATH``: a checkout of an older commit,
for a before/after); the result is written to ``benchmarks/cold_compile.json`` (``--out``)
under ``--label``.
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
sys.path.insert(0, str(HERE))

from run import ENGINE_START, JIT  # noqa: E402  (the scripts run.py times)

# appended to each script: numba's account of the three entry points (hits, misses)
_STATS = r"""
import json as _json
from twipkit.sim.engine import compiled as _c, kernel as _k
print("STATS", _json.dumps({n: [sum(d.stats.cache_hits.values()),
                                sum(d.stats.cache_misses.values())]
                            for n, d in (("tick", _k.tick_range), ("block", _c._block_ticks),
                                         ("batch", _c._block_kernel))}))
"""

# the parallel block kernel: 40 robots (two blocks) of JIT's scenario
BATCH = JIT.replace("x0=[0, 0, 0, 0, 0.1, 0])", "x0=[[0, 0, 0, 0, 0.1, 0]] * 40)")

# wait for a background compile on this cache (a tree without one: nothing to wait for)
_WAIT = r"""
try:
    from twipkit.sim.engine import warm
except ImportError:
    pass
else:
    warm.wait_background(900.0)
    import pathlib
    d = warm.cache_dir()
    log = pathlib.Path(d, "twipkit-precompile.log") if d else None
    if log is not None and log.exists():
        print("BACKGROUND", log.read_text().replace("\n", " | "))
"""


def _child(script: str, env: dict[str, str]) -> dict[str, Any]:
    """The first simulate's seconds, the process's CPU seconds, the kernel that ran and
    numba's cache hits / misses of each entry point."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", script + _STATS], capture_output=True,
                          text=True, check=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    lines = proc.stdout.splitlines()
    words = lines[0].split()
    stats = json.loads(next(ln for ln in lines if ln.startswith("STATS "))[6:])
    # ENGINE_START prints the kernel third; JIT (the block kernel) prints none
    kernel = words[2] if len(words) > 2 else "compiled-block"
    return {"first_simulate_s": float(words[0]), "process_cpu_s": cpu, "kernel": kernel,
            "stats": stats}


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
    print(f"  {label}: first simulate {row['first_simulate_s']:.2f} s, process CPU "
          f"{row['process_cpu_s']:.2f} s ({row['kernel']}; numba hits/misses "
          f"{row['stats']})", flush=True)


def measure(repeats: int, src: str | None, cross: bool = True) -> dict[str, Any]:
    """The cold runs, ``repeats`` times each (a fresh empty cache each time), the cached
    ones on the last tick run's cache, and the cross-kernel ones (module docstring)."""
    env0 = dict(os.environ)
    if src is not None:
        env0["PYTHONPATH"] = str(Path(src).resolve() / "src")
    out: dict[str, Any] = {"tick": [], "block": []}
    for r in range(repeats):
        last = r == repeats - 1
        for name, script in (("tick", ENGINE_START.format(kind="a")), ("block", JIT)):
            with tempfile.TemporaryDirectory() as cache:
                env = {**env0, "NUMBA_CACHE_DIR": cache}
                row = _child(script, env)
                out[name].append(row)
                _show(f"{name} #{r + 1}", row)
                if not last:
                    _background(env)        # (before its cache goes)
                    continue
                if name == "tick":
                    for label, kind in (("cached", "a"), ("cached_new_combo", "b")):
                        out[label] = _child(ENGINE_START.format(kind=kind), env)
                        _show(label, out[label])
                    if cross:
                        out["background_cpu_s_after_tick"] = _background(env)
                        for label, script2 in (("block_after_tick", JIT),
                                               ("batch_after_tick", BATCH)):
                            out[label] = _child(script2, env)
                            _show(label, out[label])
                elif cross:
                    out["background_cpu_s_after_block"] = _background(env)
                    out["tick_after_block"] = _child(ENGINE_START.format(kind="b"), env)
                    _show("tick_after_block", out["tick_after_block"])
        if last and cross:
            with tempfile.TemporaryDirectory() as cache:
                env = {**env0, "NUMBA_CACHE_DIR": cache}
                _child(JIT, env)
                row = _child(ENGINE_START.format(kind="b"), env)
                out["tick_right_after_block"] = row
                _show("tick_right_after_block", row)
                _background(env)
    for name in ("tick", "block"):
        for key in ("first_simulate_s", "process_cpu_s"):
            vals = [row[key] for row in out[name]]
            out[f"{name}_{key}_range"] = [min(vals), max(vals)]
            out[f"{name}_{key}_median"] = statistics.median(vals)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--src", default=None, help="another source tree (its src/ is used)")
    ap.add_argument("--label", default="this tree")
    ap.add_argument("--out", default=str(HERE / "cold_compile.json"))
    ap.add_argument("--no-cross", action="store_true", help="leave out the cross-kernel runs")
    args = ap.parse_args()
    load = os.getloadavg()
    res = measure(args.repeats, args.src, cross=not args.no_cross)
    res["load_average_at_start"] = load
    res["load_average_at_end"] = os.getloadavg()
    path = Path(args.out)
    data = json.loads(path.read_text()) if path.exists() else {}
    data[args.label] = res
    path.write_text(json.dumps(data, indent=2))
    for name in ("tick", "block"):
        lo, hi = res[f"{name}_process_cpu_s_range"]
        wlo, whi = res[f"{name}_first_simulate_s_range"]
        print(f"{args.label}: {name} kernel cold: CPU {lo:.1f}-{hi:.1f} s, first simulate "
              f"{wlo:.1f}-{whi:.1f} s wall (load {load[0]:.1f})")
    for key in ("block_after_tick", "batch_after_tick", "tick_after_block",
                "tick_right_after_block"):
        if key in res:
            row = res[key]
            print(f"{args.label}: {key}: first simulate {row['first_simulate_s']:.2f} s, "
                  f"CPU {row['process_cpu_s']:.2f} s")


if __name__ == "__main__":
    main()
