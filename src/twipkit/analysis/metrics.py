"""Step-response metrics: overshoot, settling and rise times, steady-state error, IAE/ISE, effort.

Every metric is computed on the *normalised* response ``z = (y - y0) / (r - y0)``, which
goes from 0 (the initial value ``y0``) to 1 (the target ``r``). That one definition covers:

* **negative steps** (``r < y0``): overshoot is how far y goes *below* the target;
* **responses that start away from their target**, such as Muhammad et al. (2013)'s tilt released
  from pi/6 back to 0 (``y0 = pi/6``, ``r = 0``): overshoot is the swing past the target (the
  tilt undershooting past zero) as a percentage of the initial deviation |r - y0|;
* **non-minimum-phase starts** (a TWIP first rolls the wrong way): ``undershoot`` is the
  largest excursion away from the target, beyond the initial value, in % of |r - y0|.

Definitions (times in s, measured from ``t[0]``; crossing times linearly interpolated between
samples):

=====================  =====================================================================
overshoot              max(0, max z - 1) * 100 %
undershoot             max(0, -min z) * 100 %
peak, peak_time        y where z is largest, and when
rise_time              time from z first reaching 0.1 to z first reaching 0.9 (None if never)
settling_time_2 / _5   time after which |y - r| <= 2 % / 5 % of |r - y0| until the end of the
                       record; None (and ``settled_2`` / ``settled_5`` False) when the last
                       sample is outside the band or the response has stayed inside it for less
                       than ``min_hold`` -- a response that never settles gets no number
final_value            mean of y over the last ``min_hold`` seconds
converged              y stays within 2 % of |r - y0| of final_value over that window (it has
                       stopped moving, wherever it stopped)
steady_state_error     r - final_value, only when converged (else None): a response that
                       settles beside its target has a steady-state error but no settling time
iae, ise               integral of |r - y| and of (r - y)^2 over the record (trapezoidal)
command_peak           max |u| over time and channels
command_rms            sqrt of the time-average (trapezoidal) of u^2, averaged over channels
=====================  =====================================================================
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.names import STATE_INDEX
from twipkit.sim.result import SimResult

__all__ = ["STEP_SIGNALS", "DisturbanceResponse", "StepMetrics", "StepMetricsBatch",
           "disturbance_response", "iae", "ise", "rms", "simulation_metrics", "step_metrics",
           "step_metrics_batch"]


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response (module docstring for the definitions).

    Attributes
    ----------
    initial, target, final_value : float
        y0, r and the mean of the last ``min_hold`` seconds, in y's unit.
    overshoot, undershoot : float
        Percent of |r - y0|.
    peak : float
        y at the largest normalised excursion, y's unit.
    peak_time : float
        s from t[0].
    rise_time : float or None
        10-90 % rise time, s; None if the response never reaches 90 %.
    settling_time_2, settling_time_5 : float or None
        Settling times into the 2 % and 5 % bands, s; None if not settled.
    settled_2, settled_5 : bool
        Whether the response settled into each band.
    converged : bool
        Whether y stays within 2 % of |r - y0| of ``final_value`` over the last ``min_hold``.
    steady_state_error : float or None
        r - final_value, y's unit; None unless converged.
    iae : float
        Integral of |r - y|, y's unit times s.
    ise : float
        Integral of (r - y)^2, y's unit squared times s.
    command_peak, command_rms : float or None
        Peak and RMS of the command (its unit); None when no command was given.
    min_hold : float
        The hold time used for settling and the final value, s.
    """

    initial: float
    target: float
    final_value: float
    overshoot: float
    undershoot: float
    peak: float
    peak_time: float
    rise_time: float | None
    settling_time_2: float | None
    settling_time_5: float | None
    settled_2: bool
    settled_5: bool
    converged: bool
    steady_state_error: float | None
    iae: float
    ise: float
    command_peak: float | None
    command_rms: float | None
    min_hold: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (None for quantities that do not exist)."""
        return asdict(self)


@dataclass(frozen=True)
class StepMetricsBatch:
    """Metrics of N step responses, each field an array of shape (N,).

    Same fields as :class:`StepMetrics`; where a quantity does not exist (not settled, never
    rises to 90 %, no command) the float array holds NaN and the ``settled_*`` / ``rose``
    masks say so (``rose``: the response reached 90 % of the step). Use :meth:`item` to get
    one robot's :class:`StepMetrics` with None there.
    """

    initial: np.ndarray
    target: np.ndarray
    final_value: np.ndarray
    overshoot: np.ndarray
    undershoot: np.ndarray
    peak: np.ndarray
    peak_time: np.ndarray
    rise_time: np.ndarray
    rose: np.ndarray
    settling_time_2: np.ndarray
    settling_time_5: np.ndarray
    settled_2: np.ndarray
    settled_5: np.ndarray
    converged: np.ndarray
    steady_state_error: np.ndarray
    iae: np.ndarray
    ise: np.ndarray
    command_peak: np.ndarray
    command_rms: np.ndarray
    min_hold: float

    def __len__(self) -> int:
        return int(self.initial.shape[0])

    def item(self, i: int) -> StepMetrics:
        """Robot ``i``'s metrics, with None for what does not exist."""
        def opt(value: float, ok: bool) -> float | None:
            return float(value) if ok else None

        has_u = bool(np.isfinite(self.command_peak[i]))
        return StepMetrics(
            initial=float(self.initial[i]), target=float(self.target[i]),
            final_value=float(self.final_value[i]), overshoot=float(self.overshoot[i]),
            undershoot=float(self.undershoot[i]), peak=float(self.peak[i]),
            peak_time=float(self.peak_time[i]),
            rise_time=opt(self.rise_time[i], bool(self.rose[i])),
            settling_time_2=opt(self.settling_time_2[i], bool(self.settled_2[i])),
            settling_time_5=opt(self.settling_time_5[i], bool(self.settled_5[i])),
            settled_2=bool(self.settled_2[i]), settled_5=bool(self.settled_5[i]),
            converged=bool(self.converged[i]),
            steady_state_error=opt(self.steady_state_error[i], bool(self.converged[i])),
            iae=float(self.iae[i]), ise=float(self.ise[i]),
            command_peak=opt(self.command_peak[i], has_u),
            command_rms=opt(self.command_rms[i], has_u), min_hold=self.min_hold)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary of lists (NaN where a quantity does not exist)."""
        return {key: (value.tolist() if isinstance(value, np.ndarray) else value)
                for key, value in asdict(self).items()}


# ---------------------------------------------------------------------------- helpers
def _trapezoid(f: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Trapezoidal integral over the last axis (f (..., T), t (T,))."""
    return np.sum(0.5 * (f[..., 1:] + f[..., :-1]) * np.diff(t), axis=-1)


