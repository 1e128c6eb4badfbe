"""Muhammad et al. 2013 reproduction (issue 5, item 1): every published number is a row, and the
verdicts the physics decides come out as measured."""

import json
import math

import pytest

from twipkit.studies.published import muhammad2013 as pub


@pytest.fixture(scope="module")
def study(quick_study):
    """The study's quick run (outcome, folder), from the session's one quick report."""
    out, outcome = quick_study("muhammad2013")
    return outcome, out / "muhammad2013"


def rows(outcome):
    return {c.claim: c for c in outcome.claims}


def test_every_published_model_and_gain_entry_is_in_one_claim(study):
    outcome, _ = study
    r = rows(outcome)
    models = [c for c in outcome.claims if c.section.startswith("Sector models")]
    gains = [c for c in outcome.claims if c.section.startswith("Gains")]
    # a printed table is one claim: 3 for the models, 4 for the gains, each entry kept inside
    assert len(models) == 3 and len(gains) == 4
    # 13 printed A_i x 4 entries, 7 B pairs x 3, 14 K_i and N_i x 6 (section III.2 and IV)
    assert sum(len(c.entries) for c in models) == 13 * 4 + 7 * 3
    assert sum(len(c.entries) for c in gains) == 2 * 14 * 6
    a = r["A_i of the 13 printed sector models (4 entries each)"]
    # the 14 printed zeros are zero by the model's structure: listed, not counted
    assert a.reproduced and a.uncounted == 14
    for number, *_ in pub.A_TABLE:
        assert any(e.claim == f"model {number} A(phi',phi)" for e in a.entries)
    # N_i = K_i by eq. 21 in 64 of its 84 entries: not counted again
    n = next(c for c in gains if c.claim.startswith("N_i entries"))
    assert n.reproduced and n.uncounted == 64
    # the misprints are named, not hidden
    b = r["B_11/B_12 B(v) and B(phi') as printed (a misprint)"]
    assert b.verdict == "differs" and "misprint" in b.reason and len(b.entries) == 2
    inherited = r["K_11, K_12, N_11, N_12 as printed (inherit the B_11/B_12 misprint)"]
    assert inherited.verdict == "differs"
    assert any(e.claim == "K_11 phi" and e.verdict == "differs" for e in inherited.entries)
    assert r["N_4 and N_6 phi' as printed (copies of K's entries)"].verdict == "differs"
    # everything else about the models and gains reproduces, entry by entry
    others = [c for c in models + gains if "as printed" not in c.claim]
    assert len(others) == 4 and all(c.reproduced for c in others)
    assert all(e.reproduced for c in others for e in c.entries[: len(c.entries) - c.uncounted])


def test_simulation_claims(study):
    outcome, _ = study
    r = rows(outcome)
    for label in ("proposed", "conventional"):
        for what in ("tilt", "velocity", "orientation"):
            assert f"{what} settling time (2 %), {label}" in r
            assert f"{what} overshoot, {label}" in r
    # measured, not copied: the proposed controller's tilt overshoot is the paper's 12.8 %
    # even in the shortened run (measured 12.806 %, a deterministic run): the band is half a
    # unit in the paper's last printed digit (Muhammad et al. 2013, section V: 12.8 %)
    assert r["tilt overshoot, proposed"].ours == pytest.approx(12.8, abs=0.05)
    assert r["conventional controller fails to balance"].reproduced
    assert r["proposed controller balances"].reproduced
    # with unlimited torque a 30 N push does not topple the conventional controller
    assert not r["conventional controller falls under the 30 N push"].reproduced
    assert r["proposed controller withstands the 30 N push"].reproduced


def test_report_files(study):
    outcome, folder = study
    for name in ("report.md", "report.html", "results.json", "tracking.png", "push.png"):
        assert (folder / name).is_file()
    html = (folder / "report.html").read_text()
    assert "data:image/png;base64," in html and "tilt settling time" in html
    # the summary (badges and findings) comes before the figures, the figures before tables
    assert html.index('id="summary"') < html.index('id="results"') < html.index('id="claims"')
    assert "Misprints found" in html and "paper: overshoot 12.8 %" not in html  # in the PNG
    assert len(outcome.findings) >= 3
    data = json.loads((folder / "results.json").read_text())
    assert len(data["claims"]) == len(outcome.claims)
    assert data["data"]["push"]["assumed"]["duration_s"] == 0.5


def test_the_push_robustness_claim_follows_the_thresholds(study):
    outcome, _ = study
    th = outcome.data["push"]["thresholds"]
    tp, tc = th["proposed"]["0.5 s at G, forward"], th["conventional"]["0.5 s at G, forward"]
    c = rows(outcome)["proposed controller is more robust to pushes than the conventional"]
    if tp is None and tc is None:
        assert c.verdict == "not applicable"       # nothing toppled either: no comparison
    else:
        # strictly more: an equal smallest toppling force is not "more robust"
        more = (tp if tp is not None else math.inf) > (tc if tc is not None else math.inf)
        assert c.verdict == ("reproduced" if more else "not reproduced")
    assert "proposed" in c.reason and "conventional" in c.reason
