"""The Q-parameterisation paper (2016) reproduction (issue 5, item 2): every published number and
claim is a row, and the verdicts the physics decides come out as measured."""

import json

import pytest

from twipkit.studies import qparam2016 as study_module
from twipkit.studies.published import qparam2016 as pub


@pytest.fixture(scope="module")
def study(quick_study):
    """The study's quick run (outcome, folder), from the session's one quick report."""
    out, outcome = quick_study("qparam2016")
    return outcome, out / "qparam2016"


def rows(outcome):
    return {c.claim: c for c in outcome.claims}


def _entries(claim):
    return {e.claim: e for e in claim.entries}


def test_every_published_design_number_is_in_one_claim(study):
    outcome, _ = study
    r = rows(outcome)
    for name in ("damping ratio zeta for 10 % overshoot",
                 "natural frequency omega_n (0.1 s, zeta 0.6)"):
        assert r[name].reproduced, name
    poles = r["state-feedback poles s1 from the specification"]
    assert poles.reproduced and len(poles.entries) == 6
    shared = r["design numbers any plant of eq. 4's structure shares (F2 on X and v, K(s)'s "
               "s^3 coefficient)"]
    assert shared.reproduced
    assert set(_entries(shared)) == {"F2 gain on X", "F2 gain on v",
                                     "K(s) denominator s^3 coefficient"}
    plant = r["plant-dependent design numbers (F1, F2 on theta and omega, Q, K(s))"]
    # the paper prints no plant: its plant-dependent numbers cannot be compared, one claim
    assert plant.verdict == "not applicable"
    e = _entries(plant)
    assert sum(k.startswith("F1 gain") for k in e) == len(pub.F1)
    assert sum(k.startswith("K(s) numerator") for k in e) == 5
    # Q scales with the plant: ours (for a 15 kg robot) is nowhere near the printed 3.4e10
    # (a ratio, not a percentage), and the printed K(s) is inconsistent with the printed Q
    # (measured 4.6e16 against 3.4e10: 1e14 is over 1000 times the printed value, so the
    # verdict does not hang on the plant's details)
    assert e["scalar Q = Y(0) / Nt(0)"].ours > 1e14
    assert e["scalar Q = Y(0) / Nt(0)"].difference.endswith("x")
    assert not r["printed K(s) is consistent with the printed Q (K(inf) = Q)"].reproduced
    # checks true by construction of our own design are not claims
    assert "observer poles placed (largest error)" not in r
    assert "K(s) has an integrator (denominator constant term 0)" not in r
    assert outcome.data["design"]["self_checks"]["K_has_integrator"]
    # pole placement on the 6-state observer: measured 1e-11 (rounding times the
    # eigenvector conditioning); 1e-8 leaves a factor 1000 for another LAPACK
    assert outcome.data["design"]["self_checks"]["observer_poles_placed_error"] < 1e-8


def test_paper_design_linear_and_nonlinear(study):
    outcome, _ = study
    r = rows(outcome)
    assert r["the designed controller stabilises the TWIP (linear model)"].reproduced
    # on the robot it falls: the linear loop asks for more than 1e8 N m in every test
    assert not r["the designed controller stabilises the TWIP (nonlinear robot)"].reproduced
    demanded = outcome.data["nonlinear_paper"]["torque_demanded_linear_Nm"]
    # (measured 8e9 at least): 1e8 N m is seven orders of magnitude above a wheel motor's
    # few N m, so "falls" is no near miss
    assert min(demanded.values()) > 1e8
    assert all(v["status"] != "ok" for v in outcome.data["nonlinear_paper"]["outcome"].values())
    label = "(paper's design, linear)"
    # its tilt reaches 1e5-1e12 deg on the linear model: no comparison there counts as
    # reproduced (or as not reproduced): all are "not applicable"
    linear = [c for c in outcome.claims if c.claim.endswith(label)]
    assert len(linear) == 9 and all(c.verdict == "not applicable" for c in linear)
    assert "the linear model holds for a few degrees" in linear[0].reason
    # the paper's design on our linear plant rejects the 20 % push far worse than LQR
    m = outcome.data["linear"]["metrics"]
    # measured 1.2e5 rad against 0.38 rad (3e5 times); 100 times is the claim "far worse"
    # with room for any plant detail
    assert m["qparam"]["step"]["peak_phi"] > 100 * m["lqr"]["step"]["peak_phi"]
    # and the step force's static lean is physics: atan-free linear value F E / ... = -0.3 rad
    # (measured 1.8e-4 rad apart at the end of the run: the LQR's remaining transient;
    # 1e-3 rad is 5 times that)
    assert outcome.data["linear"]["series"]["qparam"]["step"]["phi"][-1] == pytest.approx(
        outcome.data["linear"]["series"]["lqr"]["step"]["phi"][-1], abs=1e-3)


