"""Plots of ``twip assess`` (the datasheet) and ``twip identify`` (fit vs held-out log).
matplotlib's object API with the Agg canvas, as :mod:`twipkit.report.plots`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["save_datasheet_plot", "save_fit_plots"]


def save_datasheet_plot(sheet: Any, path: str | Path) -> Path:
    """The datasheet's figure: recoverable (tilt, tilt rate) map, the fall from 1 deg, and
    the push search. Returns the path written."""
    maps = sheet.maps
    n = 3 if "pushes" in maps else 2
    fig = Figure(figsize=(4.0 * n, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, n, 1)
    tilts, rates = np.degrees(maps["tilts"]), maps["rates"]
    ax.pcolormesh(rates, tilts, maps["recovered"].astype(float), cmap="RdYlGn", vmin=0, vmax=1,
                  shading="nearest")
    ax.set_xlabel("initial tilt rate (rad/s)")
    ax.set_ylabel("initial tilt (deg)")
    ax.set_title("recovered (green) / lost (red)", fontsize="small")
    ax = fig.add_subplot(1, n, 2)
    ax.plot(maps["fall_t"], np.degrees(maps["fall_phi"]))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tilt (deg)")
    ax.set_title("fall from 1 deg, zero command", fontsize="small")
    ax.grid(True, alpha=0.3)
    if n == 3:
        ax = fig.add_subplot(1, n, 3)
        ax.plot(maps["pushes"], maps["push_recovered"].astype(float), "o-")
        ax.set_xlabel("impulse at the top (N s)")
        ax.set_ylabel("recovered")
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{sheet.robot}: {sheet.controller['kind']} at "
                 f"{sheet.controller['rate_hz']:g} Hz", fontsize="small")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path


def save_fit_plots(t: np.ndarray, measured: dict[str, np.ndarray],
                   predicted: dict[str, np.ndarray], split: float, folder: str | Path,
                   *, stem: str = "fit") -> list[Path]:
    """Measured vs model readings, one panel per reading, the held-out part shaded.

    Parameters
    ----------
    t : numpy.ndarray (T,)
        s.
    measured, predicted : dict of str to numpy.ndarray (T,)
        By measurement key; ``predicted`` may hold NaN where the model has no segment.
    split : float
        s: the held-out part starts here.
    """
    keys = list(measured)
    fig = Figure(figsize=(8.0, 1.9 * len(keys) + 0.6), dpi=100)
    FigureCanvasAgg(fig)
    for k, key in enumerate(keys):
        ax = fig.add_subplot(len(keys), 1, k + 1)
        ax.plot(t, measured[key], lw=0.8, color="0.4", label="log")
        ax.plot(t, predicted[key], lw=0.9, color="C1", label="fitted model")
        ax.axvspan(split, t[-1], color="C0", alpha=0.08,
                   label="held out" if k == 0 else None)
        ax.set_ylabel(key, fontsize="small")
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(loc="upper right", fontsize="x-small", ncol=3)
    ax.set_xlabel("t (s)")
    fig.tight_layout()
    folder = Path(folder)
    path = folder / f"{stem}.png"
    fig.savefig(path)
    return [path]
