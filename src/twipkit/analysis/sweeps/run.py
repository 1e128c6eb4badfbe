"""Running a sweep: every check first, then the chunks (here or on dask), the summary, the
worst cases; plots by a caller-given plotter (compute code never imports plotting).

Before anything is written the output folder is checked (a file, a parent that is not a
folder, no permission, a name too long), every controller is designed (a design error names
the sweep file's ``[[controller]] i``), and one chunk's resources are estimated. A folder
that holds another sweep's ``spec.json`` but no finished chunk (a sweep that failed before
its first chunk) is taken over; one with finished chunks of another sweep is refused. A
failure before the first chunk removes the folder this call created.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.analysis.sweeps.roa import roa_summary
from twipkit.analysis.sweeps.sampling import batch_scenario, compute_chunk, sample_runs
from twipkit.analysis.sweeps.spec import SweepSpec, load_sweep
from twipkit.analysis.sweeps.statistics import grid_summary, summarise
from twipkit.analysis.sweeps.store import (
    _pyarrow,
    finished_chunks,
    load_results,
    load_roa_results,
    todo,
    write_chunk,
)
from twipkit.analysis.sweeps.worst_cases import write_worst_cases
from twipkit.errors import ConfigError
from twipkit.io import check_output_dir, user_mode_dir

__all__ = ["Plotter", "Progress", "SweepOutcome", "check_sweep", "dask_client", "run_sweep"]

Progress = Callable[[int, int], None]
Plotter = Callable[[Mapping[str, Any], Any, Path], list[Path]]
"""``(summary, table, folder) -> paths``: writes the sweep's figures (twipkit.report)."""


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out_dir : Path
    summary : dict
        The content of ``summary.json``.
    computed, reused : int
        Chunks computed in this call and finished chunks found and kept.
    wall_time : float
        s, this call.
    """

    out_dir: Path
    summary: dict[str, Any]
    computed: int
    reused: int
    wall_time: float


def _write_json(path: Path, data: Any) -> None:
    from twipkit.sim.output import _jsonable

    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


@contextlib.contextmanager
def dask_client(*, workers: int | None = None, scheduler: str | None = None
                ) -> Iterator[Any]:
    """A ``distributed.Client``: a local cluster of ``workers`` processes (one thread each)
    or the existing scheduler at ``scheduler`` (``tcp://host:8786``)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("--workers/--scheduler need dask.distributed: pip install "
                          "'twipkit[sweep]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise ConfigError(f"--scheduler: cannot reach {scheduler!r} ({exc})") from None
        with client:
            yield client
        return
    if workers is None or workers < 1:
        raise ConfigError(f"--workers: expected a positive integer; got {workers!r}")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield client


def check_sweep(spec: SweepSpec) -> None:
    """Every check that needs no output: each controller designed (cached for this
    thread's chunks), one chunk's resources estimated."""
    from twipkit.config.assembly import assemble, check_resources

    runs = np.array([0])
    draws, seeds = sample_runs(spec, runs)
    for c in spec.controllers:
        batch = batch_scenario(spec, c, runs, draws=draws, seeds=seeds)
        assemble(batch, cache=True, controller_where=c["where"], describe=False)
        check_resources(c["scenario"], robots=min(spec.chunk_size, spec.runs),
                        channels=40, where=spec.source)
        if spec.roa is not None:
            from dataclasses import replace

            check_resources(replace(c["scenario"], duration=spec.roa.duration),
                            robots=min(spec.chunk_size, spec.roa.items), channels=40,
                            where=spec.source)


def run_sweep(spec: SweepSpec | str | Path, out_dir: str | Path, *,
              progress: Progress | None = None, client: Any = None,
              monte_carlo: bool = True, roa: bool = True,
              plots: Plotter | bool | None = None) -> SweepOutcome:
    """Run (or resume) a sweep into ``out_dir``: chunks, summary, worst cases, plots.

    Finished chunks in ``out_dir`` whose hash matches the spec are kept; only the missing
    runs are computed, so an interrupted sweep re-run with the same file continues where it
    stopped and the result is the same however it was split.

    Parameters
    ----------
    spec : SweepSpec or path
        From :func:`~twipkit.analysis.sweeps.spec.load_sweep`, or a sweep file.
    out_dir : path
        Result folder (created with the user's umask).
    progress : callable ``(items_done, items_total) -> None``, optional
        Called after each chunk (items: runs plus region-of-attraction points).
    client : distributed.Client, optional
        Run the chunks as dask tasks (:func:`dask_client`).
    monte_carlo, roa : bool
        Which parts to run (the region of attraction only if the spec has [roa]).
    plots : callable, optional
        A :data:`Plotter` (``twipkit.report.sweep_plots.save_sweep_plots``); None or False:
        no figures.

    Returns
    -------
    SweepOutcome
    """
    start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    if plots is True:
        raise ConfigError("run_sweep(plots=...) takes a plotter, e.g. "
                          "twipkit.report.sweep_plots.save_sweep_plots")
    out = check_output_dir(out_dir, what="--out", allow_existing=True)
    _pyarrow()
    check_sweep(spec)
    created = not out.exists()
    user_mode_dir(out)
    try:
        outcome = _run(spec, out, progress=progress, client=client,
                       monte_carlo=monte_carlo, roa=roa, start=start,
                       plotter=plots or None)
    except BaseException:
        if created and not any((out / d).is_dir() and any((out / d).glob("*.parquet"))
                               for d in ("chunks", "roa")):
            shutil.rmtree(out, ignore_errors=True)   # nothing worth resuming
        raise
    return outcome


def _run(spec: SweepSpec, out: Path, *, progress: Progress | None, client: Any,
         monte_carlo: bool, roa: bool, start: float, plotter: Plotter | None
         ) -> SweepOutcome:
    info_path = out / "spec.json"
    n_ctrl = len(spec.controllers)
    if info_path.is_file():
        try:
            old = json.loads(info_path.read_text(encoding="utf-8")).get("hash")
        except (OSError, ValueError):
            old = None
        has_chunks = any((out / d).is_dir() and any((out / d).glob("*.parquet"))
                         for d in ("chunks", "roa"))
        if old != spec.hash and has_chunks:
            raise ConfigError(f"{out} holds another sweep's results (hash {str(old)[:12]}, "
                              f"this one {spec.hash[:12]}): resume needs the same sweep "
                              "file; use another --out or remove the folder")
    info = {"hash": spec.hash, "roa_hash": spec.roa_hash,
            "spec": {**spec.to_dict(), "roa_items": spec.roa.items if spec.roa else 0},
            "resolved": spec.describe()}
    _write_json(info_path, info)

    parts: list[tuple[str, Path, str, int]] = []
    if monte_carlo:
        parts.append(("runs", out / "chunks", spec.hash, spec.runs))
    if roa and spec.roa is not None:
        parts.append(("roa", out / "roa", spec.roa_hash, spec.roa.items))
    tasks: list[tuple[str, Path, str, int, int]] = []
    reused = done_items = total_items = 0
    for part, folder, digest, total in parts:
        user_mode_dir(folder)
        finished, _broken = finished_chunks(folder, digest, total, n_ctrl)
        reused += len(finished)
        total_items += total
        remaining = todo(finished, total, spec.chunk_size)
        done_items += total - sum(b - a for a, b in remaining)
        tasks += [(part, folder, digest, a, b) for a, b in remaining]
    if progress is not None:
        progress(done_items, total_items)

    def finish(task: tuple[str, Path, str, int, int], cols: Mapping[str, Any]) -> None:
        nonlocal done_items
        part, folder, digest, a, b = task
        write_chunk(folder, part, a, b, cols, digest)
        done_items += b - a
        if progress is not None:
            progress(done_items, total_items)

    if client is None:
        for task in tasks:
            finish(task, compute_chunk(spec, task[0], task[3], task[4]))
    else:
        from distributed import as_completed

        futures = {client.submit(compute_chunk, spec, t[0], t[3], t[4], pure=False): t
                   for t in tasks}
        try:
            for future in as_completed(futures):
                finish(futures[future], future.result())
        finally:
            for future in futures:
                future.cancel()

    summary: dict[str, Any] = {"name": spec.name, "description": spec.description,
                               "source": spec.source, "hash": spec.hash, "runs": spec.runs,
                               "seed": spec.seed, "controllers": list(spec.controller_names),
                               "draws": {k: d.to_dict() for k, d in spec.draws.items()},
                               "worst_metric": spec.worst_metric}
    table = None
    if monte_carlo:
        table = load_results(out, spec)
        summary["results"] = summarise(spec, table)
        listing = write_worst_cases(spec, table, out)
        for name, cases in listing.items():
            summary["results"][name]["worst_cases"] = cases
        grid = grid_summary(spec, table)
        if grid is not None:
            summary["grid"] = grid
    if roa and spec.roa is not None:
        summary["roa"] = roa_summary(spec, load_roa_results(out, spec))
    summary["chunks"] = {"computed": len(tasks), "reused": reused}
    wall = time.perf_counter() - start
    summary["wall_time_s"] = wall
    if plotter is not None:
        summary["plots"] = [p.name for p in plotter(summary, table, out)]
    _write_json(out / "summary.json", summary)
    return SweepOutcome(out_dir=out, summary=summary, computed=len(tasks), reused=reused,
                        wall_time=wall)
