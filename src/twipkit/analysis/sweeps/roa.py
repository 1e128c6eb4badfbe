"""The region of attraction of a sweep: the fraction of runs that balance per (phi_0,
phi_dot_0) grid cell, per controller (the runs themselves: sampling.compute_chunk)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["roa_summary"]


def roa_summary(spec: Any, table: Any) -> dict[str, Any]:
    roa = spec.roa
    assert roa is not None
    shape = (roa.phi.size, roa.phi_dot.size)
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    ok = np.asarray(table["status"].to_pylist(), dtype=object) == "ok"
    cell = table["cell"].to_numpy()
    end = table["end_time"].to_numpy()
    out: dict[str, Any] = {**roa.to_dict(), "controllers": {}}
    for name in spec.controller_names:
        sel = ctrl == name
        frac = np.bincount(cell[sel], weights=ok[sel], minlength=shape[0] * shape[1])
        frac = frac / roa.samples
        mean_end = np.bincount(cell[sel], weights=end[sel], minlength=frac.size) / roa.samples
        out["controllers"][name] = {
            "balanced_fraction": frac.reshape(shape).tolist(),
            "mean_end_time": mean_end.reshape(shape).tolist(),
            "grid_balanced": float(frac.mean())}
    return out


