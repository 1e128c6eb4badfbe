"""Lee, Kim and Kwak (KAIST): LQR on the published linear model of the KAIST robot.

What is reproduced:

* **The gain and the poles (section 4, eq. 8-9).** The printed LQR gain on the printed
  (A, B) (preset ``lee_kaist``, signs from twipkit's conventions) against the printed
  closed-loop poles; the LQR weights behind them, recovered by fitting a diagonal Q with
  R = I to the printed poles and, separately, to the printed gain; and whether the paper's
  three sets of numbers (model, gain, poles) agree with each other.
* **The sensors in the loop (section 2, Table 1).** The tilt sensor (0.05 deg rms, 125 Hz,
  +/-20 deg) and the gyro (0.1 deg/s, 7 Hz, +/-80 deg/s) measured independently -- no gyro
  integration -- plus wheel encoders for position and yaw: the sampled closed loop with the
  sensors' bandwidths, analysed exactly (linear, zero-order hold), and simulated with noise.
* **The three experiments (section 5, Fig. 4-6)** in simulation: upright balancing from an
  inclined start, rectilinear velocity tracking and spinning in place, each ideal (the
  controller sees the true state) and with the sensors.

The plant is the paper's *linear* model: there are no physical parameters, so torque limits,
saturation and nonlinearity cannot be judged. The paper's experiments are plots of runs on
the real robot without numbers; each becomes a yes/no row with our measured figures.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import brentq

from twipkit.analysis.inverse_lqr import fit_lqr_weights, lqr_for_weights
from twipkit.analysis.metrics import step_metrics
from twipkit.analysis.sampled import direct_sensing_loop_poles
from twipkit.control.state_feedback import StateFeedbackController, design_from_gains
from twipkit.errors import DesignError
from twipkit.estimation.direct import DirectEstimator
from twipkit.model import LinearModel, load_model
from twipkit.names import N_STATES, STATE_INDEX, STATE_NAMES
from twipkit.sim.engine import simulate
from twipkit.sim.sensors import Gyro, Sensor, TiltSensor, WheelEncoders
from twipkit.studies.base import StudyOutcome
from twipkit.studies.claims import (
    MIN_SEEDS,
    Claim,
    compare_bool,
    compare_number,
    compare_rate,
    matrix_claim,
)
from twipkit.studies.claims import format_number as fmt
from twipkit.studies.published import lee_kaist as pub

__all__ = ["CITATION", "TITLE", "compute", "implied_geometry", "loop_poles", "paper_sensors",
           "plot", "printed_gain"]

TITLE = "LQR on the published linear model of the KAIST robot (Lee, Kim and Kwak)"
AUTHORS = "Lee, Kim and Kwak (KAIST)"
PAPER = "Dynamics and Control of Non-holonomic Two Wheeled Inverted Pendulum Robot"
CITATION = ("D. Y. Lee, Y. H. Kim, B. S. Kim, Y. K. Kwak (KAIST), 'Dynamics and Control of "
            "Non-holonomic Two Wheeled Inverted Pendulum Robot'")

_X, _V, _PSI, _W, _PHI, _PD = (STATE_INDEX[k] for k in STATE_NAMES)
DEG = math.pi / 180.0
GRAVITY = 9.81  # m/s^2: ASSUMED (the paper prints no constants); only used by implied_geometry

# ----------------------------------------------------------------------------- assumptions
DT = 1.0 / 200.0        # s: controller period, ASSUMED (the paper does not give its rate)
RATES_HZ = (50.0, 100.0, 200.0, 500.0, 1000.0)   # controller-rate sensitivity (analysis)
HALF_TRACK = 0.15       # m: ASSUMED; only scales the encoders' yaw quantisation
COUNTS_PER_REV = 2000   # ASSUMED: a 500-line quadrature encoder, counted at the wheel
COUNTS_SWEEP = (500, 2000, 8000, 32000)
PHI0 = 10.0 * DEG       # rad: the "constant initial inclined angle" (not given; ASSUMED,
                        # inside the tilt sensor's +/-20 deg linear range)
PHI0_SWEEP_DEG = (2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
V_REF = 0.5             # m/s: rectilinear reference (Fig. 5's value is not in the text)
RAMP_TIME = 1.0         # s: v_ref ramps to V_REF over this time (ASSUMED; a step is the
                        # sensitivity case in data["rectilinear"]["step_with_sensors"])
SPIN_RATE = 1.0         # rad/s: spin reference (Fig. 6's value is not in the text)
STEP_TIME = 1.0         # s: when the velocity and spin references start
NOISE_SEED = 2002
#: Recovered LQR weights (R = I): the fit to the printed poles converges to these round
#: numbers (compute() shows the fit); state order x, v, psi, psi', phi, phi'.
RECOVERED_Q = {"x": 20.0, "v": 5.0, "psi": 5.0, "psi_dot": 1.0, "phi": 100.0, "phi_dot": 0.0}

# ----------------------------------------------------------------------------- tolerances
# Poles: rounding the printed A and B (4 significant digits) and K (5) to their last digit
# moves the closed-loop poles by at most ~0.14 % (computed in compute(): data["gain"]
# ["rounding_sensitivity"]). 0.5 % (3.5x that) separates rounding from real disagreement.
POLE_RTOL = 5e-3
# Gain entries: printed to 5 digits; the model's 4-digit rounding moves an LQR gain by
# ~0.1 % at most (same argument), so 1e-3.
GAIN_RTOL = 1e-3
# "Adequate" sensor bandwidth: every closed-loop pole with the sensors' dynamics keeps a
# damping ratio of at least 0.1 (a mode below that rings for more than ~1.5 periods per
# e-fold); the loop without sensor dynamics has 0.85.
MIN_DAMPING = 0.1
# Experiments: "follows the reference quite well" = steady velocity error within 10 % of
# the reference (RMS over the last 2 s); the spin the same for the yaw rate, plus a world
# position held within 5 cm ("on the fixed world position"); "balances" = stays up and
# the tilt is inside +/-0.5 deg (5 % of the 10 deg start) over the last second.
TRACK_RTOL = 0.10
SPIN_DRIFT = 0.05
BALANCE_BAND = 0.05

SOURCE_GAIN = "Lee, Kim and Kwak (KAIST) section 4, eq. 8-9"
SOURCE_SENSORS = "Lee, Kim and Kwak (KAIST) section 2, Table 1"
SOURCE_EXP = "Lee, Kim and Kwak (KAIST) section 5"


# ============================================================================== the gain
def _printed_model() -> LinearModel:
    return load_model("lee_kaist").linearize()


def _gain_matrix(magnitudes: np.ndarray, signs: np.ndarray, row2_phi_dot: float | None = None
                 ) -> np.ndarray:
    """(2, 6) gain, rows (left, right), from per-wheel magnitudes and one sign per state.

    The paper's inputs are (tau_R, tau_L): its first printed row is the right wheel's. The
    yaw entries change sign between the wheels (B(psi') does).
    """
    right = -signs * magnitudes
    left = right.copy()
    left[[_PSI, _W]] *= -1.0
    if row2_phi_dot is not None:
        left[_PD] = -signs[_PD] * row2_phi_dot
    return np.vstack([left, right])


def printed_gain(*, row2_as_printed: bool = True) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    """The printed gain (eq. 8) with the sign pattern that stabilises the printed model.

    Every sign of the six magnitudes is tried (the yaw pair antisymmetric between wheels);
    exactly one pattern makes ``A - B K`` Hurwitz.

    Parameters
    ----------
    row2_as_printed : bool
        Use the second (left-wheel) row's phi' entry as printed (2.0988) rather than the
        first row's 2.0908.

    Returns
    -------
    K : numpy.ndarray (2, 6)
        N m per state unit, rows (left, right), ``u = -K x``.
    stabilising : list of tuple of int
        Every stabilising sign pattern (+1 / -1 per state).
    """
    lin = _printed_model()
    k = np.asarray(pub.K, dtype=float)
    stabilising = []
    for signs in itertools.product((1, -1), repeat=N_STATES):
        K = _gain_matrix(k, np.array(signs, dtype=float))
        if np.max(np.linalg.eigvals(lin.A - lin.B @ K).real) < 0:
            stabilising.append(signs)
    if not stabilising:
        raise DesignError("no sign pattern of the printed gain stabilises the printed model")
    signs = np.array(stabilising[0], dtype=float)
    K = _gain_matrix(k, signs, pub.K_ROW2_PHI_DOT if row2_as_printed else None)
    return K, stabilising


def _sorted(poles: np.ndarray) -> np.ndarray:
    poles = np.asarray(poles, dtype=complex)
    return poles[np.lexsort((poles.imag, poles.real))]


def _printed_poles() -> np.ndarray:
    out = []
    for p in pub.POLES:
        p = complex(p)
        out += [p, p.conjugate()] if p.imag else [p]
    return _sorted(np.array(out))


def _nearest(poles: np.ndarray, target: complex) -> complex:
    return complex(poles[np.argmin(np.abs(poles - target))])


def _max_pole_error(poles: np.ndarray, targets: np.ndarray) -> float:
    return float(max(abs(_nearest(poles, p) - p) / abs(p) for p in targets))


def _rounding_sensitivity(K: np.ndarray, samples: int = 2000) -> float:
    """Largest relative pole shift when the printed A, B, K move by half a last digit."""
    lin = _printed_model()
    rng = np.random.default_rng(0)
    base = np.linalg.eigvals(lin.A - lin.B @ K)
    A = np.broadcast_to(lin.A, (samples, 6, 6)).copy()
    B = np.broadcast_to(lin.B, (samples, 6, 2)).copy()
    A[:, _V, _PHI] += rng.uniform(-5e-4, 5e-4, samples)     # 1.885
    A[:, _PD, _PHI] += rng.uniform(-5e-3, 5e-3, samples)    # 25.77
    for row, half in ((_V, 5e-4), (_W, 5e-3), (_PD, 5e-3)):  # 3.213, 31.22, 12.19
        B[:, row, :] += np.sign(lin.B[row]) * rng.uniform(-half, half, (samples, 1))
    Kp = K + np.sign(K) * rng.uniform(-5e-5, 5e-5, (samples, *K.shape))
    eig = np.linalg.eigvals(A - B @ Kp)                        # (samples, 6)
    shift = np.abs(eig[:, :, None] - base[None, None, :]).min(axis=1) / np.abs(base)
    return float(shift.max())


def _gain_study() -> tuple[list[Claim], dict[str, Any]]:
    """Section 4: printed gain on the printed model; the weights; consistency."""
    section = "LQR gain and closed-loop poles (section 4, eq. 8-9)"
    lin = _printed_model()
    K, patterns = printed_gain()
    K_sym, _ = printed_gain(row2_as_printed=False)
    ours = _sorted(np.linalg.eigvals(lin.A - lin.B @ K))
    printed = _printed_poles()
    sensitivity = _rounding_sensitivity(K)

    # the weights behind the printed poles: match the characteristic polynomial
    target_poly = np.real(np.poly(printed))

    def poly_residual(_K: np.ndarray, poles: np.ndarray) -> np.ndarray:
        return (np.real(np.poly(poles))[1:] - target_poly[1:]) / target_poly[1:]

    q_poles = fit_lqr_weights(lin, poly_residual, np.array([10.0, 1.0, 1.0, 1.0, 10.0, 1.0]))
    q_star = np.array([RECOVERED_Q[s] for s in STATE_NAMES])
    K_star, poles_star = lqr_for_weights(lin, q_star)
    poles_star = _sorted(poles_star)

    # the weights behind the printed gain (per-wheel magnitudes, first row)
    k = np.asarray(pub.K)

    def gain_residual(K_fit: np.ndarray, _poles: np.ndarray) -> np.ndarray:
        return (np.abs(K_fit[1]) - k) / k

    q_gain = fit_lqr_weights(lin, gain_residual, q_star + 0.5)
    K_gfit, poles_gfit = lqr_for_weights(lin, q_gain)
    gain_fit_error = np.abs(np.abs(K_gfit[1]) - k) / k

    claims: list[Claim] = []
    # -- printed poles against the printed gain on the printed model: one claim
    star_err = _max_pole_error(poles_star, printed)
    own_err = _max_pole_error(ours, printed)
    pole_entries = []
    for p in pub.POLES:
        p = complex(p)
        mine = _nearest(ours, p)
        reason = (f"LQR with Q = diag(20, 5, 5, 1, 100, 0), R = I gives "
                  f"{_nearest(poles_star, p):.4f}")
        if p.imag:
            text = f"{p.real:.4f} +/- {p.imag:.4f}i"
            for part, a_, b_ in (("real part", p.real, mine.real),
                                 ("imaginary part", p.imag, abs(mine.imag))):
                pole_entries.append(compare_number(
                    f"closed-loop pole {text}, {part}", a_, b_, unit="rad/s",
                    rel_tol=POLE_RTOL, reason=reason, source=SOURCE_GAIN, section=section))
        else:
            pole_entries.append(compare_number(
                f"closed-loop pole {p.real:.4f}", p.real, mine.real, unit="rad/s",
                rel_tol=POLE_RTOL, reason=reason, source=SOURCE_GAIN, section=section))
    claims.append(matrix_claim(
        "the printed poles (eq. 9) are those of the printed gain (eq. 8) on the printed "
        "model", pole_entries, source=SOURCE_GAIN, section=section,
        reason=(f"up to {fmt(100 * own_err, '%', sig=2)} apart (rounding explains "
                f"{fmt(100 * sensitivity, '%', sig=3)}); LQR with "
                f"Q = diag(20, 5, 5, 1, 100, 0), R = I gives the printed poles to "
                f"{fmt(100 * star_err, '%', sig=3)}: the gain printed is not the one whose poles "
                f"are printed")))
    claims.append(compare_bool(
        pub.CLAIMS["lqr_stable"][0], True, bool(ours.real.max() < 0),
        reason=f"printed K on printed (A, B), slowest pole {ours.real.max():.3f} rad/s; "
               f"{len(patterns)} of 64 sign patterns stabilises",
        source=SOURCE_GAIN, section=section))
    # -- the printed gain against the LQR gain of the recovered weights
    names = ("x", "v", "psi", "psi'", "phi", "phi'")
    k_star = np.abs(K_star[1])
    gain_entries: list[Claim] = []
    for name, printed_k, mine in zip(names, k, k_star):
        reason = ""
        if name == "psi'":
            reason = (f"{mine:.4f} -> {printed_k:.4f} looks like a one-digit misprint: the "
                      f"printed yaw poles need {mine:.4f}")
        elif name in ("v", "phi", "phi'"):
            reason = ("the printed drive gain is not this LQR's, whose poles are the printed "
                      "ones")
        gain_entries.append(compare_number(
            f"gain {name}, LQR Q = diag(20, 5, 5, 1, 100, 0), R = I", printed_k, float(mine),
            rel_tol=GAIN_RTOL, reason=reason, source=SOURCE_GAIN,
            section="LQR weights behind the printed numbers (section 4, eq. 6-9)"))
    gain_entries.append(compare_number(
        "gain phi' (second row, as printed), LQR Q = diag(20, 5, 5, 1, 100, 0), R = I",
        pub.K_ROW2_PHI_DOT, float(abs(K_star[0, _PD])), rel_tol=GAIN_RTOL,
        reason=(f"an LQR gives both rows the same entry; the printed rows' {k[_PD]:.4f} and "
                f"{pub.K_ROW2_PHI_DOT:.4f} differ by "
                f"{fmt(100 * (abs(pub.K_ROW2_PHI_DOT - k[_PD]) / k[_PD]), '%', sig=2)}"),
        source=SOURCE_GAIN,
        section="LQR weights behind the printed numbers (section 4, eq. 6-9)"))
    claims.append(matrix_claim(
        "the printed gain (eq. 8) is the LQR gain whose poles are the printed ones (Q = "
        "diag(20, 5, 5, 1, 100, 0), R = I)", gain_entries, source=SOURCE_GAIN,
        section="LQR weights behind the printed numbers (section 4, eq. 6-9)",
        reason="x and psi match (sqrt(10), sqrt(2.5)); psi' looks like a one-digit misprint"))
    claims.append(compare_bool(
        "the printed gain is an LQR gain (eq. 6-7) for R = I and some diagonal Q", True,
        bool(gain_fit_error.max() <= GAIN_RTOL),
        reason=(f"best diagonal Q = diag({', '.join(f'{fmt(q, sig=3)}' for q in q_gain)}) still "
                f"misses entries by up to {fmt(100 * gain_fit_error.max(), '%', sig=2)} (v: "
                f"{fmt(100 * gain_fit_error[_V], '%', sig=2)}); a non-diagonal Q was not searched"),
        source=SOURCE_GAIN,
        section="LQR weights behind the printed numbers (section 4, eq. 6-9)"))

    sym_poles = _sorted(np.linalg.eigvals(lin.A - lin.B @ K_sym))
    yaw = np.ix_([_PSI, _W], [_PSI, _W])     # the yaw block is decoupled from the drive

    def yaw_poles(gain: np.ndarray) -> list[list[float]]:
        return [[p.real, p.imag] for p in np.linalg.eigvals((lin.A - lin.B @ gain)[yaw])]

    data = {
        "yaw_poles_printed_gain": yaw_poles(K),
        "yaw_poles_recovered_weights": yaw_poles(np.asarray(K_star)),
        "printed_gain": K.tolist(),
        "stabilising_sign_patterns": [list(p) for p in patterns],
        "poles_printed": [[p.real, p.imag] for p in printed],
        "poles_printed_gain": [[p.real, p.imag] for p in ours],
        "poles_printed_gain_row2_2.0908": [[p.real, p.imag] for p in sym_poles],
        "rounding_sensitivity": sensitivity,
        "weights_fitted_to_printed_poles": dict(zip(STATE_NAMES, q_poles.tolist())),
        "weights_recovered": RECOVERED_Q,
        "lqr_gain_recovered_weights": K_star.tolist(),
        "poles_recovered_weights": [[p.real, p.imag] for p in poles_star],
        "recovered_weights_pole_error": star_err,
        "weights_fitted_to_printed_gain": dict(zip(STATE_NAMES, q_gain.tolist())),
        "gain_fit_relative_error": dict(zip(STATE_NAMES, gain_fit_error.tolist())),
        "poles_gain_fit": [[p.real, p.imag] for p in _sorted(poles_gfit)],
    }
    return claims, data


# ============================================================================== geometry
def implied_geometry(lin: LinearModel, *, gravity: float = GRAVITY) -> dict[str, float]:
    """Wheel radius and lumped masses implied by a planar TWIP model's A and B.

    For the standard planar model with wheel torque tau (total of both wheels) between wheel
    and body (M_a = body + wheel mass + wheel inertia / R^2, ``ml`` = body mass times
    centre-of-mass height, I_a = body pitch inertia about the axle)::

        M_a x'' + ml phi'' = tau / R            ml x'' + I_a phi'' - ml g phi = -tau

    the linearised entries obey ``|A(v,phi)| / A(phi',phi) = ml / M_a``, ``A(phi',phi) =
    ml g / (I_a/M_a - (ml/M_a)^2)`` and ``|B(phi')| / B(v) = (R M_a + ml) / (I_a + ml R)``
    -- three equations that fix R, ml/M_a and I_a/M_a; ``B(v) = (I_a/R + ml) / D`` with
    ``D = M_a I_a - (ml)^2`` then fixes M_a.

    Parameters
    ----------
    lin : LinearModel
        The published model (per-wheel inputs, N m).
    gravity : float
        m/s^2 (the paper prints none; 9.81 assumed).

    Returns
    -------
    dict
        ``wheel_radius`` (m), ``mass_effective`` (M_a, kg), ``ml`` (kg m), ``inertia_axle``
        (I_a, kg m^2).
    """
    a = abs(lin.A[_V, _PHI])
    b = lin.A[_PD, _PHI]
    bv = lin.B[_V, 0]
    bp = abs(lin.B[_PD, 0])
    mu = a / b                              # ml / M_a
    c = mu * gravity / b + mu ** 2           # I_a / M_a
    rho = bp / bv
    radius = (c - mu / rho) / (1.0 / rho - mu)
    mass = (c / radius + mu) / (bv * (c - mu ** 2))
    return {"wheel_radius": float(radius), "mass_effective": float(mass),
            "ml": float(mu * mass), "inertia_axle": float(c * mass)}


# ============================================================================== sensing
def paper_sensors(*, wheel_radius: float, gyro_bandwidth_hz: float | None = 7.0,
                  counts_per_rev: int = COUNTS_PER_REV, seed: int = NOISE_SEED
                  ) -> list[Sensor]:
    """Table 1's tilt sensor and gyro, and the (assumed) encoders, sampled every tick.

    Resolutions are modelled as white noise of that rms (the tilt sensor's is given as rms;
    the gyro's 0.1 deg/s is read the same way: ``Gyro(resolution=...)``); bandwidths as
    first-order low-passes; linear ranges as saturation.

    Parameters
    ----------
    wheel_radius : float
        m, for the encoders (a published linear model has none).
    gyro_bandwidth_hz : float or None
        Gyro corner frequency, Hz (Table 1: 7); None for an unlimited bandwidth.
    counts_per_rev : int
        Encoder counts per wheel revolution.
    seed : int
        Root of the tilt sensor's and gyro's noise streams.

    Returns
    -------
    list of Sensor
        Tilt sensor, gyro, encoders.
    """
    tilt = pub.TILT_SENSOR
    gyro = pub.GYRO
    streams = np.random.SeedSequence(seed).spawn(2)
    return [
        TiltSensor(rate_hz=None, resolution=tilt["resolution_deg_rms"] * DEG,
                   bandwidth_hz=tilt["bandwidth_hz"], range=tilt["linear_range_deg"] * DEG,
                   seed=streams[0]),
        Gyro(rate_hz=None, bandwidth_hz=gyro_bandwidth_hz,
             resolution=gyro["resolution_deg_s"] * DEG,
             range=gyro["linear_range_deg_s"] * DEG, seed=streams[1]),
        WheelEncoders(rate_hz=None, counts_per_rev=counts_per_rev,
                      wheel_radius=wheel_radius, half_track=HALF_TRACK),
    ]


# ============================================================================== loop analysis
def loop_poles(K: np.ndarray, dt: float, *, gyro_hz: float | None, tilt_hz: float | None,
               wheel_radius: float, ideal: bool = False) -> np.ndarray:
    """Closed-loop poles (z-plane) of gain ``K`` on the printed model, sensors as read.

    :func:`twipkit.analysis.sampled.direct_sensing_loop_poles` on the paper's printed linear
    model (see there for the loop and the parameters).
    """
    return direct_sensing_loop_poles(_printed_model(), K, dt, gyro_hz=gyro_hz, tilt_hz=tilt_hz,
                                     wheel_radius=wheel_radius, ideal=ideal)


def _s_plane(z: np.ndarray, dt: float) -> np.ndarray:
    return np.log(np.asarray(z, dtype=complex)) / dt


def _least_damped(z: np.ndarray, dt: float) -> tuple[float, complex]:
    """Smallest damping ratio of the poles (continuous equivalents) and that pole."""
    s = _s_plane(z, dt)
    s = s[np.abs(s) > 1e-9]
    zeta = -s.real / np.abs(s)
    i = int(np.argmin(zeta))
    return float(zeta[i]), complex(s[i])


def _critical_bandwidth(K: np.ndarray, dt: float, radius: float, grid: np.ndarray
                        ) -> float | None:
    """Gyro bandwidth (Hz) above which the loop is stable: the last crossing of spectral
    radius 1 on the ascending ``grid``, refined by bisection; None if never stable."""
    def margin(g: float) -> float:
        z = loop_poles(K, dt, gyro_hz=g, tilt_hz=pub.TILT_SENSOR["bandwidth_hz"],
                       wheel_radius=radius)
        return float(np.abs(z).max()) - 1.0

    values = [margin(g) for g in grid]
    if values[-1] >= 0:
        return None
    unstable = [i for i, v in enumerate(values) if v >= 0]
    if not unstable:
        return float(grid[0])
    i = unstable[-1]
    return float(brentq(margin, grid[i], grid[i + 1], xtol=1e-4))


def _sensor_analysis(K: np.ndarray, radius: float, quick: bool
                     ) -> tuple[list[Claim], dict[str, Any]]:
    section = "The sensors in the loop (section 2, Table 1)"
    K_star, _ = lqr_for_weights(_printed_model(), np.array([RECOVERED_Q[n] for n in STATE_NAMES]))
    tilt_hz = pub.TILT_SENSOR["bandwidth_hz"]
    gyro_hz = pub.GYRO["bandwidth_hz"]
    cases = {}
    for label, kw in (("ideal", {"ideal": True, "gyro_hz": None, "tilt_hz": None}),
                      ("tilt 125 Hz only", {"gyro_hz": None, "tilt_hz": tilt_hz}),
                      ("tilt 125 Hz + gyro 7 Hz", {"gyro_hz": gyro_hz, "tilt_hz": tilt_hz}),
                      ("LQR Q*, tilt 125 Hz + gyro 7 Hz",
                       {"gyro_hz": gyro_hz, "tilt_hz": tilt_hz, "gain": "recovered"})):
        gain = kw.pop("gain", None)
        z = loop_poles(K_star if gain else K, DT, wheel_radius=radius, **kw)
        zeta, pole = _least_damped(z, DT)
        cases[label] = {"spectral_radius": float(np.abs(z).max()), "min_damping": zeta,
                        "least_damped_pole": [pole.real, pole.imag],
                        "poles": [[p.real, p.imag] for p in _sorted(_s_plane(z, DT))]}
    grid = np.geomspace(2.0, 50.0, 17 if quick else 49)
    radii = {"R = 0": 0.0, f"R = {radius:.3f} m (implied)": radius, "R = 0.1 m": 0.1,
             "R = 0.15 m": 0.15}
    sweep = {}
    for label, R in radii.items():
        zetas, radius_z = [], []
        for g in grid:
            z = loop_poles(K, DT, gyro_hz=g, tilt_hz=tilt_hz, wheel_radius=R)
            zetas.append(_least_damped(z, DT)[0])
            radius_z.append(float(np.abs(z).max()))
        sweep[label] = {"min_damping": zetas, "spectral_radius": radius_z,
                        "critical_bandwidth_hz": _critical_bandwidth(K, DT, R, grid)}
    rates = {}
    for hz in RATES_HZ:
        z_ideal = loop_poles(K, 1 / hz, gyro_hz=None, tilt_hz=None, wheel_radius=radius,
                             ideal=True)
        z_sens = loop_poles(K, 1 / hz, gyro_hz=gyro_hz, tilt_hz=tilt_hz, wheel_radius=radius)
        rates[f"{hz:g} Hz"] = {
            "ideal_spectral_radius": float(np.abs(z_ideal).max()),
            "ideal_min_damping": _least_damped(z_ideal, 1 / hz)[0],
            "sensors_spectral_radius": float(np.abs(z_sens).max()),
            "sensors_min_damping": _least_damped(z_sens, 1 / hz)[0]}
    full = cases["tilt 125 Hz + gyro 7 Hz"]
    crit = sweep[f"R = {radius:.3f} m (implied)"]["critical_bandwidth_hz"]
    crit0 = sweep["R = 0"]["critical_bandwidth_hz"]
    pole = complex(*full["least_damped_pole"])
    claims = [compare_bool(
        "the sensors' bandwidths (tilt 125 Hz, gyro 7 Hz) suffice for this loop (sensors "
        "chosen for bandwidth)", True,
        full["spectral_radius"] < 1.0 and full["min_damping"] >= MIN_DAMPING,
        reason=(f"at {1 / DT:g} Hz with R = {radius:.3f} m the 7 Hz gyro leaves a pole pair at "
                f"{pole.real:.2f} +/- {abs(pole.imag):.1f}i rad/s (damping "
                f"{full['min_damping']:.3f}, ideal {cases['ideal']['min_damping']:.2f}); "
                f"unstable below {crit:.2f} Hz ({crit0:.2f} Hz with exact odometry, R = 0)"
                if crit is not None and crit0 is not None else
                f"damping {full['min_damping']:.3f}"),
        source=SOURCE_SENSORS, section=section)]
    data = {"cases": cases, "gyro_bandwidth_grid_hz": grid.tolist(), "gyro_sweep": sweep,
            "controller_rates": rates, "controller_rate_hz": 1 / DT}
    return claims, data


# ============================================================================== simulations
def _controller(K: np.ndarray) -> StateFeedbackController:
    """The given gain on the printed model; N by Muhammad et al. 2013's eq. 21 (the library
    default)."""
    return StateFeedbackController(design_from_gains(_printed_model(), K), dt=DT)


def _velocity_reference(t: float, ramp: float = RAMP_TIME) -> np.ndarray:
    """v_ref ramping from 0 at STEP_TIME to V_REF over ``ramp`` s (0: a step), with
    x_ref its integral: the LQR tracks a rate through a state reference with position."""
    tau = max(0.0, t - STEP_TIME)
    if ramp > 0 and tau < ramp:
        return np.array([0.5 * V_REF * tau ** 2 / ramp, V_REF * tau / ramp, 0, 0, 0, 0.0])
    x = V_REF * (tau - 0.5 * ramp) if t >= STEP_TIME else 0.0
    return np.array([x, V_REF if t >= STEP_TIME else 0.0, 0.0, 0.0, 0.0, 0.0])


def _velocity_step(t: float) -> np.ndarray:
    return _velocity_reference(t, 0.0)


def _spin_reference(t: float) -> np.ndarray:
    tau = max(0.0, t - STEP_TIME)
    on = t >= STEP_TIME
    return np.array([0.0, 0.0, SPIN_RATE * tau, SPIN_RATE if on else 0.0, 0.0, 0.0])


def _run(K: np.ndarray, sensing: str, *, x0: np.ndarray, reference: Any, duration: float,
         radius: float, batch: int, counts: int = COUNTS_PER_REV):
    kwargs: dict[str, Any] = {}
    if sensing != "ideal":
        gyro_hz = None if sensing == "sensors, gyro unlimited" else pub.GYRO[
            "bandwidth_hz"]
        kwargs["sensors"] = paper_sensors(wheel_radius=radius, gyro_bandwidth_hz=gyro_hz,
                                          counts_per_rev=counts)
        kwargs["estimator"] = DirectEstimator(dt=DT, tilt_source="tilt", wheel_radius=radius,
                                              half_track=HALF_TRACK)
    x = np.atleast_2d(x0)
    if x.shape[0] == 1 and batch > 1:
        x = np.tile(x, (batch, 1))
    return simulate(load_model("lee_kaist"), _controller(K), duration=duration, x0=x,
                    reference=reference, **kwargs)


SENSING = ("ideal", "sensors", "sensors, gyro unlimited")


def _window_rms(t: np.ndarray, y: np.ndarray, start: float) -> float:
    """RMS of ``y`` (N, T) or (N, T, m) over the samples at ``t >= start``."""
    return float(np.sqrt(np.mean(np.square(y[:, t >= start]))))


def _series(res: Any, robot: int = 0, every: int = 4) -> dict[str, list[float]]:
    end = int(res.end_index[robot]) + 1
    s = res.states[robot, :end:every]
    out = {"t": res.t[:end:every].tolist(), "X": res.X[robot, :end:every].tolist(),
           "Y": res.Y[robot, :end:every].tolist(),
           "u_left": res.commands[robot, :end:every, 0].tolist(),
           "u_right": res.commands[robot, :end:every, 1].tolist()}
    for j, name in enumerate(STATE_NAMES):
        out[name] = s[:, j].tolist()
    for key in ("tilt", "gyro_pitch"):
        if key in res.measurements:
            out[key] = res.measurements[key][robot, :end:every].tolist()
    return out


def _balancing(K: np.ndarray, radius: float, duration: float, batch: int
               ) -> dict[str, Any]:
    x0 = np.zeros(N_STATES)
    x0[_PHI] = PHI0
    out: dict[str, Any] = {}
    for sensing in SENSING:
        # ideal sensing is deterministic: one run; with sensors, a Monte Carlo of the noise
        res = _run(K, sensing, x0=x0, reference=None, duration=duration, radius=radius,
                   batch=1 if sensing == "ideal" else batch)
        t = res.t
        metrics = [step_metrics(t, res.states[i, :, _PHI], target=0.0, initial=PHI0,
                                min_hold=1.0) for i in range(res.n_robots)]
        settle = [m.settling_time_5 for m in metrics]
        tail = res.states[:, t >= duration - 1.0, _PHI]
        gyro = res.measurements.get("gyro_pitch")
        gyro_range = pub.GYRO["linear_range_deg_s"] * DEG
        out[sensing] = {
            "status": list(res.status),
            "end_time_s": res.end_time.tolist(),
            "settling_time_2_s": [m.settling_time_2 for m in metrics],
            "settling_time_5_s": settle,
            "overshoot_percent": [m.overshoot for m in metrics],
            "undershoot_percent": [m.undershoot for m in metrics],
            "tail_tilt_max_deg": float(np.abs(tail).max() / DEG),
            "tail_tilt_max_each_deg": (np.abs(tail).max(axis=1) / DEG).tolist(),
            "tail_tilt_rms_deg": _window_rms(t, res.states[:, :, _PHI], duration - 1.0) / DEG,
            "tail_torque_rms_Nm": _window_rms(t, res.commands, duration - 1.0),
            "peak_tilt_rate_deg_s": float(np.abs(res.states[:, :, _PD]).max() / DEG),
            "gyro_saturated_fraction": (None if gyro is None else float(
                np.mean(np.abs(gyro) >= gyro_range * (1 - 1e-9)))),
            "peak_torque_Nm": float(np.abs(res.commands).max()),
            "series": _series(res),
        }
    return out


def _balancing_sweeps(K: np.ndarray, radius: float, duration: float, quick: bool
                      ) -> dict[str, Any]:
    """Initial tilts beyond the tilt sensor's range; encoder resolution (sensors on)."""
    angles = np.array(PHI0_SWEEP_DEG) * DEG
    x0 = np.zeros((len(angles), N_STATES))
    x0[:, _PHI] = angles
    out: dict[str, Any] = {"initial_tilt_deg": list(PHI0_SWEEP_DEG)}
    for sensing in ("ideal", "sensors"):
        res = _run(K, sensing, x0=x0, reference=None, duration=duration, radius=radius,
                   batch=len(angles))
        tail = np.abs(res.states[:, res.t >= duration - 1.0, _PHI]).max(axis=1)
        out[sensing] = {
            "status": list(res.status),
            "settling_time_5_s": [step_metrics(res.t, res.states[i, :, _PHI], target=0.0,
                                               initial=float(a), min_hold=1.0).settling_time_5
                                  for i, a in enumerate(angles)],
            "tail_tilt_max_deg": (tail / DEG).tolist(),
            "peak_tilt_rate_deg_s": (np.abs(res.states[:, :, _PD]).max(axis=1) / DEG).tolist(),
            "series": {"t": res.t[::4].tolist(),
                       "phi_deg": (res.states[:, ::4, _PHI] / DEG).tolist()},
        }
    # encoder resolution: the paper's sensors holding the robot upright from rest (noise,
    # quantisation and the lightly damped gyro mode only)
    counts_out = {}
    for counts in (() if quick else COUNTS_SWEEP):
        res = _run(K, "sensors", x0=np.zeros(N_STATES), reference=None, duration=duration,
                   radius=radius, batch=2, counts=counts)
        counts_out[str(counts)] = {
            "status": list(res.status),
            "tilt_rms_deg": _window_rms(res.t, res.states[:, :, _PHI], 1.0) / DEG,
            "position_rms_mm": _window_rms(res.t, res.states[:, :, _X], 1.0) * 1e3,
            "torque_rms_Nm": _window_rms(res.t, res.commands, 1.0)}
    out["encoder_counts"] = counts_out
    return out


def _tracking(K: np.ndarray, radius: float, duration: float, batch: int, *, spin: bool
              ) -> dict[str, Any]:
    ref_fn = _spin_reference if spin else _velocity_reference
    rate_i = _W if spin else _V
    target = SPIN_RATE if spin else V_REF
    out: dict[str, Any] = {}
    for sensing in SENSING:
        res = _run(K, sensing, x0=np.zeros(N_STATES), reference=ref_fn, duration=duration,
                   radius=radius, batch=1 if sensing == "ideal" else batch)
        t = res.t
        after = t >= STEP_TIME
        tt = t[after] - STEP_TIME
        rate = res.states[:, after, rate_i]
        metrics = [step_metrics(tt, rate[i], target=target, initial=0.0, min_hold=1.0)
                   for i in range(res.n_robots)]
        # lag of the response behind the reference at half the final rate
        ref_rate = res.references[0, after, rate_i]
        ref_half = float(tt[np.nonzero(ref_rate >= 0.5 * target)[0][0]])
        half = []
        for i in range(res.n_robots):
            above = np.nonzero(rate[i] >= 0.5 * target)[0]
            half.append(float(tt[above[0]]) - ref_half if above.size else None)
        err = rate - target
        tail = tt >= tt[-1] - 2.0
        entry = {
            "status": list(res.status),
            "end_time_s": res.end_time.tolist(),
            "delay_to_half_s": half,
            "rise_time_s": [m.rise_time for m in metrics],
            "settling_time_5_s": [m.settling_time_5 for m in metrics],
            "overshoot_percent": [m.overshoot for m in metrics],
            "undershoot_percent": [m.undershoot for m in metrics],
            "tail_rate_error_rms": float(np.sqrt(np.mean(err[:, tail] ** 2))),
            "tail_rate_error_rms_each": np.sqrt(np.mean(err[:, tail] ** 2, axis=1)).tolist(),
            "tail_rate_error_mean": float(np.mean(err[:, tail])),
            "tail_tilt_rms_deg": _window_rms(t, res.states[:, :, _PHI], t[-1] - 2.0) / DEG,
            "tail_torque_rms_Nm": _window_rms(t, res.commands, t[-1] - 2.0),
            "series": _series(res),
        }
        if spin:
            entry["world_drift_max_m"] = float(np.hypot(res.X, res.Y).max())
            entry["world_drift_each_m"] = np.hypot(res.X, res.Y).max(axis=1).tolist()
        else:
            lag = res.references[:, after, _X] - res.states[:, after, _X]
            entry["final_position_lag_m"] = float(np.mean(lag[:, -1]))
        out[sensing] = entry
    if not spin:
        res = _run(K, "sensors", x0=np.zeros(N_STATES), reference=_velocity_step,
                   duration=duration, radius=radius, batch=1)
        out["step_with_sensors"] = {"status": res.status[0],
                                    "end_time_s": float(res.end_time[0]),
                                    "peak_tilt_deg": float(np.abs(res.states[0, :, _PHI]).max()
                                                           / DEG)}
        res = _run(K, "ideal", x0=np.zeros(N_STATES), reference=_velocity_step,
                   duration=duration, radius=radius, batch=1)
        out["step_ideal"] = {"status": res.status[0],
                             "peak_tilt_rate_deg_s": float(np.abs(res.states[0, :, _PD]).max()
                                                           / DEG)}
    return out


def _mean(values: list[Any]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(finite)) if len(finite) == len(values) and finite else None


def _fmt(value: float | None, unit: str) -> str:
    """The report's number format; "never" for a time that is not reached."""
    return "never" if value is None else fmt(value, unit)


def _experiment_claims(bal: dict[str, Any], sweeps: dict[str, Any], rect: dict[str, Any],
                       spin: dict[str, Any]) -> list[Claim]:
    section = "Experiments in simulation (section 5, Fig. 4-6)"
    claims = []

    def balanced(entry: dict[str, Any]) -> bool:
        return (all(s == "ok" for s in entry["status"])
                and entry["tail_tilt_max_deg"] <= BALANCE_BAND * PHI0 / DEG)

    def balanced_runs(entry: dict[str, Any]) -> int:
        return sum(st == "ok" and tail <= BALANCE_BAND * PHI0 / DEG
                   for st, tail in zip(entry["status"], entry["tail_tilt_max_each_deg"]))

    def follows_runs(entry: dict[str, Any], target: float, drift: float | None = None) -> int:
        drifts = entry.get("world_drift_each_m", [0.0] * len(entry["status"]))
        return sum(st == "ok" and err <= TRACK_RTOL * target
                   and (drift is None or d <= drift)
                   for st, err, d in zip(entry["status"], entry["tail_rate_error_rms_each"],
                                         drifts))

    s, i, u = bal["sensors"], bal["ideal"], bal["sensors, gyro unlimited"]
    sw = sweeps["sensors"]
    up = [(a, tail) for a, st, tail in zip(sweeps["initial_tilt_deg"], sw["status"],
                                           sw["tail_tilt_max_deg"]) if st == "ok"]
    up_text = ("" if not up else
               f" (from {up[-1][0]:g} deg it stays up, its tilt still swinging to "
               f"{up[-1][1]:.2f} deg in the last second; from {up[0][0]:g} deg to "
               f"{up[0][1]:.2f} deg)")
    if all(st == "ok" for st in s["status"]):
        what = (f"stays up but its tilt still swings to {s['tail_tilt_max_deg']:.2f} deg in "
                f"the last second; 5 % "
                f"settling {_fmt(_mean(s['settling_time_5_s']), 's')}")
    else:
        what = (f"falls at {min(s['end_time_s']):.2f} s, the gyro at its +/-80 deg/s limit "
                f"{fmt(100 * s['gyro_saturated_fraction'], '%', sig=2)} of the time")
    claims.append(compare_rate(
        pub.CLAIMS["balancing"][0] + f" ({PHI0 / DEG:g} deg), with its sensors", True,
        balanced_runs(s), len(s["status"]), what="balanced",
        reason=(f"7 Hz gyro: {what}{up_text}; gyro without its 7 Hz limit: 5 % settling "
                f"{_fmt(_mean(u['settling_time_5_s']), 's')}, overshoot "
                f"{np.mean(u['overshoot_percent']):.0f} %; ideal: "
                f"{_fmt(_mean(i['settling_time_5_s']), 's')}, "
                f"{np.mean(i['overshoot_percent']):.0f} %"),
        source=pub.CLAIMS["balancing"][1], section=section))
    claims.append(compare_bool(
        pub.CLAIMS["balancing"][0] + " (ideal sensing)", True, balanced(i),
        reason=(f"5 % settling {_fmt(_mean(i['settling_time_5_s']), 's')}, overshoot "
                f"{np.mean(i['overshoot_percent']):.1f} %, peak tilt rate "
                f"{i['peak_tilt_rate_deg_s']:.0f} deg/s"),
        source=pub.CLAIMS["balancing"][1], section=section))

    def follows(entry: dict[str, Any], target: float) -> bool:
        return (all(st == "ok" for st in entry["status"])
                and entry["tail_rate_error_rms"] <= TRACK_RTOL * target)

    step = rect["step_with_sensors"]
    step_text = {"with its sensors": (
        f"; a {V_REF:g} m/s step instead: falls at {step['end_time_s']:.2f} s"
        if step["status"] != "ok" else f"; a {V_REF:g} m/s step instead: stays up")}
    for label, entry in (("with its sensors", rect["sensors"]), ("ideal sensing", rect["ideal"])):
        name = (pub.CLAIMS["rectilinear"][0] + f" ({V_REF:g} m/s, {RAMP_TIME:g} s "
                f"ramp), {label}")
        verdict = (compare_rate(name, True, follows_runs(entry, V_REF), len(entry["status"]),
                                what="followed") if label != "ideal sensing" else
                   compare_bool(name, True, follows(entry, V_REF)))
        claims.append(_with_reason(verdict, pub.CLAIMS["rectilinear"][1], section,
            reason=(f"falls at {min(entry['end_time_s']):.2f} s"
                    if any(st != "ok" for st in entry["status"]) else
                    f"v error rms {fmt(entry['tail_rate_error_rms'], 'm/s', sig=2)} over the "
                    f"last 2 s; rise {_fmt(_mean(entry['rise_time_s']), 's')}, overshoot "
                    f"{fmt(np.mean(entry['overshoot_percent']), '%', sig=2)}, position lag "
                    f"{fmt(entry['final_position_lag_m'] * 100, 'cm', sig=2)}")
            + step_text.get(label, "")))
    ri = rect["ideal"]
    delay = _mean(ri["delay_to_half_s"])
    claims.append(compare_bool(
        pub.CLAIMS["reaction_delay"][0], True,
        delay is not None and delay > 2 * DT,
        reason=(f"ideal sensing: v reaches half the final speed {_fmt(delay, 's')} after "
                f"v_ref does, first rolling back by {np.mean(ri['undershoot_percent']):.0f} % "
                "(non-minimum phase: it must lean forward before it can drive forward)"),
        source=pub.CLAIMS["reaction_delay"][1], section=section))

    def spins(entry: dict[str, Any]) -> bool:
        return follows(entry, SPIN_RATE) and entry["world_drift_max_m"] <= SPIN_DRIFT

    for label, entry in (("with its sensors", spin["sensors"]), ("ideal sensing", spin["ideal"])):
        name = pub.CLAIMS["spinning"][0] + f" ({SPIN_RATE:g} rad/s), {label}"
        verdict = (compare_rate(name, True, follows_runs(entry, SPIN_RATE, SPIN_DRIFT),
                                len(entry["status"]), what="spun in place")
                   if label != "ideal sensing" else compare_bool(name, True, spins(entry)))
        claims.append(_with_reason(verdict, pub.CLAIMS["spinning"][1], section,
            reason=(f"yaw-rate error rms {fmt(entry['tail_rate_error_rms'], 'rad/s', sig=2)} "
                    f"over the last 2 s, rise {_fmt(_mean(entry['rise_time_s']), 's')}, world "
                    f"drift {fmt(entry['world_drift_max_m'] * 100, 'cm', sig=2)}; the linear "
                    "model has no yaw-tilt coupling")))
    return claims


def _with_reason(claim: Claim, source: str, section: str, *, reason: str) -> Claim:
    """The claim with its source and section, and ``reason`` after any Monte Carlo text."""
    import dataclasses

    text = f"{claim.reason}; {reason}" if claim.reason else reason
    return dataclasses.replace(claim, reason=text, source=source, section=section)


# ============================================================================== compute
def _fall_story(bal: dict[str, Any], sensor_data: dict[str, Any]) -> str:
    """A note on how the 10 deg start goes with the 7 Hz gyro, from the measured series."""
    series = bal["sensors"]["series"]
    t = np.asarray(series["t"])
    rate = np.asarray(series["phi_dot"])
    gyro = np.asarray(series["gyro_pitch"])
    limit = pub.GYRO["linear_range_deg_s"] * DEG
    hit = np.nonzero(np.abs(gyro) >= limit * (1 - 1e-9))[0]
    damping = sensor_data["cases"]["tilt 125 Hz + gyro 7 Hz"]["min_damping"]
    text = (f"The {PHI0 / DEG:g} deg start with the 7 Hz gyro: the linear loop's smallest "
            f"damping is {damping:.3f}; even a perfect gyro would see "
            f"{bal['ideal']['peak_tilt_rate_deg_s']:.0f} deg/s against its +/-80 deg/s range")
    if hit.size and hit[0] > 0:
        k = hit[0] - 1
        text += (f"; the band-limited gyro reads {gyro[k] / DEG:.0f} deg/s when the body turns "
                 f"at {rate[k] / DEG:.0f} deg/s ({t[k] * 1e3:.0f} ms) and is at its limit by "
                 f"{t[hit[0]] * 1e3:.0f} ms, so the tilt-rate feedback is capped while the "
                 "velocity feedback keeps growing and the body pitches back past the tilt "
                 "sensor's -20 deg range")
    if all(st == "ok" for st in bal["sensors"]["status"]):
        text += "; it stays up"
    return text + "."


def compute(*, quick: bool = False,
            progress: Callable[[str], None] | None = None) -> StudyOutcome:
    """Run the study; ``quick`` shortens the simulations and sweeps (for CI)."""
    progress = progress or (lambda _msg: None)
    progress("Lee, Kim and Kwak (KAIST): printed gain, poles and LQR weights")
    claims, gain_data = _gain_study()
    K, _ = printed_gain()
    geometry = implied_geometry(_printed_model())
    radius = geometry["wheel_radius"]
    progress("Lee, Kim and Kwak (KAIST): sampled loop with the sensors' bandwidths")
    sensor_claims, sensor_data = _sensor_analysis(K, radius, quick)
    claims += sensor_claims
    batch = MIN_SEEDS         # noise realisations of every "with its sensors" experiment
    progress("Lee, Kim and Kwak (KAIST): balancing from an inclined start")
    bal = _balancing(K, radius, 4.0 if quick else 6.0, batch)
    sweeps = _balancing_sweeps(K, radius, 4.0 if quick else 6.0, quick)
    progress("Lee, Kim and Kwak (KAIST): rectilinear velocity tracking")
    rect = _tracking(K, radius, 6.0 if quick else 8.0, batch, spin=False)
    progress("Lee, Kim and Kwak (KAIST): spinning in place")
    spin = _tracking(K, radius, 6.0 if quick else 8.0, batch, spin=True)
    claims += _experiment_claims(bal, sweeps, rect, spin)

    worst_rate_damping = max(r["sensors_min_damping"]
                             for r in sensor_data["controller_rates"].values())
    notes = [
        "Plant: the paper's printed linear model (preset lee_kaist; minus signs lost in the "
        "text, set from twipkit's conventions). It has no physical parameters, so torque "
        "limits, motor saturation and nonlinearity (large tilts, the yaw-tilt coupling of a "
        "spin) cannot be judged; torque is unlimited and the tilt never 'falls' except by "
        "the 80 deg limit.",
        "Controller: the printed gain (eq. 8) with the only one of 64 sign patterns that "
        "stabilises the printed model; its second (left-wheel) row keeps the printed phi' "
        "entry 2.0988. The paper's inputs (tau_R, tau_L) are taken as rows (right, left).",
        f"Controller rate: {1 / DT:g} Hz, ASSUMED (the paper does not say; its controller ran "
        "on a host PC through a motion-control processor); zero-order hold, no computation "
        "delay. data.sensors.controller_rates shows 50 Hz to 1 kHz: with the 7 Hz gyro the "
        f"smallest damping ratio stays below {worst_rate_damping:.3f} at every one of them, "
        "so the sensor verdict does not hinge on the assumed rate.",
        "Sensing as in section 2: tilt from the tilt sensor, tilt rate from the gyro, each "
        "used as read -- no gyro integration, no filter blending them (estimator kind "
        "'direct', DirectEstimator); x, v, "
        "psi, psi_dot from wheel encoders (WheelOdometry: v = R/2 d(th_L + th_R)/dt + R "
        "gyro, psi_dot by differencing). All sensors are read every controller tick.",
        "Tilt sensor: TiltSensor with 0.05 deg rms white noise, first-order 125 Hz, "
        "saturating at +/-20 deg. Gyro: Gyro with a first-order 7 Hz low-pass "
        "(bandwidth_hz) and the 0.1 deg/s resolution read, as the tilt sensor's, as "
        "0.1 deg/s rms white noise (resolution); range +/-80 deg/s saturates. "
        "Sensitivities (35 mV/deg, 20.4 mV/deg/s) only "
        "scale voltages and do not enter. A gyro with a higher-order 7 Hz response would "
        "lag more than the first-order one used here.",
        f"Encoders: {COUNTS_PER_REV} counts per wheel revolution, ASSUMED (the paper names "
        "incremental encoders on the motors, no resolution, no gear ratio); "
        "data.balancing_sweeps.encoder_counts shows 500 to 32000. The published linear "
        "model has no wheel geometry, so WheelEncoders is given the wheel radius and half "
        "track below (wheel_radius, half_track).",
        f"Wheel radius R = {radius:.4f} m is not assumed but implied by the printed A and B "
        "for the standard planar TWIP model (implied_geometry: |B(phi')|/B(v), "
        f"A(v,phi)/A(phi',phi) and A(phi',phi) with g = 9.81; effective mass "
        f"{geometry['mass_effective']:.2f} kg). Half track {HALF_TRACK} m is ASSUMED (only "
        "the encoders' yaw resolution uses it).",
        "R matters for the sensor verdict: the odometry's v = ... + R gyro carries the 7 Hz "
        "gyro's lag into the velocity feedback (R K_v phi_dot at high frequency); "
        "data.sensors.gyro_sweep gives the damping for R = 0 to 0.15 m.",
        "LQR weights: fitting a diagonal Q with R = I to the printed poles converges to "
        "Q = diag(20, 5, 5, 1, 100, 0) (data.gain.weights_fitted_to_printed_poles); with it "
        "the LQR reproduces the printed poles and the printed x and psi gains (sqrt(10), "
        "sqrt(2.5)), but not the printed v, psi', phi and phi' gains.",
        f"Experiments: initial tilt {PHI0 / DEG:g} deg, velocity {V_REF} m/s reached by a "
        f"{RAMP_TIME:g} s ramp, and a {SPIN_RATE} rad/s spin step, both from t = {STEP_TIME} s, "
        "are ASSUMED (the figures' numbers are not in the text); a velocity step is the "
        "sensitivity case (data.rectilinear.step_with_sensors); references include position "
        "(x_ref or psi_ref ramps), the LQR's reading of tracking a rate. Noise statistics "
        f"over {batch} robots with independent noise per run.",
        _fall_story(bal, sensor_data),
        "The recovered-weights LQR gain is hardly better with the 7 Hz gyro (smallest "
        f"damping {sensor_data['cases']['LQR Q*, tilt 125 Hz + gyro 7 Hz']['min_damping']:.3f}"
        "): the margin is the design's, not a misprint's. The real robot balanced (Fig. 4), "
        "so its gyro must have lagged less than a first-order 7 Hz filter at ~5 Hz, or its "
        "plant or gains differed from the printed ones.",
        "Future work named by the paper (section 6): a model on uneven terrain with "
        "wheel-ground friction. Nothing to reproduce.",
    ]
    summary = ("The paper's printed closed-loop poles are not those of its printed gain on its "
               "printed model: they are the poles of an LQR with Q = diag(20, 5, 5, 1, 100, 0), "
               "R = I, whose gain matches the printed one in x and psi only. With ideal sensing "
               "the printed gain balances, tracks a velocity ramp and spins in place; with the "
               "paper's 7 Hz gyro (first order) in the loop it sits on the stability boundary, "
               "and a 10 deg start saturates the gyro and falls.")
    data = {"gain": gain_data, "geometry": {**geometry, "half_track_assumed": HALF_TRACK,
                                            "counts_per_rev_assumed": COUNTS_PER_REV},
            "sensors": sensor_data, "balancing": bal, "balancing_sweeps": sweeps,
            "rectilinear": rect, "spinning": spin,
            "assumed": {"controller_rate_hz": 1 / DT, "initial_tilt_deg": PHI0 / DEG,
                        "velocity_step_m_s": V_REF, "spin_rate_rad_s": SPIN_RATE,
                        "step_time_s": STEP_TIME}}
    return StudyOutcome(summary=summary, claims=claims, data=data, notes=notes,
                        findings=_findings(claims, data))


def _findings(claims: list[Claim], data: dict[str, Any]) -> list[str]:
    """The findings that matter, in words, from the computed claims."""
    from twipkit.studies.claims import format_number

    poles = next(c for c in claims if c.claim.startswith("the printed poles (eq. 9)"))
    gain = next(c for c in claims if c.claim.startswith("the printed gain (eq. 8) is the LQR"))
    psi = next(e for e in gain.entries if e.claim.startswith("gain psi',"))
    sensed = [c for c in claims if c.claim.endswith("with its sensors")]
    ideal = [c for c in claims if c.claim.endswith(("ideal sensing", "(ideal sensing)"))]
    damping = data["sensors"]["cases"]["tilt 125 Hz + gyro 7 Hz"]["min_damping"]
    return [
        "Inconsistency found: the printed poles (eq. 9) are not those of the printed gain "
        f"(eq. 8) on the printed model ({poles.verdict}, worst {poles.difference}); they are "
        "the poles of an LQR with Q = diag(20, 5, 5, 1, 100, 0), R = I, whose gain matches the "
        "printed one in x and psi only.",
        f"Likely misprint: the printed psi' gain {format_number(psi.paper, sig=4)} for "
        f"{format_number(psi.ours, sig=4)}, which the printed yaw poles need.",
        "With ideal sensing the printed gain "
        + ("does all three experiments as published (balancing, velocity ramp, spin)"
           if all(c.reproduced for c in ideal) else "fails some of the experiments")
        + ".",
        f"With the paper's 7 Hz gyro in the loop the smallest closed-loop damping is "
        f"{format_number(damping, sig=2)}: "
        + "; ".join(f"{c.claim.split(' (')[0].split(' from')[0]}: {c.ours}" for c in sensed)
        + " (Monte Carlo of the sensor noise).",
    ]


# ============================================================================== figures
def plot(outcome: StudyOutcome, folder: Path) -> list[tuple[str, str]]:
    """The paper's Fig. 4-6 regenerated, the poles, and the gyro-bandwidth sweep."""
    from twipkit.report.study_plots import (
        damping_sweep_figure,
        panels_figure,
        pole_map_figure,
        tilt_runs_figure,
    )

    d = outcome.data
    deg = 1.0 / DEG
    figures = []

    def lines(block: dict[str, Any], key: str, scale: float = 1.0):
        return [(block[s]["series"]["t"], np.asarray(block[s]["series"][key]) * scale, s)
                for s in SENSING]

    bal = d["balancing"]
    panels_figure(folder / "balancing.png",
                  title=f"Upright balancing from {PHI0 * deg:g} deg (cf. Fig. 4)", panels=[
                      {"ylabel": "tilt phi (deg)", "lines": lines(bal, "phi", deg), "hline": 0},
                      {"ylabel": "tilt rate phi' (deg/s)", "lines": lines(bal, "phi_dot", deg),
                       "hline": 0},
                      {"ylabel": "left wheel torque (N m)", "lines": lines(bal, "u_left")},
                      {"ylabel": "position x (m)", "lines": lines(bal, "x"), "hline": 0}])
    figures.append(("balancing.png", "Balancing from an inclined start: ideal sensing, the "
                    "paper's sensors, and the sensors with an unlimited gyro bandwidth"))
    rect = d["rectilinear"]
    panels_figure(folder / "rectilinear.png",
                  title=f"Rectilinear motion: {V_REF:g} m/s step at {STEP_TIME:g} s "
                        "(cf. Fig. 5)", panels=[
                      {"ylabel": "velocity v (m/s)", "lines": lines(rect, "v"), "hline": V_REF},
                      {"ylabel": "tilt phi (deg)", "lines": lines(rect, "phi", deg),
                       "hline": 0},
                      {"ylabel": "left wheel torque (N m)", "lines": lines(rect, "u_left")},
                      {"ylabel": "position x (m)", "lines": lines(rect, "x")}])
    figures.append(("rectilinear.png", "Rectilinear velocity tracking (reference includes "
                    "x_ref = integral of v_ref)"))
    spin = d["spinning"]
    panels_figure(folder / "spinning.png",
                  title=f"Spinning in place: {SPIN_RATE:g} rad/s from {STEP_TIME:g} s "
                        "(cf. Fig. 6)", panels=[
                      {"ylabel": "yaw rate psi' (rad/s)", "lines": lines(spin, "psi_dot"),
                       "hline": SPIN_RATE},
                      {"ylabel": "tilt phi (deg)", "lines": lines(spin, "phi", deg),
                       "hline": 0},
                      {"ylabel": "left wheel torque (N m)", "lines": lines(spin, "u_left")},
                      {"ylabel": "world X (mm)", "lines": lines(spin, "X", 1000.0),
                       "hline": 0}])
    figures.append(("spinning.png", "Spinning in place: yaw rate, tilt, torque and the world "
                    "position (it should stay put)"))

    # s-plane: printed poles, printed gain's, the recovered LQR's, with the sensors
    g = d["gain"]
    pole_sets = (("poles_printed", "paper: printed poles (eq. 9)", "o"),
                 ("poles_printed_gain", "printed gain on printed model", "x"),
                 ("poles_recovered_weights", "LQR Q = diag(20,5,5,1,100,0)", "+"))
    pole_map_figure(folder / "poles.png",
                    sets=[(np.asarray(g[key]), label, marker) for key, label, marker in pole_sets],
                    sensed=(np.asarray(d["sensors"]["cases"]["tilt 125 Hz + gyro 7 Hz"]["poles"]),
                            "with 125 Hz tilt + 7 Hz gyro"),
                    yaw_reference=np.asarray(g["yaw_poles_printed_gain"]
                                             + g["yaw_poles_recovered_weights"]))
    figures.append(("poles.png", "Closed-loop poles: the paper's printed ones (red circles), "
                    "the printed gain's, the recovered LQR weights', and the sampled loop with "
                    "the sensors' bandwidths; drive and yaw poles apart"))

    damping_sweep_figure(folder / "gyro_bandwidth.png",
                         grid_hz=d["sensors"]["gyro_bandwidth_grid_hz"],
                         sweep={label: entry["min_damping"]
                                for label, entry in d["sensors"]["gyro_sweep"].items()},
                         paper_hz=pub.GYRO["bandwidth_hz"], min_damping=MIN_DAMPING,
                         title=f"Printed gain at {1 / DT:g} Hz with the 125 Hz tilt sensor")
    figures.append(("gyro_bandwidth.png", "How much gyro bandwidth the loop needs: below zero "
                    "damping it is unstable; R is the wheel radius in the velocity odometry"))

    sw = d["balancing_sweeps"]
    tilt_runs_figure(folder / "initial_tilt.png", panels=[
        (sw[sensing]["series"]["t"], sw["initial_tilt_deg"], sw[sensing]["series"]["phi_deg"],
         sw[sensing]["status"],
         "ideal sensing" if sensing == "ideal" else
         "tilt sensor (+/-20 deg) and 7 Hz gyro (+/-80 deg/s)")
        for sensing in ("ideal", "sensors")], limit_deg=-20.0)
    figures.append(("initial_tilt.png", "Balancing from initial tilts of 2 to 30 deg: the linear "
                    "plant recovers from any (left); with the paper's sensors only the small "
                    "starts stay up, and they keep ringing at ~5 Hz (right)"))
    return figures
