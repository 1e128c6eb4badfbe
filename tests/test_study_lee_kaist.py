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


# ------------------------------------------------------------- oracles for the experiments
# The study's plant is the paper's printed linear model under the printed gain at 200 Hz
# (zero-order hold), so each experiment has an exact discrete-time answer, computed here by
# hand (scipy's matrix exponential, not the engine): the ideal runs must equal it, and the
# runs with the sensors must lie within the noise's reach of the same loop with the
# sensors' dynamics and no noise.
def _zoh():
    from twipkit.model.linear import discretize_zoh

    lin = lee_kaist._printed_model()
    K, _ = lee_kaist.printed_gain()
    Phi, Gam = discretize_zoh(np.asarray(lin.A), np.asarray(lin.B), lee_kaist.DT)
    return lin, K, Phi, Gam


def _ideal_response(reference, duration):
    """The sampled loop u_k = -K (x_k - r(t_k)) from rest (or the 10 deg start when
    ``reference`` is None): t (T,), x (T, 6)."""
    _, K, Phi, Gam = _zoh()
    n = round(duration / lee_kaist.DT)
    t = np.arange(n + 1) * lee_kaist.DT
    x = np.zeros((n + 1, 6))
    if reference is None:
        x[0, 4] = lee_kaist.PHI0
    for k in range(n):
        r = np.zeros(6) if reference is None else reference(t[k])
        x[k + 1] = Phi @ x[k] - Gam @ (K @ (x[k] - r))
    return t, x


def _sensed_loop():
    """The loop with Table 1's tilt sensor (125 Hz first-order low-pass of the tilt samples,
    exact for an input linear between ticks, as the engine's law states), an unlimited gyro
    and the direct estimate (x = the wheels' mean x - R phi + R tilt, v its backward
    difference + R gyro, psi from the wheels' difference, psi' its backward difference), as
    s_{k+1} = A s_k + Bn n_k: s = (x 6, filtered tilt, previous tilt, previous wheels'
    x - R phi, previous psi, previous wheel and yaw noise), n = (tilt noise, gyro noise,
    the encoders' quantisation error in x (m) and in psi (rad)). Returns (A, Bn, noise
    covariance)."""
    lin, K, Phi, Gam = _zoh()
    dt = lee_kaist.DT
    R = lee_kaist.implied_geometry(lin)["wheel_radius"]
    e = np.eye(12)
    tau = 1.0 / (2 * math.pi * pub.TILT_SENSOR["bandwidth_hz"])
    a = math.exp(-dt / tau)
    filtered = a * e[6] + (1 - a) * e[7] + (1 - tau * (1 - a) / dt) * (e[4] - e[7])
    wheel = e[0] - R * e[4]
    C = np.vstack([wheel + R * filtered, (wheel - e[8] - e[10]) / dt + R * e[5], e[2],
                   (e[2] - e[9] - e[11]) / dt, filtered, e[5]])
    D = np.array([[R, 0, 1, 0], [0, R, 1 / dt, 0], [0, 0, 0, 1], [0, 0, 0, 1 / dt],
                  [1, 0, 0, 0], [0, 1, 0, 0]])
    A = np.zeros((12, 12))
    Bn = np.zeros((12, 4))
    A[:6, :6] = Phi
    A[:6] -= Gam @ K @ C
    Bn[:6] = -Gam @ K @ D
    A[6], A[7], A[8], A[9] = filtered, e[4], wheel, e[2]
    Bn[10, 2] = Bn[11, 3] = 1.0
    # Table 1's resolutions as white noise of that rms (as the study models them); each
    # wheel's count error uniform over one count q (variance q^2/12), independent: x takes
    # R times their mean, psi R / (2 L) times their difference
    q = 2 * math.pi / lee_kaist.COUNTS_PER_REV
    noise = np.diag([(pub.TILT_SENSOR["resolution_deg_rms"] * lee_kaist.DEG) ** 2,
                     (pub.GYRO["resolution_deg_s"] * lee_kaist.DEG) ** 2,
                     R ** 2 * q ** 2 / 24, (R / (2 * lee_kaist.HALF_TRACK)) ** 2 * q ** 2 / 6])
    return A, Bn, noise, R


