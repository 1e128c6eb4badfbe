"""The Arduino adaptive-PD study (twipkit.studies.adaptive_pd): rows, physics-given verdicts,
report."""

from __future__ import annotations

import itertools
import json
import math

import pytest

from twipkit.studies import adaptive_pd as study
from twipkit.studies.published import adaptive_pd as pub


@pytest.fixture(scope="module")
def outcome(quick_study):
    """The study's quick run, from the session's one quick report."""
    return quick_study("adaptive_pd")[1]


def _claim(outcome, name):
    matches = [c for c in outcome.claims if c.claim == name]
    assert len(matches) == 1, f"claim {name!r} appears {len(matches)} times"
    return matches[0]


def test_every_published_claim_is_a_row(outcome) -> None:
    for label, kind in pub.TABLE1_CONTROLLERS:
        for column, paper in zip(("balances", "overshoot", "resists a push"),
                                 pub.TABLE1[kind]):
            if paper is None:      # the paper's "-": not a claim, no row
                assert not [c for c in outcome.claims if c.claim == f"{label}: {column}"]
            else:
                _claim(outcome, f"{label}: {column}")
    for name in ("delay decreases as a goes from 0.90 to 0.75",
                 "distortion (content above 5 Hz) increases as a goes from 0.90 to 0.75",
                 "a = 0.80 is a good compromise of the four",
                 "the error limit protects the balance from a large speed error",
                 "the speed loop drives the robot forward at the reference speed"):
        _claim(outcome, name)
    # true by construction (the clip bounds what it clips): checked, not claimed
    assert not [c for c in outcome.claims if "keeps the tilt reference bounded" in c.claim]
    for c in outcome.claims:
        assert c.verdict in ("reproduced", "differs", "not reproduced", "not applicable")
        assert c.source and c.section


def test_stochastic_claims_rest_on_a_monte_carlo(outcome) -> None:
    rows = outcome.data["table1"]
    # 30 runs: the Wilson 95 % interval's half-width is then at most 0.17 (at a rate of
    # 0.5), so a verdict against 0.5 ("balances" / "falls") is decided for a measured rate
    # outside about 0.5 +- 0.17, and an all-or-nothing row (0/30, 30/30) has its far bound
    # within 0.12 of 0 or 1
    for label, kind in pub.TABLE1_CONTROLLERS:
        c = _claim(outcome, f"{label}: balances")
        assert rows[kind]["runs"] >= 30 and c.interval is not None
        assert "95 % interval" in c.reason
        lo, hi = c.interval
        assert lo <= rows[kind]["balanced"] / rows[kind]["runs"] <= hi
    for c in outcome.claims:
        if c.claim.endswith(": resists a push") and c.verdict != "not applicable":
            assert c.interval is not None


def test_the_hardware_variants_settle_the_question(outcome) -> None:
    hw = outcome.data["hardware"]
    assert set(hw) == set(study.HARDWARE)
    nominal = hw[study.NOMINAL]
    # on the voltage drive as assumed the D-containing controllers all fall: Table 1 does
    # not come true
    assert not nominal["table1_holds"]
    for kind in ("PD_7_20", "PD_4_40", "PID", "adaptive_untuned", "adaptive_tuned"):
        assert nominal["balanced"][kind][0] == 0
    # a current-controlled (torque-source) drive makes the motor a torque source: every
    # published PD set balances every run there
    current = [h for h in hw if hw[h]["drive"] == "current"]
    for h in current:
        for kind in ("P", "PD_7_20", "PID", "adaptive_untuned", "adaptive_tuned"):
            ok, n = hw[h]["balanced"][kind]
            assert ok == n, (h, kind)
    best = max(hw.values(), key=lambda h: h["as_published"])
    assert best["drive"] == "current" and best["as_published"] > nominal["as_published"]
    table = outcome.tables[0]
    assert table["rows"][0][0] == "the paper (Table 1)" and len(table["rows"]) == 5
    assert any("hardware" in f or "Table 1 comes true" in f for f in outcome.findings)


def test_filter_metrics_follow_the_filter_physics(outcome) -> None:
    coeffs = outcome.data["filter"]["coefficients"]
    assert outcome.data["filter"]["status"] == "ok"      # the recording robot stayed up
    hf = [coeffs[str(a)]["hf_error_deg"] for a in pub.COMPLEMENTARY["coefficients"]]
    # more weight on the accelerometer (smaller a) lets more of its noise and the body's own
    # acceleration through: the high-frequency error grows monotonically from 0.90 to 0.75
    assert all(x < y for x, y in itertools.pairwise(hf))
    # tau = a dt / (1 - a) (eq. 2 inverted): 90 ms at 0.90, 30 ms at 0.75
    assert coeffs["0.9"]["tau_s"] == pytest.approx(0.09)
    assert coeffs["0.75"]["tau_s"] == pytest.approx(0.03)
    # behind the raw accelerometer tilt, the lag shrinks with tau: a first-order low-pass
    # delays slow content by its time constant, so the lags differ by about 90 - 30 = 60 ms
    # (measured 70.5 and 15.5 ms: 55 ms); half that difference, 30 ms, is the band
    assert coeffs["0.9"]["lag_vs_accel_ms"] > coeffs["0.75"]["lag_vs_accel_ms"] + 30.0
    assert _claim(outcome, "distortion (content above 5 Hz) increases as a goes from 0.90 "
                           "to 0.75").reproduced


