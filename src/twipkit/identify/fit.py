"""Output-error fit of a robot's physical parameters to a log, by multiple shooting.

The problem
-----------
A balancing robot is open-loop unstable (pole ``p``, a few 1/s): replaying a log's commands
through a model from one initial state diverges within ``1/p`` s whatever the parameters,
because every small error grows as ``exp(p t)``. A plain output-error fit over the whole log
therefore has a cost that is flat (everything diverges) almost everywhere.

The method
----------
**Multiple shooting** (Bock 1983; for unstable systems see Ribeiro and Aguirre 2017, Chaos
27, "Shooting methods for parameter estimation of output error models"): the fitted part of
the log is cut into short segments of ``segment`` s (default ``2 / p``, over which an error
grows by ``e^2``). Each segment is simulated from its own initial state, a nuisance
parameter fitted with the physical ones; continuity between segments is not imposed (each
segment's start is free), so no error carries from one segment to the next. The recorded
commands drive every segment: the controller that produced them need not be known, and a
closed-loop log is as good as an open-loop one (the commands are known inputs; the
feedback is in the data, not in the model).

Every segment, and every perturbed copy of it, is one robot in ONE batch run of the engine
(:func:`twipkit.sim.engine.simulate` with a
:class:`~twipkit.control.playback.CommandPlayback` controller, per-robot parameter rows and
initial states, and the log's sensor models from :mod:`twipkit.sim.sensors`): the residuals
and their forward-difference sensitivities to every parameter come from one call. The
solver is :func:`scipy.optimize.least_squares` (trust-region reflective) on

    r = (model reading - logged reading) / sigma_channel

for every reading, sample and segment, with ``sigma`` each channel's noise level: the
residual scatter after a first fit (initially the larger of the sample-to-sample scatter
and the quantisation step / sqrt(12)). Positive physical parameters are fitted as
``log(value)`` (scale-free, stay positive); those that start at 0 (friction, rotor inertia)
linearly with a lower bound of 0. Sensor biases add to the model's readings.

Uncertainty
-----------
At the solution, the white-noise covariance of all parameters is ``s^2 (J^T J)^-1``
(``s^2`` the residual variance per degree of freedom). Encoder quantisation is not white:
while a wheel stays within one count its reading's error stays the same for many samples
(and sensor filters and model error colour the rest), so the fit also forms the
cluster-robust sandwich over the segments (:func:`_cluster_covariance`: errors correlated
in any way within a segment, independent between segments) and reports, per parameter, the
larger of the two standard errors. The block of the physical parameters is their covariance
with the nuisance initial states marginalised. A segment's first accelerometer reading is
left out: it is the acceleration under the input held before the segment, which the
segment's model does not have (kept, it biased every fitted parameter by several standard
errors). A parameter is **poorly
determined** if its relative standard error exceeds :data:`POOR_RELATIVE` (or, for one that
can be zero, its standard error exceeds its value), or if it is correlated beyond
:data:`POOR_CORRELATION` with another; the smallest singular direction of the scaled
information names the combination the experiment cannot separate.

The held-out part of the log (the last ``holdout`` fraction) is not used in the fit: its
segments get their own initial states fitted with the physical parameters fixed, and the
prediction error there is reported beside the start robot's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.names import N_STATES
from twipkit.params import PARAM_NAMES, RobotParams

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

__all__ = ["FREE_PARAMETERS", "POOR_CORRELATION", "POOR_RELATIVE", "FitResult", "fit_log",
           "parse_free", "segment_model"]

FREE_PARAMETERS: dict[str, tuple[str, str, str]] = {
    "mass": ("plant", "body_mass", "kg"),
    "com_height": ("plant", "com_height", "m"),
    "inertia_pitch": ("plant", "inertia_pitch", "kg m^2"),
    "inertia_yaw": ("plant", "inertia_yaw", "kg m^2"),
    "inertia_roll": ("plant", "inertia_roll", "kg m^2"),
    "wheel_mass": ("plant", "wheel_mass", "kg"),
    "wheel_inertia": ("plant", "wheel_inertia_spin", "kg m^2"),
    "wheel_inertia_diameter": ("plant", "wheel_inertia_diameter", "kg m^2"),
    "rotor_inertia": ("plant", "rotor_inertia", "kg m^2"),
    "torque_constant": ("plant", "torque_constant", "N m/A"),
    "back_emf_constant": ("plant", "back_emf_constant", "V s/rad"),
    "resistance": ("plant", "resistance", "ohm"),
    "friction_body_wheel": ("plant", "friction_body_wheel", "N m s/rad"),
    "friction_wheel_ground": ("plant", "friction_wheel_ground", "N m s/rad"),
    "gyro_pitch_bias": ("bias", "gyro_pitch", "rad/s"),
    "gyro_yaw_bias": ("bias", "gyro_yaw", "rad/s"),
    "accel_forward_bias": ("bias", "accel_forward", "m/s^2"),
    "accel_up_bias": ("bias", "accel_up", "m/s^2"),
    "tilt_bias": ("bias", "tilt", "rad"),
}
"""Parameters ``--free`` may name: kind (plant parameter or sensor bias), the parameter
vector entry or measurement key, unit. The segments' initial states are always fitted."""

