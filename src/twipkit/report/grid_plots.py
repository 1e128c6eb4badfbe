"""Figures of a grid sweep: each metric against the grid key, per controller.

``grid_success.png`` (success rate with its Wilson 95 % interval) and ``grid_<metric>.png``
(the median over the runs that balanced) against the first grid key; with two keys, one
line per value of the second. matplotlib's object API on the Agg canvas, as
report/sweep_plots.py.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["GRID_METRICS", "save_all_sweep_plots", "save_grid_plots"]

GRID_METRICS: dict[str, str] = {
    "phi.iae": "tilt IAE (rad s)",
    "phi.settling_time_2": "tilt settling time, 2 % (s)",
    "phi.overshoot": "tilt overshoot (%)",
    "v.iae": "velocity IAE (m)",
    "command_peak": "peak wheel command (input unit)",
    "command_rms": "rms wheel command (input unit)",
}
"""Metric column -> axis label of the metric-against-key figures."""


def _label(key: str) -> str:
    return key.split(".", 1)[1] if key.startswith(("parameters.", "initial.")) else key


def save_grid_plots(summary: Mapping[str, Any], folder: str | Path) -> list[Path]:
    """Write the metric-against-key figures of ``summary["grid"]``; returns the paths."""
    grid = summary.get("grid")
    if not grid:
        return []
    folder = Path(folder)
    keys, values = grid["keys"], [np.asarray(v, float) for v in grid["values"]]
    shape = tuple(v.size for v in values)
    metrics = {"success_rate": "success rate", **{summary.get("worst_metric", "phi.iae"):
                                                  summary.get("worst_metric", "phi.iae")},
               **GRID_METRICS}
    paths = []
    for metric, label in metrics.items():
        fig = Figure(figsize=(7.0, 4.0), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        drawn = False
        for name, rows in grid["controllers"].items():
            y = np.array([np.nan if (r["success_rate"] if metric == "success_rate" else
                                     r["median"].get(metric)) is None else
                          (r["success_rate"] if metric == "success_rate" else
                           r["median"][metric]) for r in rows], float).reshape(shape)
            second = range(shape[1]) if len(shape) == 2 else [None]
            for j in second:
                line = y if j is None else y[:, j]
                tag = name if j is None else f"{name}, {_label(keys[1])} = {values[1][j]:.4g}"
                if np.all(np.isnan(line)):
                    continue
                ax.plot(values[0], line, marker="o", label=tag)
                drawn = True
                if metric == "success_rate":
                    ci = np.array([r["ci95"] for r in rows], float).reshape(*shape, 2)
                    band = ci if j is None else ci[:, j]
                    ax.fill_between(values[0], band[..., 0], band[..., 1], alpha=0.2)
        if not drawn:
            continue
        ax.set_xlabel(_label(keys[0]))
        ax.set_ylabel(label + (" (95 % Wilson interval shaded)" if metric == "success_rate"
                               else ", median of balanced runs"))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        stem = "grid_success" if metric == "success_rate" else f"grid_{metric}"
        path = folder / f"{stem.replace('.', '_')}.png"
        fig.savefig(path)
        paths.append(path)
    return paths


def save_all_sweep_plots(summary: Mapping[str, Any], table: Any, folder: str | Path
                         ) -> list[Path]:
    """The sweep's figures (report/sweep_plots.py) and, for a grid, these."""
    from twipkit.report.sweep_plots import save_sweep_plots

    return [*save_sweep_plots(summary, table, folder), *save_grid_plots(summary, folder)]
