"""Firmware export figures for every example scenario: SIL agreement, PIL cycles, flash, RAM.

    python benchmarks/firmware.py            # whole runs, about 5-10 minutes on 2 cores
    python benchmarks/firmware.py --quick    # 2 s runs

For each example scenario: the exported library (host gcc) in the engine's closed loop over
the scenario's whole duration, double and float, against the Python laws run beside it on the
same readings (tests/test_export_firmware.py defines the error: the largest command
difference over the run as a fraction of the run's largest command); then the float library
on the ATmega328P in simavr on 200 recorded ticks (cycles per twip_step, measured), and the
flash / static RAM of the library, and of the Arduino sketch with its drivers and the Arduino
core where the scenario can be exported to the Arduino. Writes benchmarks/firmware.json and
prints the README's table.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from twipkit.analysis.metrics import simulation_metrics  # noqa: E402
from twipkit.config.assembly import run_scenario  # noqa: E402
from twipkit.errors import ConfigError  # noqa: E402
from twipkit.export.firmware import build_laws, export_firmware, library_for  # noqa: E402
from twipkit.export.pil import measure_budget  # noqa: E402
from twipkit.export.sil import load_exported, run_with_firmware  # noqa: E402
from twipkit.sim.scenario import load_scenario  # noqa: E402

SCENARIOS = ["arduino_pd", "arduino_lqr", "lee_kaist_lqr", "muhammad2013_conventional",
             "muhammad2013_lqr", "muhammad2013_pid", "muhammad2013_pole_placement",
             "muhammad2013_qparam", "muhammad2013_scheduled"]


def _err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name in SCENARIOS:
            path = ROOT / "examples" / f"{name}.toml"
            spec = load_scenario(path)
            if args.quick:
                spec = spec.with_duration(min(spec.duration, 2.0))
            row: dict = {"scenario": name, "duration": spec.duration,
                         "rate_hz": 1.0 / spec.dt}
            for precision in ("double", "float"):
                out = work / f"{name}-{precision}"
                export_firmware(path, out, precision=precision)
                lib = load_exported(out, work / f"b-{name}-{precision}")
                t0 = time.perf_counter()
                _, rec = run_with_firmware(spec, lib, shadow=True,
                                           sync=name.endswith("qparam"))
                a = rec.arrays()
                row[f"sil_{precision}"] = _err(a["c_command"], a["py_command"])
                row[f"sil_{precision}_seconds"] = time.perf_counter() - t0
                if precision == "double":
                    c_run, _ = run_with_firmware(spec, lib)
                    py_run = run_scenario(spec)
                    cm, pm = simulation_metrics(c_run), simulation_metrics(py_run)
                    row["status"] = cm["status"]
                    row["metrics_status_equal"] = cm["status"] == pm["status"]
                    row["command_rms_rel_diff"] = abs(cm["command_rms"] - pm["command_rms"]) \
                        / pm["command_rms"]
                    row["state_max_abs_diff"] = float(np.max(np.abs(c_run.states
                                                                     - py_run.states)))
                    row["ticks"] = len(a["c_command"])
            laws = build_laws(path)
            try:
                out = work / f"{name}-arduino"
                export_firmware(path, out, target="arduino")
                row["arduino"] = True
            except ConfigError as exc:
                out = work / f"{name}-float"
                row["arduino"] = False
                row["arduino_refused"] = str(exc).split(": ", 2)[-1]
            budget = measure_budget(laws, out, library_for(laws, "float"))
            budget.pop("lines", None)
            row["pil"] = budget
            rows.append(row)
            print(f"{name}: SIL double {row['sil_double']:.2g}, float {row['sil_float']:.2g}; "
                  f"PIL {budget.get('cycles_max')} cycles ({100 * budget['cpu_fraction']:.1f} "
                  f"%), flash {budget['flash']} B, RAM {budget['ram']} B ({budget['size_of']})",
                  flush=True)
    (ROOT / "benchmarks" / "firmware.json").write_text(json.dumps(
        {"quick": args.quick, "rows": rows}, indent=2) + "\n")
    print("\n| scenario | rate | SIL double | SIL float32 | PIL float32 vs host | cycles/step "
          "(max) | CPU at 16 MHz | flash | static RAM | size of |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        p = r["pil"]
        print(f"| {r['scenario']} | {r['rate_hz']:g} Hz | {r['sil_double']:.1g} | "
              f"{r['sil_float']:.1g} | {p['pil_vs_host_float']:.1g} | {p['cycles_max']} | "
              f"{100 * p['cpu_fraction']:.1f} % | {p['flash']} B | {p['ram']} B | "
              f"{'sketch + drivers + core' if r['arduino'] else 'library + state'} |")


if __name__ == "__main__":
    main()
