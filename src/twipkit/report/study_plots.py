"""Figures of the paper reproductions: time series compared across controllers.

matplotlib's object API on the Agg canvas (no pyplot, no global state), as report/plots.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["bar_figure", "panels_figure"]


def panels_figure(path: Path, *, title: str, panels: Sequence[dict[str, Any]],
                  columns: int = 2) -> Path:
    """A grid of time-series panels, each with several labelled lines.

    Parameters
    ----------
    panels : sequence of dict
        Each with ``ylabel``, ``lines`` (list of ``(t, y, label)``), optional ``hline``
        (a reference value drawn dashed) and ``xlabel`` (default ``t (s)``).
    """
    rows = (len(panels) + columns - 1) // columns
    fig = Figure(figsize=(5.0 * columns, 3.0 * rows), dpi=100)
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(rows, columns, k + 1)
        for t, y, label in panel["lines"]:
            ax.plot(t, y, label=label, linewidth=1.2)
        if panel.get("hline") is not None:
            ax.axhline(panel["hline"], color="grey", linestyle="--", linewidth=0.8)
        ax.set_xlabel(panel.get("xlabel", "t (s)"))
        ax.set_ylabel(panel["ylabel"])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def bar_figure(path: Path, *, title: str, categories: Sequence[str],
               groups: dict[str, Sequence[float]], ylabel: str) -> Path:
    """Grouped bars: one bar per group in each category (NaN drawn as missing)."""
    fig = Figure(figsize=(8.0, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(categories))
    width = 0.8 / max(1, len(groups))
    for k, (label, values) in enumerate(groups.items()):
        ax.bar(x + (k - (len(groups) - 1) / 2) * width, np.asarray(values, float), width,
               label=label)
    ax.set_xticks(x, list(categories), rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path
