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

__all__ = ["write_result_files"]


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
        Which robot of a batch the CSV holds.
    """
    folder = Path(folder)
    document = {"metrics": metrics, "robots": result.summary(),
                "description": result.description}
    result.to_csv(folder / "trajectory.csv", robot=robot)
    (folder / "metrics.json").write_text(
        json.dumps(_jsonable(document), indent=2, default=str) + "\n", encoding="utf-8")