def test_the_exact_loop_oracles_are_stable():
    """The two hand-built loops above are stable (the oracles' spread is stationary)."""
    A, _, _, _ = _sensed_loop()
    assert np.abs(np.linalg.eigvals(A)).max() < 1.0
    _, K, Phi, Gam = _zoh()
    assert np.abs(np.linalg.eigvals(Phi - Gam @ K)).max() < 1.0


def test_experiments(study):
    from scipy.linalg import solve_discrete_lyapunov

    from twipkit.analysis.metrics import step_metrics

    outcome, _ = study
    d = outcome.data
    bal = d["balancing"]
    duration = bal["ideal"]["end_time_s"][0]         # the quick run's 4 s
    # Ideal sensing: the exact sampled loop. The engine integrates it with RK4 at 1 ms
    # substeps; on modes up to |lambda| = 44 /s the local error is (h lambda)^5/120 = 1.4e-9
    # per substep and ~2e-8 of the signal over the dominant (14 /s) modes' 4000 substeps:
    # 1e-6 relative is 50x that (measured 1e-11), and a one-tick shift of a settling or
    # half-rate crossing (5 ms) is far outside it.
    t, x = _ideal_response(None, duration)
    ideal = step_metrics(t, x[:, 4], target=0.0, initial=lee_kaist.PHI0, min_hold=1.0)
    assert bal["ideal"]["status"] == ["ok"]
    assert bal["ideal"]["settling_time_5_s"][0] == pytest.approx(ideal.settling_time_5,
                                                                 rel=1e-6)
    assert bal["ideal"]["overshoot_percent"][0] == pytest.approx(ideal.overshoot, rel=1e-6)
    # Table 1's tilt sensor and an unlimited gyro, 30 noise realisations: each run is the
    # noise-free sensed loop (exact, _sensed_loop) plus the loop's response to the sensors' noise:
    # the tilt sensor's 0.05 deg rms and the gyro's 0.1 deg/s rms (Table 1's resolutions,
    # read as white noise as the study models them) and the encoders' quantisation (2000
    # counts: uniform, q^2/12). The stationary tilt deviation sigma_phi comes from the
    # discrete Lyapunov equation of that loop (0.0119 deg; an upper bound this early in the
    # run, where the noise response has not reached its stationary spread: the 30 runs show
    # 0.7 of it). Overshoot moves by 100 sigma_phi / 10 deg (0.12 %), the 5 % settling time
    # by sigma_phi over the tilt's slope where it enters the band (6 ms). Each run within
    # 4.5 sigma: two-sided Gaussian false alarm 6.8e-6 per value, 4e-4 for all 60 (the
    # bands before: settling < 2 s and mean overshoot 15-45 %).
    A, Bn, noise, R = _sensed_loop()
    s0 = np.zeros(12)
    s0[[4, 6, 7]] = lee_kaist.PHI0
    s0[8] = -R * lee_kaist.PHI0
    s = np.empty((len(t), 12))
    s[0] = s0
    for k in range(len(t) - 1):
        s[k + 1] = A @ s[k]
    sensed = step_metrics(t, s[:, 4], target=0.0, initial=lee_kaist.PHI0, min_hold=1.0)
    spread = solve_discrete_lyapunov(A, Bn @ noise @ Bn.T)
    sigma_phi = math.sqrt(spread[4, 4])
    k = round(sensed.settling_time_5 / lee_kaist.DT)
    slope = abs(s[k + 1, 4] - s[k - 1, 4]) / (2 * lee_kaist.DT)
    unlimited = bal["sensors, gyro unlimited"]
    assert all(st == "ok" for st in unlimited["status"])
    assert len(unlimited["status"]) >= 30
    for settle, over in zip(unlimited["settling_time_5_s"], unlimited["overshoot_percent"]):
        assert settle == pytest.approx(sensed.settling_time_5, abs=4.5 * sigma_phi / slope)
        assert over == pytest.approx(sensed.overshoot, abs=4.5 * 100 * sigma_phi /
                                     lee_kaist.PHI0)
    # the paper's 7 Hz gyro: from 10 deg the gyro saturates and the robot falls. The claim
    # is that saturation is the regime, not an incident: more than half of its samples at
    # the +/-80 deg/s range (Table 1) before the fall
    assert all(st == "fallen" for st in bal["sensors"]["status"])
    assert bal["sensors"]["gyro_saturated_fraction"] > 0.5
    sweep = d["balancing_sweeps"]
    assert sweep["sensors"]["status"][0] == "ok"                     # 2 deg stays up
    assert all(st == "ok" for st in sweep["ideal"]["status"])       # linear plant
    r = rows(outcome)
    balancing = pub.CLAIMS["balancing"][0]
    sensed_claim = r[balancing + " (10 deg), with its sensors"]
    # decided from a Monte Carlo of the sensor noise, not from a couple of runs
    assert not sensed_claim.reproduced and sensed_claim.ours == "balanced 0/30" and \
        sensed_claim.interval
    assert r[balancing + " (ideal sensing)"].reproduced
    # rectilinear ramp: tracked with either sensing, against the claim's own threshold
    # ("follows the reference quite well": TRACK_RTOL of the reference, the study's
    # definition); the ideal run is the exact loop's (same 1e-6 as above; the delay to half
    # the rate is a difference of tick times, so equal when the crossing tick is)
    rect = d["rectilinear"]
    for sensing in ("ideal", "sensors"):
        assert all(st == "ok" for st in rect[sensing]["status"])
        assert rect[sensing]["tail_rate_error_rms"] < lee_kaist.TRACK_RTOL * lee_kaist.V_REF
    t, x = _ideal_response(lee_kaist._velocity_reference, rect["ideal"]["end_time_s"][0])
    after = t >= lee_kaist.STEP_TIME
    tt = t[after] - lee_kaist.STEP_TIME
    v_ref = np.array([lee_kaist._velocity_reference(ti)[1] for ti in t[after]])
    half = lee_kaist.V_REF / 2
    delay = tt[np.argmax(x[after, 1] >= half)] - tt[np.argmax(v_ref >= half)]
    assert rect["ideal"]["delay_to_half_s"][0] == pytest.approx(delay, abs=1e-9)
    v = step_metrics(tt, x[after, 1], target=lee_kaist.V_REF, initial=0.0, min_hold=1.0)
    assert rect["ideal"]["undershoot_percent"][0] == pytest.approx(v.undershoot, rel=1e-6)
    tail = tt >= tt[-1] - 2.0
    assert rect["ideal"]["tail_rate_error_rms"] == pytest.approx(
        math.sqrt(np.mean((x[after, 1][tail] - lee_kaist.V_REF) ** 2)), rel=1e-6)
    # "the reaction time delay to the reference" (section 5, Fig. 5): the delay is there and
    # the wheels first roll back (non-minimum phase: 9 % undershoot, far above rounding)
    assert delay >= 10 * lee_kaist.DT and v.undershoot > 1.0
    assert rect["step_with_sensors"]["status"] == "fallen"
    assert r[pub.CLAIMS["reaction_delay"][0]].reproduced
    # spinning: yaw is decoupled in the linear model, so the spot is held either way (the
    # claim's SPIN_DRIFT). The yaw rate's tail error with the sensors is the loop's
    # response to the encoders' quantisation through psi' (the backward difference of the
    # wheels' yaw): sigma_psi' from the same Lyapunov equation, 0.0157 rad/s, whatever the
    # gyro (yaw does not see the tilt loop). The RMS over 30 runs x 2 s has ~1 % standard
    # error; the count errors of a steady spin are a deterministic pattern, not white
    # noise, and that model error dominates: measured 0.6 % and 3.7 % above sigma; the
    # band, 15 %, is 4x the larger (the band before: < 0.05 rad/s, 3 sigma)
    spin = d["spinning"]
    sigma_rate = math.sqrt(spread[3, 3])
    for sensing in ("ideal", "sensors", "sensors, gyro unlimited"):
        assert all(st == "ok" for st in spin[sensing]["status"])
        assert spin[sensing]["world_drift_max_m"] < lee_kaist.SPIN_DRIFT
    for sensing in ("sensors", "sensors, gyro unlimited"):
        assert spin[sensing]["tail_rate_error_rms"] == pytest.approx(sigma_rate, rel=0.15)
    t, x = _ideal_response(lee_kaist._spin_reference, spin["ideal"]["end_time_s"][0])
    tail = t >= t[-1] - 2.0
    assert spin["ideal"]["tail_rate_error_rms"] == pytest.approx(
        math.sqrt(np.mean((x[tail, 3] - lee_kaist.SPIN_RATE) ** 2)), rel=1e-6)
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