def _check_time(t: Any) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ConfigError(f"t must be a 1-D array of at least 2 sample times (s); got shape "
                          f"{t.shape}")
    if not np.all(np.isfinite(t)):
        raise ConfigError("t must be finite; got NaN or inf sample times")
    if np.any(np.diff(t) <= 0):
        raise ConfigError("t must be strictly increasing; got repeated or decreasing times")
    return t


def _check_finite(array: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(array)):
        bad = int(np.sum(~np.isfinite(array)))
        raise ConfigError(f"{what} must be finite; got {bad} NaN or inf value(s) (a run that "
                          "fell or diverged should be cut before its metrics are taken)")


def iae(t: np.ndarray, error: np.ndarray) -> np.ndarray | float:
    """Integral of |error| dt over the last axis (trapezoidal), error's unit times s."""
    t = _check_time(t)
    e = np.asarray(error, dtype=float)
    _check_finite(e, "error")
    return _trapezoid(np.abs(e), t)


def ise(t: np.ndarray, error: np.ndarray) -> np.ndarray | float:
    """Integral of error^2 dt over the last axis (trapezoidal), error's unit squared times s."""
    t = _check_time(t)
    e = np.asarray(error, dtype=float)
    _check_finite(e, "error")
    return _trapezoid(e * e, t)


