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

__all__ = ["PAPER_COLOR", "bar_figure", "damping_sweep_figure", "metric_panels_figure",
           "panels_figure", "pole_map_figure", "rate_grid_figure", "tilt_runs_figure"]


PAPER_COLOR = "#b3261e"   # the paper's values: one colour, dashed/dotted, always labelled


def _paper_marks(ax: Any, panel: dict[str, Any]) -> None:
    """Reference lines and markers from the paper, each labelled "paper: ..."."""
    for y, label in panel.get("paper_hlines", ()):
        ax.axhline(y, color=PAPER_COLOR, linestyle=(0, (5, 3)), linewidth=1.1,
                   label=f"paper: {label}")
    for x, label in panel.get("paper_vlines", ()):
        ax.axvline(x, color=PAPER_COLOR, linestyle=":", linewidth=1.4,
                   label=f"paper: {label}")
    for x, y, label in panel.get("paper_points", ()):
        ax.plot([x], [y], marker="D", color=PAPER_COLOR, markersize=7, linestyle="none",
                label=f"paper: {label}")


def panels_figure(path: Path, *, title: str, panels: Sequence[dict[str, Any]],
                  columns: int = 2, note: str | None = None) -> Path:
    """A grid of time-series panels, each with several labelled lines.

    Parameters
    ----------
    panels : sequence of dict
        Each with ``ylabel``, ``lines`` (list of ``(t, y, label)`` or ``(t, y, label,
        style)`` with ``style`` a dict of matplotlib line keywords, plus ``band``: (lo, hi)
        arrays shaded around the line in its colour, e.g. a 95 % interval), optional
        ``title``,
        ``hline`` (our reference value, grey dashed), ``vlines`` ((x, label) ...: our own
        marks, grey dotted), ``xlabel`` (default ``t (s)``),
        ``yscale`` (``"symlog"``, ``"log"``), ``linthresh`` (for symlog), ``ylim``,
        ``xlim``, ``legend_loc`` (matplotlib's ``loc``, default "best"), and the paper's
        values: ``paper_hlines`` ((y, label) ...),
        ``paper_vlines`` ((x, label) ...), ``paper_points`` ((x, y, label) ...), drawn in
        :data:`PAPER_COLOR` and labelled "paper: ...".
    note : str, optional
        A line under the title (e.g. a sign convention that differs from the paper's).
    """
    rows = (len(panels) + columns - 1) // columns
    fig = Figure(figsize=(5.4 * columns, 3.3 * rows + (0.3 if note else 0.0)), dpi=100)
    FigureCanvasAgg(fig)
    fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=11 if note else 12)
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(rows, columns, k + 1)
        for line in panel["lines"]:
            t, y, label = line[:3]
            style = {"linewidth": 1.2, **(line[3] if len(line) > 3 else {})}
            band = style.pop("band", None)
            (drawn,) = ax.plot(t, y, label=label, **style)
            if band is not None:
                ax.fill_between(t, band[0], band[1], color=drawn.get_color(), alpha=0.18,
                                linewidth=0)
        if panel.get("hline") is not None:
            ax.axhline(panel["hline"], color="grey", linestyle="--", linewidth=0.8)
        for x, label in panel.get("vlines", ()):
            ax.axvline(x, color="0.45", linestyle=":", linewidth=1.2, label=label)
        _paper_marks(ax, panel)
        if panel.get("yscale") == "symlog":
            from matplotlib.ticker import FixedLocator, NullLocator

            linthresh = panel.get("linthresh", 1.0)
            ax.set_yscale("symlog", linthresh=linthresh)
            top = max((float(np.nanmax(np.abs(np.asarray(line[1], float))))
                       for line in panel["lines"] if len(line[1])), default=linthresh)
            decades = max(1.0, np.log10(max(top, linthresh) / linthresh))
            # at most ~4 labelled decades each side (a tick every `step` decades, none
            # inside the linear band but 0 and its edges, where labels would collide)
            step = int(np.ceil(decades / 4.0))
            first = 0 if decades < 3 else 1       # few decades: label the band edges too
            mags = [linthresh * 10.0 ** (step * k)
                    for k in range(first, int(decades // step) + 2)]
            ax.yaxis.set_major_locator(FixedLocator([-m for m in mags[::-1]] + [0.0] + mags))
            ax.yaxis.set_minor_locator(NullLocator())
        elif panel.get("yscale"):
            ax.set_yscale(panel["yscale"])
        if panel.get("ylim") is not None:
            ax.set_ylim(*panel["ylim"])
        if panel.get("xlim") is not None:
            ax.set_xlim(*panel["xlim"])
        if panel.get("title"):
            ax.set_title(panel["title"], fontsize=10)
        ax.set_xlabel(panel.get("xlabel", "t (s)"))
        ax.set_ylabel(panel["ylabel"])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7.5, loc=panel.get("legend_loc", "best"))
    fig.tight_layout()
    fig.savefig(path)
    return path


def bar_figure(path: Path, *, title: str, categories: Sequence[str],
               groups: dict[str, Sequence[float]], ylabel: str,
               paper_hlines: Sequence[tuple[float, str]] = (), yscale: str | None = None,
               annotate: bool = False, note: str | None = None) -> Path:
    """Grouped bars: one bar per group in each category (NaN drawn as missing).

    ``paper_hlines``: the paper's values as labelled lines; ``yscale="log"`` where bars of
    very different heights would hide each other; ``annotate`` writes each bar's value on it.
    """
    fig = Figure(figsize=(8.5, 4.4), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(categories))
    width = 0.8 / max(1, len(groups))
    for k, (label, values) in enumerate(groups.items()):
        bars = ax.bar(x + (k - (len(groups) - 1) / 2) * width, np.asarray(values, float),
                      width, label=label)
        if annotate:
            ax.bar_label(bars, fmt="%.3g", fontsize=7, padding=1)
    for y, label in paper_hlines:
        ax.axhline(y, color=PAPER_COLOR, linestyle=(0, (5, 3)), linewidth=1.2,
                   label=f"paper: {label}")
    if yscale:
        ax.set_yscale(yscale)
    ax.set_xticks(x, list(categories), rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title + (f"\n{note}" if note else ""), fontsize=11)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def metric_panels_figure(path: Path, *, title: str, metrics: Sequence[dict[str, Any]],
                         groups: Sequence[str], columns: int = 3) -> Path:
    """One small bar panel per measure, each with its own unit on its own axis.

    Parameters
    ----------
    metrics : sequence of dict
        Each with ``title``, ``unit`` and ``values`` (one per group, NaN: none, e.g. fell);
        optional ``yscale``.
    groups : sequence of str
        The bars' labels (same order as ``values``).
    """
    rows = (len(metrics) + columns - 1) // columns
    fig = Figure(figsize=(4.0 * columns, 3.2 * rows + 0.4), dpi=100)
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    colors = [f"C{k}" for k in range(len(groups))]
    for k, m in enumerate(metrics):
        ax = fig.add_subplot(rows, columns, k + 1)
        vals = np.asarray(m["values"], float)
        x = np.arange(len(groups))
        bars = ax.bar(x, np.nan_to_num(vals, nan=0.0), color=colors)
        for b, v in zip(bars, vals):
            ax.annotate("fell" if not np.isfinite(v) else f"{v:.3g}",
                        (b.get_x() + b.get_width() / 2, b.get_height()), ha="center",
                        va="bottom", fontsize=7)
        if m.get("yscale"):
            ax.set_yscale(m["yscale"])
        ax.set_xticks(x, [""] * len(groups))
        ax.set_title(m["title"], fontsize=9)
        ax.set_ylabel(m["unit"])
        ax.grid(True, axis="y", alpha=0.3)
    from matplotlib.patches import Patch

    fig.legend([Patch(color=c) for c in colors], list(groups), loc="lower center",
               ncol=min(len(groups), 4), fontsize=8)
    fig.tight_layout(rect=(0, 0.07 + 0.03 * (len(groups) > 4), 1, 0.95))
    fig.savefig(path)
    return path


def rate_grid_figure(path: Path, *, counts: Sequence[Sequence[Sequence[int]]],
                     marks: Sequence[Sequence[str]], rows: Sequence[str],
                     columns: Sequence[str], title: str, label: str) -> Path:
    """A grid of Monte Carlo rates: cell (r, c) coloured by ``k / n`` of ``counts[r][c] =
    (k, n)``, written "k/n" with ``marks[r][c]`` (e.g. a verdict symbol) beside it."""
    rates = np.array([[k / n if n else np.nan for k, n in row] for row in counts])
    fig = Figure(figsize=(11.0, 1.0 + 0.9 * len(rows) + 1.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(rates, vmin=0, vmax=1, cmap="viridis", aspect="auto")
    for r, row in enumerate(counts):
        for c, (k, n) in enumerate(row):
            ax.text(c, r, f"{k}/{n} {marks[r][c]}", ha="center", va="center", fontsize=10,
                    color="white" if rates[r, c] < 0.6 else "black")
    ax.set_xticks(range(len(columns)), list(columns), fontsize=7.5)
    ax.set_yticks(range(len(rows)), list(rows), fontsize=7.5)
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=ax, label=label, fraction=0.03)
    fig.tight_layout()
    fig.savefig(path)
    return path


def pole_map_figure(path: Path, *, sets: Sequence[tuple[np.ndarray, str, str]],
                    sensed: tuple[np.ndarray, str], yaw_reference: np.ndarray) -> None:
    """Closed-loop poles in the s-plane: all of them, the drive poles and the yaw poles.

    Parameters
    ----------
    path : Path
        The PNG written.
    sets : sequence of (poles (n, 2), label, marker)
        Pole sets as (real, imaginary) rows, rad/s; marker ``"o"`` is the paper's (open
        circles in the paper's colour).
    sensed : (poles (m, 2), label)
        The sampled loop with its sensors, drawn in the first two panels.
    yaw_reference : ndarray (k, 2)
        Yaw poles: a pole within 3 % of one of these is a yaw pole (the drive (x, v, phi)
        and yaw (psi) subsystems are decoupled, so each gets its own panel).
    """
    zy = yaw_reference[:, 0] + 1j * yaw_reference[:, 1]

    def split(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(drive, yaw) poles."""
        zp = p[:, 0] + 1j * p[:, 1]
        near = np.array([np.min(np.abs(zy - z) / np.abs(z)) < 0.03 for z in zp], dtype=bool)
        return p[~near], p[near]

    fig = Figure(figsize=(13.0, 4.4), dpi=100)
    FigureCanvasAgg(fig)
    sp_all, sensed_label = sensed
    for k, (xlim, which, title) in enumerate((((-48, 1), None, "all poles"),
                                              ((-14, 0.5), 0, "drive poles (x, v, phi)"),
                                              ((-48, 1), 1, "yaw poles (psi)"))):
        ax = fig.add_subplot(1, 3, k + 1)
        for poles, label, marker in sets:
            p = poles if which is None else split(poles)[which]
            paper = marker == "o"
            ax.scatter(p[:, 0], p[:, 1], marker=marker, s=90 if paper else 70,
                       facecolors="none" if paper else None,
                       edgecolors=PAPER_COLOR if paper else None,
                       linewidths=1.6 if paper else None, label=label)
        if which != 1:
            sp = sp_all[(sp_all[:, 0] > xlim[0]) & (np.abs(sp_all[:, 1]) < 60)]
            if which == 0:
                sp = split(sp)[0]
            ax.scatter(sp[:, 0], sp[:, 1], marker="^", s=30, label=sensed_label)
        ax.axvline(0.0, color="grey", linewidth=0.8)
        ax.set_xlim(*xlim)
        if which == 1:
            ax.set_ylim(-5, 5)                  # the yaw poles are real
        ax.set_xlabel("real (rad/s)")
        ax.set_ylabel("imaginary (rad/s)")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def damping_sweep_figure(path: Path, *, grid_hz: Sequence[float],
                         sweep: dict[str, Sequence[float]], paper_hz: float,
                         min_damping: float, title: str) -> None:
    """The smallest closed-loop damping ratio against a sensor's bandwidth (Hz, log axis).

    ``sweep`` maps a curve's label to its damping at each ``grid_hz``; the paper's sensor
    (``paper_hz``) and the damping asked for (``min_damping``) are drawn as lines.
    """
    from matplotlib.ticker import NullFormatter

    fig = Figure(figsize=(8.0, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for label, damping in sweep.items():
        ax.semilogx(grid_hz, damping, label=label)
    ax.axvline(paper_hz, color="k", linestyle="--", linewidth=0.8,
               label=f"the paper's gyro, {paper_hz:g} Hz")
    ax.axhline(0.0, color="grey", linewidth=0.8)
    ax.axhline(min_damping, color="grey", linestyle=":", linewidth=0.8)
    ticks = [2, 3, 5, 7, 10, 20, 30, 50]
    ax.set_xticks(ticks, [str(t) for t in ticks])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("gyro bandwidth (Hz, first order)")
    ax.set_ylabel("smallest closed-loop damping ratio")
    ax.set_ylim(-0.3, 1.0)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def tilt_runs_figure(path: Path, *, panels: Sequence[tuple[Any, Sequence[float], Sequence[Any],
                                                             Sequence[str], str]],
                     limit_deg: float) -> None:
    """Tilt (deg) against time for runs from several initial tilts, one panel per case.

    Each panel is ``(t, initial_tilts_deg, tilt_series_deg, statuses, title)``; a run whose
    status is not ``"ok"`` is labelled "(falls)"; ``limit_deg`` is drawn dotted (a sensor's
    range).
    """
    fig = Figure(figsize=(10.0, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    for k, (t, angles, series, statuses, title) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), k + 1)
        for angle, phi, status in zip(angles, series, statuses):
            ax.plot(t, phi, linewidth=1.0,
                    label=f"{angle:g} deg" + ("" if status == "ok" else " (falls)"))
        ax.axhline(limit_deg, color="grey", linestyle=":", linewidth=0.8)
        ax.set_ylim(-32, 32)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("tilt phi (deg)")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
