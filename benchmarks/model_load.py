"""Cold derivation vs warm load of the model (issue 2, item 4).

Cold: derive the equations with sympy (Kane's method) and generate the numeric code, as a
user would pay without the committed generated modules. Warm: a fresh interpreter that
imports twipkit and loads a model (what every user pays). Writes
benchmarks/model_load.json and prints a table.

    python benchmarks/model_load.py
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent


def _fresh(code: str, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True)
        times.append(float(out.stdout.strip()))
    return times


COLD = """
import time; t0 = time.perf_counter()
from twipkit.model import codegen
model = codegen.symbolic.derive()
for kind in codegen.KINDS:
    codegen.generate(kind, model)
print(time.perf_counter() - t0)
"""

WARM = """
import time; t0 = time.perf_counter()
import twipkit
from twipkit.model import load_model
m = load_model("muhammad2013")
m.linearize()
print(time.perf_counter() - t0)
"""

IMPORT = """
import time; t0 = time.perf_counter()
import twipkit
print(time.perf_counter() - t0)
"""


def main() -> None:
    results = {
        "cold_derive_and_generate_s": statistics.median(_fresh(COLD, 3)),
        "warm_import_load_linearize_s": statistics.median(_fresh(WARM, 5)),
        "import_twipkit_s": statistics.median(_fresh(IMPORT, 5)),
    }
    results["cold_over_warm"] = (results["cold_derive_and_generate_s"]
                                 / results["warm_import_load_linearize_s"])
    results["measured_at"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    (HERE / "model_load.json").write_text(json.dumps(results, indent=2) + "\n")
    for key, value in results.items():
        print(f"{key:32s} {value if isinstance(value, str) else f'{value:.4g}'}")


if __name__ == "__main__":
    main()
