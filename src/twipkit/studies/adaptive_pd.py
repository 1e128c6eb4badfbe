"""The Arduino adaptive-PD paper: two-level adaptive PD on an Arduino balancing robot.

What is reproduced, on the ``arduino_pd`` preset (the paper's PITTMAN 24 V / 46:1 motors on
its 12 V battery; every other robot value ASSUMED, see the preset's notes), simulated as the
paper's robot runs: PWM motors on the sagging 12 V battery with 8-bit duty, ADXL335-like
accelerometer and IDG500-like gyro read by a 10-bit ADC, the complementary filter with
a = 0.80, 1024-count encoders, the firmware loop at 100 Hz, the outer speed loop of Fig. 17
at zero speed reference:

1. the complementary filter (eq. 2) with a in {0.90, 0.85, 0.80, 0.75} on accelerometer and
   gyro data of the robot actually driving and being pushed: delay (cross-correlation lag of
   the estimate against the true tilt, and against the raw accelerometer tilt) and distortion
   (RMS error, and its part above 5 Hz);
2. Table 1 regenerated: P, both published PD sets, PI, PID and the two-level adaptive PD
   (untuned and tuned) -- balances for 20 s from a 3 deg tilt? overshoot of that response?
   survives a stated push at the body?
3. driving forward with the speed loop and its error limit (Fig. 17): a speed reference step.

The study's own design choices (stated in the notes): kd is read per loop (firmware computing
e(k) - e(k-1) without the division of eq. 5); the speed-loop gain is chosen per controller by
the largest stability margin of the linearised sampled loop. A sensitivity batch re-runs the
"balances?" column on other robots, other readings of kd and a 200 Hz loop.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.analysis.sampled import pid_loop_radius
from twipkit.control.base import Controller
from twipkit.control.pid import (
    ControllerUnits,
    PIDBalanceController,
    PIDGains,
    SpeedLoop,
    TwoLevelSchedule,
    adaptive_pd_gains,
)
from twipkit.estimation.complementary import (
    ComplementaryEstimator,
    complementary_time_constant,
    tilt_from_accelerometer,
)
from twipkit.model import load_model
from twipkit.model.linear import discretize_zoh
from twipkit.model.plant import Plant
from twipkit.names import STATE_INDEX
from twipkit.params import RobotParams, load_params
from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator
from twipkit.sim.disturbances import force_pulse
from twipkit.sim.engine import estimate_offline, simulate
from twipkit.sim.sensors import Accelerometer, Gyro, WheelEncoders
from twipkit.studies.base import StudyOutcome
from twipkit.studies.claims import (
    MIN_SEEDS,
    NOT_APPLICABLE,
    NOT_REPRODUCED,
    REPRODUCED,
    Claim,
    compare_bool,
    compare_rate,
    format_number,
    not_applicable,
    wilson_interval,
    with_verdict,
)
from twipkit.studies.claims import format_number as fmt
from twipkit.studies.published import adaptive_pd as pub

TITLE = "Two-level adaptive PD on an Arduino balancing robot"
AUTHORS = "the Arduino adaptive-PD robot"
PAPER = ("Design Implementation of a Two Wheel Self Balancing Robot with a Two Level "
         "Adaptive Control")
THUMBNAIL = "hardware.png"
CITATION = ("'Design Implementation of a Two Wheel Self Balancing Robot with a Two Level "
            "Adaptive Control' (Arduino UNO robot)")

# ------------------------------------------------------------------------------ assumptions
ROBOT = "arduino_pd"
DT = 0.01                 # s: firmware loop, ASSUMED 100 Hz (the paper gives no rate)
SUBSTEPS = 5              # RK4 substeps per tick (2 ms; the fastest plant pole is ~ -100/s)
BATTERY = 12.0            # V, nominal and open-circuit motor battery (paper: 12 V 2.3 Ah)
BATTERY_RESISTANCE = 0.2  # ohm, ASSUMED: a new 2.3 Ah SLA (~0.1 ohm) plus wiring and H-bridge
DEADZONE = 0.3            # V, ASSUMED: H-bridge dead time and gear-motor breakaway
A_CHOSEN = pub.COMPLEMENTARY["chosen"]
PHI0 = math.radians(3.0)  # initial tilt of the Table 1 runs ("a small initial tilt")
KD_READINGS = {           # s: what kd (printed) is multiplied by to give eq. 5's kd
    "per loop": None,     # filled with the loop period: kd multiplies e(k) - e(k-1)
    "per ms": 1e-3,       # firmware dividing by a millis() difference
    "literal (per s)": 1.0,   # eq. 5 with dt in seconds
}
READING = "per loop"
ERROR_LIMIT = 0.1         # m/s, the speed loop's error limit block (value ASSUMED)
TILT_LIMIT = 0.2          # rad, clip of the speed loop's tilt reference (ASSUMED)
# Sensors (ASSUMED from the parts the paper names, read by the UNO's 10-bit ADC at 5 V):
# ADXL335 at 300 mV/g gives 4.9 mV / 0.3 V/g = 0.016 g per count -> quantisation noise
# 0.016 g / sqrt(12) = 0.046 m/s^2; IDG500 XOUT at 2 mV/(deg/s) gives 2.44 deg/s per count
# -> 0.70 deg/s = 0.0123 rad/s. Both are modelled as white noise of that size.
ACCEL_NOISE = 0.046       # m/s^2 per sample
ACCEL_RANGE = 3.0 * 9.81  # m/s^2, ADXL335 +/-3 g
ACCEL_HEIGHT = 0.10       # m above the axle, ASSUMED (on the electronics deck)
GYRO_NOISE = 0.0123       # rad/s per sample
GYRO_RANGE = math.radians(500.0)   # rad/s, IDG500 XOUT
GYRO_BIAS = 0.002         # rad/s, ASSUMED residual after a power-up zero-rate calibration
GYRO_WALK = 1e-4          # rad/s/sqrt(s), ASSUMED
ENCODER_COUNTS = pub.HARDWARE["encoder_counts_per_rev"]
# Pushes: a horizontal force at the body's centre of mass for PUSH_LENGTH s, forward.
PUSH_LENGTH = 0.1         # s
PUSH_FORCES = (2.0, 5.0, 8.0, 12.0, 16.0, 20.0, 30.0)   # N -> 0.2 .. 3 N s
# The stated push (ASSUMED): 0.5 N s, a light tap: on the free 4 kg robot it is a change of
# speed of 0.125 m/s, under a third of the wheels' 0.42 m/s top speed at 12 V, so a robot
# that cannot take it cannot take any push worth the name.
PUSH_REFERENCE = 0.5      # N s
OVERSHOOT_WINDOW = 2.0    # s after the first zero crossing in which the overshoot is taken
# Complementary filter analysis
RECORD_PUSH = 2.0         # N for PUSH_LENGTH s, alternating every 2 s: keeps it moving
FILTER_BAND = 5.0         # Hz: "higher frequency components" = error content above this
LAG_RANGE = 40            # samples searched either side in the cross-correlation
COMPROMISE_RTOL = 0.10    # 0.80 is "a good compromise" if its RMS error is within 10 % of
                          # the best of the four coefficients
# Driving (Fig. 17)
DRIVE_STEPS = (0.1, 0.2, 0.3)     # m/s speed reference steps at DRIVE_START
DRIVE_START = 2.0                 # s
NO_LIMIT = 100.0                  # m/s: "no error limit"
# Sensitivity of the "balances?" column (robot ASSUMPTIONS changed one at a time)
VARIANTS: dict[str, dict[str, float]] = {
    "nominal": {},
    "light 2 kg body": {"body_mass": 2.0, "inertia_pitch": 0.0172, "inertia_yaw": 0.0089,
                        "inertia_roll": 0.025},
    "heavy 5 kg body": {"body_mass": 5.0, "inertia_pitch": 0.043, "inertia_yaw": 0.022,
                        "inertia_roll": 0.0625},
    "COM 0.10 m": {"com_height": 0.10},
    "COM 0.18 m": {"com_height": 0.18},
    "motor 1.5 ohm": {"motor.resistance": 1.5},
    "motor 4 ohm": {"motor.resistance": 4.0},
}
FAST_DT = 0.005           # s: the 200 Hz loop of the sensitivity run
DEG = 180.0 / math.pi

_X, _V, _PHI, _PD = (STATE_INDEX[k] for k in ("x", "v", "phi", "phi_dot"))
SECTION_FILTER = "Complementary filter (section 4.2, eq. 2, Figs. 8-11)"
SECTION_TABLE = "Table 1 (P, PD, PI, PID, two-level adaptive PD)"
SECTION_DRIVE = "Driving with the speed loop (Fig. 17)"
SOURCE_TABLE = "the Arduino adaptive-PD paper Table 1"


# ------------------------------------------------------------------------------ the robot
def robot_params(**changes: float) -> RobotParams:
    """The ``arduino_pd`` preset with some values changed (``"motor.resistance"`` for motor
    fields); the inertias are kept unless given."""
    base = load_params(ROBOT)
    motor = {k.split(".", 1)[1]: v for k, v in changes.items() if k.startswith("motor.")}
    body = {k: v for k, v in changes.items() if not k.startswith("motor.")}
    if motor:
        body["motor"] = dataclasses.replace(base.motor, **motor)
    return dataclasses.replace(base, **body) if body else base


def torque_source_params(params: RobotParams | None = None) -> RobotParams:
    """The robot driven by current-controlled (torque-source) H-bridges.

    A current loop around each motor makes the command a torque, whatever the back-EMF: the
    model drops the motor's electrical part (torque input, ``motor=None``) and keeps what is
    mechanical -- the rotor and gear-head inertia, reflected to the wheel as ``N^2 J_rotor``
    (46^2 x 5e-6 = 0.0106 kg m^2, 30 times the wheel's own spin inertia), and the gear-head
    friction. An ideal current source: it ignores the voltage headroom that limits the torque
    near the 0.42 m/s top speed.
    """
    p = params or load_params(ROBOT)
    m = p.motor
    return dataclasses.replace(
        p, motor=None,
        wheel_inertia_spin=p.wheel_inertia_spin + m.gear_ratio ** 2 * m.rotor_inertia)


def stall_torque(params: RobotParams | None = None) -> float:
    """Wheel torque at the stall current of the 12 V battery, N m: the current-controlled
    drive's full scale (255 counts), ASSUMED (``N k_t V / R``)."""
    m = (params or load_params(ROBOT)).motor
    return m.gear_ratio * m.torque_constant * BATTERY / m.resistance


def command_per_count(drive: str) -> float:
    """Robot command per PWM count: V for the voltage drive, N m for the current drive."""
    return BATTERY / 255.0 if drive == "voltage" else stall_torque() / 255.0


def controller_units(drive: str) -> ControllerUnits:
    """The firmware's units: degrees in, 8-bit counts out -- PWM duty on the 12 V battery
    (``"voltage"``) or a current command whose full scale is the stall torque
    (``"current"``)."""
    if drive == "voltage":
        return ControllerUnits.arduino_pwm(battery_voltage=BATTERY)
    return ControllerUnits(name="arduino_current", angle_per_rad=DEG,
                           command_per_output=command_per_count("current"),
                           output_limit=255.0, angle_unit="deg", output_unit="counts")


def loop_radius(model: Plant, gains: PIDGains, speed_gain: float, dt: float, *,
                drive: str = "voltage", derivative: str = "difference") -> float:
    """Spectral radius of the sampled, linearised balance + speed loop (ideal sensing).

    The plant is the upright Jacobian linearisation under a zero-order hold of ``dt`` s (both
    wheels the same command: volts for ``drive="voltage"``, N m for ``"current"``); the
    controller is eq. 3-6 in PWM units with the immediate indexing (``u(k)`` from
    ``e(k) - e(k-1)``, or from the measured tilt rate with ``derivative="rate"``) and a P
    speed loop at zero reference. The decoupled yaw states and the pure position integrator
    (eigenvalue 1) are left out. Below 1: the loop is stable for small motions.
    """
    key = (tuple(model.param_vector()), model.input_unit, dt)
    if key not in _PLANTS:
        lin = model.linearize()
        _PLANTS[key] = discretize_zoh(lin.A, lin.B, dt)
    Ad, Bd = _PLANTS[key]
    return pid_loop_radius(Ad, Bd, gains, speed_gain=speed_gain, dt=dt,
                           units=controller_units(drive), derivative=derivative)


def choose_speed_gain(model: Plant, gains: PIDGains, dt: float, *, drive: str = "voltage",
                      derivative: str = "difference") -> tuple[float, float]:
    """The speed-loop gain (rad per m/s) with the smallest :func:`loop_radius`; and that radius.

    This stands in for the paper's "hit and trial": the one gain of the cascade the paper
    leaves unstated is set, per controller, where its sampled loop has the most margin.
    """
    key = (tuple(model.param_vector()), gains.kp, gains.ki, gains.kd, dt, drive, derivative)
    if key not in _SPEED_GAINS:
        grid = np.arange(0.3, 5.0001, 0.05)
        radii = np.array([loop_radius(model, gains, k, dt, drive=drive, derivative=derivative)
                          for k in grid])
        i = int(np.argmin(radii))
        _SPEED_GAINS[key] = (float(grid[i]), float(radii[i]))
    return _SPEED_GAINS[key]


_SPEED_GAINS: dict[tuple, tuple[float, float]] = {}
_PLANTS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def controller_for(kind: str, model: Plant, dt: float, *, reading: str = READING,
                   error_limit: float = ERROR_LIMIT, speed_loop: bool = True,
                   drive: str = "voltage", derivative: str = "difference"
                   ) -> tuple[PIDBalanceController, dict]:
    """The Arduino adaptive-PD robot's controller ``kind``, its kd read as ``reading``, its
    speed loop (``speed_loop=False``: the tilt loop alone); ``drive`` ("voltage": counts are
    PWM duty on the 12 V battery; "current": counts are a current command, full scale the
    stall torque) and ``derivative`` ("difference" of the tilt error, eq. 5; "rate": the
    measured tilt rate) pick the hardware variant."""
    scale = dt if KD_READINGS[reading] is None else KD_READINGS[reading]
    balance = adaptive_pd_gains(kind, loop_period=scale)
    design = balance.near if isinstance(balance, TwoLevelSchedule) else balance
    speed_gain, radius = choose_speed_gain(model, design, dt, drive=drive,
                                           derivative=derivative)
    loop = (SpeedLoop(kp=speed_gain, error_limit=error_limit, tilt_limit=TILT_LIMIT)
            if speed_loop else None)
    ctrl = PIDBalanceController(dt=dt, balance=balance, units=controller_units(drive),
                                speed_loop=loop,
                                indexing="immediate", derivative=derivative)
    return ctrl, {"speed_gain": speed_gain if speed_loop else None, "linear_radius": radius,
                  "kd_scale_s": scale}


def _rig(params: RobotParams, dt: float, seed: Any, decay: str = "brake",
         drive: str = "voltage"):
    """Sensors, complementary-filter estimator and drive (PWM H-bridge, or a current-
    controlled one for ``drive="current"``) of the paper's robot. ``seed``: one int for the
    batch or one per robot."""
    def shifted(k: int) -> Any:
        return seed + k if isinstance(seed, int) else [x + k for x in seed]

    sensors = [
        Accelerometer(rate_hz=1.0 / dt, mount_height=ACCEL_HEIGHT, noise_std=ACCEL_NOISE,
                      range=ACCEL_RANGE, seed=shifted(0)),
        Gyro(rate_hz=1.0 / dt, noise_std=GYRO_NOISE, bias=GYRO_BIAS,
             bias_random_walk=GYRO_WALK, range=GYRO_RANGE, seed=shifted(1)),
        WheelEncoders(rate_hz=1.0 / dt, counts_per_rev=ENCODER_COUNTS),
    ]
    estimator = ComplementaryEstimator.from_params(params, dt=dt, a=A_CHOSEN)
    if drive == "voltage":
        actuator = PWMMotorDriver(nominal_voltage=BATTERY,
                                  internal_resistance=BATTERY_RESISTANCE, pwm_bits=8,
                                  deadzone=DEADZONE, decay=decay)
    else:
        actuator = TorqueActuator(torque_limit=stall_torque())
    return sensors, estimator, actuator


# ------------------------------------------------------------------------------ one big batch
@dataclasses.dataclass
class _Case:
    group: str
    label: str
    kind: str
    controller: Controller
    info: dict
    params: RobotParams
    push: float = 0.0                       # N, forward at the centre of mass
    speed_ref: Callable[[float], float] = lambda t: 0.0
    extra: dict = dataclasses.field(default_factory=dict)
    seed: int = 0                           # this robot's noise seed within ``stream``
    stream: int = 3                         # which test the seed belongs to (table, push...)


def _record_sensors(model: Plant, duration: float):
    """The paper's sensors on a balancing robot that is kept moving by pushes.

    The P controller (speed loop at zero reference) sees the true state here, so the
    recording does not depend on the filter being compared; the accelerometer and gyro record
    what they would on the real robot, the body's own acceleration included. The robot is
    pushed back and forth (:data:`RECORD_PUSH` N for 0.1 s at the centre of mass, alternating,
    every 2 s) rather than driven: a speed step drives this robot's P speed loop into its
    error limit, which opens the loop (see the driving section).
    """
    ctrl, _ = controller_for("P", model, DT)
    sensors, _, actuator = _rig(model.params, DT, seed=11)
    pushes = [force_pulse(start=1.0 + 2.0 * k, duration=PUSH_LENGTH,
                          force=RECORD_PUSH * (-1.0) ** k, on="body")
              for k in range(int(duration // 2.0))]
    return simulate(model, ctrl, duration=duration, x0=np.zeros(6), actuator=actuator,
                    sensors=sensors, disturbances=pushes, substeps=SUBSTEPS)


def _step_profile(v: float) -> Callable[[float], float]:
    return lambda t: v if t >= DRIVE_START else 0.0


@dataclasses.dataclass(frozen=True)
class _Runs:
    """What the study keeps of a batch: per robot its tilt, speed and speed estimate
    (N, T), status, end time and end index (the full :class:`SimResult` of thousands of
    robots would hold ~30 signals per tick each)."""

    t: np.ndarray
    phi: np.ndarray
    v: np.ndarray
    v_hat: np.ndarray
    status: tuple[str, ...]
    end_time: np.ndarray
    end_index: np.ndarray


def _simulate(cases: list[_Case], *, dt: float, duration: float, push_start: float,
              substeps: int, decay: str = "brake", drive: str = "voltage") -> _Runs:
    """Simulate ``cases`` (all on one drive, at one rate, for one duration).

    Consecutive cases of one design share one controller; each such group is one batch of
    the engine's compiled kernel (the engine runs one controller law per batch). Each
    robot's sensor noise has its own stream
    (``_Case.stream`` and ``_Case.seed``), so a robot's noise does not depend on the batch it
    runs in.
    """
    groups: list[list[_Case]] = []
    for c in cases:
        if groups and groups[-1][0].controller is c.controller:
            groups[-1].append(c)
        else:
            groups.append([c])
    runs = [_run_batch(g, [(g[0].controller, len(g))], dt=dt, duration=duration,
                       push_start=push_start, substeps=substeps, decay=decay, drive=drive)
            for g in groups]
    return _Runs(t=runs[0].t, phi=np.concatenate([r.phi for r in runs]),
                 v=np.concatenate([r.v for r in runs]),
                 v_hat=np.concatenate([r.v_hat for r in runs]),
                 status=tuple(s for r in runs for s in r.status),
                 end_time=np.concatenate([r.end_time for r in runs]),
                 end_index=np.concatenate([r.end_index for r in runs]))


def _run_batch(cases: list[_Case], groups: list[tuple[Controller, int]], *, dt: float,
               duration: float, push_start: float, substeps: int, decay: str,
               drive: str) -> _Runs:
    model = load_model(cases[0].params)
    params = np.array([c.params.vector() for c in cases])
    x0 = np.zeros((len(cases), 6))
    x0[:, _PHI] = [c.extra.get("phi0", PHI0) for c in cases]
    seeds = [10 * (c.stream * 100000 + c.seed) for c in cases]
    sensors, estimator, actuator = _rig(cases[0].params, dt, seeds, decay, drive)
    forces = np.array([c.push for c in cases])
    disturbances = ([force_pulse(start=push_start, duration=PUSH_LENGTH, force=forces,
                                 on="body")] if np.any(forces) else [])
    profiles = [c.speed_ref for c in cases]
    if any(c.extra.get("v_ref") for c in cases):
        def reference(t: float) -> np.ndarray:
            r = np.zeros((len(cases), 6))
            r[:, _V] = [f(t) for f in profiles]
            return r
    else:
        reference = None    # zero speed reference: no Python call per tick
    res = simulate(model, groups[0][0], duration=duration, x0=x0, reference=reference,
                   actuator=actuator, sensors=sensors, estimator=estimator,
                   disturbances=disturbances, params=params, substeps=substeps)
    return _Runs(t=res.t, phi=res.states[:, :, _PHI].copy(), v=res.states[:, :, _V].copy(),
                 v_hat=res.estimates["v"].copy(), status=tuple(res.status),
                 end_time=np.asarray(res.end_time, float),
                 end_index=np.asarray(res.end_index, int))


# ------------------------------------------------------------------------------ metrics
def _overshoot(t: np.ndarray, phi: np.ndarray, phi0: float, end: float) -> float:
    """Swing past upright after the first zero crossing, % of the initial tilt."""
    sign = np.sign(phi0)
    crossed = np.nonzero((sign * phi <= 0) & (t < end))[0]
    if crossed.size == 0:
        return 0.0
    t0 = t[crossed[0]]
    window = (t >= t0) & (t <= min(t0 + OVERSHOOT_WINDOW, end))
    return float(max(0.0, np.max(-sign * phi[window])) / abs(phi0) * 100.0)


def _lag(estimate: np.ndarray, truth: np.ndarray, dt: float) -> float:
    """Delay of ``estimate`` behind ``truth`` from the cross-correlation peak, s.

    Means removed; the peak is refined by a parabola through its neighbours. Positive: the
    estimate lags.
    """
    a = estimate - estimate.mean()
    b = truth - truth.mean()
    lags = np.arange(-LAG_RANGE, LAG_RANGE + 1)
    n = len(a)
    corr = np.array([np.dot(a[max(0, k):n + min(0, k)], b[max(0, -k):n - max(0, k)])
                     for k in lags])
    i = int(np.argmax(corr))
    shift = 0.0
    if 0 < i < len(lags) - 1:
        y0, y1, y2 = corr[i - 1], corr[i], corr[i + 1]
        denom = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float((lags[i] + shift) * dt)


def _high_frequency_rms(signal: np.ndarray, dt: float, band: float) -> float:
    spectrum = np.fft.rfft(signal - signal.mean())
    freq = np.fft.rfftfreq(len(signal), dt)
    spectrum[freq < band] = 0.0
    return float(np.sqrt(np.mean(np.fft.irfft(spectrum, len(signal)) ** 2)))


def filter_metrics(a: float, *, phi: np.ndarray, accel_forward: np.ndarray,
                   accel_up: np.ndarray, gyro: np.ndarray, dt: float, skip: int) -> dict:
    """Run the complementary filter offline on recorded sensor data and measure it.

    The filter is the engine's compiled complementary-filter law
    (:func:`twipkit.sim.engine.estimate_offline` with a
    :class:`~twipkit.estimation.complementary.ComplementaryEstimator` without encoders),
    the code the closed-loop runs use.

    Parameters
    ----------
    a : float
        Coefficient (eq. 2); 0 < a < 1.
    phi, accel_forward, accel_up, gyro : numpy.ndarray (T,)
        True tilt (rad), specific force (m/s^2) and pitch rate reading (rad/s) per tick.
    dt : float
        Sample period, s.
    skip : int
        Samples left out at the start (filter start-up).

    Returns
    -------
    dict
        ``tau_s``, ``lag_ms`` (vs the true tilt), ``lag_vs_accel_ms`` (vs the raw
        accelerometer tilt), ``rms_error_deg``, ``hf_error_deg`` (error above
        :data:`FILTER_BAND`), ``bias_offset_deg`` (mean error).
    """
    angle = tilt_from_accelerometer(accel_forward, accel_up)
    est = estimate_offline(ComplementaryEstimator(dt=dt, a=a, encoders=False),
                           {"accel_forward": accel_forward, "accel_up": accel_up,
                            "gyro_pitch": gyro})[:, _PHI]
    e, truth, raw = est[skip:], phi[skip:], angle[skip:]
    err = e - truth
    return {"a": float(a), "tau_s": complementary_time_constant(a=a, dt=dt),
            "lag_ms": 1e3 * _lag(e, truth, dt), "lag_vs_accel_ms": 1e3 * _lag(e, raw, dt),
            "rms_error_deg": float(np.sqrt(np.mean(err ** 2)) * DEG),
            "hf_error_deg": _high_frequency_rms(err, dt, FILTER_BAND) * DEG,
            "bias_offset_deg": float(np.mean(err) * DEG),
            "estimate": e}


# ------------------------------------------------------------------------------ the study
#: The hardware that decides Table 1: the H-bridge drive and where the derivative is taken.
#: The first is the documented assumption (the preset, PWM voltage drive, eq. 5's
#: difference of the error); the others change one or both.
HARDWARE: dict[str, tuple[str, str]] = {
    "PWM voltage drive, D on the error (as assumed)": ("voltage", "difference"),
    "PWM voltage drive, D on the measured tilt rate": ("voltage", "rate"),
    "current drive (torque source), D on the error": ("current", "difference"),
    "current drive (torque source), D on the measured tilt rate": ("current", "rate"),
}
NOMINAL = next(iter(HARDWARE))
MC_SEEDS = MIN_SEEDS      # noise realisations per controller, hardware and test


#: Hardware on which the toppling-impulse sweep is run: as assumed, and the drive on which
#: the most controllers balance (a sweep of a controller that cannot stand tests nothing).
SWEEP_HARDWARE = (NOMINAL, "current drive (torque source), D on the measured tilt rate")
#: Noise streams of the tests (a robot's seed is ``10 (stream 1e5 + seed)``).
STREAMS = {"table": 3, "push": 4, "sweep": 6, "drive": 3, "sensitivity": 8, "fast": 5,
           "coast": 7}


def _mc(group: str, label: str, kind: str, ctrl: Controller, info: dict, params: RobotParams,
        **kw: Any) -> list[_Case]:
    """MC_SEEDS cases of one test, each with its own noise seed."""
    return [_Case(group, label, kind, ctrl, info, params, seed=s, stream=STREAMS[group], **kw)
            for s in range(MC_SEEDS)]


def _table_cases(kinds: Sequence[str], hardware: str) -> tuple[list[_Case], dict]:
    """Monte Carlo cases of Table 1 on one hardware, MC_SEEDS of each: from 3 deg
    (``table``), with the reference push (``push``; its verdict only counts for a controller
    that balances) and, on :data:`SWEEP_HARDWARE`, with each push of the toppling sweep."""
    drive, derivative = HARDWARE[hardware]
    params = robot_params() if drive == "voltage" else torque_source_params()
    model = load_model(params)
    cases, design = [], {}
    for kind in kinds:
        ctrl, info = controller_for(kind, model, DT, drive=drive, derivative=derivative)
        design[kind] = info
        extra = {"hw": hardware}
        cases += _mc("table", f"{kind} from 3 deg", kind, ctrl, info, params, extra=extra)
        cases += _mc("push", f"{kind} push", kind, ctrl, info, params, extra=extra,
                     push=PUSH_REFERENCE / PUSH_LENGTH)
        if hardware in SWEEP_HARDWARE:
            for force in PUSH_FORCES:
                cases += _mc("sweep", f"{kind} push {force} N", kind, ctrl, info, params,
                             push=force, extra=extra)
    return cases, design


def _sensitivity_cases(kinds: Sequence[str]) -> list[_Case]:
    """The balance test (MC_SEEDS seeds) on other robots and other readings of kd."""
    cases = []
    for name, changes in VARIANTS.items():
        if name == "nominal":
            continue
        params = robot_params(**changes)
        model = load_model(params)
        for kind in kinds:
            ctrl, info = controller_for(kind, model, DT)
            cases += _mc("sensitivity", name, kind, ctrl, info, params)
    model = load_model(robot_params())
    for reading in KD_READINGS:
        if reading == READING:
            continue
        for kind in kinds:
            ctrl, info = controller_for(kind, model, DT, reading=reading)
            cases += _mc("sensitivity", f"kd {reading}", kind, ctrl, info, model.params)
    return cases


def _drive_cases(model: Plant, kind: str) -> list[_Case]:
    cases = []
    for limited in (True, False):
        ctrl, info = controller_for(kind, model, DT,
                                    error_limit=ERROR_LIMIT if limited else NO_LIMIT)
        for v in DRIVE_STEPS:
            label = f"{v:g} m/s, {'error limit' if limited else 'no limit'}"
            for s in range(MC_SEEDS):
                cases.append(_Case("drive", label, kind, ctrl, info, model.params,
                                   speed_ref=_step_profile(v), seed=3000 + s,
                                   stream=STREAMS["drive"],
                                   extra={"phi0": 0.0, "v_ref": v, "limited": limited,
                                          "mc": s}))
    return cases


def _fell(result: Any, i: int) -> bool:
    return result.status[i] != "ok"


def _word(value: float | None, unit: str = "%") -> str:
    return "-" if value is None else fmt(value, unit, sig=2)


def _balances(row: dict) -> bool | None:
    """Whether a Monte Carlo row balances: True / False when the 95 % interval of the rate
    is above / below one half, None when it straddles it (sometimes)."""
    lo, hi = row["balance_interval"]
    return True if lo > 0.5 else (False if hi < 0.5 else None)


def _outcome(balanced: int, runs: int) -> str:
    """A Monte Carlo balance count in words, by its 95 % Wilson interval against one half."""
    lo, hi = wilson_interval(balanced, runs)
    return "balances" if lo > 0.5 else ("falls" if hi < 0.5 else "sometimes")


def _rows(res: _Runs, cases: list[_Case], kinds: Sequence[str], hardware: str, design: dict,
          labels: dict, push_start: float) -> dict[str, dict[str, Any]]:
    """Table 1's rows on one hardware, from its Monte Carlo runs in ``res``."""
    t = res.t
    rows: dict[str, dict[str, Any]] = {}
    for kind in kinds:
        mine = [(i, c) for i, c in enumerate(cases) if c.kind == kind
                and c.extra.get("hw") == hardware]
        table = [i for i, c in mine if c.group == "table"]
        pushes = [i for i, c in mine if c.group == "push"]
        impulses = sorted({c.push * PUSH_LENGTH for _, c in mine if c.group == "sweep"})
        sweep = {}
        for j in impulses:
            runs = [i for i, c in mine if c.group == "sweep"
                    and math.isclose(c.push * PUSH_LENGTH, j)]
            ok = sum(not _fell(res, i) for i in runs)
            sweep[f"{j:.1f}"] = {"survived": ok, "runs": len(runs),
                                 "interval": wilson_interval(ok, len(runs))}
        stood = [i for i in table if not _fell(res, i)]
        overs = [_overshoot(t, res.phi[i], PHI0, push_start) for i in stood]
        wobble = [float(np.sqrt(np.mean(res.phi[i, (t > 2.0) & (t < push_start)] ** 2)) * DEG)
                  for i in stood]
        survived = sum(not _fell(res, i) for i in pushes)
        # toppling: the push topples it in most runs (survival interval below one half)
        toppling = [float(j) for j, r in sweep.items() if r["interval"][1] < 0.5]
        first_fall = [float(res.end_time[i]) for i in table if _fell(res, i)]
        row = {
            "label": labels[kind], "hardware": hardware,
            "balanced": len(stood), "runs": len(table),
            "balance_interval": wilson_interval(len(stood), len(table)),
            "first_fall_s": min(first_fall, default=None),
            "median_fall_s": float(np.median(first_fall)) if first_fall else None,
            "overshoot_percent": float(np.mean(overs)) if overs else None,
            "tilt_rms_deg": float(np.mean(wobble)) if wobble else None,
            "survived_push": survived, "push_runs": len(pushes),
            "push_interval": wilson_interval(survived, len(pushes)),
            "push_sweep": sweep,
            "smallest_toppling_impulse_Ns": toppling[0] if toppling else None,
            "series_index": (stood[0] if stood else table[0]),
            "example_indices": table[:6],
            **design[kind],
        }
        row["balances"] = _balances(row) is True
        row["overshoot_percent"] = row["overshoot_percent"] if row["balances"] else None
        if not row["balances"]:         # a robot that cannot stand has no toppling push
            row["smallest_toppling_impulse_Ns"] = None
        rows[kind] = row
    return rows


def compute(*, quick: bool = False,
            progress: Callable[[str], None] | None = None) -> StudyOutcome:
    """Run the study; ``quick`` shortens the simulations (for CI)."""
    progress = progress or (lambda _msg: None)
    duration = 8.0 if quick else 20.0
    push_start = 4.0 if quick else 8.0
    kinds = [k for _, k in pub.TABLE1_CONTROLLERS]
    labels = dict((k, lab) for lab, k in pub.TABLE1_CONTROLLERS)
    model = load_model(robot_params())

    progress("Arduino adaptive PD: designing the speed loops")
    volt_cases, current_cases, designs = [], [], {}
    for hw, (drive, _) in HARDWARE.items():
        cases_hw, designs[hw] = _table_cases(kinds, hw)
        (volt_cases if drive == "voltage" else current_cases).extend(cases_hw)
    design = designs[NOMINAL]
    drive_kind = "P"
    cases = volt_cases + _drive_cases(model, drive_kind) + _sensitivity_cases(kinds)
    progress(f"Arduino adaptive PD: PWM voltage drive, {len(cases)} robots for {duration:g} s "
             f"at 100 Hz ({MC_SEEDS} noise seeds per controller and test)")
    res = _simulate(cases, dt=DT, duration=duration, push_start=push_start,
                    substeps=SUBSTEPS)
    progress(f"Arduino adaptive PD: current-controlled drive, {len(current_cases)} robots")
    res_current = _simulate(current_cases, dt=DT, duration=duration, push_start=push_start,
                            substeps=SUBSTEPS, drive="current")
    fast_cases = []
    for kind in kinds:
        ctrl, info = controller_for(kind, model, FAST_DT)
        fast_cases += _mc("fast", "200 Hz loop (kd per loop)", kind, ctrl, info,
                          model.params)
    progress(f"Arduino adaptive PD: the 200 Hz loop, {len(fast_cases)} robots")
    fast = _simulate(fast_cases, dt=FAST_DT, duration=duration, push_start=push_start,
                     substeps=max(1, SUBSTEPS // 2))

    # The H-bridge's decay mode is not stated either: "coast" (sign-magnitude, fast decay)
    # barely brakes at small duties and makes the drive much more torque-like.
    coast_cases = []
    for kind in kinds:
        for with_loop in (True, False):
            ctrl, info = controller_for(kind, model, DT, speed_loop=with_loop)
            label = "coast decay, speed loop" if with_loop else "coast decay, tilt loop only"
            coast_cases += _mc("coast", label, kind, ctrl, info, model.params)
    progress(f"Arduino adaptive PD: coast-decay drive, {len(coast_cases)} robots")
    coast = _simulate(coast_cases, dt=DT, duration=duration, push_start=push_start,
                      substeps=SUBSTEPS, decay="coast")

    progress("Arduino adaptive PD: recording the sensors of a driving robot")
    recording = _record_sensors(model, duration)
    t = res.t
    index = {id(c): i for i, c in enumerate(cases)}
    claims: list[Claim] = []
    data: dict[str, Any] = {"design": design, "assumptions": _assumptions(duration),
                            "monte_carlo_seeds": MC_SEEDS}

    # ---------------------------------------------------------------- 1. complementary filter
    fi = 0
    end = int(recording.end_index[fi]) + 1
    skip = int(1.0 / DT)
    record = {k: recording.measurements[k][fi, :end] for k in ("accel_forward", "accel_up",
                                                                 "gyro_pitch")}
    phi_true = recording.states[fi, :end, _PHI]
    t_rec = recording.t

    def metrics(a: float) -> dict:
        return filter_metrics(a, phi=phi_true, accel_forward=record["accel_forward"],
                              accel_up=record["accel_up"], gyro=record["gyro_pitch"], dt=DT,
                              skip=skip)

    coefficients = pub.COMPLEMENTARY["coefficients"]
    four = {a: metrics(a) for a in coefficients}
    sweep_a = np.round(np.arange(0.50, 0.991, 0.01), 2)
    sweep = [metrics(float(a)) for a in sweep_a]
    accel_only = tilt_from_accelerometer(record["accel_forward"], record["accel_up"])[skip:]
    filter_data = {
        "status": recording.status[fi], "seconds": float(t_rec[end - 1]),
        "coefficients": {str(a): {k: v for k, v in m.items() if k != "estimate"}
                         for a, m in four.items()},
        "accelerometer_only": {
            "rms_error_deg": float(np.sqrt(np.mean((accel_only - phi_true[skip:]) ** 2)) * DEG),
            "hf_error_deg": _high_frequency_rms(accel_only - phi_true[skip:], DT,
                                                FILTER_BAND) * DEG},
        "sweep": {k: [m[k] for m in sweep] for k in ("a", "lag_ms", "lag_vs_accel_ms",
                                                      "rms_error_deg", "hf_error_deg")},
        "series": {"t": t_rec[skip:end].tolist(), "phi_deg": (phi_true[skip:] * DEG).tolist(),
                   "accel_deg": (accel_only * DEG).tolist(),
                   **{f"a={a}": (m["estimate"] * DEG).tolist() for a, m in four.items()}},
    }
    data["filter"] = filter_data
    claims += _filter_claims(four, sweep, recording.status[fi])

    # ---------------------------------------------------------------- 2. Table 1, per hardware
    all_rows: dict[str, dict[str, dict[str, Any]]] = {}
    hardware_claims: dict[str, list[Claim]] = {}
    for hw, (drive, _) in HARDWARE.items():
        r, cs = (res, cases) if drive == "voltage" else (res_current, current_cases)
        all_rows[hw] = _rows(r, cs, kinds, hw, designs[hw], labels, push_start)
        hardware_claims[hw] = _table_claims(all_rows[hw], kinds)
    rows = all_rows[NOMINAL]
    data["table1"] = rows
    data["push_sweep"] = {hw: {k: r["push_sweep"] for k, r in all_rows[hw].items()
                               if r["balances"]} for hw in SWEEP_HARDWARE}
    claims += hardware_claims[NOMINAL]
    data["hardware"] = _hardware_summary(all_rows, hardware_claims, kinds)

    def series(r: Any, i: int) -> dict[str, list[float]]:
        return {"t": r.t[::2].tolist(), "phi_deg": (r.phi[i, ::2] * DEG).tolist(),
                "status": r.status[i], "end_time": float(r.end_time[i])}

    data["table1_series"] = {kind: series(res, rows[kind]["series_index"]) for kind in kinds}
    data["table1_examples"] = {
        hw: {kind: [series(res if HARDWARE[hw][0] == "voltage" else res_current, i)
                    for i in all_rows[hw][kind]["example_indices"]] for kind in kinds}
        for hw in HARDWARE}
    for hw_rows in all_rows.values():
        for row in hw_rows.values():
            row.pop("example_indices"), row.pop("series_index")

    # ---------------------------------------------------------------- 3. driving
    drive: dict[str, dict[str, Any]] = {}
    for c in (c for c in cases if c.group == "drive"):
        i = index[id(c)]
        last = int(res.end_index[i]) + 1
        v_hat = res.v_hat[i, :last]
        v_ref = np.array([c.speed_ref(tt) for tt in t[:last]])
        limit = c.controller.speed_loop.error_limit
        gain = c.controller.speed_loop.kp
        # the speed loop is P: its tilt reference is recomputed exactly from what it saw
        tilt_ref = np.clip(gain * np.clip(v_ref - v_hat, -limit, limit), -TILT_LIMIT,
                           TILT_LIMIT)
        after = t[:last] > DRIVE_START + 0.5 * (duration - DRIVE_START)
        ok = res.status[i] == "ok"
        speed = float(np.mean(res.v[i, :last][after])) if ok else None
        run = drive.setdefault(c.label, {
            "v_ref": c.extra["v_ref"], "error_limit": c.extra["limited"], "runs": 0,
            "upright": 0, "moved": 0, "max_tilt_reference_deg": 0.0, "max_tilt_deg": 0.0,
            "tilt_reference_bound_deg": float(min(gain * limit, TILT_LIMIT) * DEG),
            "speeds_reached_mps": []})
        run["runs"] += 1
        run["upright"] += ok
        run["moved"] += bool(ok and speed > 0.5 * c.extra["v_ref"])
        run["max_tilt_reference_deg"] = max(run["max_tilt_reference_deg"],
                                            float(np.max(np.abs(tilt_ref)) * DEG))
        run["max_tilt_deg"] = max(run["max_tilt_deg"],
                                  float(np.max(np.abs(res.phi[i, :last])) * DEG))
        if speed is not None:
            run["speeds_reached_mps"].append(speed)
        if c.extra["mc"] == 0:
            run["status"] = res.status[i]
            run["end_time_s"] = float(res.end_time[i])
            run["series"] = {"t": t[:last:2].tolist(), "v": res.v[i, :last:2].tolist(),
                             "tilt_ref_deg": (tilt_ref[::2] * DEG).tolist(),
                             "phi_deg": (res.phi[i, :last:2] * DEG).tolist()}
    for run in drive.values():
        sp = run.pop("speeds_reached_mps")
        run["speed_reached_mps"] = float(np.mean(sp)) if sp else None
    data["driving"] = {"controller": drive_kind, "speed_gain": design[drive_kind]["speed_gain"],
                       "runs": drive}
    claims += _drive_claims(drive)

    # ---------------------------------------------------------------- sensitivity
    # each variant's balance test is a Monte Carlo of MC_SEEDS runs, decided as Table 1's
    # balance column is (the 95 % interval of the rate against one half)
    counts: dict[str, dict[str, list[int]]] = {
        "nominal": {k: [rows[k]["balanced"], rows[k]["runs"]] for k in kinds}}
    for r, group in ((res, [(i, c) for i, c in enumerate(cases) if c.group == "sensitivity"]),
                     (fast, list(enumerate(fast_cases))), (coast, list(enumerate(coast_cases)))):
        for i, c in group:
            k_n = counts.setdefault(c.label, {}).setdefault(c.kind, [0, 0])
            k_n[0] += not _fell(r, i)
            k_n[1] += 1
    sens = {label: {k: {"balanced": b, "runs": n, "outcome": _outcome(b, n)}
                    for k, (b, n) in by.items()} for label, by in counts.items()}
    data["sensitivity_balances"] = sens
    speed_gains: dict[str, dict[str, float | None]] = {}
    for c in cases:
        if c.group == "sensitivity":
            speed_gains.setdefault(c.label, {})[c.kind] = c.info["speed_gain"]
    data["sensitivity_speed_gain"] = speed_gains

    notes = _notes(rows, sens, four, design, duration, push_start)
    summary = ("On the robot the paper describes (its 24 V motors on 12 V, every other value "
               "assumed and documented), a PWM voltage command sets a wheel speed, so the "
               "tilt loop alone cannot balance it and Table 1 does not come true. Monte Carlo "
               f"runs ({MC_SEEDS} noise seeds per controller and test) on four hardware "
               "variants show what would make it come true.")
    tables = [_hardware_table(data["hardware"], kinds, labels),
              _sensitivity_table(sens, kinds, labels)]
    return StudyOutcome(summary=summary, claims=claims, data=data, notes=notes,
                        findings=_findings(claims, data, kinds), tables=tables)


def _hardware_summary(all_rows: dict, hardware_claims: dict, kinds: Sequence[str]) -> dict:
    """Per hardware: each controller's balance and push rates, and how many of Table 1's
    entries come out as published."""
    out: dict[str, Any] = {}
    for hw, rows in all_rows.items():
        cl = hardware_claims[hw]
        table1 = [c for c in cl if c.claim.endswith((": balances", ": overshoot",
                                                     ": resists a push"))]
        out[hw] = {
            "drive": HARDWARE[hw][0], "derivative": HARDWARE[hw][1],
            "balanced": {k: [rows[k]["balanced"], rows[k]["runs"]] for k in kinds},
            "survived_push": {k: [rows[k]["survived_push"], rows[k]["push_runs"]]
                              for k in kinds},
            "balances": {k: rows[k]["balances"] for k in kinds},
            "speed_gain": {k: rows[k]["speed_gain"] for k in kinds},
            "entries": len(table1),
            "as_published": sum(c.reproduced for c in table1),
            "balance_as_published": sum(c.reproduced for c in table1
                                        if c.claim.endswith(": balances")),
            "verdicts": {c.claim: c.verdict for c in cl},
        }
        out[hw]["table1_holds"] = out[hw]["as_published"] == out[hw]["entries"]
    return out


def _hardware_table(hardware: dict, kinds: Sequence[str], labels: dict) -> dict[str, Any]:
    columns = ["hardware"] + [labels[k] for k in kinds] + ["Table 1 entries as published"]
    rows = []
    paper = ["the paper (Table 1)"] + [
        "balances" if pub.TABLE1[k][0] else "falls" for k in kinds] + ["-"]
    rows.append(paper)
    for hw, h in hardware.items():
        rows.append([hw] + [f"{h['balanced'][k][0]}/{h['balanced'][k][1]} balanced"
                            + (f", {h['survived_push'][k][0]}/{h['survived_push'][k][1]} "
                               "survive the push" if h["balances"][k] else "")
                            for k in kinds]
                    + [f"{h['as_published']} of {h['entries']}"])
    return {"title": "Which hardware makes Table 1 come true (Monte Carlo)",
            "caption": f"{MC_SEEDS} sensor-noise seeds per controller and test, from a 3 deg "
                       f"tilt; the push is {PUSH_REFERENCE} N s at the centre of mass. Counted "
                       "entries: the balance, overshoot and push columns where the paper gives "
                       "a value.", "columns": columns, "rows": rows}


def _sensitivity_table(sens: dict, kinds: Sequence[str], labels: dict) -> dict[str, Any]:
    words = {"balances": "balances", "falls": "falls", "sometimes": "sometimes"}
    rows = [[name] + [f"{by[k]['balanced']}/{by[k]['runs']} ({words[by[k]['outcome']]})"
                      for k in kinds] for name, by in sens.items()]
    return {"title": "Does the balance column depend on what we assumed? (Monte Carlo)",
            "caption": f"PWM voltage drive; one assumption changed per row, {MC_SEEDS} "
                       "sensor-noise seeds per cell, runs from 3 deg that balance for the "
                       "full run; 'balances' / 'falls' where the 95 % interval of the rate "
                       "lies above / below one half, 'sometimes' where it straddles it.",
            "columns": ["variant"] + [labels[k] for k in kinds], "rows": rows}


def _findings(claims: list[Claim], data: dict, kinds: Sequence[str]) -> list[str]:
    by = {c.claim: c for c in claims}
    hw = data["hardware"]
    rows = data["table1"]
    standing = [rows[k]["label"] for k in kinds if rows[k]["balances"]]
    nominal = hw[NOMINAL]
    best = max(hw, key=lambda h: hw[h]["as_published"])
    holds = [h for h in hw if hw[h]["table1_holds"]]
    f = data["filter"]["coefficients"]
    out = [
        f"On the hardware as assumed ({NOMINAL.split(' (')[0]}), "
        + (("only " + ", ".join(standing) + " balance" + ("s" if len(standing) == 1 else ""))
           if standing else "no controller balances")
        + f" in the Monte Carlo runs; {nominal['as_published']} of {nominal['entries']} "
        "Table 1 entries come out as published.",
        ("Table 1 comes true on: " + "; ".join(holds) + "." if holds else
         f"No hardware variant makes all of Table 1 come true; the closest is '{best}' "
         f"({hw[best]['as_published']} of {hw[best]['entries']} entries, balance column "
         f"{hw[best]['balance_as_published']} of {len(kinds)}); there, not as published: "
         + ", ".join(f"{c} ({v})" for c, v in hw[best]["verdicts"].items()
                     if v != "reproduced" and c.endswith((": balances", ": overshoot",
                                                          ": resists a push")))
         + ". On the PWM voltage drive: "
         + "; ".join(f"{h.split(', ', 1)[1]}: {hw[h]['as_published']} of {hw[h]['entries']}"
                     for h in hw if hw[h]["drive"] == "voltage") + ".")
        + " Table below.",
        "The complementary filter behaves as the paper says: from a = 0.90 to 0.75 the lag "
        f"behind the accelerometer shrinks ({f['0.9']['lag_vs_accel_ms']:.0f} to "
        f"{f['0.75']['lag_vs_accel_ms']:.0f} ms) and the error above 5 Hz grows "
        f"({f['0.9']['hf_error_deg']:.2f} to {f['0.75']['hf_error_deg']:.2f} deg); a = 0.80 "
        + ("is" if by["a = 0.80 is a good compromise of the four"].reproduced else "is not")
        + " the best compromise of the four.",
        "Driving (Fig. 17): "
        + by["the speed loop drives the robot forward at the reference speed"].ours.replace(
            "moved ", "").replace("/", " of ")
        + " runs stay up and reach half the reference speed; "
        + {"reproduced": "the error limit protects the balance.",
           "not applicable": "it falls with and without the error limit (P, PWM voltage "
                             "drive as assumed).",
           }.get(by["the error limit protects the balance from a large speed error"].verdict,
                 "the error limit does not protect the balance."),
    ]
    return out


# ------------------------------------------------------------------------------ claims
def _filter_claims(four: dict[float, dict], sweep: list[dict], status: str) -> list[Claim]:
    a_hi, a_lo = max(four), min(four)
    lag_hi, lag_lo = four[a_hi]["lag_ms"], four[a_lo]["lag_ms"]
    hf_hi, hf_lo = four[a_hi]["hf_error_deg"], four[a_lo]["hf_error_deg"]
    best = min(four, key=lambda a: four[a]["rms_error_deg"])
    rms = {a: four[a]["rms_error_deg"] for a in four}
    sweep_best = min(sweep, key=lambda m: m["rms_error_deg"])
    src = "the Arduino adaptive-PD paper section 4.2, Figs. 8-11"
    claims = [
        # the paper's plots show the filter output against the accelerometer's reading, so
        # its "delay" is measured there; a delay must shrink by more than a millisecond (a
        # tenth of a sample) to count. Against the true tilt the lag is in the reason.
        compare_bool("delay decreases as a goes from 0.90 to 0.75", True,
                     four[a_hi]["lag_vs_accel_ms"] - four[a_lo]["lag_vs_accel_ms"] > 1.0,
                     reason=(f"lag behind the raw accelerometer tilt "
                             f"{four[a_hi]['lag_vs_accel_ms']:.1f} ms at a = {a_hi} vs "
                             f"{four[a_lo]['lag_vs_accel_ms']:.1f} ms at a = {a_lo} "
                             f"(cross-correlation); behind the true tilt {lag_hi:.1f} vs "
                             f"{lag_lo:.1f} ms (negative: the estimate leads)"),
                     source=src, section=SECTION_FILTER),
        compare_bool("distortion (content above 5 Hz) increases as a goes from 0.90 to 0.75",
                     True, hf_lo > hf_hi,
                     reason=f"error above {FILTER_BAND:g} Hz {hf_hi:.3f} deg rms at a = {a_hi} "
                            f"vs {hf_lo:.3f} deg at a = {a_lo}",
                     source=src, section=SECTION_FILTER),
        compare_bool("a = 0.80 is a good compromise of the four", True,
                     rms[0.8] <= (1.0 + COMPROMISE_RTOL) * rms[best],
                     reason=(f"RMS tilt error {', '.join(f'{a}: {rms[a]:.2f}' for a in four)} "
                             f"deg; best of the four a = {best}, best of 0.50-0.99 a = "
                             f"{sweep_best['a']:.2f} ({sweep_best['rms_error_deg']:.2f} deg); "
                             f"criterion: within {fmt(100 * COMPROMISE_RTOL, '%', sig=2)} of the "
                             f"best of the four"),
                     source=src, section=SECTION_FILTER),
    ]
    if status != "ok":
        claims = [with_verdict(c, NOT_APPLICABLE, "the recording robot fell: " + c.reason)
                  for c in claims]
    return claims


def _table_claims(rows: dict[str, dict], kinds: Sequence[str]) -> list[Claim]:
    """Table 1's entries on one hardware, each from its Monte Carlo rate.

    "-" entries (the paper's PI row) are not claims. A controller that does not balance has
    no overshoot or push to compare (not applicable); "PI does not balance" says nothing when
    no controller balances (not applicable).
    """
    claims: list[Claim] = []
    over = {k: rows[k]["overshoot_percent"] for k in kinds}
    balancing = [k for k in kinds if rows[k]["balances"]]
    none_balances = not balancing

    def na(name: str, paper: Any, why: str) -> Claim:
        return not_applicable(name, paper, why, source=SOURCE_TABLE, section=SECTION_TABLE)

    def overshoot_row(kind: str, paper: str) -> Claim:
        ours = over[kind]
        name = f"{rows[kind]['label']}: overshoot"
        if ours is None:
            return na(name, paper, "it does not balance, so there is no overshoot to compare")
        if paper == "present":
            ok, why = ours > 5.0, "swing past upright > 5 % of the initial tilt"
        elif paper == "reduced":
            ref = over["P"]
            if ref is None:
                return na(name, paper, "P does not balance: no overshoot to be reduced from")
            ok, why = ours < ref, f"lower than P's ({_word(ref)})"
        elif paper == "increases":
            ref = over["PD_7_20"]
            if ref is None:
                return na(name, paper, "PD kp 7, kd 20 does not balance: nothing to compare")
            ok, why = ours > ref, f"higher than PD kp 7, kd 20 it extends ({_word(ref)})"
        else:   # minimized
            others = [over[k] for k in balancing if k != kind]
            if not others:
                return na(name, paper, "no other controller balances to compare with")
            ok, why = all(ours <= o for o in others), "lowest of the controllers that balance"
        return Claim(name, paper, _word(ours), "", REPRODUCED if ok else NOT_REPRODUCED,
                     f"from a 3 deg tilt, mean of the runs that balance; paper's word read as "
                     f"'{why}'", SOURCE_TABLE, SECTION_TABLE)

    for kind in kinds:
        balance, overshoot, resists = pub.TABLE1[kind]
        row = rows[kind]
        label = row["label"]
        fall = (f"; falls first at {row['first_fall_s']:.1f} s, median "
                f"{row['median_fall_s']:.1f} s" if row["first_fall_s"] is not None else "")
        c = compare_rate(f"{label}: balances", balance, row["balanced"], row["runs"],
                         what="balanced", source=SOURCE_TABLE, section=SECTION_TABLE,
                         reason=f"no fall (|tilt| < 80 deg) for the full run from 3 deg{fall}; "
                                f"speed gain {row['speed_gain']:.2f} rad per m/s (linear "
                                f"margin radius {row['linear_radius']:.3f})")
        if not balance and none_balances and c.verdict == REPRODUCED:
            c = with_verdict(c, NOT_APPLICABLE,
                             "no controller balances this robot, so this one falling says "
                             "nothing about it; " + c.reason)
        claims.append(c)
        if overshoot is not None:              # "-" in the paper: not a claim
            claims.append(overshoot_row(kind, overshoot))
        if resists is None:                    # "-" in the paper: not a claim
            continue
        name = f"{label}: resists a push"
        if not row["balances"]:
            claims.append(na(name, resists, "it does not balance (reliably), so no push can "
                                            "be tested"))
            continue
        j = row["smallest_toppling_impulse_Ns"]
        claims.append(compare_rate(
            name, resists, row["survived_push"], row["push_runs"], what="survived",
            source=SOURCE_TABLE, section=SECTION_TABLE,
            reason=(f"{PUSH_REFERENCE} N s ({PUSH_REFERENCE / PUSH_LENGTH:g} N for "
                    f"{PUSH_LENGTH} s, forward, at the centre of mass); a pushed run that "
                    f"fell before the push counts as a fall (unpushed: balanced "
                    f"{row['balanced']}/{row['runs']})"
                    + ("" if not row["push_sweep"] else
                       f"; smallest impulse that topples most of {MC_SEEDS} runs: "
                       + (format_number(j, "N s") if j is not None else
                          f"none up to {format_number(max(PUSH_FORCES) * PUSH_LENGTH)} N s")))))
    # the comparison the paper's PD row rests on: reducing kp lowers the push resistance
    for kind in ("PD_7_20", "PD_4_40"):
        name = f"{rows[kind]['label']} resists pushes less than P"
        src = "the Arduino adaptive-PD paper section 4.3 (PD observations)"
        if not (rows["P"]["balances"] and rows[kind]["balances"]):
            claims.append(not_applicable(name, True, "not both balance, so their push "
                                         "resistance cannot be compared", source=src,
                                         section=SECTION_TABLE))
            continue
        lo_p, _ = rows["P"]["push_interval"]
        _, hi_d = rows[kind]["push_interval"]
        claims.append(compare_bool(
            name, True, hi_d < lo_p, source=src, section=SECTION_TABLE,
            reason=(f"survived the push: P {rows['P']['survived_push']}/"
                    f"{rows['P']['push_runs']}, {rows[kind]['label']} "
                    f"{rows[kind]['survived_push']}/{rows[kind]['push_runs']} (less: 95 % "
                    "intervals apart)")))
    return claims


def _drive_claims(drive: dict[str, dict]) -> list[Claim]:
    """Fig. 17's two statements, from Monte Carlo runs of the speed steps.

    That the error limit keeps the tilt reference within speed gain x limit is true by
    construction of the clip, so it is checked (results.json) but not claimed.
    """
    src = "the Arduino adaptive-PD paper, 'Robot Movement', Fig. 17"
    limited = [r for r in drive.values() if r["error_limit"]]
    free = [r for r in drive.values() if not r["error_limit"]]
    n_lim = sum(r["runs"] for r in limited)
    n_free = sum(r["runs"] for r in free)
    up_lim = sum(r["upright"] for r in limited)
    up_free = sum(r["upright"] for r in free)
    moved = sum(r["moved"] for r in limited)
    lo_lim, hi_lim = wilson_interval(up_lim, n_lim)
    lo_free, hi_free = wilson_interval(up_free, n_free)
    worst_lim = max(r["max_tilt_deg"] for r in limited)
    worst_free = max(r["max_tilt_deg"] for r in free)
    if up_lim == 0 and up_free == 0:
        protects = None          # it falls either way: the limit's effect cannot be seen
    elif up_lim == n_lim and up_free == n_free:
        protects = worst_lim < worst_free
    else:
        protects = lo_lim > hi_free
    speeds = ", ".join(f"{r['v_ref']:g} -> "
                       + ("fell" if r["speed_reached_mps"] is None
                          else f"{r['speed_reached_mps']:.2f}") for r in limited)
    return [
        compare_bool("the error limit protects the balance from a large speed error",
                     pub.DRIVING["error_limit_protects_balance"], protects,
                     reason=("the robot falls with and without the limit, so what the limit "
                             "protects cannot be seen (driving itself fails: next claim); "
                             if protects is None else "")
                     + f"upright with / without the limit: {up_lim}/{n_lim} / "
                            f"{up_free}/{n_free} runs (95 % intervals "
                            f"{fmt(100 * lo_lim, '%', sig=2)}-{fmt(100 * hi_lim, '%', sig=2)} / "
                            f"{fmt(100 * lo_free, '%', sig=2)}-{fmt(100 * hi_free, '%', sig=2)}); "
                            f"largest tilt {worst_lim:.1f} / {worst_free:.1f} deg",
                     source=src, section=SECTION_DRIVE),
        compare_rate("the speed loop drives the robot forward at the reference speed",
                     pub.DRIVING["robot_moves_forward"], moved, n_lim, what="moved",
                     reason=f"reference -> mean speed over the second half (m/s): {speeds}; "
                            "criterion: upright and above half the reference",
                     source=src, section=SECTION_DRIVE),
    ]


# ------------------------------------------------------------------------------ notes
def _assumptions(duration: float) -> dict[str, Any]:
    p = load_params(ROBOT)
    return {"loop_hz": 1.0 / DT, "kd_reading": READING, "indexing": "immediate",
            "complementary_a": A_CHOSEN, "battery_V": BATTERY,
            "battery_resistance_ohm": BATTERY_RESISTANCE, "deadzone_V": DEADZONE,
            "pwm_bits": 8, "encoder_counts": ENCODER_COUNTS, "accel_noise": ACCEL_NOISE,
            "accel_height_m": ACCEL_HEIGHT, "gyro_noise": GYRO_NOISE, "gyro_bias": GYRO_BIAS,
            "initial_tilt_deg": PHI0 * DEG, "duration_s": duration,
            "push_length_s": PUSH_LENGTH, "push_reference_Ns": PUSH_REFERENCE,
            "error_limit_mps": ERROR_LIMIT, "tilt_limit_rad": TILT_LIMIT,
            "robot": {"body_mass": p.body_mass, "com_height": p.com_height,
                      "wheel_radius": p.wheel_radius, "motor_resistance": p.motor.resistance},
            "robot_notes": list(p.notes)}


def _notes(rows: dict, sens: dict, four: dict, design: dict, duration: float,
           push_start: float) -> list[str]:
    p = load_params(ROBOT)
    m = p.motor
    ke_wheel = m.back_emf_constant * m.gear_ratio
    top = BATTERY / ke_wheel * p.wheel_radius
    per_speed = ke_wheel / p.wheel_radius            # V per m/s of back-EMF
    counts_per_speed = per_speed / (BATTERY / 255.0)
    nominal = {k: v["outcome"] for k, v in sens["nominal"].items()}
    label = {k: lab for lab, k in pub.TABLE1_CONTROLLERS}
    varying = [f"{name} ({', '.join(f'{label[k]} {v}' for k, v in changed.items())})"
               for name, by in sens.items()
               if (changed := {k: v["outcome"] for k, v in by.items()
                               if v["outcome"] != nominal[k]})]
    return [
        "Robot: the arduino_pd preset. The paper gives only the motors (PITTMAN 24 V, 6118 rpm "
        "rated, 46:1), the batteries and the encoders; mass "
        f"{p.body_mass + 2 * p.wheel_mass:.1f} kg, centre of mass {p.com_height} m, wheel "
        f"radius {p.wheel_radius} m and motor resistance {m.resistance} ohm are ASSUMED from "
        "the parts the paper lists (see the preset's notes), not fitted to its results.",
        f"Why nothing balances on tilt alone: at the wheel the motor's back-EMF constant is "
        f"{ke_wheel:.3f} V s/rad and its electrical damping {ke_wheel ** 2 / m.resistance:.2f} "
        "N m s/rad, so the wheel reaches the commanded speed in ~20 ms while the body falls "
        "in ~0.2 s: a voltage command sets a speed. A tilt PD that sets a speed leaves a real "
        "unstable pole (the pendulum needs an acceleration, not a speed, proportional to its "
        f"tilt). Top speed at 12 V is only {top:.2f} m/s.",
        "What balances it is the outer speed loop (Fig. 17) at zero reference: it feeds back "
        "kp x speed gain x 180/pi counts per m/s, and balance needs that to cancel the "
        f"back-EMF ({per_speed:.1f} V = {counts_per_speed:.0f} counts per m/s) and a bit "
        "more, which turns the motor back into a torque source. The band of speed gains "
        "that works is narrow (about 1.0-1.25 times the cancelling gain); the study picks "
        "each controller's speed gain where its linearised sampled loop has the most margin "
        "(design in results.json).",
        "kd reading: eq. 5 divides by dt, but read so (dt in seconds) kd = 20 counts per deg/s "
        "saturates the 8-bit output at 12.8 deg/s and turns the 0.06 deg sample-to-sample "
        "jitter of the filtered tilt into ~100 counts of noise; the derivative time kd/kp "
        "would be 2.9 s and 10 s, against a pendulum time constant of ~0.2 s. Read per loop "
        "(firmware computing e(k) - e(k-1), kd x dt in eq. 5's units) at 100 Hz, kd/kp is "
        "29 ms and 100 ms: the size a hand-tuned balancing PD has. We use the per-loop reading; "
        "'per ms' (a millis() difference, kd x 1 ms) and the literal reading are in the "
        "sensitivity run.",
        "Loop rate: ASSUMED 100 Hz (the paper gives none; an Arduino UNO reading two analog "
        "sensors and two encoders runs balancing loops at 100-200 Hz); a 200 Hz run is in the "
        "sensitivity run (with kd read per loop it halves the derivative gain in SI units).",
        "Firmware form: u(k) = kp e(k) + ki e_i + kd (e(k) - e(k-1)) (the immediate indexing, "
        "as Arduino code computes it); the tilt comes from the complementary filter (a = 0.80) "
        "and the speed from encoder differences plus R x gyro (no extra filter).",
        "Chosen (not published) gains, twipkit.control.pid.adaptive_pd_gains: P kp = 7; PI kp = 7, "
        "ki = 5; PID kp = 7, ki = 2, kd = 20; adaptive untuned = the two published PD sets "
        "(4/40 near upright, 7/20 beyond 3 deg of tilt error); adaptive tuned as documented "
        "there.",
        f"Balances: no fall (|tilt| < 80 deg) for {duration:g} s from a 3 deg tilt, decided "
        f"from {MC_SEEDS} runs with independent sensor noise: balances if the 95 % Wilson "
        "interval of the rate lies above one half, falls if below, 'sometimes' (differs) if "
        "it straddles it. Overshoot: mean over the runs that balance of the swing past "
        "upright within "
        f"{OVERSHOOT_WINDOW:g} s after the first zero crossing, as % of the 3 deg, before the "
        f"push. Resists a push: survives {PUSH_REFERENCE} N s ({PUSH_REFERENCE / PUSH_LENGTH:g}"
        f" N for {PUSH_LENGTH} s, forward, at the centre of mass, at t = {push_start:g} s), "
        f"from another {MC_SEEDS} runs (a run that falls before the push counts as a fall). "
        f"Toppling sweep: {MC_SEEDS} runs per impulse of 0.2-3 N s on the hardware as "
        "assumed and on the current drive with the derivative on the measured rate; the "
        "smallest toppling impulse is the smallest that topples most runs (the survival "
        "rate's 95 % interval below one half). '-' entries of the paper (PI's overshoot and "
        "push) are not claims.",
        "Hardware variants (results.json hardware), each with the same gains and the same "
        "Monte Carlo: the PWM voltage drive as assumed; the derivative taken on the measured "
        "tilt rate (the gyro through the filter, derivative='rate') instead of eq. 5's "
        "difference of the error (which also differentiates the speed loop's tilt reference); "
        "a current-controlled H-bridge (torque source: 255 counts = the stall torque "
        f"{stall_torque():.2f} N m per wheel at 12 V, ASSUMED; model: torque input, the rotor "
        "and gear-head inertia reflected to the wheels), with either derivative. The speed "
        "gain is re-chosen per variant by the same margin rule.",
        "Complementary filter: the same recorded accelerometer and gyro data (the P-controlled "
        "robot, fed the true state, pushed back and forth by "
        f"{RECORD_PUSH:g} N for {PUSH_LENGTH} s every 2 s, the accelerometer 0.10 m above the axle "
        "feeling the body's own acceleration) filtered offline with each a. Delay = "
        "cross-correlation lag of the estimate behind the raw accelerometer tilt (what the "
        "paper's Figs. 8-11 show) and behind the true tilt; distortion = RMS error "
        f"and its part above {FILTER_BAND:g} Hz.",
        "Driving: with P loops the cascade settles where kp x speed gain x (v - v_ref) "
        "supplies the back-EMF voltage of v, i.e. faster than the reference (about v_ref / "
        "(1 - 1/1.18) with the chosen gain), so the speed error soon exceeds the error limit; "
        "once it saturates, the speed loop -- the only thing that balances this robot -- is "
        "open, and the robot falls. The limit bounds the tilt reference as the paper says, "
        "but cannot protect this robot's balance.",
        "ASSUMED H-bridge decay mode: 'brake' (drive-brake, the motor shorted between PWM "
        "pulses, so its back-EMF brakes at any duty). The paper's own bridge is not described; "
        "a 'coast' (sign-magnitude, fast decay) drive conducts only during the on-time and "
        "brakes far less at small duties -- results.json sensitivity_balances has both the "
        "speed-loop and the tilt-loop-only controllers with it.",
        "Sensitivity of 'balances?' to the robot's assumed values, kd readings, a 200 Hz loop "
        f"and a coast-decay bridge (table above; results.json sensitivity_balances): {MC_SEEDS} "
        "noise seeds per variant and controller, decided as the balance column is. The "
        "outcome differs from the nominal one for "
        + ("; ".join(varying) if varying else "none of the variants") + ".",
    ]


# ------------------------------------------------------------------------------ figures
def _hardware_figure(path: Path, data: dict) -> None:
    """The answer at a glance: balance rate per hardware (rows) and controller (columns),
    each cell "k/n" with a mark where it agrees with the paper's Table 1 or not."""
    import textwrap

    from twipkit.report.study_plots import rate_grid_figure

    hw = data["hardware"]
    kinds = [k for _, k in pub.TABLE1_CONTROLLERS]
    labels = [lab for lab, _ in pub.TABLE1_CONTROLLERS]
    marks = {"reproduced": "\u2713", "not reproduced": "\u2717", "differs": "\u2248"}
    rate_grid_figure(
        path, counts=[[hw[h]["balanced"][k] for k in kinds] for h in hw],
        marks=[[marks.get(hw[h]["verdicts"].get(f"{lab}: balances", ""), "\u2205")
                for lab in labels] for h in hw],
        columns=[textwrap.fill(lab, 16) + "\npaper: "
                 + ("balances" if pub.TABLE1[k][0] else "falls")
                 for lab, k in zip(labels, kinds)],
        rows=[f"{h}\n({hw[h]['as_published']} of {hw[h]['entries']} Table 1 entries as "
              "published)" for h in hw],
        title=f"Runs that balance from 3 deg, of {MC_SEEDS} noise seeds (\u2713 agrees with "
              "the paper, \u2717 contradicts it, \u2248 sometimes)",
        label="fraction balanced")


def plot(outcome: StudyOutcome, folder: Path) -> list[tuple[str, str]]:
    """Figures: the hardware answer, Table 1 responses, filter estimates and metrics,
    pushes, driving."""
    import textwrap

    from twipkit.report.study_plots import panels_figure

    data = outcome.data
    figures = []
    _hardware_figure(folder / "hardware.png", data)
    figures.append(("hardware.png", "Which hardware makes Table 1's balance column come true: "
                    "Monte Carlo balance counts per controller on four drives (PWM voltage or "
                    "current-controlled; derivative of the error or of the measured tilt)"))
    rows = data["table1"]
    kinds = list(rows)
    ex = data["table1_examples"][NOMINAL]
    panels = []
    for k in kinds:
        r = rows[k]
        paper = "balances" if pub.TABLE1[k][0] else "falls"
        panels.append({
            "title": f"{r['label']}: balanced {r['balanced']}/{r['runs']} (paper: {paper})",
            "ylabel": "tilt (deg)", "ylim": (-85, 85), "hline": 0,
            "lines": [(e["t"], e["phi_deg"],
                       f"seed {n}" + ("" if e["status"] == "ok" else
                                      f" (falls at {e['end_time']:.1f} s)"),
                       {"linewidth": 0.9})
                      for n, e in enumerate(ex[k][:4])]})
    panels_figure(folder / "table1_initial_tilt.png",
                  title="From a 3 deg tilt, PWM voltage drive as assumed (cf. the paper's "
                        "Figs. 12-16): four of the Monte Carlo runs per controller",
                  note="a line that leaves the plot at +/-80 deg is a fall; the counts are of "
                       f"all {MC_SEEDS} runs", panels=panels, columns=2)
    figures.append(("table1_initial_tilt.png",
                    "Tilt of each controller from a 3 deg initial tilt (four of its Monte "
                    "Carlo runs), with the counts and the paper's Table 1 entry in each title"))
    fd = data["filter"]
    s = fd["series"]
    window = [i for i, tt in enumerate(s["t"]) if 3.0 <= tt <= 9.0]

    def cut(values: Sequence[float]) -> list[float]:
        return [values[i] for i in window]

    tt = cut(s["t"])
    panels = [{"title": f"a = {a} ({pub.COMPLEMENTARY['figures'][a]})",
               "ylabel": "tilt (deg)", "lines": [
                   (tt, cut(s["accel_deg"]), "accelerometer only",
                    {"color": "0.65", "linewidth": 0.8}),
                   (tt, cut(s["phi_deg"]), "true", {"color": "black", "linewidth": 1.6}),
                   (tt, cut(s[f"a={a}"]), f"estimate, a = {a}",
                    {"color": "C1", "linestyle": "--", "linewidth": 1.2})]}
              for a in pub.COMPLEMENTARY["coefficients"]]
    panels_figure(folder / "complementary_filter.png",
                  title="Complementary filter on the pushed robot's sensors (cf. Figs. 8-11)",
                  panels=panels)
    figures.append(("complementary_filter.png",
                    "Tilt estimate (dashed) for a = 0.90, 0.85, 0.80, 0.75 against the true "
                    "tilt (black) and the accelerometer's own tilt (grey), cf. the paper's "
                    "Figs. 8-11"))
    sw = fd["sweep"]
    chosen = pub.COMPLEMENTARY["chosen"]
    panels_figure(folder / "filter_tradeoff.png", title="Delay and distortion against a",
                  panels=[
                      {"ylabel": "error (deg rms)", "xlabel": "a", "lines": [
                          (sw["a"], sw["rms_error_deg"], "total"),
                          (sw["a"], sw["hf_error_deg"], f"above {FILTER_BAND:g} Hz")],
                       "paper_vlines": [(chosen, f"a = {chosen} chosen")]},
                      {"ylabel": "lag (ms)", "xlabel": "a", "hline": 0, "lines": [
                          (sw["a"], sw["lag_ms"], "vs true tilt"),
                          (sw["a"], sw["lag_vs_accel_ms"], "vs accelerometer tilt")],
                       "paper_vlines": [(chosen, f"a = {chosen} chosen")]}])
    figures.append(("filter_tradeoff.png",
                    "RMS error, its high-frequency part and the lag for a from 0.50 to 0.99, "
                    "with the paper's choice a = 0.80"))
    sweep_panels = []
    for hw, by_kind in data["push_sweep"].items():
        lines = []
        for k, sw in by_kind.items():
            x = [float(j) for j in sw]
            lines.append((x, [r["survived"] / r["runs"] for r in sw.values()],
                          rows[k]["label"],
                          {"marker": "o", "markersize": 3,
                           "band": ([r["interval"][0] for r in sw.values()],
                                    [r["interval"][1] for r in sw.values()])}))
        sweep_panels.append({
            "title": textwrap.fill(hw, 60), "ylabel": f"survived (of {MC_SEEDS} runs)",
            "xlabel": f"push impulse (N s, {PUSH_LENGTH:g} s at the centre of mass)",
            "ylim": (-0.03, 1.03), "hline": 0.5,
            "vlines": [(PUSH_REFERENCE, f"{PUSH_REFERENCE:g} N s: the verdicts' push "
                                        "(ASSUMED)")],
            # where the curves are not: they start high on the current drive, low on the
            # voltage drive
            "legend_loc": "upper right" if hw == NOMINAL else "lower left",
            "lines": lines or [([0.0], [np.nan], "no controller balances")]})
    panels_figure(folder / "table1_push.png",
                  title="Which push topples it: survival rate per impulse, 95 % intervals "
                        "shaded", panels=sweep_panels, columns=len(sweep_panels),
                  note="controllers with the same counts draw one line over another")
    figures.append(("table1_push.png",
                    f"Share of {MC_SEEDS} noise seeds that survive a forward push of 0.2-3 N s, "
                    "for the controllers that balance, on the hardware as assumed and on the "
                    "current drive with the derivative on the measured rate; the shaded band "
                    "is the 95 % Wilson interval"))
    runs = data["driving"]["runs"]
    panels_figure(folder / "driving.png",
                  title=f"Speed reference steps at {DRIVE_START:g} s, "
                        f"{data['driving']['controller']} controller (seed 0 of {MC_SEEDS})",
                  panels=[
                      {"ylabel": "speed v (m/s)", "lines": [
                          (r["series"]["t"], r["series"]["v"],
                           f"{k} (upright {r['upright']}/{r['runs']})")
                          for k, r in runs.items()]},
                      {"ylabel": "tilt reference (deg)", "lines": [
                          (r["series"]["t"], r["series"]["tilt_ref_deg"], k)
                          for k, r in runs.items()]}])
    figures.append(("driving.png", "Driving forward with the speed loop, with and without its "
                    "error limit (Fig. 17); the legend counts the runs that stayed upright"))
    return figures
