"""Sweep statistics (twipkit.analysis.sweeps.statistics) against hand computations and
brute-force counts on a table built by hand: no sweep is run, so every expected number
comes from plain Python loops over the rows written here, not from the code under test."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pytest

from twipkit.analysis.sweeps.sampling import metric_columns
from twipkit.analysis.sweeps.spec import GridSpec
from twipkit.analysis.sweeps.statistics import (
    QUANTILES,
    WILSON_Z,
    fmt_rate,
    grid_summary,
    summarise,
    summary_lines,
    wilson_interval,
    worst_rows,
)
from twipkit.errors import ConfigError

CONTROLLERS = ("lqr", "pid")
RUNS = 12        # per controller; a 2 x 3 grid cycles twice over them


def _rows() -> list[dict]:
    """Two controllers x 12 runs. Statuses, end times and metric values are chosen so that
    ties, NaN and infinity occur: 'lqr' has 4 falls and 1 divergence, 'pid' all balanced
    but one fall."""
    rng = np.random.default_rng(16)
    status = {"lqr": ["ok", "fallen", "ok", "ok", "diverged", "fallen", "ok", "ok",
                      "fallen", "ok", "fallen", "ok"],
              "pid": ["ok"] * 7 + ["fallen"] + ["ok"] * 4}
    rows = []
    for name in CONTROLLERS:
        for run in range(RUNS):
            st = status[name][run]
            row = {"run": run, "controller": name, "status": st}
            for col in metric_columns():
                row[col] = float(np.round(rng.uniform(0.0, 5.0), 3))
            row["end_time"] = 2.0 if st == "ok" else float(0.1 * (run % 5) + 0.3)
            row["fall_time"] = math.nan if st == "ok" else row["end_time"]
            rows.append(row)
    # NaN and infinity where a metric does not exist or blew up, and a tie in the worst
    # metric (phi.iae) between two balanced runs of 'lqr'
    rows[0]["phi.iae"] = math.nan
    rows[2]["phi.iae"] = math.inf
    rows[3]["phi.iae"] = rows[6]["phi.iae"] = 4.5
    rows[15]["v.overshoot"] = math.nan
    # two falls of 'lqr' at the same instant (runs 5 and 10: 0.3 s each), the run breaks it
    return rows


def _table(rows: list[dict]) -> pa.Table:
    names = list(rows[0])
    return pa.table({k: [r[k] for r in rows] for k in names})


def _spec(grid: GridSpec | None = None, worst_cases: int = 3) -> SimpleNamespace:
    return SimpleNamespace(controller_names=list(CONTROLLERS), worst_metric="phi.iae",
                           worst_cases=worst_cases, grid=grid)


def _hand_quantile(sorted_values: list[float], q: float) -> float:
    """The linear-interpolation quantile (Hyndman & Fan 1996, definition 7, numpy's
    default) by hand: position q (n - 1) between the order statistics."""
    pos = q * (len(sorted_values) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(sorted_values) - 1)
    return sorted_values[lo] + (pos - lo) * (sorted_values[hi] - sorted_values[lo])


def _hand_wilson(k: int, n: int) -> tuple[float, float]:
    z = 1.959963984540054     # Phi^-1(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (0.0 if k == 0 else centre - half), (1.0 if k == n else centre + half)


def test_wilson_z_is_the_two_sided_95_percent_normal_quantile():
    # Phi(z) = (1 + erf(z / sqrt 2)) / 2 = 0.975; erf is accurate to ~1e-16 here
    assert 0.5 * (1 + math.erf(WILSON_Z / math.sqrt(2))) == pytest.approx(0.975, abs=1e-15)
    # the default z is this one: the interval with z given explicitly is the same
    assert wilson_interval(7, 19) == wilson_interval(7, 19, WILSON_Z)
    # a larger z widens it (99 %: 2.5758)
    lo95, hi95 = wilson_interval(7, 19)
    lo99, hi99 = wilson_interval(7, 19, 2.5758293035489)
    assert lo99 < lo95 and hi99 > hi95


@pytest.mark.parametrize(("k", "n"), [(0, 1), (1, 1), (0, 7), (3, 7), (7, 7), (1, 40),
                                      (39, 40), (500, 1000)])
def test_wilson_interval_equals_the_formula_by_hand_at_edges_and_inside(k, n):
    # the same formula written out in this file; 1e-14: a few ulps of the sums of O(1)
    assert wilson_interval(k, n) == pytest.approx(_hand_wilson(k, n), abs=1e-14)


def test_wilson_interval_is_exactly_0_or_1_at_no_or_all_successes():
    # centre - half at k = 0 is 0 in exact arithmetic but rounds to +-1e-17 (either sign,
    # depending on n): the bound must be set to exactly 0 (1 at k = n), not computed
    for n in range(1, 300):
        assert wilson_interval(0, n)[0] == 0.0, n
        assert wilson_interval(n, n)[1] == 1.0, n
        lo, hi = wilson_interval(1, n)
        assert 0.0 < lo < hi <= 1.0


@pytest.mark.parametrize(("k", "n"), [(-1, 5), (6, 5), (0, 0), (1, 0), (0, -3)])
def test_wilson_interval_rejects_counts_outside_0_to_n_and_empty_trials(k, n):
    with pytest.raises(ConfigError, match=rf"0 <= successes <= n and n > 0; got {k} of {n}"):
        wilson_interval(k, n)


def test_summarise_counts_rates_intervals_and_quantiles_by_brute_force():
    rows = _rows()
    out = summarise(_spec(), _table(rows))
    assert list(out) == list(CONTROLLERS)
    for name in CONTROLLERS:
        mine = [r for r in rows if r["controller"] == name]
        n = len(mine)
        k = sum(1 for r in mine if r["status"] == "ok")
        res = out[name]
        assert (res["runs"], res["balanced"]) == (n, k)
        assert res["success_rate"] == k / n
        assert res["ci95"] == pytest.approx(list(_hand_wilson(k, n)), abs=1e-14)
        assert res["ci_method"] == "Wilson score, 95 %"
        assert res["status"] == {s: sum(1 for r in mine if r["status"] == s)
                                 for s in ("ok", "fallen", "diverged")}
        # every metric but fall_time/end_time over the balanced runs, finite values only;
        # fall_time over the runs that did not balance
        expected_keys = [c for c in metric_columns() if c not in ("fall_time", "end_time")]
        assert sorted(res["metrics"]) == sorted([*expected_keys, "fall_time"])
        for key in [*expected_keys, "fall_time"]:
            pool = [r for r in mine if (r["status"] == "ok") == (key != "fall_time")]
            values = sorted(r[key] for r in pool if math.isfinite(r[key]))
            got = res["metrics"][key]
            assert got["n"] == len(values), key
            if not values:
                assert "mean" not in got and "quantiles" not in got
                continue
            # 1e-12: sums of a dozen numbers below 5, rounded in a different order
            assert got["mean"] == pytest.approx(sum(values) / len(values), abs=1e-12)
            assert list(got["quantiles"]) == ["0", "0.05", "0.25", "0.5", "0.75", "0.95", "1"]
            for q in QUANTILES:
                assert got["quantiles"][f"{q:g}"] == pytest.approx(
                    _hand_quantile(values, q), abs=1e-12), (key, q)
    # the NaN and infinite phi.iae of lqr's runs 0 and 2 are left out: 7 balanced, 5 finite
    assert out["lqr"]["metrics"]["phi.iae"]["n"] == 5
    assert out["lqr"]["status"] == {"ok": 7, "fallen": 4, "diverged": 1}


def test_worst_rows_lists_falls_earliest_first_then_largest_metric_by_brute_force():
    rows = _rows()
    table = _table(rows)
    for name in CONTROLLERS:
        idx = [i for i, r in enumerate(rows) if r["controller"] == name]

        def badness(i: int) -> tuple:
            r = rows[i]
            if r["status"] != "ok":                     # falls and divergences first,
                return (0, r["end_time"], r["run"])     # the earliest first
            m = r["phi.iae"]
            m = math.inf if math.isnan(m) else m        # NaN counts as the worst
            return (1, -m, r["run"])                    # then the largest metric

        expected = sorted(idx, key=badness)
        for cases in (1, 3, 8, 12, 30):
            assert worst_rows(_spec(worst_cases=cases), table, name) == expected[:cases]
    # spelled out for lqr: the runs that did not balance end at 0.1 (run mod 5) + 0.3 s:
    # runs 5 and 10 at 0.3 s (the tie broken by run), 1 at 0.4 s, 8 at 0.6 s, and the
    # divergence of run 4 at 0.7 s
    lqr = worst_rows(_spec(worst_cases=12), table, "lqr")
    assert [rows[i]["run"] for i in lqr[:5]] == [5, 10, 1, 8, 4]
    # then the balanced runs: NaN and inf (runs 0 and 2, both counted infinite: run order),
    # then the rest by decreasing phi.iae with the tie at 4.5 broken by run (3 before 6)
    assert [rows[i]["run"] for i in lqr[5:7]] == [0, 2]
    rest = [rows[i]["phi.iae"] for i in lqr[7:]]
    assert rest == sorted(rest, reverse=True)
    assert [rows[i]["run"] for i in lqr[7:] if rows[i]["phi.iae"] == 4.5] == [3, 6]


def test_grid_summary_per_point_counts_and_medians_by_brute_force():
    rows = _rows()
    grid = GridSpec(keys=("parameters.body.mass", "initial.phi"),
                    values=(np.array([1.0, 2.0]), np.array([-0.1, 0.0, 0.1])))
    assert grid.points == 6
    out = grid_summary(_spec(grid), _table(rows))
    assert out["keys"] == ["parameters.body.mass", "initial.phi"]
    assert out["values"] == [[1.0, 2.0], [-0.1, 0.0, 0.1]]
    assert list(out["controllers"]) == list(CONTROLLERS)
    for name in CONTROLLERS:
        points = out["controllers"][name]
        assert [p["point"] for p in points] == list(range(6))
        for p in range(6):
            mine = [r for r in rows if r["controller"] == name and r["run"] % 6 == p]
            ok = [r for r in mine if r["status"] == "ok"]
            got = points[p]
            assert (got["runs"], got["balanced"]) == (len(mine), len(ok)) == (2, len(ok))
            assert got["success_rate"] == len(ok) / 2
            assert got["ci95"] == pytest.approx(list(_hand_wilson(len(ok), 2)), abs=1e-14)
            assert sorted(got["median"]) == sorted(metric_columns())
            for key in metric_columns():
                finite = sorted(r[key] for r in ok if math.isfinite(r[key]))
                if not finite:
                    assert got["median"][key] is None, (name, p, key)
                else:
                    mid = len(finite) // 2
                    median = (finite[mid] if len(finite) % 2
                              else 0.5 * (finite[mid - 1] + finite[mid]))
                    assert got["median"][key] == pytest.approx(median, abs=1e-12)
    # lqr's point 4 (runs 4 and 10) never balanced: a rate of 0 with Wilson's [0, z^2/(n+z^2)]
    p4 = out["controllers"]["lqr"][4]
    assert p4["balanced"] == 0 and p4["ci95"][0] == 0.0
    assert p4["ci95"][1] == pytest.approx(WILSON_Z**2 / (2 + WILSON_Z**2), abs=1e-15)


def test_grid_summary_of_a_point_with_no_runs_is_nan_and_none():
    rows = [r for r in _rows() if r["run"] < 5]     # point 5 of 6 has no runs
    grid = GridSpec(keys=("initial.phi",), values=(np.linspace(-0.1, 0.1, 6),))
    out = grid_summary(_spec(grid), _table(rows))
    empty = out["controllers"]["pid"][5]
    assert (empty["runs"], empty["balanced"], empty["success_rate"]) == (0, 0, None)
    assert all(math.isnan(v) for v in empty["ci95"])
    assert all(v is None for v in empty["median"].values())


def test_grid_summary_without_a_grid_is_none():
    assert grid_summary(_spec(None), _table(_rows())) is None


def test_fmt_rate_and_summary_lines_print_the_numbers_exactly():
    result = {"success_rate": 0.973, "ci95": [0.969, 0.976], "balanced": 9730, "runs": 10000}
    assert fmt_rate(result) == "97.30 % (95 % CI 96.90-97.60 %), 9730/10000 balanced"
    summary = {"results": {"lqr": result,
                           "pid": {"success_rate": 0.5, "ci95": [0.25, 0.75], "balanced": 1,
                                   "runs": 2}},
               "roa": {"controllers": {"lqr": {"grid_balanced": 0.4567}}}}
    assert summary_lines(summary) == [
        "lqr: success 97.30 % (95 % CI 96.90-97.60 %), 9730/10000 balanced",
        "pid: success 50.00 % (95 % CI 25.00-75.00 %), 1/2 balanced",
        "lqr: region of attraction, 45.7 % of the (phi_0, phi_dot_0) grid balanced"]
    assert summary_lines({}) == []
    assert summary_lines({"results": {"lqr": result}}) == [
        "lqr: success 97.30 % (95 % CI 96.90-97.60 %), 9730/10000 balanced"]
