"""Lee, Kim and Kwak (KAIST) reproduction (issue 5, item 3): every published number and claim is a
row, and the verdicts the linear algebra and the simulation decide come out as measured."""

import json
import math

import numpy as np
import pytest

from twipkit.model import load_model
from twipkit.studies import lee_kaist
from twipkit.studies.published import lee_kaist as pub


@pytest.fixture(scope="module")
def study(quick_study):
    """The study's quick run (outcome, folder), from the session's one quick report."""
    out, outcome = quick_study("lee_kaist")
    return outcome, out / "lee_kaist"


def rows(outcome):
    """Every claim and every entry of a matrix claim, by name."""
    out = {c.claim: c for c in outcome.claims}
    out.update({e.claim: e for c in outcome.claims for e in c.entries})
    return out


def test_every_printed_pole_and_gain_entry_has_a_row(study):
    outcome, _ = study
    r = rows(outcome)
    for p in pub.POLES:
        p = complex(p)
        if p.imag:
            text = f"closed-loop pole {p.real:.4f} +/- {p.imag:.4f}i"
            assert f"{text}, real part" in r and f"{text}, imaginary part" in r
        else:
            assert f"closed-loop pole {p.real:.4f}" in r
    for name in ("x", "v", "psi", "psi'", "phi", "phi'"):
        assert f"gain {name}, LQR Q = diag(20, 5, 5, 1, 100, 0), R = I" in r
    assert "gain phi' (second row, as printed), LQR Q = diag(20, 5, 5, 1, 100, 0), R = I" in r
    for key in ("lqr_stable", "balancing", "rectilinear", "reaction_delay", "spinning"):
        statement = pub.CLAIMS[key][0]
        assert any(c.claim.startswith(statement) for c in outcome.claims), key


def test_printed_gain_stabilises_with_exactly_one_sign_pattern():
    K, patterns = lee_kaist.printed_gain()
    assert len(patterns) == 1
    lin = load_model("lee_kaist").linearize()
    assert np.linalg.eigvals(lin.A - lin.B @ K).real.max() < 0


def test_printed_poles_are_not_the_printed_gains(study):
    """The drive poles of the printed K are 5-10 % off the printed ones, far beyond the
    ~0.15 % that rounding the printed A, B, K can explain; the yaw pair ~0.9 % off."""
    outcome, _ = study
    r = rows(outcome)
    g = outcome.data["gain"]
    # rounding every printed entry of A, B and K by half its last digit moves the poles by
    # 0.15 % (measured, deterministic linear algebra); the band is a tenth of the 3 % below,
    # so a pole that differs by more than 3 % cannot be the printing's rounding
    assert g["rounding_sensitivity"] < 0.003
    drive = [c for name, c in r.items() if name.startswith("closed-loop pole -11.4653")
             or name.startswith("closed-loop pole -1.1780")]
    assert len(drive) == 4
    for c in drive:
        assert c.verdict.startswith("differs")
        # measured 4.9-10.2 %; 3 % is 20 times the rounding sensitivity above
        assert abs(c.ours - c.paper) / abs(c.paper) > 0.03
    for name in ("closed-loop pole -44.1030", "closed-loop pole -2.2389"):
        rel = abs(r[name].ours - r[name].paper) / abs(r[name].paper)
        # the docstring's "~0.9 %" (measured 0.88 % and 0.89 %: deterministic): above 3
        # rounding sensitivities (0.45 %), below half the drive poles' smallest gap (2.5 %)
        assert 0.0045 < rel < 0.012
    assert r[pub.CLAIMS["lqr_stable"][0]].reproduced
    poles = r["the printed poles (eq. 9) are those of the printed gain (eq. 8) on the "
              "printed model"]
    # one claim for the six printed numbers (they are one statement of the paper)
    assert poles.verdict == "differs" and len(poles.entries) == 6
    assert sum(c.claim.startswith("closed-loop pole") for c in outcome.claims) == 0