def test_realisable_comparison_rows_and_measured_verdicts(study):
    outcome, _ = study
    r = rows(outcome)
    for label in ("realisable, nonlinear", "optimised Q(s), nonlinear"):
        for name in ("Q-param rejects the 20 % step force better: peak tilt",
                     "Q-param rejects the 20 % step force better: position ISE",
                     "Q-param rejects the impulse better: peak tilt",
                     "Q-param rejects the impulse better: position ISE",
                     "Q-param responds faster: position step settling (2 %)",
                     "Q-param responds faster: position step rise time (10-90 %)",
                     "LQR's tilt response is smoother (impulse): total variation",
                     "Q-param shows an initial control spike on the position step"):
            assert f"{name} ({label})" in r
    m = outcome.data["nonlinear"]["metrics"]
    # every realisable controller balances through all three tests
    for c in ("qparam", "qparam_optimised", "lqr"):
        assert set(m[c]["status"].values()) == {"ok"}, c
    # under the constant push both keep a position offset (the robot must lean ~0.3 rad into
    # it; K's integrator acts on a mix of x and phi errors); the Q-param one is smaller
    assert r["Q-param rejects the 20 % step force better: position ISE "
             "(realisable, nonlinear)"].reproduced
    # the scalar Q's first command is Q times the step: hundreds of N m for 0.1 m
    q = outcome.data["nonlinear"]["scalar_q"]
    # the first command is Q times the step exactly (an ideal actuator; measured equal to
    # the last digit): 1e-9 for rounding
    assert m["qparam"]["peak_u"]["reference"] == pytest.approx(q * study_module.REF_NONLINEAR,
                                                               rel=1e-9)
    assert r["Q-param shows an initial control spike on the position step "
             "(realisable, nonlinear)"].reproduced
    # a response that overshoots by more than its step has no speed-of-response rise time:
    # 10 % and 90 % are crossed on the way up of the spike (the scalar Q's overshoots
    # ~300 % with its first command at hundreds of N m)
    assert m["qparam"]["reference"]["overshoot"] > study_module.OVERSHOOT_RISE_LIMIT
    for c, label in (("qparam", "realisable, nonlinear"),
                     ("qparam_optimised", "optimised Q(s), nonlinear")):
        rise = r[f"Q-param responds faster: position step rise time (10-90 %) ({label})"]
        if m[c]["reference"]["overshoot"] > study_module.OVERSHOOT_RISE_LIMIT:
            assert rise.verdict == "not applicable" and "spike" in rise.reason
        else:
            assert rise.verdict in ("reproduced", "not reproduced")
    # the optimised Q(s) respects its effort limit on the robot, and removes the spike
    assert r["optimised Q(s) keeps the position-step command within the effort limit"].reproduced
    assert m["qparam_optimised"]["peak_u"]["reference"] < 0.1 * m["qparam"]["peak_u"]["reference"]
    # position alone cannot hold the 20 % push: a right-half-plane zero below the RHP pole
    po = outcome.data["nonlinear"]["position_only"]
    assert 0 < max(po["zeros"]) < max(po["poles"])
    assert min(po["peak_tilt_linear_rad"].values()) > 1.0


def test_report_files(study):
    outcome, folder = study
    for name in ("report.md", "report.html", "results.json", "linear_paper_design.png",
                 "nonlinear_step.png", "nonlinear_impulse.png", "nonlinear_reference.png",
                 "comparison.png"):
        assert (folder / name).is_file(), name
    html = (folder / "report.html").read_text()
    assert "data:image/png;base64," in html and "scalar Q" in html
    data = json.loads((folder / "results.json").read_text())
    assert len(data["claims"]) == len(outcome.claims)
    assert data["data"]["step_force_N"] == pytest.approx(0.2 * 15.0 * 9.81)