def rms(t: np.ndarray, signal: np.ndarray) -> np.ndarray | float:
    """Time-RMS over the last axis: sqrt(trapezoid(signal^2) / duration), signal's unit."""
    t = _check_time(t)
    s = np.asarray(signal, dtype=float)
    _check_finite(s, "signal")
    return np.sqrt(_trapezoid(s * s, t) / (t[-1] - t[0]))


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Time z (N, T) first reaches ``level`` (interpolated) and whether it does."""
    above = z >= level
    reached = above.any(axis=1)
    i = np.argmax(above, axis=1)
    lo = np.maximum(i - 1, 0)
    z_lo = np.take_along_axis(z, lo[:, None], axis=1)[:, 0]
    z_hi = np.take_along_axis(z, i[:, None], axis=1)[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(i > 0, (level - z_lo) / (z_hi - z_lo), 0.0)
    time = t[lo] + np.clip(frac, 0.0, 1.0) * (t[i] - t[lo])
    return np.where(reached, time, np.nan), reached


def _settling(t: np.ndarray, z: np.ndarray, band: float,
              min_hold: float) -> tuple[np.ndarray, np.ndarray]:
    """Settling time into |z - 1| <= band, and whether it settled (stays to the end)."""
    excess = np.abs(z - 1.0) - band        # > 0 outside the band
    outside = excess > 0
    T = z.shape[1]
    ever_out = outside.any(axis=1)
    last_out = T - 1 - np.argmax(outside[:, ::-1], axis=1)
    ends_inside = ~outside[:, -1]
    nxt = np.minimum(last_out + 1, T - 1)
    d_lo = np.take_along_axis(excess, last_out[:, None], axis=1)[:, 0]
    d_hi = np.take_along_axis(excess, nxt[:, None], axis=1)[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.clip(d_lo / (d_lo - d_hi), 0.0, 1.0)
    crossing = t[last_out] + frac * (t[nxt] - t[last_out])
    time = np.where(ever_out, crossing, t[0])
    settled = ends_inside & (t[-1] - time >= min_hold)
    return np.where(settled, time - t[0], np.nan), settled


# ---------------------------------------------------------------------------- public API
def step_metrics_batch(t: np.ndarray, y: np.ndarray, *, target: np.ndarray | float,
                       initial: np.ndarray | float | None = None,
                       command: np.ndarray | None = None,
                       min_hold: float | None = None) -> StepMetricsBatch:
    """Step metrics of N responses sampled at common times, vectorised over the batch.

    Parameters
    ----------
    t : numpy.ndarray, shape (T,)
        Sample times, s, strictly increasing.
    y : numpy.ndarray, shape (N, T)
        Responses (any unit).
    target : float or numpy.ndarray (N,)
        The value each response should reach, y's unit.
    initial : float or numpy.ndarray (N,), optional
        The value each response starts from (default ``y[:, 0]``); must differ from target.
    command : numpy.ndarray, shape (N, T) or (N, T, m), optional
        The command (e.g. wheel torques), for ``command_peak`` and ``command_rms``.
    min_hold : float, optional
        How long (s) a response must stay inside a band, at the end of the record, to count
        as settled; also the window of ``final_value``. Default: 10 % of the record.

    Raises
    ------
    ConfigError
        NaN or inf anywhere, shapes that do not match, t not increasing, or a zero step.
    """
    t = _check_time(t)
    Y = np.asarray(y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] != t.size:
        raise ConfigError(f"y must have shape (N, {t.size}) (one row per response, one column "
                          f"per sample time); got {Y.shape}")
    _check_finite(Y, "y")
    N = Y.shape[0]
    r = np.broadcast_to(np.asarray(target, dtype=float), (N,)).astype(float)
    _check_finite(r, "target")
    y0 = Y[:, 0].copy() if initial is None else np.broadcast_to(
        np.asarray(initial, dtype=float), (N,)).astype(float)
    _check_finite(y0, "initial")
    step = r - y0
    if np.any(step == 0):
        raise ConfigError("step metrics need a step: the target must differ from the initial "
                          f"value; got target == initial for {int(np.sum(step == 0))} "
                          "response(s) (use iae/ise for a regulation run)")
    duration = t[-1] - t[0]
    if min_hold is None:
        hold = float(0.1 * duration)
    else:
        hold = float(min_hold)
        if not (math.isfinite(hold) and 0 <= hold <= duration):
            raise ConfigError(f"min_hold must be between 0 and the record length {duration:g} "
                              f"s; got {min_hold!r}")

    z = (Y - y0[:, None]) / step[:, None]
    z_max = z.max(axis=1)
    i_peak = np.argmax(z, axis=1)
    overshoot = np.maximum(0.0, z_max - 1.0) * 100.0
    undershoot = np.maximum(0.0, -z.min(axis=1)) * 100.0 + 0.0   # no -0.0
    t10, _ = _first_crossing(t, z, 0.1)
    t90, rose = _first_crossing(t, z, 0.9)
    rise = np.where(rose, t90 - t10, np.nan)
    ts2, settled2 = _settling(t, z, 0.02, hold)
    ts5, settled5 = _settling(t, z, 0.05, hold)
    tail = t >= t[-1] - hold           # never empty: hold >= 0 keeps the last sample
    final = Y[:, tail].mean(axis=1)
    converged = np.all(np.abs(Y[:, tail] - final[:, None]) <= 0.02 * np.abs(step)[:, None],
                       axis=1)
    error = r[:, None] - Y

    if command is None:
        c_peak = np.full(N, np.nan)
        c_rms = np.full(N, np.nan)
    else:
        U = np.asarray(command, dtype=float)
        if U.ndim == 2:
            U = U[:, :, None]
        if U.ndim != 3 or U.shape[:2] != (N, t.size):
            raise ConfigError(f"command must have shape ({N}, {t.size}) or ({N}, {t.size}, m); "
                              f"got {np.shape(command)}")
        _check_finite(U, "command")
        c_peak = np.abs(U).max(axis=(1, 2))
        c_rms = np.sqrt(_trapezoid(np.mean(U * U, axis=2), t) / duration)

    return StepMetricsBatch(
        initial=y0, target=r, final_value=final, overshoot=overshoot, undershoot=undershoot,
        peak=Y[np.arange(N), i_peak], peak_time=t[i_peak] - t[0], rise_time=rise, rose=rose,
        settling_time_2=ts2, settling_time_5=ts5, settled_2=settled2, settled_5=settled5,
        converged=converged, steady_state_error=np.where(converged, r - final, np.nan),
        iae=_trapezoid(np.abs(error), t), ise=_trapezoid(error * error, t),
        command_peak=c_peak, command_rms=c_rms, min_hold=hold)


def step_metrics(t: np.ndarray, y: np.ndarray, *, target: float, initial: float | None = None,
                 command: np.ndarray | None = None,
                 min_hold: float | None = None) -> StepMetrics:
    """Step metrics of one response (module docstring for the definitions).

    Parameters
    ----------
    t : numpy.ndarray, shape (T,)
        Sample times, s, strictly increasing.
    y : numpy.ndarray, shape (T,)
        Response.
    target : float
        Value the response should reach, y's unit.
    initial : float, optional
        Value it starts from (default ``y[0]``); must differ from ``target``.
    command : numpy.ndarray, shape (T,) or (T, m), optional
        Command, for peak and RMS effort.
    min_hold : float, optional
        Hold time for settling and the final value, s (default 10 % of the record).

    Returns
    -------
    StepMetrics

    Raises
    ------
    ConfigError
        NaN or inf input, mismatched shapes, non-increasing t, or target == initial.

    Examples
    --------
    Muhammad et al. (2013)'s tilt, released from pi/6 and brought back to 0::

        m = step_metrics(t, phi, target=0.0)     # initial = phi[0] = pi/6
        m.overshoot     # how far phi swings below 0, in % of pi/6

    A first-order response ``1 - e^-t``: no overshoot, 2 % settling at ``ln 50 = 3.91 s``:

    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 1001)
    >>> m = step_metrics(t, 1 - np.exp(-t), target=1.0)
    >>> m.overshoot, round(m.settling_time_2, 2)
    (0.0, 3.91)
    """
    Y = np.asarray(y, dtype=float)
    if Y.ndim != 1:
        raise ConfigError(f"y must be a 1-D response (use step_metrics_batch for several); "
                          f"got shape {Y.shape}")
    U = None if command is None else np.asarray(command, dtype=float)[None, ...]
    batch = step_metrics_batch(t, Y[None, :], target=target,
                               initial=None if initial is None else float(initial),
                               command=U, min_hold=min_hold)
    return batch.item(0)


# ------------------------------------------------------------ one run's metrics (metrics.json)
STEP_SIGNALS: tuple[str, ...] = ("phi", "v", "psi")
"""States whose step metrics ``metrics.json`` reports: tilt, velocity, yaw."""


def simulation_metrics(result: SimResult, *, robot: int = 0) -> dict[str, Any]:
    """Metrics of one robot's run, JSON-ready.

    Parameters
    ----------
    result : SimResult
        The run.
    robot : int
        Which robot of the batch.

    Returns
    -------
    dict
        ``status``, ``end_time`` (s), ``fall_time`` (s or None), ``command_peak`` and
        ``command_rms`` (input unit, over the robot's trajectory, both wheels; rms None for
        a one-sample trajectory), ``input_unit``
        ``steps``: per signal in :data:`STEP_SIGNALS`, :func:`step_metrics` as a dict, or
        ``{"skipped": reason}`` where the signal starts on its target (no step) or the run
        did not finish. Each step's target is the reference at the last sample (a ramp's
        target is its final value, so its metrics read as tracking the end point). The step
        is measured up to the first disturbance (``step_window_end``, s), so a push does not
        count as overshoot. ``disturbances``: one entry per disturbance of the run (kind,
        start, duration) with, for tilt and velocity, :func:`disturbance_response` (peak
        deviation, recovery time, command energy) until the next disturbance.
        and ``steps``: per signal in :data:`STEP_SIGNALS`,
        :func:`step_metrics` as a dict, or ``{"skipped": reason}``
        where the signal starts on its target (no step) or the run did not finish; with a
        [course], ``course``: :func:`twipkit.analysis.course.course_metrics`. Each
        step's target is the reference at the last sample (a ramp's target is its final
        value, so its metrics read as tracking the end point).
    """
    r = result.robot(robot)
    n = r.trajectory_length(0)      # >= 1: a trajectory holds at least its initial sample
    t = r.t[:n]
    u = r.commands[0, :n]
    ref = r.references[0, n - 1]
    status = r.status[0]
    out: dict[str, Any] = {
        "robot": robot, "status": status, "end_time": float(r.end_time[0]),
        "fall_time": None if status == "ok" else float(r.end_time[0]),
        "input_unit": r.input_unit,
        "command_peak": float(np.max(np.abs(u))),
        "command_rms": float(np.mean(np.atleast_1d(rms(t, u.T)))) if n > 1 else None,
        "steps": {},
    }
    pushes = sorted((d for d in (result.description or {}).get("disturbances", [])
                     if isinstance(d, dict) and d.get("start") is not None),
                    key=lambda d: d["start"])
    # the initial-condition step is measured before the first disturbance acts
    cut = n
    if pushes and pushes[0]["start"] > t[0]:
        cut = int(np.searchsorted(t, pushes[0]["start"], side="left"))
    out["step_window_end"] = float(t[cut - 1])
    course = result.description.get("scenario", {}).get("course")
    if course is not None:
        from twipkit.analysis.course import course_metrics
        from twipkit.sim.course import Course

        spec = Course(course["waypoints"], course["speed"], loop=course["loop"],
                      lookahead=course["lookahead"], reach_radius=course["reach_radius"])
        out["course"] = course_metrics(spec, t, r.X[0, :n], r.Y[0, :n])
    for name in STEP_SIGNALS:
        y = r.states[0, :cut, STATE_INDEX[name]]
        target = float(ref[STATE_INDEX[name]])
        if status != "ok":
            out["steps"][name] = {"skipped": f"run ended early ({status})"}
        elif cut < 3:
            out["steps"][name] = {"skipped": "too few samples before the first disturbance"
                                  if cut < n else "too few samples"}
        elif math.isclose(float(y[0]), target, rel_tol=0.0, abs_tol=1e-12):
            out["steps"][name] = {"skipped": "starts on its target (no step)"}
        else:
            out["steps"][name] = step_metrics(t[:cut], y, target=target, initial=float(y[0]),
                                              command=u[:cut]).to_dict()
    out["disturbances"] = []
    for k, d in enumerate(pushes):
        start = float(d["start"])
        duration = d.get("duration")
        end = math.inf if duration is None else start + float(duration)
        nxt = pushes[k + 1]["start"] if k + 1 < len(pushes) else float(t[-1])
        entry: dict[str, Any] = {"kind": d.get("kind"), "on": d.get("on"), "start": start,
                                 "duration": duration, "signals": {}}
        if start >= t[-1]:
            entry["skipped"] = f"the run ended ({status}) before it"
        else:
            for name in ("phi", "v"):
                entry["signals"][name] = disturbance_response(
                    t, r.states[0, :n, STATE_INDEX[name]], start=start, end=end,
                    window_end=nxt, command=u).to_dict()
            if status != "ok" and float(r.end_time[0]) <= nxt:
                entry["fell"] = True
        out["disturbances"].append(entry)
    return out


# ---------------------------------------------------------------------------- disturbances
@dataclass(frozen=True)
class DisturbanceResponse:
    """How one signal answers one disturbance, apart from any initial-condition step.

    Attributes
    ----------
    start, end : float
        When the disturbance acts, s (``end`` = ``start`` for an impulse-like pulse that has
        ended by the next sample; inf for a held step).
    window_end : float
        End of the window measured (the next disturbance's start or the record's end), s.
    before : float
        The signal at ``start`` (y's unit): what it was doing when the disturbance came.
    peak_deviation : float
        Largest |y - before| in the window, y's unit.
    peak_time : float
        When it happens, s after ``start``.
    final_value : float
        Mean of y over the last 10 % of the window, y's unit (for a held force, the new
        equilibrium).
    recovery_time : float or None
        s after the disturbance ends (after ``start`` for a held step) until |y - final_value|
        stays within ``band`` to the end of the window; None if it never does, or is back only
        after the window's last 10 % begins, or if it still moves by more than ``band`` over the
        window's last fifth (a drift, not a recovery).
    band : float
        10 % of ``peak_deviation`` (at least 1e-9), y's unit.
    command_energy : float or None
        Integral over the window of the sum of the squared commands, (command unit)^2 s;
        None without a command.
    """

    start: float
    end: float
    window_end: float
    before: float
    peak_deviation: float
    peak_time: float
    final_value: float
    recovery_time: float | None
    band: float
    command_energy: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (inf as None)."""
        out = asdict(self)
        out["end"] = None if math.isinf(self.end) else self.end
        return out


