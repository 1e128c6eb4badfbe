"""Wheel friction and inertia from a free-wheel spin-down (robot on a stand, wheels free).

The experiment
--------------
The robot is held (body fixed upright, on a stand or in a vice) with its wheels off the
ground. Each wheel is driven at a constant command for a couple of seconds (spin-up), then
its motor terminals are **opened** (the driver's outputs off: no current, so neither drive
nor back-EMF braking) and the wheel coasts to a stop while the encoders are logged
(``twip identify --plan`` writes the settings: half the voltage limit, 2 s drive, 3 s coast).

The model
---------
With the body fixed, each wheel turns about its axle at ``w`` (rad/s, relative to the body
= absolute), its rotor at ``N w``; no ground contact::

    J w' = tau(t) - b w - c sign(w)          (J = J_s + N^2 J_r)

* ``J`` the inertia at the wheel: the wheel's spin inertia ``J_s`` plus the rotor's
  ``J_r`` reflected through the gear ratio ``N`` (twipkit's model, docs/identification.md);
* ``b`` viscous friction between wheel and body (bearings, gearbox): the robot file's
  ``[friction] body_wheel``;
* ``c`` Coulomb (dry) friction, N m: twipkit's plant does not model it, so it is reported
  beside ``b`` (a large ``c`` says the viscous model is an approximation) and not written to
  the robot file; when ``|tau| <= c`` a stopped wheel stays stopped;
* ``tau`` the motor torque at the wheel: with the terminals at voltage ``V``
  ``tau = N K_t (V - K_e N w) / R_a`` (twipkit's motor law, the generated
  ``wheel_torque``), ``0`` with the terminals open (command exactly 0 in the
  log: **a spin-down log writes 0 only while the terminals are open**); a torque-input
  robot's command is ``tau`` itself.

Between samples the command is held, so every interval has the exact solution of a linear
ODE (an exponential approach to ``(tau - c s) / b_e`` with ``b_e = b + N^2 K_t K_e / R_a``
while driven, ``b`` while open), split where the wheel stops. The encoder reading is the
angle quantised, ``floor(theta / q) q``; the model's angle minus ``q / 2`` (the counter's
mean offset) is compared with it.

The coast alone gives only ``b / J`` and ``c / J`` (a decay with no known torque). The
spin-up at a known command fixes the torque's scale, so ``J``, ``b`` and ``c`` are all
determined from the two together, given the motor constants of the robot file (a wrong
``K_t / R_a`` scales all three). The rotor inertia follows as ``(J - J_s) / N^2`` with the
robot file's wheel inertia ``J_s``.

The fit
-------
:func:`scipy.optimize.least_squares` on the encoder angles of each wheel separately
(parameters ``log J``, ``b``, ``c`` >= 0 and the nuisance initial angle and speed). Standard
errors: the angles' errors are the encoder's quantisation (``q^2 / 12`` variance while the
wheel turns many counts per sample, but the *same* error for many samples when it turns
slowly) and are therefore correlated in time. Samples after the wheel has stopped (constant
readings to the end) are dropped (one reading repeated, not new information), and the
covariance is the heteroscedasticity-and-autocorrelation-consistent sandwich of Newey and
West (1987, Econometrica 55: Bartlett weights), with a lag window that spans the longest
run of equal readings in the fitted part, so that a repeated quantisation error is counted
once. ``tests/test_identify_spindown.py`` checks the stated coverage over seeds.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from twipkit.errors import ConfigError
from twipkit.params import RobotParams

__all__ = ["SpinDownFit", "fit_spin_down", "motor_coefficients", "simulate_spin_down",
           "wheel_angle"]

_KEYS = ("wheel_left", "wheel_right")


def motor_coefficients(robot: RobotParams) -> tuple[float, float]:
    """``(a, k)`` of the wheel torque ``tau = a u - k w`` with the terminals driven (u the
    command: V or N m; w the wheel's rate relative to the body, rad/s), from twipkit's
    motor law (the generated ``wheel_torque`` of :mod:`twipkit.model.generated.voltage`):
    ``a = N K_t / R_a``, ``k = N^2 K_t K_e / R_a``; a torque-input robot has ``(1, 0)``."""
    if robot.motor is None:
        return 1.0, 0.0
    from twipkit.model.generated import voltage

    p = tuple(float(v) for v in robot.vector())
    # the left wheel at 1 V, at rest; then turning at 1 rad/s relative to the fixed body
    # (v = R, psi_dot = phi_dot = 0) with 0 V
    per_volt = voltage.wheel_torque(0.0, 0.0, 0.0, 1.0, 0.0, *p)[0]
    per_speed = voltage.wheel_torque(robot.wheel_radius, 0.0, 0.0, 0.0, 0.0, *p)[0]
    return float(per_volt), float(-per_speed)


@numba.njit(cache=True)
def _phi1(x: float) -> float:
    """(1 - e^-x) / x, accurate near 0."""
    if abs(x) < 1e-6:
        return 1.0 - x / 2 + x * x / 6
    return -math.expm1(-x) / x


@numba.njit(cache=True)
def _phi2(x: float) -> float:
    """(x - 1 + e^-x) / x^2, accurate near 0."""
    if abs(x) < 1e-4:
        return 0.5 - x / 6 + x * x / 24
    return (x + math.expm1(-x)) / (x * x)


@numba.njit(cache=True)
def _angles(h: float, command: np.ndarray, J: np.ndarray, b: np.ndarray, c: np.ndarray,
            theta0: np.ndarray, omega0: np.ndarray, a: float, k: float) -> np.ndarray:
    """(M, T) wheel angles: the exact interval solutions of the module docstring."""
    M, T = J.size, command.size
    out = np.empty((M, T))
    for m in range(M):
        th, w = theta0[m], omega0[m]
        out[m, 0] = th
        for i in range(T - 1):
            u = command[i]
            driven = u != 0.0
            tau = a * u if driven else 0.0
            be = b[m] + (k if driven else 0.0)
            beta = be / J[m]
            left = h
            for _ in range(2):                     # at most one stop (and restart)
                if w == 0.0:
                    if abs(tau) <= c[m]:
                        break                      # stays stopped (stiction)
                    s = 1.0 if tau > 0 else -1.0
                else:
                    s = 1.0 if w > 0 else -1.0
                F = tau - c[m] * s
                x = beta * left
                w1 = w * math.exp(-x) + F / J[m] * left * _phi1(x)
                if w != 0.0 and w1 * s <= 0.0:
                    # stops within the interval: w0 e^-bt + F/be (1 - e^-bt) = 0
                    if x > 1e-9:
                        t_stop = math.log1p(-w * be / F) / beta
                    else:
                        t_stop = -w * J[m] / F
                    t_stop = min(max(t_stop, 0.0), left)
                    xs = beta * t_stop
                    th += w * t_stop * _phi1(xs) + F / J[m] * t_stop * t_stop * _phi2(xs)
                    w = 0.0
                    left -= t_stop
                    if left <= 0.0:
                        break
                    continue
                th += w * left * _phi1(x) + F / J[m] * left * left * _phi2(x)
                w = w1
                break
            out[m, i + 1] = th
    return out


def wheel_angle(t: np.ndarray, command: np.ndarray, *, J: Any, b: Any, c: Any,
                theta0: Any, omega0: Any, a: float, k: float) -> np.ndarray:
    """The spin-down model's wheel angle (module docstring) at the samples ``t``.

    Parameters
    ----------
    t : numpy.ndarray (T,)
        Sample times, s, evenly spaced.
    command : numpy.ndarray (T,)
        The command held from each sample to the next (V or N m); exactly 0 = terminals
        open.
    J, b, c, theta0, omega0 : float or numpy.ndarray (M,)
        Inertia (kg m^2), viscous (N m s/rad) and Coulomb (N m) friction, angle (rad) and
        speed (rad/s) at ``t[0]``; arrays evaluate M models at once.
    a, k : float
        :func:`motor_coefficients`.

    Returns
    -------
    numpy.ndarray (M, T) (or (T,) for scalar parameters)
        rad.
    """
    scalar = all(np.ndim(v) == 0 for v in (J, b, c, theta0, omega0))
    rows = [np.ascontiguousarray(np.atleast_1d(v), dtype=float)
            for v in np.broadcast_arrays(J, b, c, theta0, omega0)]
    out = _angles(float(t[1] - t[0]), np.ascontiguousarray(command, dtype=float), *rows,
                  float(a), float(k))
    return out[0] if scalar else out


@dataclass(frozen=True)
class SpinDownFit:
    """What a spin-down log gives, per wheel and for the robot file.

    Attributes
    ----------
    wheels : dict of str to dict
        ``wheel_left`` / ``wheel_right``: ``inertia`` (J at the wheel, kg m^2),
        ``viscous`` (b, N m s/rad), ``coulomb`` (c, N m), their ``std`` (same keys),
        ``correlation`` (3 x 3 of J, b, c), ``rotor_inertia`` and its std (kg m^2, from J
        and the robot file's wheel inertia), ``rms`` (rad), ``samples`` fitted.
    robot : RobotParams
        The start robot with ``friction_body_wheel`` and the rotor inertia (motor robots)
        set to the two wheels' mean.
    poorly_determined : dict of str to str
        ``wheel: parameter`` -> why (an inertia with a relative standard error above 5 %).
        A friction whose value is below twice its standard error is listed in the wheel's
        ``consistent_with_zero`` instead: the log cannot tell it from none.
    """

    wheels: dict[str, dict[str, Any]]
    robot: RobotParams
    poorly_determined: dict[str, str] = field(default_factory=dict)

    def summary(self) -> str:
        """A few lines for the terminal."""
        lines = []
        for key, w in self.wheels.items():
            sd = w["std"]
            line = (f"{key}: J = {w['inertia']:.5g} +/- {sd['inertia']:.2g} kg m^2, b = "
                    f"{w['viscous']:.4g} +/- {sd['viscous']:.2g} N m s/rad, c = "
                    f"{w['coulomb']:.4g} +/- {sd['coulomb']:.2g} N m")
            if "rotor_inertia" in w:
                line += (f", rotor J_r = {w['rotor_inertia']:.4g} +/- "
                         f"{w['rotor_inertia_std']:.2g} kg m^2")
            if w.get("consistent_with_zero"):
                line += (f" ({' and '.join(w['consistent_with_zero'])} friction consistent "
                         "with none)")
            lines.append(line)
        lines += [f"POORLY DETERMINED {k}: {v}" for k, v in self.poorly_determined.items()]
        return "\n".join(lines)

    def report(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"model": "J w' = tau - b w - c sign(w), J = J_s + N^2 J_r (docs/"
                         "identification.md)",
                "wheels": self.wheels, "poorly_determined": self.poorly_determined,
                "robot": {"friction_body_wheel": self.robot.friction_body_wheel,
                          "rotor_inertia": (self.robot.motor.rotor_inertia
                                            if self.robot.motor else None)}}


def _newey_west(J: np.ndarray, r: np.ndarray, lag: int) -> np.ndarray:
    """Sandwich covariance (J^T J)^-1 S (J^T J)^-1 with the Bartlett-weighted long-run
    covariance S of the scores ``J_t r_t`` (Newey and West 1987)."""
    g = J * r[:, None]
    S = g.T @ g
    for lag_i in range(1, lag + 1):
        w = 1.0 - lag_i / (lag + 1.0)
        G = g[lag_i:].T @ g[:-lag_i]
        S += w * (G + G.T)
    A = np.linalg.pinv(J.T @ J)
    n, p = J.shape
    return A @ S @ A * n / max(n - p, 1)


def _longest_run(values: np.ndarray) -> int:
    best = run = 1
    for i in range(1, values.size):
        run = run + 1 if values[i] == values[i - 1] else 1
        best = max(best, run)
    return best


def _unpack(zf: np.ndarray, setting: tuple) -> tuple[float, float, float, float, float]:
    """J, b, c, theta0, omega0 of the scaled free unknowns ``zf``."""
    z0, free, J0, scales, theta_first, _ = setting
    z = z0.copy()
    z[free] = zf
    return (J0 * math.exp(z[0]), scales[1] * z[1], scales[2] * z[2],
            theta_first + scales[3] * z[3], scales[4] * z[4])


def _residual(zf: np.ndarray, setting: tuple) -> np.ndarray:
    """Model angle (less the counter's mean offset q/2) minus reading, in counts."""
    J, b, c, th0, w0 = _unpack(zf, setting)
    tt, uu, mm, q, a, k = setting[5]
    model = wheel_angle(tt, uu, J=J, b=b, c=c, theta0=th0, omega0=w0, a=a, k=k)
    return (model - 0.5 * q - mm) / q


def fit_spin_down(log: Any, robot: RobotParams, *, coulomb: bool = True) -> SpinDownFit:
    """Fit each wheel's ``J``, ``b`` (and ``c``) to a spin-down log (module docstring).

    Parameters
    ----------
    log : RobotLog
        Evenly sampled, with ``enc_left``/``enc_right`` (read as ``wheel_left`` /
        ``wheel_right``) and the commands; 0 = terminals open.
    robot : RobotParams
        Gives the motor constants and the wheel inertia.
    coulomb : bool
        Fit Coulomb friction too (else ``c = 0``).

    Raises
    ------
    ConfigError
        No encoder readings, no coast or no drive phase.
    """
    from scipy.optimize import least_squares

    missing = [k for k in _KEYS if k not in log.readings]
    if missing:
        raise ConfigError(f"{log.path}: a spin-down log needs both encoder columns "
                          f"(enc_left, enc_right); missing {', '.join(missing)}")
    t = log.t - log.t[0]
    dt = log.sample_period()
    u_all = log.plant_input(robot.input_unit)
    a, k = motor_coefficients(robot)
    q = 2.0 * math.pi / float(log.sensors["encoders"]["counts_per_rev"])
    N = robot.motor.gear_ratio if robot.motor is not None else 1.0
    J_s = robot.wheel_inertia_spin
    wheels: dict[str, dict[str, Any]] = {}
    poor: dict[str, str] = {}
    for side, key in enumerate(_KEYS):
        u = u_all[:, side]
        meas = log.readings[key]
        if not (u != 0).any() or not (u == 0).any():
            raise ConfigError(f"{log.path}: a spin-down needs a driven part (command not 0) "
                              f"and a coast (command exactly 0: terminals open) on {key}; "
                              f"got {'no drive' if not (u != 0).any() else 'no coast'}")
        # drop the readings after the wheel has stopped for good: one value repeated
        last_move = int(np.flatnonzero(np.diff(meas) != 0)[-1]) + 2 if np.any(
            np.diff(meas) != 0) else 2
        T = min(meas.size, last_move + 1)
        tt, uu, mm = t[:T], u[:T], meas[:T]
        # start values: J from the wheel and rotor, b from the coast's decay rate
        J0 = J_s + (N * N * robot.motor.rotor_inertia if robot.motor is not None else 0.0)
        J0 = max(J0, 1e-6)
        w_est = np.gradient(mm, dt)
        coast = np.flatnonzero(uu == 0)
        b0 = max(robot.friction_body_wheel, 1e-5)
        moving = coast[np.abs(w_est[coast]) > 5 * q / dt]
        if moving.size > 5:
            slope = np.polyfit(tt[moving], np.log(np.abs(w_est[moving])), 1)[0]
            b0 = max(-slope * J0, 1e-6)
        scales = np.array([1.0, b0, max(b0 * 1.0, 1e-6), q, 1.0])

        z0 = np.array([0.0, 1.0, 0.1 if coulomb else 0.0, 0.5, 0.0])
        lo = np.array([-np.inf, 0.0, 0.0, -np.inf, -np.inf])
        hi = np.full(5, np.inf)
        free = [0, 1, 2, 3, 4] if coulomb else [0, 1, 3, 4]
        setting = (z0, free, J0, scales, mm[0], (tt, uu, mm, q, a, k))
        sol = least_squares(_residual, z0[free], bounds=(lo[free], hi[free]), method="trf",
                            x_scale=1.0, xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200,
                            args=(setting,))
        J, b, c, _, _ = _unpack(sol.x, setting)
        r = sol.fun
        # standard errors: Newey-West over a window spanning the longest run of equal
        # readings (a quantisation error repeated over that many samples)
        lag = max(_longest_run(mm), 2)
        cov_nw = _newey_west(sol.jac, r, lag)
        cov_white = np.linalg.pinv(sol.jac.T @ sol.jac) * float(r @ r) / max(
            r.size - len(free), 1)
        # the larger of the two per parameter: in finite samples each alone was too small
        # on some seeds (tests/test_identify_spindown.py); the correlations are the white
        # ones scaled to these standard errors
        scale = np.sqrt(np.maximum(np.diag(cov_nw), np.diag(cov_white)) /
                        np.maximum(np.diag(cov_white), 1e-300))
        cov_z = cov_white * np.outer(scale, scale)
        d_value = np.array([J, scales[1], scales[2], scales[3], scales[4]])[free]
        cov = cov_z * np.outer(d_value, d_value)        # d J = J d z0; others linear
        names = ["inertia", "viscous", "coulomb", "theta0", "omega0"]
        names = [names[i] for i in free]
        std = {n: float(math.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(names)}
        cov_w = cov_white * np.outer(d_value, d_value)
        std_white = {n: float(math.sqrt(max(cov_w[i, i], 0.0))) for i, n in enumerate(names)}
        phys = [n for n in ("inertia", "viscous", "coulomb") if n in names]
        idx = [names.index(n) for n in phys]
        sub = cov[np.ix_(idx, idx)]
        dd = np.sqrt(np.maximum(np.diag(sub), 1e-300))
        corr = sub / np.outer(dd, dd)
        values = {"inertia": J, "viscous": b, "coulomb": c}
        entry: dict[str, Any] = {n: values[n] for n in ("inertia", "viscous", "coulomb")}
        entry["std"] = {n: std.get(n, 0.0) for n in ("inertia", "viscous", "coulomb")}
        entry["std_white_noise"] = {n: std_white.get(n, 0.0)
                                    for n in ("inertia", "viscous", "coulomb")}
        entry["correlation"] = {"names": phys, "matrix": corr.tolist()}
        if robot.motor is not None:
            entry["rotor_inertia"] = (J - J_s) / (N * N)
            entry["rotor_inertia_std"] = std["inertia"] / (N * N)
        entry["rms"] = float(np.sqrt(np.mean(r * r))) * q
        entry["samples"] = int(T)
        entry["newey_west_lag"] = int(lag)
        wheels[key] = entry
        entry["consistent_with_zero"] = []
        for n in phys:
            v, s = values[n], std[n]
            if n == "inertia" and s > 0.05 * v:
                poor[f"{key}: {n}"] = (f"relative standard error {s / v:.1%}: a longer "
                                       "spin-up at a higher command, or a finer encoder")
            elif n != "inertia" and v < 2 * s:
                # at (or near) its bound of 0: the experiment says "below 2 s", which is an
                # answer, not a failure
                entry["consistent_with_zero"].append(n)
        if robot.motor is not None and entry["rotor_inertia"] < -2 * entry[
                "rotor_inertia_std"]:
            poor[f"{key}: rotor_inertia"] = (
                f"J = {J:.3g} kg m^2 at the wheel is below the robot file's wheel inertia "
                f"{J_s:.3g}: the wheel inertia or the motor constants in the file are off")
    b_mean = 0.5 * (wheels[_KEYS[0]]["viscous"] + wheels[_KEYS[1]]["viscous"])
    fields: dict[str, Any] = {"friction_body_wheel": b_mean,
                              "source": f"{robot.source}; friction and rotor inertia from "
                                        f"the spin-down {log.path.name}"}
    if robot.motor is not None:
        jr = 0.5 * (wheels[_KEYS[0]]["rotor_inertia"] + wheels[_KEYS[1]]["rotor_inertia"])
        fields["motor"] = dataclasses.replace(robot.motor, rotor_inertia=max(jr, 0.0))
    return SpinDownFit(wheels=wheels, robot=dataclasses.replace(robot, **fields),
                       poorly_determined=poor)


def simulate_spin_down(robot: RobotParams, *, command: float, drive_s: float = 2.0,
                       coast_s: float = 3.0, rate_hz: float = 100.0,
                       counts_per_rev: int = 1024) -> Any:
    """The spin-down of ``robot`` as the model predicts it, as a robot log (``twip identify
    --plan``): both wheels driven at ``command`` (V, or N m for a torque robot) for
    ``drive_s`` s, then open for ``coast_s`` s; encoders quantised to ``counts_per_rev``;
    the robot file's wheel and rotor inertia and viscous friction, no Coulomb friction."""
    from pathlib import Path

    from twipkit.identify.log import RobotLog

    t = np.arange(round((drive_s + coast_s) * rate_hz) + 1) / rate_hz
    u = np.where(t < drive_s - 1e-9, float(command), 0.0)
    a, k = motor_coefficients(robot)
    N = robot.motor.gear_ratio if robot.motor is not None else 1.0
    J = robot.wheel_inertia_spin + (N * N * robot.motor.rotor_inertia
                                    if robot.motor is not None else 0.0)
    theta = wheel_angle(t, u, J=J, b=robot.friction_body_wheel, c=0.0, theta0=0.0,
                        omega0=0.0, a=a, k=k)
    q = 2.0 * math.pi / counts_per_rev
    counts = np.floor(theta / q) * q
    return RobotLog(path=Path("spin_down_simulated.csv"), t=t, commands=np.column_stack(
        [u, u]), command_unit="voltage" if robot.motor is not None else "torque",
        battery_voltage=None, readings={"wheel_left": counts, "wheel_right": counts.copy()},
        sensors={"encoders": {"counts_per_rev": int(counts_per_rev), "rate_hz": rate_hz}},
        robot=robot.name, notes="spin-down simulated by twip identify --plan (robot held, "
                                "wheels off the ground; command 0 = terminals open)")
