"""Cold compile of the engine's kernels: the first `simulate` in a fresh process with an
empty numba cache, repeated, in wall and CPU time.

```
python benchmarks/cold_compile.py [--repeats 3] [--src PATH] [--label NAME] [--out FILE]
```

Two first runs, each in a fresh process with its own empty ``NUMBA_CACHE_DIR``:

* ``tick``: Muhammad et al. (2013)'s robot under LQR with an IMU, encoders and a
  complementary filter (the tick kernel, ``benchmarks/run.py``'s ``ENGINE_START``);
* ``block``: the conventional controller with ideal sensing (the block kernel,
  ``benchmarks/run.py``'s ``JIT``);

then, on the tick run's filled cache, the same scenario again (``cached``) and another
combination of laws (PID, Kalman filter, a 500 Hz gyro, tilt sensor, encoders:
``cached_new_combo``). CPU time (user + system of the child process) is the steadier
figure on a shared machine: the compile runs on one thread, and wall time grows with the
load. ``--src`` measures another source tree (its ``src`` folder on ``PYTHONPATH``: a
checkout of an older commit, for a before/after); the result is written to
``benchmarks/cold_compile.json`` (``--out``) under ``--label``.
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


def _child(script: str, env: dict[str, str]) -> tuple[float, float, str]:
    """(seconds of the first simulate, CPU seconds of the process, the kernel that ran)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    words = proc.stdout.split()
    # ENGINE_START prints the kernel third; JIT (the block kernel) prints none
    kernel = words[2] if len(words) > 2 and words[1] != "ASM" else "compiled-block"
    return float(words[0]), cpu, kernel


def measure(repeats: int, src: str | None) -> dict[str, Any]:
    """The cold runs, ``repeats`` times each (a fresh empty cache each time), and the
    cached ones on the last tick run's cache."""
    env0 = dict(os.environ)
    if src is not None:
        env0["PYTHONPATH"] = str(Path(src).resolve() / "src")
    out: dict[str, Any] = {"tick": [], "block": []}
    for r in range(repeats):
        for name, script in (("tick", ENGINE_START.format(kind="a")), ("block", JIT)):
            with tempfile.TemporaryDirectory() as cache:
                env = {**env0, "NUMBA_CACHE_DIR": cache}
                first, cpu, kernel = _child(script, env)
                out[name].append({"first_simulate_s": first, "process_cpu_s": cpu,
                                  "kernel": kernel})
                print(f"  {name} #{r + 1}: first simulate {first:.2f} s, "
                      f"process CPU {cpu:.2f} s ({kernel})", flush=True)
                if name == "tick" and r == repeats - 1:
                    for label, kind in (("cached", "a"), ("cached_new_combo", "b")):
                        first, cpu, kernel = _child(ENGINE_START.format(kind=kind), env)
                        out[label] = {"first_simulate_s": first, "process_cpu_s": cpu,
                                      "kernel": kernel}
                        print(f"  {label}: first simulate {first:.2f} s, process CPU "
                              f"{cpu:.2f} s", flush=True)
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
    args = ap.parse_args()
    load = os.getloadavg()
    res = measure(args.repeats, args.src)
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


if __name__ == "__main__":
    main()
