"""Figures of a Monte Carlo sweep: success rates with confidence intervals, metric
histograms, region-of-attraction heat maps.

matplotlib's object API on the Agg canvas (no pyplot, no global state), as report/plots.py.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["HISTOGRAM_METRICS", "roa_figure", "save_sweep_plots", "success_figure"]

HISTOGRAM_METRICS: dict[str, tuple[str, str]] = {
    "fall_time": ("time to fall (runs that fell)", "s"),
    "phi.iae": ("tilt IAE", "rad s"),
    "phi.undershoot": ("tilt swing past upright", "% of phi_0"),
    "v.iae": ("velocity IAE", "m"),
    "command_peak": ("peak wheel command", "input unit"),
}
"""Metric column -> (title, unit) of the histograms drawn."""


def _figure(width: float = 7.0, height: float = 4.0) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def success_figure(results: Mapping[str, Mapping[str, Any]], *, title: str) -> Figure:
    """Bars of each controller's success rate (%) with its 95 % interval as error bars."""
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    names = list(results)
    rate = np.array([100.0 * results[n]["success_rate"] for n in names])
    lo = np.array([100.0 * results[n]["ci95"][0] for n in names])
    hi = np.array([100.0 * results[n]["ci95"][1] for n in names])
    x = np.arange(len(names))
    ax.bar(x, rate, color="tab:blue", alpha=0.8)
    ax.errorbar(x, rate, yerr=[rate - lo, hi - rate], fmt="none", ecolor="black", capsize=6,
                label="95 % Wilson interval")
    for xi, r, n in zip(x, rate, names):
        ax.annotate(f"{r:.1f} %\n{results[n]['balanced']}/{results[n]['runs']}", (xi, r),
                    textcoords="offset points", xytext=(0, 8), ha="center", fontsize=8)
    ax.set_xticks(x, names)
    ax.set_ylim(0, 110)
    ax.set_ylabel("balanced to the end (%)")
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    fig.tight_layout()
    return fig


def _histogram_figure(table: Any, column: str, names: list[str], *, title: str,
                      unit: str) -> Figure | None:
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    values = table[column].to_numpy().astype(float)
    finite = np.isfinite(values)
    if not finite.any():
        return None
    lo, hi = np.quantile(values[finite], [0.0, 0.995])   # a far outlier would hide the rest
    if not hi > lo:
        hi = lo + 1.0
    bins = np.linspace(lo, hi, 41)
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    for name in names:
        sel = (ctrl == name) & finite
        if sel.any():
            ax.hist(np.clip(values[sel], lo, hi), bins=bins, histtype="step", linewidth=1.5,
                    label=f"{name} (n = {int(sel.sum())})")
    ax.set_xlabel(f"{column} ({unit})")
    ax.set_ylabel("runs")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def roa_figure(grid: Mapping[str, Any], phi: np.ndarray, phi_dot: np.ndarray, *, name: str,
               duration: float) -> Figure:
    """Two heat maps over (phi_0 in deg, phi_dot_0 in rad/s): the fraction of runs that
    balanced, and the mean time the runs lasted (``duration`` for all balanced)."""
    fig = _figure(11.0, 4.5)
    frac = np.asarray(grid["balanced_fraction"], dtype=float)
    end = np.asarray(grid["mean_end_time"], dtype=float)
    deg = np.degrees(phi)

    def edges(values: np.ndarray) -> np.ndarray:
        if values.size == 1:
            return np.array([values[0] - 0.5, values[0] + 0.5])
        mid = 0.5 * (values[1:] + values[:-1])
        return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])

    for k, (data, label, vmax, cmap) in enumerate(
            ((frac, "fraction balanced", 1.0, "RdYlGn"),
             (end, "mean time before falling (s)", duration, "viridis"))):
        ax = fig.add_subplot(1, 2, k + 1)
        mesh = ax.pcolormesh(edges(deg), edges(phi_dot), data.T, vmin=0.0, vmax=vmax,
                             cmap=cmap, shading="flat")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel("phi_0 (deg)")
        ax.set_ylabel("phi_dot_0 (rad/s)")
        ax.set_title(f"{name}: {label}")
    fig.suptitle(f"region of attraction, {name} "
                 f"({100 * float(np.mean(frac)):.0f} % of the grid balanced)")
    fig.tight_layout()
    return fig


def _stem(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


def save_sweep_plots(summary: Mapping[str, Any], table: Any, folder: str | Path
                     ) -> list[Path]:
    """Write the sweep's PNG figures into ``folder``; returns the paths.

    ``success_rates.png``, ``hist_<metric>.png`` (:data:`HISTOGRAM_METRICS`) from the
    Monte Carlo table (a pyarrow table, or None), and ``roa_<controller>.png`` from the
    summary's region of attraction.
    """
    folder = Path(folder)
    paths: list[Path] = []
    results = summary.get("results")
    if results:
        fig = success_figure(results, title=f"sweep {summary['name']}: success rate "
                                            f"({summary['runs']} runs)")
        paths.append(folder / "success_rates.png")
        fig.savefig(paths[-1])
    if table is not None:
        names = list(summary["controllers"])
        for column, (title, unit) in HISTOGRAM_METRICS.items():
            if column not in table.column_names:
                continue
            fig = _histogram_figure(table, column, names, title=title, unit=unit)
            if fig is not None:
                paths.append(folder / f"hist_{_stem(column)}.png")
                fig.savefig(paths[-1])
    roa = summary.get("roa")
    if roa:
        phi, phi_dot = np.asarray(roa["phi"]), np.asarray(roa["phi_dot"])
        for name, grid in roa["controllers"].items():
            fig = roa_figure(grid, phi, phi_dot, name=name, duration=float(roa["duration"]))
            paths.append(folder / f"roa_{_stem(name)}.png")
            fig.savefig(paths[-1])
    return paths