def test_recovered_weights_give_the_printed_poles(study):
    """Fitting diagonal Q (R = I) to the printed poles lands on diag(20, 5, 5, 1, 100, ~0);
    with those weights the LQR poles match the printed ones to well under 0.5 %."""
    outcome, _ = study
    g = outcome.data["gain"]
    fit = g["weights_fitted_to_printed_poles"]
    for name, expected in lee_kaist.RECOVERED_Q.items():
        # the weights the paper's authors most likely used are round numbers; the fit is
        # to poles printed to 5 significant figures, whose rounding (0.15 %, above) moves
        # a weight by at most 0.2 % here (measured: the largest miss 0.08 % on x, and
        # 0.005 absolute on the zero weight): 1 % and 0.02 leave a factor 5 for the
        # optimiser's stopping tolerance
        assert fit[name] == pytest.approx(expected, rel=0.01, abs=0.02), name
    # pole error of the recovered weights: measured 0.23 %, about the 0.15 % rounding of the
    # printed numbers plus the fitted weights' own rounding; 0.5 % is 3.3 rounding
    # sensitivities, and a tenth of the 5 % the printed gain's poles miss by
    assert g["recovered_weights_pole_error"] < 0.005
    r = rows(outcome)
    # x = sqrt(10) and psi = sqrt(2.5) follow from Q alone; v is the worst entry (~3 %)
    for name in ("x", "psi"):
        assert r[f"gain {name}, LQR Q = diag(20, 5, 5, 1, 100, 0), R = I"].reproduced
    v = r["gain v, LQR Q = diag(20, 5, 5, 1, 100, 0), R = I"]
    # measured 3.2 % (deterministic): the comment's "~3 %", to within a third either way,
    # and far above the 0.15 % rounding
    assert 0.02 < abs(v.ours - v.paper) / v.paper < 0.05
    psi_dot = r["gain psi', LQR Q = diag(20, 5, 5, 1, 100, 0), R = I"]
    # deterministic (the LQR of the printed model, measured 0.742055); 0.7421 is that to
    # the paper's 4 decimals, so the band is half a unit in the last printed digit (the
    # paper prints 0.7481)
    assert psi_dot.ours == pytest.approx(0.7421, abs=5e-5)
    # and no diagonal Q reproduces the printed gain itself: the best fit misses an entry
    # by 1.9 % (measured), over 10 times the 0.15 % rounding; 1 % is 6 roundings
    assert max(g["gain_fit_relative_error"].values()) > 0.01
    assert not r["the printed gain is an LQR gain (eq. 6-7) for R = I and some diagonal "
                 "Q"].reproduced


def test_implied_wheel_radius_is_physical():
    lin = load_model("lee_kaist").linearize()
    geo = lee_kaist.implied_geometry(lin)
    # the planar model M_a x'' + ml phi'' = tau / R, ml x'' + I_a phi'' - ml g phi = -tau
    # (implied_geometry's docstring) solved here for the accelerations, with the implied
    # numbers: it must give back the printed entries (four equations, four unknowns: exact
    # up to rounding, 1e-9)
    R, Ma, ml, Ia = (geo[k] for k in ("wheel_radius", "mass_effective", "ml", "inertia_axle"))
    g = 9.81
    D = Ma * Ia - ml ** 2
    V, PHI, PHI_DOT = 1, 4, 5
    assert -ml ** 2 * g / D == pytest.approx(lin.A[V, PHI], rel=1e-9)
    assert Ma * ml * g / D == pytest.approx(lin.A[PHI_DOT, PHI], rel=1e-9)
    assert (Ia / R + ml) / D == pytest.approx(lin.B[V, 0], rel=1e-9)
    assert -(Ma + ml / R) / D == pytest.approx(lin.B[PHI_DOT, 0], rel=1e-9)
    # and it is a plausible robot (a sanity check, not a derivation: the paper gives no
    # geometry): a small lab robot's wheel, a few kg, a positive inertia
    assert 0.04 < R < 0.12
    assert 2.0 < Ma < 15.0
    assert Ia > 0


def test_the_7_hz_gyro_is_near_the_stability_boundary(study):
    """Against the ~14 rad/s tilt/drive poles the 7 Hz (44 rad/s) first-order gyro leaves a
    barely damped pair; without it the loop is well damped."""
    outcome, _ = study
    s = outcome.data["sensors"]
    assert s["cases"]["ideal"]["min_damping"] > 0.7
    assert s["cases"]["tilt 125 Hz only"]["min_damping"] > 0.5
    full = s["cases"]["tilt 125 Hz + gyro 7 Hz"]
    assert full["min_damping"] < lee_kaist.MIN_DAMPING
    for entry in s["gyro_sweep"].values():
        assert 5.0 < entry["critical_bandwidth_hz"] < 10.0
    for rate in s["controller_rates"].values():
        assert rate["ideal_spectral_radius"] < 1.0
        assert rate["sensors_min_damping"] < lee_kaist.MIN_DAMPING
    claim = next(c for c in outcome.claims if c.claim.startswith("the sensors' bandwidths"))
    assert not claim.reproduced


