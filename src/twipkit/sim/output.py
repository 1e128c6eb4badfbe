"""Writing a simulation's data files: ``trajectory.csv`` and ``metrics.json``.

The result folder as a whole (these files and the plots, written atomically) is
:func:`twipkit.report.simulation.write_simulation`; the metrics are
:func:`twipkit.analysis.metrics.simulation_metrics`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.sim.result import SimResult

__all__ = ["BATCH_TRAJECTORIES", "write_result_files"]

BATCH_TRAJECTORIES = 64
"""A batch's result folder keeps the trajectories of its first this many robots
(``trajectories.npz``, for ``twip animate --robots``): at 200 Hz over 10 s about 5 MB."""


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


def write_result_files(folder: str | Path, result: SimResult, metrics: dict[str, Any], *,
                       robot: int = 0) -> None:
    """Write ``trajectory.csv`` and ``metrics.json`` into the existing folder ``folder``.

    Parameters
    ----------
    folder : path
        An existing folder (the caller makes it atomic).
    result : SimResult
        The run.
    metrics : dict
        What ``metrics.json`` holds under ``"metrics"``, beside every robot's status and end
        time (``"robots"``) and the run's description.
    robot : int
        Which robot of a batch the CSV holds. A batch also gets ``trajectories.npz``: ``t``
        (T,), ``states`` (n, T, 6), ``X``, ``Y`` (n, T), ``commands`` (n, T, 2), ``end_index``
        and ``status`` (n,) of its first n = min(N, :data:`BATCH_TRAJECTORIES`) robots,
        float32 (what an animation draws).
    """
    folder = Path(folder)
    document = {"metrics": metrics, "robots": result.summary(),
                "description": result.description}
    result.to_csv(folder / "trajectory.csv", robot=robot)
    if result.n_robots > 1:
        n = min(result.n_robots, BATCH_TRAJECTORIES)
        np.savez_compressed(
            folder / "trajectories.npz", t=np.asarray(result.t),
            states=np.asarray(result.states[:n], dtype=np.float32),
            X=np.asarray(result.X[:n], dtype=np.float32),
            Y=np.asarray(result.Y[:n], dtype=np.float32),
            commands=np.asarray(result.commands[:n], dtype=np.float32),
            end_index=np.asarray(result.end_index[:n]),
            status=np.array(result.status[:n], dtype=str), n_robots=result.n_robots)
    (folder / "metrics.json").write_text(
        json.dumps(_jsonable(document), indent=2, default=str) + "\n", encoding="utf-8")
