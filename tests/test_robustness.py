"""Monte Carlo robustness sweeps (issue 6, items 3-5): spec validation, determinism across
chunkings, resume after an interruption, re-runnable worst cases, Wilson intervals, dask,
the command line."""

import copy
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from twipkit.analysis import robustness
from twipkit.analysis.robustness import (
    compute_chunk,
    load_results,
    load_sweep,
    run_seed_sequence,
    run_sweep,
    simulate_run,
    sweep_from_dict,
    wilson_interval,
)
from twipkit.cli import app
from twipkit.errors import ConfigError
from twipkit.report.grid_plots import save_all_sweep_plots

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SMALL = EXAMPLES / "sweep_small.toml"
runner = CliRunner()


def small_doc(**sweep) -> dict:
    """examples/sweep_small.toml, shortened for tests (0.4 s runs, the push at 0.2 s)."""
    data = tomllib.loads(SMALL.read_text())
    data["sweep"].update({"runs": 20, "duration": 0.4, **sweep})
    data["disturbance"][0]["start"] = 0.2
    data["roa"] = {"phi": {"low": "-40deg", "high": "40deg", "points": 3},
                   "phi_dot": {"low": -2.0, "high": 2.0, "points": 2}, "duration": 0.3}
    return data


def small_spec(**sweep):
    return sweep_from_dict(small_doc(**sweep), where="test.toml", base_dir=EXAMPLES)


def columns(table) -> dict:
    return {name: table[name].to_pylist() for name in table.column_names}