def test_experiments(study):
    outcome, _ = study
    d = outcome.data
    bal = d["balancing"]
    # ideal sensing and the sensors with an unlimited gyro settle within ~1 s of a 10 deg start
    for sensing in ("ideal", "sensors, gyro unlimited"):
        assert all(st == "ok" for st in bal[sensing]["status"])
        assert all(t is not None and t < 2.0 for t in bal[sensing]["settling_time_5_s"])
        assert 15.0 < np.mean(bal[sensing]["overshoot_percent"]) < 45.0
    # the paper's 7 Hz gyro: from 10 deg the gyro saturates and the robot falls
    assert all(st == "fallen" for st in bal["sensors"]["status"])
    assert bal["sensors"]["gyro_saturated_fraction"] > 0.5
    sweep = d["balancing_sweeps"]
    assert sweep["sensors"]["status"][0] == "ok"                     # 2 deg stays up
    assert all(st == "ok" for st in sweep["ideal"]["status"])       # linear plant
    r = rows(outcome)
    balancing = pub.CLAIMS["balancing"][0]
    sensed = r[balancing + " (10 deg), with its sensors"]
    # decided from a Monte Carlo of the sensor noise, not from a couple of runs
    assert not sensed.reproduced and sensed.ours == "balanced 0/30" and sensed.interval
    assert r[balancing + " (ideal sensing)"].reproduced
    # rectilinear ramp: tracked with either sensing; non-minimum-phase delay
    rect = d["rectilinear"]
    for sensing in ("ideal", "sensors"):
        assert all(st == "ok" for st in rect[sensing]["status"])
        assert rect[sensing]["tail_rate_error_rms"] < lee_kaist.TRACK_RTOL * lee_kaist.V_REF
    delay = np.mean(rect["ideal"]["delay_to_half_s"])
    assert 0.1 < delay < 1.0
    assert np.mean(rect["ideal"]["undershoot_percent"]) > 1.0
    assert rect["step_with_sensors"]["status"] == "fallen"
    assert r[pub.CLAIMS["reaction_delay"][0]].reproduced
    # spinning: yaw is decoupled in the linear model, so the spot is held either way
    spin = d["spinning"]
    for sensing in ("ideal", "sensors"):
        assert spin[sensing]["world_drift_max_m"] < lee_kaist.SPIN_DRIFT
        assert spin[sensing]["tail_rate_error_rms"] < 0.05 * lee_kaist.SPIN_RATE
    assert all(c.reproduced for c in outcome.claims
               if c.claim.startswith(pub.CLAIMS["spinning"][0]))


def test_the_study_fits_the_library_sensors():
    """Table 1's gyro and the encoders are twipkit's own (bandwidth and resolution options,
    geometry for a published linear model), not study-local subclasses."""
    from twipkit.sim.sensors import Gyro, TiltSensor, WheelEncoders

    tilt, gyro, enc = lee_kaist.paper_sensors(wheel_radius=0.073)
    assert (type(tilt), type(gyro), type(enc)) == (TiltSensor, Gyro, WheelEncoders)
    assert gyro.bandwidth_hz == 7.0
    assert gyro.resolution == pytest.approx(math.radians(0.1))
    assert gyro.range == pytest.approx(math.radians(80.0))
    assert (enc.wheel_radius, enc.half_track) == (0.073, lee_kaist.HALF_TRACK)


def test_report_files(study):
    _, folder = study
    md = (folder / "report.md").read_text()
    assert "closed-loop pole -11.4653 +/- 7.3506i, real part" in md
    assert "uneven terrain" in md
    page = (folder / "report.html").read_text()
    assert "data:image/png;base64," in page and '<img src="balancing.png"' not in page
    payload = json.loads((folder / "results.json").read_text())
    assert {e["claim"] for c in payload["claims"] for e in c["entries"]} >= {
        "closed-loop pole -44.1030", "closed-loop pole -2.2389"}
    for name in payload["figures"]:
        assert (folder / name).stat().st_size > 1000