_MOTOR = ("rotor_inertia", "torque_constant", "back_emf_constant", "resistance")
POOR_RELATIVE = 0.05
"""Relative standard error above which a parameter is reported as poorly determined."""
POOR_CORRELATION = 0.95
"""|correlation| above which two parameters are reported as not separated."""
# scale of a parameter fitted linearly from 0 (friction, rotor inertia), its SI unit
_ZERO_SCALE = {"friction_body_wheel": 1e-3, "friction_wheel_ground": 1e-3,
               "rotor_inertia": 1e-6}
_BIAS_SCALE = {"gyro_pitch": 1e-2, "gyro_yaw": 1e-2, "accel_forward": 0.1, "accel_up": 0.1,
               "tilt": 1e-2}
# typical size of each initial-state component: scales the nuisance parameters
_STATE_SCALE = np.array([0.01, 0.1, 0.01, 0.1, 0.01, 0.1])
_FD_STEP = 1e-6     # forward-difference step in scaled units (RK4 is smooth: error ~1e-6)

# which experiment separates what, by parameter (for the report)
_REMEDY = {
    "mass": "weigh the body (kitchen scale) and fix mass, or log motor current",
    "com_height": "balance the body on a knife edge to find the centre of mass",
    "inertia_pitch": "hang the body from the axle and time its swing (bifilar or pendulum "
                     "test)",
    "inertia_yaw": "excite turning: opposite chirps on the two wheels",
    "inertia_roll": "roll barely enters a TWIP's motion: measure it by a pendulum test",
    "wheel_mass": "weigh a wheel",
    "wheel_inertia": "spin a wheel off the ground with a known torque (or compute m r^2/2)",
    "wheel_inertia_diameter": "compute it from the wheel's shape (m r^2/4 for a disc)",
    "rotor_inertia": "a free-wheel spin-up with the robot held, wheels off the ground",
    "torque_constant": "measure the resistance with an ohmmeter (then k_t / R fixes k_t), or "
                       "log motor current",
    "back_emf_constant": "a free-wheel spin-up at a known voltage (the no-load speed is "
                         "V / (G k_e))",
    "resistance": "measure it with an ohmmeter at the motor terminals",
    "friction_body_wheel": "a free-wheel spin-down with the motor terminals open",
    "friction_wheel_ground": "roll the robot on the ground with the motors disconnected",
}


def parse_free(text: str | list[str] | tuple[str, ...], *, robot: RobotParams,
               log: Any = None) -> tuple[str, ...]:
    """The ``--free`` list, checked: known names, no repeats, a motor parameter only for a
    robot with motors, a bias only for a reading the log has.

    Raises
    ------
    ConfigError
        An unknown or inapplicable name (the message lists what is allowed).
    """
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)
             if n.strip()]
    if not names:
        raise ConfigError(f"--free: name at least one parameter; expected some of "
                          f"{', '.join(FREE_PARAMETERS)}")
    seen: set[str] = set()
    for name in names:
        if name not in FREE_PARAMETERS:
            raise ConfigError(f"--free: unknown parameter {name!r}; expected some of "
                              f"{', '.join(FREE_PARAMETERS)}")
        if name in seen:
            raise ConfigError(f"--free: {name!r} is named twice")
        seen.add(name)
        if name in _MOTOR and robot.motor is None:
            raise ConfigError(f"--free: {name!r} needs a robot with a [motor] table; robot "
                              f"{robot.name!r} has torque inputs")
        kind, target, _ = FREE_PARAMETERS[name]
        if kind == "bias" and log is not None and target not in log.readings:
            raise ConfigError(f"--free: {name!r} is the bias of {target!r}, which the log "
                              f"does not have (its readings: {', '.join(log.readings)})")
    return tuple(names)


def _value(robot: RobotParams, name: str) -> float:
    kind, target, _ = FREE_PARAMETERS[name]
    if kind == "bias":
        return 0.0
    return float(robot.vector()[PARAM_NAMES.index(target)])


