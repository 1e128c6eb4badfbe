"""A simulation's result folder: ``trajectory.csv``, ``metrics.json`` and the PNG plots.

The folder is written atomically (:func:`twipkit.io.atomic_directory`): everything goes into
a temporary sibling folder that is renamed into place at the end, so an error or Ctrl-C
leaves no half-written files (and any previous folder untouched).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from twipkit.analysis.metrics import simulation_metrics
from twipkit.errors import ConfigError
from twipkit.io import atomic_directory
from twipkit.sim.output import write_result_files
from twipkit.sim.result import SimResult

__all__ = ["write_simulation"]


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
    with atomic_directory(out_dir) as tmp:
        write_result_files(tmp, result, metrics, robot=robot)
        if plots:
            from twipkit.report.plots import save_simulation_plots

            save_simulation_plots(result, tmp, robot=robot)
    return out_dir
