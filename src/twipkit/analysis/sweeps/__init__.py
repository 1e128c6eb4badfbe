"""Monte Carlo and grid sweeps with regions of attraction, resumable and distributable.

A *sweep file* (TOML; schema :mod:`twipkit.config.sweep`, every key:
docs/reference/sweep.md) names a base scenario, one or more controllers, distributions over
what is uncertain and/or a grid over one or two keys; :func:`run_sweep` simulates every run
(batched on the engine through the one assembly, in chunks), writes each finished chunk at
once, and reports success rates, metric distributions, per-grid-point summaries, the worst
cases as scenario files that re-run exactly, and a region of attraction.

One module per concept: :mod:`~twipkit.analysis.sweeps.spec` (the resolved sweep),
:mod:`~twipkit.analysis.sweeps.sampling` (draws, seeds, batches of runs),
:mod:`~twipkit.analysis.sweeps.store` (Parquet chunks), :mod:`~twipkit.analysis.sweeps.
statistics` (rates, intervals, quantiles, worst runs, grid summaries),
:mod:`~twipkit.analysis.sweeps.roa` (region of attraction),
:mod:`~twipkit.analysis.sweeps.worst_cases` (scenario files),
:mod:`~twipkit.analysis.sweeps.run` (the driver).

Output folder (``DIR``)::

    spec.json                the resolved sweep and its hash (what a resumed run must match)
    chunks/runs-A-B.parquet  one row per (run, controller) for runs A <= i < B: run,
                             controller, run_seed, draw.<key>, plant.<param> (every plant
                             parameter), status, end_time, fall_time (s), command_peak,
                             command_rms, <phi|v|psi>.<metric>
    roa/items-A-B.parquet    the region-of-attraction runs
    summary.json             per controller: success rate, Wilson 95 % interval, status
                             counts, metric quantiles, worst cases; per grid point; the ROA
    worst_cases/*.toml       scenario files: ``twip simulate`` reproduces the run exactly
    *.png                    figures (written by the command line's plotter)
"""

from twipkit.analysis.sweeps.run import SweepOutcome, check_sweep, dask_client, run_sweep
from twipkit.analysis.sweeps.sampling import (
    compute_chunk,
    run_seed_sequence,
    sample_runs,
    simulate_run,
)
from twipkit.analysis.sweeps.spec import (
    Distribution,
    GridSpec,
    RoaSpec,
    SweepSpec,
    load_sweep,
    sweep_from_dict,
)
from twipkit.analysis.sweeps.statistics import summary_lines, wilson_interval
from twipkit.analysis.sweeps.store import load_results, load_roa_results
from twipkit.analysis.sweeps.worst_cases import to_toml

__all__ = ["Distribution", "GridSpec", "RoaSpec", "SweepOutcome", "SweepSpec", "check_sweep",
           "compute_chunk", "dask_client", "load_results", "load_roa_results", "load_sweep",
           "run_seed_sequence", "run_sweep", "sample_runs", "simulate_run", "summary_lines",
           "sweep_from_dict", "to_toml", "wilson_interval"]