def _with_values(robot: RobotParams, values: dict[str, float], source: str) -> RobotParams:
    fields: dict[str, Any] = {}
    motor: dict[str, float] = {}
    for name, value in values.items():
        kind, target, _ = FREE_PARAMETERS[name]
        if kind != "plant":
            continue
        if name in _MOTOR:
            motor[target] = value
        else:
            fields[target] = value
    if motor:
        fields["motor"] = dataclasses.replace(robot.motor, **motor)  # type: ignore[arg-type]
    return dataclasses.replace(robot, source=source, **fields)


@dataclass(frozen=True)
class _Problem:
    """Everything fixed during a fit: the segments, the robot, the channels."""

    model: Plant
    dt: float
    starts: np.ndarray          # (S,) first row of each segment
    length: int                 # ticks per segment (rows)
    commands: np.ndarray        # (S, L, 2) plant inputs
    keys: tuple[str, ...]       # readings fitted
    measured: np.ndarray        # (S, L, K)
    mask: np.ndarray            # (S, L, K) bool: used (not saturated)
    sigma: np.ndarray           # (K,)
    free: tuple[str, ...]
    suite_factory: Any
    base_params: np.ndarray     # (19,)


def segment_model(problem: _Problem, params: np.ndarray, x0: np.ndarray,
                  biases: np.ndarray) -> np.ndarray:
    """Model readings of every segment: ONE engine batch run.

    Parameters
    ----------
    params : numpy.ndarray (M, 19)
        Plant parameter rows, one per robot; robot ``m`` plays segment ``m % S``.
    x0 : numpy.ndarray (M, 6)
        Initial states.
    biases : numpy.ndarray (M, K)
        Added to the model readings.

    Returns
    -------
    numpy.ndarray (M, L, K)
        Readings; NaN after a robot diverged.
    """
    from twipkit.control.playback import CommandPlayback
    from twipkit.sim.engine import simulate

    S = problem.starts.shape[0]
    M = params.shape[0]
    table = np.tile(problem.commands, (M // S, 1, 1))
    ctrl = CommandPlayback(table, dt=problem.dt)
    # RK4 substeps of at most 2 ms: integration error ~(h p)^4 ~ 1e-8 of the signal for
    # p ~ 10 1/s, far below any sensor's noise (the engine's default is 1 ms)
    res = simulate(problem.model, ctrl, duration=(problem.length - 1) * problem.dt, x0=x0,
                   params=params, sensors=problem.suite_factory(), fall_limit=math.pi,
                   substeps=max(1, math.ceil(problem.dt / 2e-3 - 1e-9)))
    out = np.stack([res.measurements[k] for k in problem.keys], axis=-1)[:, :problem.length]
    for i in range(M):
        if res.status[i] != "ok":
            out[i, res.end_index[i]:] = np.nan
    return out + biases[:, None, :]


class _Parameterisation:
    """Scaled unknowns z <-> physical values, parameter rows and biases."""

    def __init__(self, problem: _Problem, start: dict[str, float]) -> None:
        self.p = problem
        self.start = start
        self.log_scaled = {n: start[n] > 0 and FREE_PARAMETERS[n][0] == "plant"
                           for n in problem.free}

    @property
    def n_global(self) -> int:
        return len(self.p.free)

    def values(self, zg: np.ndarray) -> dict[str, float]:
        out = {}
        for z, name in zip(zg, self.p.free):
            kind, target, _ = FREE_PARAMETERS[name]
            if self.log_scaled[name]:
                out[name] = self.start[name] * math.exp(z)
            elif kind == "plant":
                out[name] = self.start[name] + _ZERO_SCALE.get(name, 1.0) * z
            else:
                out[name] = _BIAS_SCALE[target] * z
        return out

    def zero_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.full(self.n_global, -np.inf)
        for i, name in enumerate(self.p.free):
            if FREE_PARAMETERS[name][0] == "plant" and not self.log_scaled[name]:
                lo[i] = 0.0
        return lo, np.full(self.n_global, np.inf)

    def rows(self, zg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(19,) parameter vector and (K,) biases for the scaled globals."""
        vec = self.p.base_params.copy()
        bias = np.zeros(len(self.p.keys))
        for name, value in self.values(zg).items():
            kind, target, _ = FREE_PARAMETERS[name]
            if kind == "plant":
                vec[PARAM_NAMES.index(target)] = value
            else:
                bias[self.p.keys.index(target)] = value
        return vec, bias


def _residuals(problem: _Problem, pz: _Parameterisation, zg: np.ndarray, zs: np.ndarray,
               *, jacobian: bool, free_globals: bool = True
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """Residual vector and (optionally) its Jacobian wrt (globals, segment states)."""
    S, L, K = problem.measured.shape
    x0 = zs.reshape(S, N_STATES) * _STATE_SCALE
    vec, bias = pz.rows(zg)
    n_g = pz.n_global if free_globals else 0
    cols = [("base", -1)]
    if jacobian:
        cols += [("global", i) for i in range(n_g)] + [("state", c) for c in range(N_STATES)]
    P = np.empty((S * len(cols), len(PARAM_NAMES)))
    X = np.empty((S * len(cols), N_STATES))
    B = np.empty((S * len(cols), K))
    for j, (kind, i) in enumerate(cols):
        sl = slice(j * S, (j + 1) * S)
        P[sl], X[sl], B[sl] = vec, x0, bias
        if kind == "global":
            zz = zg.copy()
            zz[i] += _FD_STEP
            v2, b2 = pz.rows(zz)
            P[sl], B[sl] = v2, b2
        elif kind == "state":
            X[sl, i] = x0[:, i] + _FD_STEP * _STATE_SCALE[i]
    y = segment_model(problem, P, X, B)
    w = problem.mask / problem.sigma

    def resid(block: np.ndarray) -> np.ndarray:
        r = np.where(problem.mask, (block - problem.measured), 0.0) * w
        return np.nan_to_num(r, nan=1e6).ravel()

    r0 = resid(y[:S])
    if not jacobian:
        return r0, None
    # sparse: segment s's initial state moves only segment s's residuals
    from scipy.sparse import csr_matrix

    m = r0.size
    rows_i, cols_i, vals = [], [], []
    seg_rows = np.arange(m)
    seg_of_row = seg_rows // (L * K)
    for j, (kind, i) in enumerate(cols[1:], start=1):
        dr = (resid(y[j * S:(j + 1) * S]) - r0) / _FD_STEP
        rows_i.append(seg_rows)
        vals.append(dr)
        if kind == "global":
            cols_i.append(np.full(m, i))
        else:
            cols_i.append(n_g + seg_of_row * N_STATES + i)
    J = csr_matrix((np.concatenate(vals), (np.concatenate(rows_i), np.concatenate(cols_i))),
                   shape=(m, n_g + S * N_STATES))
    return r0, J


@dataclass(frozen=True)
class FitResult:
    """What :func:`fit_log` found.

    Attributes
    ----------
    robot : RobotParams
        The start robot with the fitted values (ready for ``twip design``).
    free : tuple of str
        The fitted parameters (``--free`` names).
    start, values, std : dict of str to float
        Start value, fitted value and standard error by name, SI units.
    correlation : numpy.ndarray (F, F)
        Correlations of the fitted parameters (nuisance initial states marginalised).
    poorly_determined : dict of str to str
        Name -> why (relative error, the parameter it cannot be told from) and what
        experiment would separate it.
    weakest_direction : dict of str to float
        The unit combination of scaled parameters the data determine least, by name.
    sigma : dict of str to float
        Noise level per reading, SI units (residual scatter).
    rms_fit, rms_holdout, rms_holdout_start : dict of str to float
        RMS residual per reading on the fitted part; on the held-out part with the fitted
        robot and with the start robot (initial states fitted in both).
    segment : float
        Segment length, s.
    n_segments, n_holdout_segments : int
    cost_history : list of float
    plot : dict
        Arrays for plots (``t``, ``measured``, ``predicted`` by key, ``split`` s).
    """

    robot: RobotParams
    free: tuple[str, ...]
    start: dict[str, float]
    values: dict[str, float]
    std: dict[str, float]
    correlation: np.ndarray
    poorly_determined: dict[str, str]
    weakest_direction: dict[str, float]
    sigma: dict[str, float]
    rms_fit: dict[str, float]
    rms_holdout: dict[str, float]
    rms_holdout_start: dict[str, float]
    segment: float
    n_segments: int
    n_holdout_segments: int
    solver: dict[str, Any] = field(default_factory=dict)
    plot: dict[str, Any] = field(default_factory=dict, repr=False)

    def report(self) -> dict[str, Any]:
        """JSON-ready identifiability report."""
        units = {n: FREE_PARAMETERS[n][2] for n in self.free}
        return {
            "method": "output-error least squares, multiple shooting (segments of "
                      f"{self.segment:g} s, each with its own fitted initial state)",
            "parameters": {n: {"start": self.start[n], "value": self.values[n],
                               "std": self.std[n],
                               "relative_std": (self.std[n] / abs(self.values[n])
                                                if self.values[n] else None),
                               "unit": units[n]} for n in self.free},
            "correlation": {"names": list(self.free), "matrix": self.correlation.tolist()},
            "poorly_determined": self.poorly_determined,
            "weakest_direction": self.weakest_direction,
            "noise": self.sigma,
            "rms_fit": self.rms_fit, "rms_holdout": self.rms_holdout,
            "rms_holdout_start_robot": self.rms_holdout_start,
            "segments": {"fit": self.n_segments, "holdout": self.n_holdout_segments},
            "solver": self.solver,
        }


def _initial_guess(log: Any, rows: np.ndarray, robot: RobotParams, biases: dict[str, float]
                   ) -> np.ndarray:
    """Rough initial states of segments starting at ``rows``, from the readings."""
    r = log.readings
    dt = float(np.median(np.diff(log.t)))
    x0 = np.zeros((len(rows), N_STATES))
    phi = np.zeros(len(rows))
    if "tilt" in r:
        phi = r["tilt"][rows] - biases.get("tilt", 0.0)
    elif "accel_forward" in r and "accel_up" in r:
        phi = np.arctan2(-(r["accel_forward"][rows] - biases.get("accel_forward", 0.0)),
                         r["accel_up"][rows] - biases.get("accel_up", 0.0))
    x0[:, 4] = phi
    if "gyro_pitch" in r:
        x0[:, 5] = r["gyro_pitch"][rows] - biases.get("gyro_pitch", 0.0)
    if "gyro_yaw" in r:
        x0[:, 3] = (r["gyro_yaw"][rows] - biases.get("gyro_yaw", 0.0)) / np.cos(phi)
    if "wheel_left" in r and "wheel_right" in r:
        R, L = robot.wheel_radius, robot.half_track
        wl, wr = r["wheel_left"], r["wheel_right"]
        x0[:, 0] = R * (0.5 * (wl[rows] + wr[rows]) + phi)
        x0[:, 2] = R * (wr[rows] - wl[rows]) / (2 * L)
        nxt = np.minimum(rows + 2, log.n_samples - 1)
        span = np.maximum(nxt - rows, 1) * dt
        x0[:, 1] = R * (0.5 * ((wl[nxt] - wl[rows]) + (wr[nxt] - wr[rows])) / span
                        + x0[:, 5])
    return x0


def fit_log(log: Any, robot: RobotParams, free: tuple[str, ...] | str, *,
            segment: float | None = None, holdout: float = 0.25, max_segments: int = 40,
            max_nfev: int = 60, truth_states: np.ndarray | None = None) -> FitResult:
    """Fit ``free`` parameters of ``robot`` to ``log`` (module docstring for the method).

    Parameters
    ----------
    log : RobotLog
        From :func:`twipkit.identify.log.read_log`; evenly sampled.
    robot : RobotParams
        The start robot: its values start the fit and fix what is not free.
    free : sequence of str or str
        Names from :data:`FREE_PARAMETERS` (comma-separated string accepted).
    segment : float, optional
        Segment length, s; default ``2 / p`` (p the start robot's unstable pole), at least
        5 samples.
    holdout : float
        Fraction of the log, at its end, kept out of the fit (0 to 0.5).
    max_segments : int
        Most segments fitted (evenly spread over the fitted part when the log is longer).
    max_nfev : int
        Most Jacobian evaluations of the solver.
    truth_states : numpy.ndarray (T, 6), optional
        For planning: the true state at every sample of a simulated log. No fit is made;
        the result's standard errors are the Cramer-Rao bound at the start robot (taken
        as the truth) with these initial states.

    Raises
    ------
    ConfigError, LogError
        Unknown parameter, a log too short for two segments, a command unit that does not
        fit the robot, uneven sampling.
    """
    from scipy.optimize import least_squares

    from twipkit.identify.figures import unstable_pole
    from twipkit.model import load_model

    free = parse_free(free, robot=robot, log=log)
    if not 0.0 <= holdout <= 0.5:
        raise ConfigError(f"holdout must be a fraction in [0, 0.5]; got {holdout!r}")
    dt = log.sample_period()
    u = log.plant_input(robot.input_unit)
    model = load_model(robot)
    if segment is None:
        segment = 2.0 / unstable_pole(model)
    L = max(5, round(segment / dt) + 1)
    keys = tuple(log.readings)
    if not keys:
        raise ConfigError(f"{log.path}: the log has no sensor readings to fit")
    T = log.n_samples
    split = round(T * (1.0 - holdout))
    fit_starts = np.arange(0, split - L + 1, L - 1)
    hold_starts = np.arange(split, T - L + 1, L - 1)
    if fit_starts.size < 2:
        raise ConfigError(f"{log.path}: {T} samples give fewer than two segments of {L} "
                          f"samples ({segment:g} s) before the held-out part; record longer")
    if fit_starts.size > max_segments:
        pick = np.linspace(0, fit_starts.size - 1, max_segments).round().astype(int)
        fit_starts = fit_starts[np.unique(pick)]
    full = np.stack([log.readings[k] for k in keys], axis=-1)          # (T, K)
    scales = []
    for j, k in enumerate(keys):
        scatter = float(np.std(np.diff(full[:, j]))) / math.sqrt(2)
        q = log.resolution(k) / math.sqrt(12)
        scales.append(max(scatter, q, 1e-9))
    sigma0 = np.array(scales)

    def saturated(rows: np.ndarray) -> np.ndarray:
        m = np.ones((*rows.shape, len(keys)), dtype=bool)
        for j, k in enumerate(keys):
            table = {"gyro_pitch": "gyro", "gyro_yaw": "gyro", "accel_forward":
                     "accelerometer", "accel_up": "accelerometer", "tilt": "tilt"}.get(k)
            fs = log.sensors.get(table, {}).get("full_scale") if table else None
            if fs is not None:
                m[..., j] = np.abs(full[rows, j]) < 0.999 * fs
            if k.startswith("accel_"):
                # a segment's first accelerometer reading is the acceleration under the
                # input held BEFORE the segment, which the segment's model does not have
                # (it starts with none): a model error at every segment start, left out
                m[:, 0, j] = False
        return m

    def problem_for(starts: np.ndarray, sigma: np.ndarray) -> _Problem:
        idx = starts[:, None] + np.arange(L)[None, :]
        return _Problem(model=model, dt=dt, starts=starts, length=L, commands=u[idx],
                        keys=keys, measured=full[idx], mask=saturated(idx), sigma=sigma,
                        free=free, suite_factory=log.sensor_suite,
                        base_params=model.param_vector())

    start = {n: _value(robot, n) for n in free}
    prob = problem_for(fit_starts, sigma0)
    pz = _Parameterisation(prob, start)
    n_g = pz.n_global
    zs0 = (_initial_guess(log, fit_starts, robot, {}) / _STATE_SCALE).ravel()
    z0 = np.concatenate([np.zeros(n_g), zs0])
    lo_g, hi_g = pz.zero_bounds()
    lo = np.concatenate([lo_g, np.full(zs0.size, -np.inf)])
    hi = np.concatenate([hi_g, np.full(zs0.size, np.inf)])
    history: list[float] = []
    cache: dict[str, Any] = {}

    def residual(z: np.ndarray, problem: _Problem) -> np.ndarray:
        # the solver's trial points need residuals only: the base rows alone (S robots)
        key = z.tobytes()
        if cache.get("rkey") != key:
            r, _ = _residuals(problem, pz, z[:n_g], z[n_g:], jacobian=False)
            cache.update(rkey=key, r=r)
            history.append(float(0.5 * r @ r))
        return cache["r"]

    def jacobian(z: np.ndarray, problem: _Problem) -> np.ndarray:
        # accepted points: the base and every perturbed copy in one batch run
        _, J = _residuals(problem, pz, z[:n_g], z[n_g:], jacobian=True)
        return J

    def rescaled(z: np.ndarray, problem: _Problem, r_scaled: np.ndarray) -> _Problem:
        r_si = r_scaled.reshape(problem.measured.shape) * problem.sigma
        used = problem.mask
        sigma = np.array([max(float(np.sqrt(np.mean(r_si[..., j][used[..., j]] ** 2))),
                              sigma0[j] * 1e-3) for j in range(len(keys))])
        return problem_for(fit_starts, sigma)

    if truth_states is not None:
        # no fit: the information at the truth (a Cramer-Rao bound for planning)
        x_hat = np.concatenate([np.zeros(n_g),
                                (np.asarray(truth_states)[fit_starts] / _STATE_SCALE).ravel()])
        r_truth, _ = _residuals(prob, pz, x_hat[:n_g], x_hat[n_g:], jacobian=False)
        prob = rescaled(x_hat, prob, r_truth)
        solver = {"status": "no fit: the information at the true parameters and states "
                            "(Cramer-Rao bound)"}
    else:
        # two passes: the second with each channel weighted by its residual scatter
        for _ in range(2):
            cache.clear()
            sol = least_squares(lambda z, p=prob: residual(z, p), z0,
                                jac=lambda z, p=prob: jacobian(z, p), bounds=(lo, hi),
                                method="trf", x_scale=1.0, max_nfev=max_nfev, xtol=1e-10,
                                ftol=1e-10, gtol=1e-10, tr_solver="lsmr")
            prob = rescaled(sol.x, prob, sol.fun)
            z0 = sol.x
        x_hat = z0
        solver = {"status": int(sol.status), "message": str(sol.message),
                  "jacobian_evaluations": int(sol.njev or 0), "cost_history": history}
    r, J = _residuals(prob, pz, x_hat[:n_g], x_hat[n_g:], jacobian=True)
    dof = max(r.size - J.shape[1], 1)
    s2 = float(r @ r) / dof
    info = (J.T @ J).toarray()
    cov_white = np.linalg.pinv(info) * s2
    cov = cov_white
    if truth_states is None:
        # the larger of the white-noise and the cluster-robust standard error, parameter by
        # parameter (each alone fell short on some seeds of the round trips in
        # tests/test_identify_fit.py; the larger covers at the stated rate), correlations
        # the white ones
        robust = _cluster_covariance(J, r, info, prob.starts.size)
        var_w = np.maximum(np.diag(cov_white), 1e-300)
        scale = np.sqrt(np.maximum(np.diag(robust), var_w) / var_w)
        cov = cov_white * np.outer(scale, scale)
    cov_g = cov[:n_g, :n_g]
    std_white_z = np.sqrt(np.maximum(np.diag(cov_white[:n_g, :n_g]), 0.0))
    std_z = np.sqrt(np.maximum(np.diag(cov_g), 0.0))
    values = pz.values(x_hat[:n_g])
    std: dict[str, float] = {}
    for i, name in enumerate(free):
        if pz.log_scaled[name]:
            std[name] = values[name] * std_z[i]        # d value = value d z
        elif FREE_PARAMETERS[name][0] == "plant":
            std[name] = _ZERO_SCALE.get(name, 1.0) * std_z[i]
        else:
            std[name] = _BIAS_SCALE[FREE_PARAMETERS[name][1]] * std_z[i]
    std_white = {name: std[name] * (std_white_z[i] / std_z[i] if std_z[i] > 0 else 1.0)
                 for i, name in enumerate(free)}
    d = np.where(std_z > 0, std_z, 1.0)
    corr = cov_g / np.outer(d, d)
    np.fill_diagonal(corr, 1.0)
    # the weakest direction of the globals' information (nuisance states marginalised)
    schur = np.linalg.pinv(cov_white[:n_g, :n_g] / s2) if n_g else np.zeros((0, 0))
    _w_eig, v_eig = np.linalg.eigh(schur) if n_g else (np.zeros(0), np.zeros((0, 0)))
    weakest = {n: float(v) for n, v in zip(free, v_eig[:, 0])} if n_g else {}

    poor: dict[str, str] = {}
    for i, name in enumerate(free):
        reasons = []
        val = values[name]
        kind = FREE_PARAMETERS[name][0]
        if kind == "plant" and (pz.log_scaled[name] and std_z[i] > POOR_RELATIVE):
            reasons.append(f"relative standard error {std_z[i]:.1%}")
        elif kind == "plant" and not pz.log_scaled[name] and std[name] > abs(val):
            reasons.append(f"standard error {std[name]:.3g} exceeds the value {val:.3g}")
        partners = [free[j] for j in range(n_g) if j != i and abs(corr[i, j]) >
                    POOR_CORRELATION]
        if partners:
            reasons.append(f"not separated from {', '.join(partners)} (|correlation| > "
                           f"{POOR_CORRELATION})")
        if reasons:
            remedy = _REMEDY.get(name, "a longer, richer excitation")
            poor[name] = "; ".join(reasons) + f". To separate it: {remedy}"

    rms_fit = {k: float(np.sqrt(np.mean(r.reshape(prob.measured.shape)[..., j][
        prob.mask[..., j]] ** 2)) * prob.sigma[j]) for j, k in enumerate(keys)}

    # held-out part: initial states only, with the fitted and with the start robot
    rms_hold: dict[str, float] = {}
    rms_hold_start: dict[str, float] = {}
    plot_pred = {k: np.full(T, np.nan) for k in keys}
    _fill_prediction(prob, pz, x_hat[:n_g], x_hat[n_g:], plot_pred)
    if hold_starts.size:
        hp = problem_for(hold_starts, prob.sigma)
        for target, zg in ((rms_hold, x_hat[:n_g]), (rms_hold_start, np.zeros(n_g))):
            zs = (_initial_guess(log, hold_starts, robot, {}) / _STATE_SCALE).ravel()
            hpz = _Parameterisation(hp, start)
            hsol = least_squares(
                lambda z, zg=zg, hpz=hpz: _residuals(hp, hpz, zg, z, jacobian=False)[0], zs,
                jac=lambda z, zg=zg, hpz=hpz: _residuals(hp, hpz, zg, z, jacobian=True,
                                                         free_globals=False)[1],
                method="trf", max_nfev=max_nfev, xtol=1e-10, ftol=1e-10, tr_solver="lsmr")
            rr = hsol.fun.reshape(hp.measured.shape) * hp.sigma
            for j, k in enumerate(keys):
                target[k] = float(np.sqrt(np.mean(rr[..., j][hp.mask[..., j]] ** 2)))
            if target is rms_hold:
                _fill_prediction(hp, hpz, zg, hsol.x, plot_pred)
    fitted = _with_values(robot, values, source=f"identified from {log.path.name} by twip "
                          f"identify (start: {robot.name})")
    return FitResult(
        robot=fitted, free=free, start=start, values=values, std=std, correlation=corr,
        poorly_determined=poor, weakest_direction=weakest,
        sigma={k: float(s) for k, s in zip(keys, prob.sigma)}, rms_fit=rms_fit,
        rms_holdout=rms_hold, rms_holdout_start=rms_hold_start, segment=(L - 1) * dt,
        n_segments=int(fit_starts.size), n_holdout_segments=int(hold_starts.size),
        solver={**solver, "residual_variance_per_dof": s2,
                "std_if_white_noise": std_white,
                "covariance": "Cramer-Rao bound (white noise)" if truth_states is not None
                else "the larger of white-noise and cluster-robust over the segments (Liang "
                     "and Zeger 1986), per parameter"},
        plot={"t": log.t - log.t[0], "measured": {k: log.readings[k] for k in keys},
              "predicted": plot_pred, "split": float(log.t[split] - log.t[0])
              if split < T else float(log.t[-1] - log.t[0])})


def _cluster_covariance(J: Any, r: np.ndarray, info: np.ndarray, n_segments: int
                        ) -> np.ndarray:
    """Covariance of all unknowns, robust to errors correlated within a segment.

    ``A^-1 B A^-1 S / (S - 1)`` with ``A = J^T J`` and ``B = sum_s g_s g_s^T``, ``g_s`` the
    score ``J_s^T r_s`` of segment s (Liang and Zeger 1986, Biometrika 73; Cameron and
    Miller 2015, J. Human Resources 50, for the small-sample factor). An encoder's
    quantisation error is the same for every sample while the wheel stays within one count
    (a balancing robot's wheels barely turn), and sensor filters and model error colour the
    rest: counted as independent, such errors make ``s^2 (J^T J)^-1`` optimistic. The
    segments are fitted independently (each its own initial state), so the errors of
    different segments are nearly independent, which is what this estimator assumes.
    """
    from scipy.sparse import csr_matrix

    m = r.size
    rows_per = m // n_segments
    seg = np.arange(m) // rows_per
    C = csr_matrix((np.ones(m), (seg, np.arange(m))), shape=(n_segments, m))
    G = (C @ J.multiply(r[:, None])).toarray()            # (S, P) segment scores
    A_inv = np.linalg.pinv(info)
    B = G.T @ G * n_segments / max(n_segments - 1, 1)
    return A_inv @ B @ A_inv


def _fill_prediction(problem: _Problem, pz: _Parameterisation, zg: np.ndarray,
                     zs: np.ndarray, out: dict[str, np.ndarray]) -> None:
    """Write the model readings of every segment into ``out`` (by key, full-log rows)."""
    S, L, _K = problem.measured.shape
    vec, bias = pz.rows(zg)
    y = segment_model(problem, np.tile(vec, (S, 1)), zs.reshape(S, N_STATES) * _STATE_SCALE,
                      np.tile(bias, (S, 1)))
    for s, start in enumerate(problem.starts):
        for j, k in enumerate(problem.keys):
            # only the readings the fit uses (not a segment's first accelerometer sample,
            # whose model value lacks the previous command; not saturated ones); a sample
            # shared with the previous segment keeps that segment's value then
            rows = out[k][start:start + L]
            out[k][start:start + L] = np.where(problem.mask[s, :, j], y[s, :, j], rows)

