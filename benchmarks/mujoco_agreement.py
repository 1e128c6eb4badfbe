"""The MuJoCo export against twipkit's own simulation: the figures in the README.

    python benchmarks/mujoco_agreement.py

Runs the cases of ``tests/test_export_mjcf.py`` (the same helper: twipkit's run and the
exported model in MuJoCo, the command held over each 5 ms tick, in closed loop computed by
twipkit's controller object from MuJoCo's state) and prints, per case, the largest error of
each signal as a fraction of its range, with MuJoCo's wall time.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.test_export_mjcf import SIGNALS, _both, _lqr, _relative_errors, _zero

from twipkit.model import TwipModel, load_model
from twipkit.params import load_params

CASES = [
    ("passive fall, muhammad2013", "muhammad2013", "zero", [0, 0, 0, 0, 0.1, 0], None),
    ("passive fall while turning", "muhammad2013", "zero", [0, 0.3, 0, 0.8, 0.05, 0], None),
    ("passive fall, arduino_pd (motors)", "arduino_pd", "zero", [0, 0, 0, 0.5, 0.1, 0], None),
    ("passive, 0.1 rad slope", "slope", "zero", [0, 0, 0, 0, 0, 0], None),
    ("LQR 5 s, muhammad2013 (torques)", "muhammad2013", "lqr", [0, 0, 0, 0, 0.2, 0],
     [1.0, 0, 1.0, 0, 0, 0]),
    ("LQR 5 s, arduino_pd (voltages)", "arduino_pd", "lqr", [0, 0, 0, 0, 0.05, 0],
     [0.3, 0, 0.5, 0, 0, 0]),
]


def main() -> None:
    header = f"| case | {' | '.join(SIGNALS)} | worst |"
    print(header)
    print("|" + " --- |" * (len(SIGNALS) + 2))
    for name, robot, kind, x0, ref in CASES:
        if robot == "slope":
            model = TwipModel(dataclasses.replace(load_params("muhammad2013"), slope=0.1))
        else:
            model = load_model(robot)
        ctrl = _zero(model) if kind == "zero" else _lqr(model)
        t0 = time.perf_counter()
        tw, mj, _ = _both(model, ctrl, np.array(x0, float), 5.0,
                          None if ref is None else np.array(ref, float))
        errors = _relative_errors(tw, mj)
        cells = [f"{errors[s]:.1e}" if s in errors else "-" for s in SIGNALS]
        print(f"| {name} | {' | '.join(cells)} | {max(errors.values()):.1e} |  "
              f"({time.perf_counter() - t0:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