def test_speed_source_robot_needs_the_speed_loop_gain_in_a_narrow_band(outcome) -> None:
    from twipkit.control.pid import adaptive_pd_gains
    from twipkit.model import load_model

    model = load_model(study.robot_params())
    p_gains = adaptive_pd_gains("P")
    # tilt feedback alone (speed gain 0) cannot balance: the linearised loop is unstable
    assert study.loop_radius(model, p_gains, 0.0, study.DT) > 1.0
    gain, radius = study.choose_speed_gain(model, p_gains, study.DT)
    # the least spectral radius on choose_speed_gain's 0.05 grid (deterministic: measured
    # 1.80, radius 0.976); the band is half a grid step either side
    assert radius < 1.0 and gain == pytest.approx(1.8, abs=0.025)
    # the published PD set read per loop at 100 Hz is unstable for every speed gain tried
    pd = adaptive_pd_gains("PD_7_20", loop_period=study.DT)
    assert study.choose_speed_gain(model, pd, study.DT)[1] > 1.0
    assert outcome.data["design"]["P"]["speed_gain"] == pytest.approx(gain)


def test_table1_verdicts_the_physics_determines(outcome) -> None:
    rows = outcome.data["table1"]
    # the D-containing controllers fall within seconds (a 5-10 Hz loop instability; measured
    # first falls 0.76-1.17 s): 3 s is over twice the latest of them, and well before the
    # first fall of P, the controller that balances (5.5 s, 2 of its 30 runs), so the band
    # separates the instability from a rare noise-driven fall
    for kind in ("PD_7_20", "PD_4_40", "PID", "adaptive_untuned"):
        assert not rows[kind]["balances"] and rows[kind]["first_fall_s"] < 3.0
    assert not _claim(outcome, "PD (kp 4, kd 40): balances").reproduced
    # the paper's PI does not balance; neither does ours (P does, so the verdict says
    # something here; were P to fall too it would be "not applicable")
    assert not rows["PI"]["balances"]
    assert _claim(outcome, "PI: balances").verdict == (
        "reproduced" if rows["P"]["balances"] else "not applicable")
    # a controller that does not balance has no push verdict
    c = _claim(outcome, "PID: resists a push")
    assert c.ours is None and c.verdict == "not applicable"


def test_error_limit_bounds_the_tilt_reference(outcome) -> None:
    runs = outcome.data["driving"]["runs"]
    for r in runs.values():
        assert r["runs"] >= 30
        if r["error_limit"]:
            assert r["max_tilt_reference_deg"] <= r["tilt_reference_bound_deg"] + 1e-9
            assert r["tilt_reference_bound_deg"] == pytest.approx(
                math.degrees(outcome.data["driving"]["speed_gain"] * study.ERROR_LIMIT))


def test_sensitivity_and_notes_are_reported(outcome) -> None:
    from twipkit.studies.claims import wilson_interval

    sens = outcome.data["sensitivity_balances"]
    assert set(study.VARIANTS) <= set(sens)
    assert "200 Hz loop (kd per loop)" in sens and "kd per ms" in sens
    # every cell is a Monte Carlo decided as the balance column is, not one run
    for variant, by_kind in sens.items():
        assert set(by_kind) == set(outcome.data["table1"])
        for kind, cell in by_kind.items():
            assert cell["runs"] >= 30, (variant, kind)
            lo, hi = wilson_interval(cell["balanced"], cell["runs"])
            assert cell["outcome"] == ("balances" if lo > 0.5 else
                                       "falls" if hi < 0.5 else "sometimes")
    rows = outcome.data["table1"]
    assert sens["nominal"]["P"]["balanced"] == rows["P"]["balanced"]
    assert outcome.tables[1]["rows"][0][0] == "nominal"
    assert len(outcome.tables[1]["rows"]) == len(sens)
    assert any("ASSUMED" in n for n in outcome.notes)
    assert any("kd reading" in n for n in outcome.notes)


def test_the_toppling_sweep_is_a_monte_carlo(outcome) -> None:
    from twipkit.studies.claims import wilson_interval

    sweeps = outcome.data["push_sweep"]
    assert set(sweeps) == set(study.SWEEP_HARDWARE)
    hw = outcome.data["hardware"]
    for h, by_kind in sweeps.items():
        # only the controllers that balance on that hardware are swept
        assert set(by_kind) == {k for k, ok in hw[h]["balances"].items() if ok}
        for sweep in by_kind.values():
            impulses = [float(j) for j in sweep]
            assert impulses == sorted(impulses) and len(impulses) == len(study.PUSH_FORCES)
            for cell in sweep.values():
                assert cell["runs"] >= 30
                assert tuple(cell["interval"]) == wilson_interval(cell["survived"],
                                                                  cell["runs"])
    for kind, row in outcome.data["table1"].items():
        j = row["smallest_toppling_impulse_Ns"]
        if j is not None:
            assert sweeps[study.NOMINAL][kind][f"{j:.1f}"]["interval"][1] < 0.5
        else:   # none topples most runs, or it does not balance (nothing to topple)
            assert not row["balances"] or all(
                c["interval"][1] >= 0.5 for c in sweeps[study.NOMINAL][kind].values())


def test_run_study_writes_the_report(tmp_path, outcome, monkeypatch) -> None:
    from twipkit.studies.base import run_study

    monkeypatch.setattr(study, "compute", lambda **_: outcome)
    _, folder = run_study("adaptive_pd", tmp_path)
    assert (folder / "report.md").is_file()
    html = (folder / "report.html").read_text()
    assert "data:image/png;base64" in html
    results = json.loads((folder / "results.json").read_text())
    assert len(results["claims"]) == len(outcome.claims)
    assert "P: balances" in (folder / "report.md").read_text()
