"""Writing a simulation's result folder: ``trajectory.csv``, ``metrics.json``, PNG plots.

The folder is written atomically (:func:`twipkit.io.atomic_directory`): everything goes into
a temporary sibling folder that is renamed into place at the end, so an error or Ctrl-C
leaves no half-written files (and any previous folder untouched).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.io import atomic_directory
from twipkit.names import STATE_INDEX
from twipkit.sim.result import SimResult

__all__ = ["STEP_SIGNALS", "simulation_metrics", "write_simulation"]

STEP_SIGNALS: tuple[str, ...] = ("phi", "v", "psi")
"""States whose step metrics ``metrics.json`` reports: tilt, velocity, yaw."""


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def simulation_metrics(result: SimResult, *, robot: int = 0) -> dict[str, Any]:
    """Metrics of one robot's run, JSON-ready.

    Parameters
    ----------
    result : SimResult
        The run.
    robot : int
        Which robot of the batch.

    Returns
    -------
    dict
        ``status``, ``end_time`` (s), ``fall_time`` (s or None), ``command_peak`` and
        ``command_rms`` (input unit, over the robot's trajectory, both wheels), ``input_unit``
        and ``steps``: per signal in :data:`STEP_SIGNALS`,
        :func:`twipkit.analysis.metrics.step_metrics` as a dict, or ``{"skipped": reason}``
        where the signal starts on its target (no step) or the run did not finish; with a
        [course], ``course``: :func:`twipkit.analysis.course.course_metrics`. Each
        step's target is the reference at the last sample (a ramp's target is its final
        value, so its metrics read as tracking the end point).
    """
    from twipkit.analysis.metrics import rms, step_metrics

    r = result.robot(robot)
    n = r.trajectory_length(0)
    t = r.t[:n]
    u = r.commands[0, :n]
    ref = r.references[0, n - 1]
    status = r.status[0]
    out: dict[str, Any] = {
        "robot": robot, "status": status, "end_time": float(r.end_time[0]),
        "fall_time": None if status == "ok" else float(r.end_time[0]),
        "input_unit": r.input_unit,
        "command_peak": float(np.max(np.abs(u))) if u.size else None,
        "command_rms": float(np.mean(np.atleast_1d(rms(t, u.T)))) if n > 1 else None,
        "steps": {},
    }
    course = result.description.get("scenario", {}).get("course")
    if course is not None:
        from twipkit.analysis.course import course_metrics
        from twipkit.sim.course import Course

        spec = Course(course["waypoints"], course["speed"], loop=course["loop"],
                      lookahead=course["lookahead"], reach_radius=course["reach_radius"])
        out["course"] = course_metrics(spec, t, r.X[0, :n], r.Y[0, :n])
    for name in STEP_SIGNALS:
        y = r.states[0, :n, STATE_INDEX[name]]
        target = float(ref[STATE_INDEX[name]])
        if status != "ok":
            out["steps"][name] = {"skipped": f"run ended early ({status})"}
        elif n < 3:
            out["steps"][name] = {"skipped": "too few samples"}
        elif math.isclose(float(y[0]), target, rel_tol=0.0, abs_tol=1e-12):
            out["steps"][name] = {"skipped": "starts on its target (no step)"}
        else:
            out["steps"][name] = step_metrics(t, y, target=target, initial=float(y[0]),
                                              command=u).to_dict()
    return out


def write_simulation(result: SimResult, metrics: dict[str, Any] | None,
                     out_dir: str | Path, *, robot: int = 0, plots: bool = True) -> Path:
    """Write ``trajectory.csv``, ``metrics.json`` and the PNG plots into ``out_dir``.

    Parameters
    ----------
    result : SimResult
        The run.
    metrics : dict or None
        What ``metrics.json`` holds; None computes :func:`simulation_metrics`.
    out_dir : path
        Result folder; replaced as a whole if it exists.
    robot : int
        Which robot of a batch the CSV and plots show (metrics.json also carries every
        robot's status and end time).
    plots : bool
        Write the PNG plots (tilt, velocity, yaw, path, commands, sensors vs estimate).

    Returns
    -------
    Path
        ``out_dir``.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"output folder {str(out_dir)!r} exists and is not a folder")
    if metrics is None:
        metrics = simulation_metrics(result, robot=robot)
    document = {"metrics": metrics, "robots": result.summary(),
                "description": result.description}
    with atomic_directory(out_dir) as tmp:
        result.to_csv(tmp / "trajectory.csv", robot=robot)
        (tmp / "metrics.json").write_text(
            json.dumps(_jsonable(document), indent=2, default=str) + "\n", encoding="utf-8")
        if plots:
            from twipkit.report.plots import save_simulation_plots

            save_simulation_plots(result, tmp, robot=robot)
    return out_dir