def disturbance_response(t: np.ndarray, y: np.ndarray, *, start: float, end: float,
                         window_end: float | None = None,
                         command: np.ndarray | None = None) -> DisturbanceResponse:
    """Peak deviation, recovery time and command energy of ``y`` after a disturbance.

    Measured from the value at ``start`` over ``[start, window_end]``, so that the initial
    condition's own step (before ``start``) does not mix in: a push at 2 s on a robot still
    settling from its release gets its own numbers, not a share of the step's overshoot.

    Parameters
    ----------
    t : numpy.ndarray, shape (T,)
        Sample times, s.
    y : numpy.ndarray, shape (T,)
        The signal.
    start, end : float
        When the disturbance starts and stops, s (inf: held).
    window_end : float, optional
        End of the window (default: the record's end), s.
    command : numpy.ndarray, shape (T,) or (T, m), optional
        The command, for ``command_energy``.

    Raises
    ------
    ConfigError
        Fewer than 2 samples in the window, or non-finite input.
    """
    t = _check_time(t)
    y = np.asarray(y, dtype=float)
    if y.shape != t.shape:
        raise ConfigError(f"y must have the shape of t {t.shape}; got {y.shape}")
    stop = float(t[-1]) if window_end is None else min(float(window_end), float(t[-1]))
    w = (t >= start - 1e-12) & (t <= stop + 1e-12)
    if np.sum(w) < 2:
        raise ConfigError(f"disturbance window {start:g}-{stop:g} s holds fewer than 2 "
                          "samples of the record")
    tw, yw = t[w], y[w]
    _check_finite(yw, "y")
    before = float(yw[0])
    dev = np.abs(yw - before)
    k = int(np.argmax(dev))
    peak = float(dev[k])
    tail = tw >= tw[-1] - 0.1 * (tw[-1] - tw[0])
    final = float(np.mean(yw[tail]))
    band = max(0.1 * peak, 1e-9)
    outside = np.abs(yw - final) > band
    release = start if math.isinf(end) else end
    late = yw[tw >= tw[-1] - 0.2 * (tw[-1] - tw[0])]
    if np.ptp(late) > band:           # still moving over the window's last fifth: a drift
        recovery: float | None = None
    elif not outside.any():
        recovery = 0.0
    elif outside[-1]:
        recovery = None
    else:
        last = int(np.nonzero(outside)[0][-1])
        back = float(tw[last + 1])
        # back inside only within the averaging tail: not shown to stay there (a drift)
        recovery = None if back > tw[-1] - 0.1 * (tw[-1] - tw[0]) else max(0.0, back - release)
    energy = None
    if command is not None:
        u = np.asarray(command, dtype=float)
        u = u[w] if u.ndim == 1 else u[w, :]
        _check_finite(u, "command")
        power = u * u if u.ndim == 1 else np.sum(u * u, axis=1)
        energy = float(_trapezoid(power, tw))
    return DisturbanceResponse(start=float(start), end=float(end), window_end=stop,
                               before=before, peak_deviation=peak,
                               peak_time=float(tw[k] - start), final_value=final,
                               recovery_time=recovery, band=band, command_energy=energy)
