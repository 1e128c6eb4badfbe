"""Muhammad et al. 2013 reproduction (issue 5, item 1): every published number is a row, and the
verdicts the physics decides come out as measured."""

import json

import pytest

from twipkit.studies.base import run_study
from twipkit.studies.published import muhammad2013 as pub


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    outcome, folder = run_study("muhammad2013", out, quick=True)
    return outcome, folder


def rows(outcome):
    return {c.claim: c for c in outcome.claims}


def test_every_published_model_and_gain_entry_has_a_row(study):
    outcome, _ = study
    r = rows(outcome)
    # 13 printed A_i x 4 entries, 7 B pairs x 3, 14 K_i and N_i x 6 (Muhammad et al. 2013, III.2 and
    # IV)
    assert sum(c.section.startswith("Sector models") for c in outcome.claims) == 13 * 4 + 7 * 3
    assert sum(c.section.startswith("Gains") for c in outcome.claims) == 2 * 14 * 6
    for number, *_ in pub.A_TABLE:
        assert f"model {number} A(phi',phi)" in r
    # the misprints are named, not hidden
    assert r["models 11/12 B(phi') per wheel"].verdict.startswith("differs")
    assert "misprint" in r["models 11/12 B(phi') per wheel"].reason
    assert r["K_11 phi"].verdict.startswith("differs") and "B11/B12" in r["K_11 phi"].reason
    assert r["N_4 phi'"].verdict.startswith("differs")
    # everything else about the models and gains reproduces
    others = [c for c in outcome.claims if c.section.startswith(("Sector", "Gains"))
              and "11" not in c.claim and "12" not in c.claim
              and c.claim not in ("N_4 phi'", "N_6 phi'")]
    assert others and all(c.reproduced for c in others)


def test_simulation_claims(study):
    outcome, _ = study
    r = rows(outcome)
    for label in ("proposed", "conventional"):
        for what in ("tilt", "velocity", "orientation"):
            assert f"{what} settling time (2 %), {label}" in r
            assert f"{what} overshoot, {label}" in r
    # measured, not copied: the proposed controller's tilt overshoot is within a point of the
    # paper's 12.8 % even in the shortened run
    assert r["tilt overshoot, proposed"].ours == pytest.approx(12.8, abs=1.0)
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
    data = json.loads((folder / "results.json").read_text())
    assert len(data["claims"]) == len(outcome.claims)
    assert data["data"]["push"]["assumed"]["duration_s"] == 0.5