def assert_tables_equal(a, b) -> None:
    """Bit-for-bit equal, NaN equal to NaN."""
    assert a.column_names == b.column_names
    for name in a.column_names:
        x, y = a[name].to_pylist(), b[name].to_pylist()
        if isinstance(x[0], float):
            np.testing.assert_array_equal(np.array(x), np.array(y), err_msg=name)
        else:
            assert x == y, name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted sweep in one chunk of 50 (all 20 runs)."""
    out = tmp_path_factory.mktemp("sweep") / "ref"
    outcome = run_sweep(small_spec(chunk_size=50), out, roa=False, plots=False)
    return out, outcome


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("change, match", [
    (lambda d: d.update(extra={}), r"test\.toml:\ \[extra\]:\ unknown\ section"),
    (lambda d: d["sweep"].update(runz=3), r"test\.toml:\ \[sweep\]\ runz:\ unknown\ key"),
    (lambda d: d["sweep"].pop("runs"),
     r"test\.toml: \[sweep\] runs: required, missing \(or give a \[grid\]\)"),
    (lambda d: d["sweep"].update(runs=0),
     r"test\.toml: \[sweep\] runs: expected an integer >= 1"),
    (lambda d: d["sweep"].update(scenario="nope.toml"),
     r"test.toml: \[sweep\] scenario: scenario file '.*nope.toml' does not exist"),
    (lambda d: d["sweep"].update(worst_metric="phi.fast"),
     r"test\.toml: \[sweep\] worst_metric: expected one of 'end_time', 'command_peak',"),
    (lambda d: d["parameters"].update(body_mass={"dist": "gamma"}),
     r"test\.toml: \[parameters\] body_mass.dist: expected one of 'constant', 'uniform', 'integ"),
    (lambda d: d["parameters"].update(body_mass={"dist": "uniform", "low": 1.0}),
     r"test\.toml: \[parameters\] body_mass: dist = 'uniform' needs high"),
    (lambda d: d["parameters"].update(body_mass={"dist": "normal", "mean": 15.0, "std": 3.0}),
     r"test\.toml: \[parameters\] body_mass: the value must be positive"),
    (lambda d: d["parameters"].update(com_height={"dist": "uniform", "low": 2.0,
                                                  "high": 1.0}),
     r"test\.toml: \[parameters\] com_height: needs low <= high"),
    (lambda d: d["parameters"].update(resistance=2.0),
     r"test\.toml: \[parameters\] resistance: robot 'muhammad2013' has no \[motor\] \(its inputs"),
    (lambda d: d["parameters"].update(masss=2.0),
     r"test\.toml: \[parameters\] masss: unknown key"),
    (lambda d: d["parameters"].update(inertia={"same_as": "com_height"}),
     r"test\.toml: \[parameters\] inertia same_as: must name another \[parameters\] key drawn wi"),
    (lambda d: d["parameters"].update(slope={"dist": "uniform", "low": 0, "high": "95deg"}),
     r"test\.toml: \[parameters\] slope: values must lie in \(-1\.5708, 1\.5708\)"),
    (lambda d: d.update(sensors={"accelerometer": {"noise_std": 0.01}}),
     r"test\.toml: \[sensors\.accelerometer\]: the base scenario fits no accelerometer \(add \[s"),
    (lambda d: d["sensors"]["gyro"].update(noise_std=0.01),
     r"test\.toml: \[sensors\.gyro\]: give one of noise_std, noise_density"),
    (lambda d: d["timing"].update(delay_ticks={"dist": "uniform", "low": 0, "high": 2}),
     r'test\.toml: \[timing\] delay_ticks: an integer quantity needs dist = "integers" or a cons'),
    (lambda d: d["initial"].update(phi={"dist": "uniform", "low": 1, "high": 2,
                                        "scale": True}),
     r"test\.toml: \[initial\] phi: scale = true is not allowed here \(give values in the key's "),
    (lambda d: d["controller"].append({"kind": "scheduled", "rate_hz": 500.0}),
     r"test\.toml: \[\[controller\]\] 3 name: two controllers are named 'scheduled'"),
    (lambda d: d["controller"][0].update(kind="magic"),
     r"test\.toml: \[\[controller\]\] 1 kind: expected one of 'pole-placement', 'lqr', 'state-fe"),
    (lambda d: d["disturbance"][0].update(on="roof"),
     r"test\.toml: \[\[disturbance\]\] 1 on: expected one of 'body', 'left', 'right', 'wheels'"),
    (lambda d: d["roa"].update(samples=4),
     r'test\.toml: \[roa\] samples: > 1 needs plants = "sampled" \(the nominal pla'),
])
def test_spec_errors_name_file_and_key(change, match):
    data = small_doc()
    change(data)
    with pytest.raises(ConfigError, match=match):
        sweep_from_dict(data, where="test.toml", base_dir=EXAMPLES)


def test_examples_load():
    expected = {"sweep_small": {"conventional", "scheduled"},
                "sweep_doubled_mass": {"conventional", "scheduled"},
                "sweep_com_height": {"lqr"}}
    paths = sorted(EXAMPLES.glob("sweep_*.toml"))
    assert {p.stem for p in paths} == set(expected)
    for path in paths:
        spec = load_sweep(path)
        assert set(spec.controller_names) == expected[path.stem], path
    assert load_sweep(EXAMPLES / "sweep_doubled_mass.toml").runs == 10_000


def test_hash_ignores_runs_and_chunking_but_not_physics():
    a = small_spec()
    assert small_spec(runs=33, chunk_size=3).hash == a.hash
    assert small_spec(seed=12).hash != a.hash
    assert small_spec(duration=0.5).hash != a.hash


# --------------------------------------------------------------------------- statistics
def test_wilson_interval_against_hand_computation():
    # 18 of 24, z = 1.959964: centre (0.75 + z^2/48) / (1 + z^2/24) = 0.715506, half width
    # z / (1 + z^2/24) sqrt(0.75 * 0.25 / 24 + z^2 / 2304) = 0.164500 (by hand, 6 digits)
    lo, hi = wilson_interval(18, 24)
    assert lo == pytest.approx(0.551006, abs=2e-6)
    assert hi == pytest.approx(0.880006, abs=2e-6)
    # 0 of 10: the interval is [0, z^2/(n + z^2)] = [0, 0.277533] (Wilson's upper bound)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(3.841459 / 13.841459, abs=1e-6)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(10 / 13.841459, abs=1e-6)
    with pytest.raises(ConfigError, match="0 <= successes <= n"):
        wilson_interval(3, 2)


# --------------------------------------------------------------------------- determinism
def test_run_randomness_is_the_spawned_child():
    children = np.random.SeedSequence(11).spawn(30)
    for i in (0, 7, 29):
        np.testing.assert_array_equal(run_seed_sequence(11, i).generate_state(4),
                                      children[i].generate_state(4))


def test_chunk_size_7_and_50_give_identical_tables(reference, tmp_path):
    ref_dir, ref = reference
    outcome = run_sweep(small_spec(chunk_size=7), tmp_path / "c7", roa=False, plots=False)
    assert outcome.computed == 3 and ref.computed == 1
    a, b = load_results(ref_dir), load_results(tmp_path / "c7")
    assert a.num_rows == 40
    assert_tables_equal(a, b)
    # and a single run recomputed on its own (a batch of one) is the same row
    alone = compute_chunk(small_spec(), "runs", 13, 14)
    row = [r for r in a.to_pylist() if r["run"] == 13]
    assert [r["status"] for r in row] == alone["status"]
    np.testing.assert_array_equal([r["phi.iae"] for r in row], alone["phi.iae"])


def test_resume_after_interruption_recomputes_only_missing_chunks(reference, tmp_path):
    ref_dir, _ = reference
    out = tmp_path / "resume"
    spec = small_spec(chunk_size=7)
    calls = []

    class Killed(Exception):
        pass

    def kill_after_one_chunk(done: int, total: int) -> None:
        calls.append(done)
        if len(calls) == 2:        # the first report is the start; the second: one chunk
            raise Killed

    with pytest.raises(Killed):
        run_sweep(spec, out, progress=kill_after_one_chunk, roa=False, plots=False)
    chunks = sorted(p.name for p in (out / "chunks").iterdir())
    assert chunks == ["runs-0000000-0000007.parquet"]
    # a kill in the middle of writing leaves only a temporary file, which is ignored
    (out / "chunks" / ".runs-0000007-0000014.parquet.1.2.tmp").write_bytes(b"half")
    finished = (out / "chunks" / chunks[0]).stat().st_mtime_ns
    outcome = run_sweep(spec, out, roa=False, plots=False)
    assert (outcome.reused, outcome.computed) == (1, 2)
    assert (out / "chunks" / chunks[0]).stat().st_mtime_ns == finished   # not recomputed
    assert_tables_equal(load_results(ref_dir), load_results(out))
    # running it again computes nothing
    assert run_sweep(spec, out, roa=False, plots=False).computed == 0
    # another sweep may not write into the folder
    with pytest.raises(ConfigError, match="holds another sweep"):
        run_sweep(small_spec(seed=99), out, roa=False, plots=False)


# --------------------------------------------------------------------------- outputs
def test_summary_counts_rates_intervals_and_worst_case_files(reference):
    out, _ = reference
    summary = json.loads((out / "summary.json").read_text())
    table = load_results(out)
    for name in ("conventional", "scheduled"):
        result = summary["results"][name]
        status = [r["status"] for r in table.to_pylist() if r["controller"] == name]
        k = status.count("ok")
        assert result["runs"] == 20 and result["balanced"] == k
        # Wilson 1927 by hand (not wilson_interval itself), z = 1.959964
        z, n = 1.959963984540054, 20
        centre = (k / n + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(k / n * (1 - k / n) / n + z * z / (4 * n * n))
        lo = 0.0 if k == 0 else centre - half
        hi = 1.0 if k == n else centre + half
        assert result["ci95"] == pytest.approx([lo, hi], abs=1e-12)
        assert result["success_rate"] == pytest.approx(k / n, abs=1e-15)
        assert len(result["worst_cases"]) == 2
        assert all((out / case["file"]).is_file() for case in result["worst_cases"])
    q = summary["results"]["scheduled"]["metrics"]["phi.iae"]["quantiles"]
    assert q["0"] <= q["0.5"] <= q["1"]


def test_worst_case_file_reproduces_the_run_exactly(reference, tmp_path):
    out, _ = reference
    summary = json.loads((out / "summary.json").read_text())
    case = summary["results"]["conventional"]["worst_cases"][0]
    result = runner.invoke(app, ["simulate", str(out / case["file"]), "--out",
                                 str(tmp_path / "rerun"), "--no-plots"])
    assert result.exit_code == 0, result.output
    metrics = json.loads((tmp_path / "rerun" / "metrics.json").read_text())["metrics"]
    row = next(r for r in load_results(out).to_pylist()
               if r["run"] == case["run"] and r["controller"] == "conventional")
    assert metrics["status"] == row["status"]
    assert metrics["end_time"] == row["end_time"]            # exact: same arithmetic
    assert metrics["command_peak"] == row["command_peak"]
    assert metrics["command_rms"] == row["command_rms"]
    for sig in ("phi", "v", "psi"):
        for name in ("iae", "undershoot", "final_value"):
            value = metrics["steps"][sig].get(name)
            assert (value is None and math.isnan(row[f"{sig}.{name}"])) or \
                value == row[f"{sig}.{name}"], (sig, name)
    # the trajectory, gyro noise included, is the sweep's own run, bit for bit
    again = simulate_run(small_spec(), case["run"], "conventional")
    csv = np.genfromtxt(tmp_path / "rerun" / "trajectory.csv", delimiter=",", names=True)
    n = again.trajectory_length(0)
    np.testing.assert_array_equal(csv["phi"], again.states[0, :n, 4])
    np.testing.assert_array_equal(csv["gyro_pitch"], again.measurements["gyro_pitch"][0, :n])
    # the file is the run's one-robot scenario: seed = its run seed, no twins, no noise_seed
    doc = tomllib.loads((out / case["file"]).read_text())
    assert doc["scenario"]["seed"] == row["run_seed"] and "noise_seed" not in doc["scenario"]
    assert doc.get("variation", {}).get("robots", 1) == 1


def test_each_runs_noise_is_its_one_robot_scenarios():
    """Run j's sensors are keyed by run_seed_j, exactly the keys of the base scenario with
    seed = run_seed_j, given to the sensors per robot (so a run's noise does not depend on
    the runs it is batched with); sampled noise settings are per robot."""
    from dataclasses import replace

    from twipkit.analysis.sweeps.sampling import batch_scenario
    from twipkit.config.assembly import build_sensors

    spec = small_spec()
    draws, seeds = robustness.sample_runs(spec, [3, 5, 9])
    batch = batch_scenario(spec, spec.controllers[0], [3, 5, 9], draws=draws, seeds=seeds)
    gyro = build_sensors(batch)["gyro"]
    assert gyro.per_robot_seeds
    for j, seed in enumerate(seeds):
        alone = build_sensors(replace(spec.base, seed=int(seed), variation={}))["gyro"].seed
        assert gyro.seed[j] == alone == int(seed)
    np.testing.assert_array_equal(gyro.noise_density,
                                  draws["sensors.gyro.noise_density"])


def test_base_scenario_may_not_name_noise_seeds(tmp_path):
    base = (EXAMPLES / "muhammad2013_scheduled.toml").read_text().replace(
        "seed = 3\n", "seed = 3\nnoise_seed = 4\n", 1)
    (tmp_path / "base.toml").write_text(base)
    data = small_doc()
    data["sweep"]["scenario"] = str(tmp_path / "base.toml")
    with pytest.raises(ConfigError,
                       match=r"base.toml: \[scenario\] noise_seed: each run's noise seed"):
        sweep_from_dict(data, where="test.toml", base_dir=EXAMPLES)


def test_roa_fractions_count_the_tables_balanced_runs_and_the_heat_map_is_written(tmp_path):
    """The map against a brute-force count of the ROA table's rows (the independent check
    against single runs is test_oracles.py's test_roa_map_equals_individual_runs_...)."""
    spec = small_spec(runs=2)
    outcome = run_sweep(spec, tmp_path / "roa", monte_carlo=False, plots=save_all_sweep_plots)
    roa = outcome.summary["roa"]
    table = robustness.load_roa_results(tmp_path / "roa").to_pylist()
    assert len(table) == 3 * 2 * 2          # 3 x 2 grid, one sample, two controllers
    for name in ("conventional", "scheduled"):
        frac = np.array(roa["controllers"][name]["balanced_fraction"])
        assert frac.shape == (3, 2)
        count = np.zeros((3, 2))
        for row in table:
            if row["controller"] == name:
                count[row["i_phi"], row["i_phi_dot"]] += row["status"] == "ok"
        np.testing.assert_array_equal(frac, count)       # one sample per cell
        assert roa["controllers"][name]["grid_balanced"] == pytest.approx(count.mean())
    png = tmp_path / "roa" / "roa_scheduled.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- dask
