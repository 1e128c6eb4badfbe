"""Plots of a simulation: tilt, velocity, yaw, path in the plane, wheel commands, sensors vs
estimate. Uses matplotlib's object API with the Agg canvas (no pyplot, no global state), so it
works headless and never changes the user's backend."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from twipkit.estimation.complementary import tilt_from_accelerometer
from twipkit.names import STATE_INDEX

__all__ = ["save_simulation_plots", "simulation_figures"]


def _figure() -> tuple[Figure, Any]:
    fig = Figure(figsize=(7.0, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _mark_end(ax: Any, result: Any, i: int) -> None:
    if result.status[i] != "ok":
        ax.axvline(result.end_time[i], color="red", linestyle=":",
                   label=f"{result.status[i]} at {result.end_time[i]:.3g} s")
        ax.legend(loc="best", fontsize="small")


def _mark_disturbances(ax: Any, result: Any) -> None:
    """Shade each disturbance's time span (a thin line for an impulse), labelled once."""
    t_end = float(result.t[-1])
    for k, d in enumerate((result.description or {}).get("disturbances", [])):
        if not isinstance(d, dict) or d.get("start") is None:
            continue
        start = float(d["start"])
        end = t_end if d.get("duration") is None else min(t_end, start + float(d["duration"]))
        label = "disturbance" if k == 0 else None
        ax.axvspan(start, max(end, start + 0.004 * t_end), color="#f4b400", alpha=0.25,
                   linewidth=0, label=label)


def simulation_figures(result: Any, *, robot: int = 0) -> dict[str, Figure]:
    """Figures of one robot's run by file stem: ``tilt``, ``velocity``, ``yaw``, ``path``,
    ``commands`` and, where an estimator ran, ``estimate``."""
    i = robot
    n = result.trajectory_length(i)
    t = result.t[:n]
    figs: dict[str, Figure] = {}

    def state_plot(name: str, label: str, scale: float, unit: str) -> Figure:
        fig, ax = _figure()
        # true signal solid and wide underneath; the estimate dashed on top in another
        # colour, so that where they agree both stay visible
        ax.plot(t, result.states[i, :n, STATE_INDEX[name]] * scale, label="true",
                color="black", linewidth=1.8, zorder=2)
        ax.plot(t, result.references[i, :n, STATE_INDEX[name]] * scale, label="reference",
                linestyle=":", color="grey", zorder=1)
        if name in result.estimates:
            ax.plot(t, result.estimates[name][i, :n] * scale, label="estimate",
                    color="#d95f02", linestyle="--", linewidth=1.1, zorder=3)
        _mark_disturbances(ax, result)
        ax.legend(loc="best", fontsize="small")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"{label} ({unit})")
        ax.set_title(f"{label}: {result.status[i]}")
        _mark_end(ax, result, i)
        return fig

    deg = 180.0 / math.pi
    figs["tilt"] = state_plot("phi", "tilt phi", deg, "deg")
    figs["velocity"] = state_plot("v", "velocity v", 1.0, "m/s")
    figs["yaw"] = state_plot("psi", "yaw psi", deg, "deg")

    fig, ax = _figure()
    ax.plot(result.X[i, :n], result.Y[i, :n])
    ax.plot(result.X[i, :1], result.Y[i, :1], "o", label="start")
    ax.plot(result.X[i, n - 1:n], result.Y[i, n - 1:n], "s", label="end")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("path in the plane")
    ax.legend(loc="best", fontsize="small")
    figs["path"] = fig

    fig, ax = _figure()
    for k, name in enumerate(("left", "right")):
        ax.step(t, result.commands[i, :n, k], where="post", label=f"{name} applied")
        ax.step(t, result.requested[i, :n, k], where="post", linestyle="--", alpha=0.6,
                label=f"{name} requested")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"wheel command ({result.input_unit})")
    ax.set_title("wheel commands")
    ax.legend(loc="best", fontsize="small")
    _mark_end(ax, result, i)
    figs["commands"] = fig

    if result.estimates:
        fig = Figure(figsize=(7.0, 5.6), dpi=100)
        FigureCanvasAgg(fig)
        ax, err = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (2.2, 1.0)})
        phi = result.states[i, :n, STATE_INDEX["phi"]]
        est = result.estimates["phi"][i, :n]
        if "accel_forward" in result.measurements:
            acc = tilt_from_accelerometer(result.measurements["accel_forward"][i, :n],
                                          result.measurements["accel_up"][i, :n])
            ax.plot(t, acc * deg, label="accelerometer tilt", color="0.7", linewidth=0.8,
                    zorder=1)
        if "tilt" in result.measurements:
            ax.plot(t, result.measurements["tilt"][i, :n] * deg, label="tilt sensor",
                    color="0.6", linewidth=0.8, zorder=1)
        ax.plot(t, phi * deg, label="true tilt", color="black", linewidth=1.8, zorder=2)
        ax.plot(t, est * deg, label="estimated tilt", color="#d95f02", linestyle="--",
                linewidth=1.1, zorder=3)
        _mark_disturbances(ax, result)
        ax.set_ylabel("tilt (deg)")
        ax.set_title("sensors vs estimate")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        # the estimate's error on its own axis: where it is small it cannot hide
        err.plot(t, (est - phi) * deg, color="#d95f02", linewidth=1.0)
        err.axhline(0.0, color="black", linewidth=0.6)
        err.set_xlabel("t (s)")
        err.set_ylabel("estimate - true (deg)")
        err.grid(True, alpha=0.3)
        fig.tight_layout()
        figs["estimate"] = fig
    return figs


def save_simulation_plots(result: Any, folder: str | Path, *, robot: int = 0) -> list[Path]:
    """Write :func:`simulation_figures` as ``<stem>.png`` into ``folder``; returns the paths."""
    folder = Path(folder)
    paths = []
    for stem, fig in simulation_figures(result, robot=robot).items():
        path = folder / f"{stem}.png"
        fig.savefig(path)
        paths.append(path)
    return paths
