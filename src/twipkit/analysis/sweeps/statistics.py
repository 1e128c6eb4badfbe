"""Statistics of a sweep's table: success rates with Wilson intervals, metric quantiles,
worst runs, and per-grid-point summaries."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from twipkit.analysis.sweeps.sampling import metric_columns
from twipkit.errors import ConfigError

__all__ = ["QUANTILES", "WILSON_Z", "fmt_rate", "grid_summary", "summarise", "summary_lines",
           "wilson_interval", "worst_rows"]

WILSON_Z = 1.959963984540054
"""Standard normal quantile for a two-sided 95 % interval, ``Phi^-1(0.975)``."""

QUANTILES: tuple[float, ...] = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95 % by default).

    ``(p + z^2/2n -/+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = k/n``
    (Wilson 1927; Agresti & Coull 1998): unlike the normal approximation it stays inside
    [0, 1] and is sensible at 0 or n successes.

    Parameters
    ----------
    successes : int
        k, 0 <= k <= n.
    n : int
        Trials, > 0.
    z : float
        Normal quantile (1.96 for 95 %).
    """
    if n <= 0 or not 0 <= successes <= n:
        raise ConfigError(f"wilson_interval needs 0 <= successes <= n and n > 0; got "
                          f"{successes} of {n}")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # at k = 0 (k = n) the lower (upper) bound is exactly 0 (1); rounding would miss it
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def _quantiles(values: np.ndarray) -> dict[str, Any]:
    finite = values[np.isfinite(values)]
    out: dict[str, Any] = {"n": int(finite.size)}
    if finite.size:
        qs = np.quantile(finite, QUANTILES)
        out["mean"] = float(finite.mean())
        out["quantiles"] = {f"{q:g}": float(v) for q, v in zip(QUANTILES, qs)}
    return out


def summarise(spec: Any, table: Any) -> dict[str, Any]:
    cols = {name: table[name].to_numpy() for name in metric_columns()}
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    status = np.asarray(table["status"].to_pylist(), dtype=object)
    out: dict[str, Any] = {}
    for name in spec.controller_names:
        sel = ctrl == name
        n = int(sel.sum())
        ok = sel & (status == "ok")
        k = int(ok.sum())
        lo, hi = wilson_interval(k, n)
        metrics = {key: _quantiles(np.asarray(cols[key], float)[ok])
                   for key in metric_columns() if key not in ("fall_time", "end_time")}
        metrics["fall_time"] = _quantiles(np.asarray(cols["fall_time"], float)[sel & ~ok])
        # every controller of a sweep has runs (wilson_interval refuses n = 0 above)
        out[name] = {"runs": n, "balanced": k, "success_rate": k / n,
                     "ci95": [lo, hi], "ci_method": "Wilson score, 95 %",
                     "status": {s: int((sel & (status == s)).sum())
                                for s in ("ok", "fallen", "diverged")},
                     "metrics": metrics}
    return out


def worst_rows(spec: Any, table: Any, name: str) -> list[int]:
    """Row indices of controller ``name``'s worst runs: falls first (earliest first), then
    the largest ``worst_metric`` (NaN counts as worst)."""
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    rows = np.flatnonzero(ctrl == name)
    status = np.asarray(table["status"].to_pylist(), dtype=object)[rows]
    end = table["end_time"].to_numpy()[rows]
    metric = table[spec.worst_metric].to_numpy()[rows].astype(float)
    metric = np.where(np.isnan(metric), np.inf, metric)
    ok = status == "ok"
    # lexsort: last key primary -> ok last; fallen by end time; ok by -metric
    key2 = np.where(ok, -metric, end)
    order = np.lexsort((table["run"].to_numpy()[rows], key2, ok))
    return rows[order[:spec.worst_cases]].tolist()




def grid_summary(spec: Any, table: Any) -> dict[str, Any] | None:
    """Per controller and grid point: runs, success rate with its interval, and the median
    of every metric (the data of the metric-against-key plots); None without a [grid]."""
    grid = spec.grid
    if grid is None:
        return None
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    status = np.asarray(table["status"].to_pylist(), dtype=object)
    point = table["run"].to_numpy() % grid.points
    cols = {name: np.asarray(table[name].to_numpy(), float) for name in metric_columns()}
    out: dict[str, Any] = {"keys": list(grid.keys),
                           "values": [v.tolist() for v in grid.values], "controllers": {}}
    for name in spec.controller_names:
        rows = []
        for p in range(grid.points):
            sel = (ctrl == name) & (point == p)
            n = int(sel.sum())
            ok = sel & (status == "ok")
            k = int(ok.sum())
            lo, hi = wilson_interval(k, n) if n else (math.nan, math.nan)
            med = {}
            for key, values in cols.items():
                finite = values[ok][np.isfinite(values[ok])]
                med[key] = float(np.median(finite)) if finite.size else None
            rows.append({"point": p, "runs": n, "balanced": k,
                         "success_rate": k / n if n else None, "ci95": [lo, hi],
                         "median": med})
        out["controllers"][name] = rows
    return out


def fmt_rate(result: Mapping[str, Any]) -> str:
    """``"97.30 % (95 % CI 96.90-97.60 %), 9730/10000 balanced"``."""
    lo, hi = result["ci95"]
    return (f"{100 * result['success_rate']:.2f} % (95 % CI {100 * lo:.2f}-{100 * hi:.2f} %),"
            f" {result['balanced']}/{result['runs']} balanced")


def summary_lines(summary: Mapping[str, Any]) -> list[str]:
    """One line per controller: success rate and interval; ROA coverage if present."""
    lines = []
    for name, result in summary.get("results", {}).items():
        lines.append(f"{name}: success {fmt_rate(result)}")
    for name, grid in summary.get("roa", {}).get("controllers", {}).items():
        lines.append(f"{name}: region of attraction, {100 * grid['grid_balanced']:.1f} % of "
                     "the (phi_0, phi_dot_0) grid balanced")
    return lines