def test_dask_two_workers_match_single_process(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    ref_dir, _ = reference
    # threads, not processes: starting two worker processes costs seconds per test run;
    # the task function and its pickled arguments are the same either way
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        outcome = run_sweep(small_spec(chunk_size=5), tmp_path / "dask", client=client,
                            roa=False, plots=False)
    assert outcome.computed == 4
    assert_tables_equal(load_results(ref_dir), load_results(tmp_path / "dask"))


# --------------------------------------------------------------------------- CLI
def test_cli_sweep_prints_one_line_per_controller(tmp_path):
    path = tmp_path / "tiny.toml"
    doc = copy.deepcopy(small_doc(runs=4, chunk_size=4, worst_cases=1))
    doc["sweep"]["scenario"] = str(EXAMPLES / "muhammad2013_scheduled.toml")
    doc.pop("roa")
    from twipkit.analysis.robustness import to_toml

    path.write_text(to_toml(doc))
    result = runner.invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out"),
                                 "--no-plots"])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stdout.splitlines() if "success" in line]
    assert [line.split(":")[0] for line in lines] == ["conventional", "scheduled"]
    assert "95 % CI" in lines[0]
    # twip roa on a file without [roa]: one line, exit 2
    result = runner.invoke(app, ["roa", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and "needs a [roa] table" in result.output


def test_cli_sweep_errors_are_one_line_exit_2_nothing_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\nname = "x"\nscenario = "none.toml"\nruns = 2\nseed = 1\n'
                   '[[controller]]\nkind = "lqr"\nrate_hz = 100.0\n')
    for args in (["sweep", str(bad), "--out", str(tmp_path / "o")],
                 ["sweep", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")],
                 ["sweep", str(SMALL), "--out", str(tmp_path / "o"), "--workers", "2",
                  "--scheduler", "tcp://x:1"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 2, result.output
        assert result.output.startswith("error: ") and result.output.count("\n") == 1
        assert not (tmp_path / "o").exists()
