"""Complementary filter of the Arduino adaptive-PD paper and wheel odometry.

The Arduino adaptive-PD paper (section 3.1, Fig. 3) low-passes the accelerometer's tilt, high-passes
the integrated
gyro rate and adds them; in discrete form, with its eq. 2 coefficient ``a = tau / (tau + dt)``::

    phi_hat(k) = a * (phi_hat(k-1) + gyro(k) * dt) + (1 - a) * phi_acc(k)
    phi_acc    = atan2(-accel_forward, accel_up)            (docs/internal-contracts.md)

``tau`` (s) is the crossover time constant: slower tilt changes come from the accelerometer, faster
ones from the gyro. Larger ``a`` (longer ``tau``) rejects more of the accelerometer's disturbance
(the body's own linear acceleration, noise), but lets a gyro bias ``b`` leave a steady error ``a dt
b / (1 - a) = tau b`` and corrects an initial or drift error more slowly; with a band-limited gyro
it also lags more. The Arduino adaptive-PD paper compared a in {0.90, 0.85, 0.80, 0.75} and chose
0.80.

Wheel odometry (contract: encoders read each wheel's angle *relative to the body*, relative =
absolute - phi; absolute spin rate = v/R -/+ L psi_dot/R for left/right)::

    x   = R/2 (th_L + th_R) + R phi          (absolute wheel angle = relative + phi)
    psi = R/(2L) (th_R - th_L)               (phi cancels)
    v   = low-pass( R/2 (d th_L + d th_R)/dt + R phi_dot ),  psi_dot = low-pass(d psi / dt)
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from twipkit.errors import ConfigError
from twipkit.estimation.base import BuiltinEstimator
from twipkit.validation import check_number

if TYPE_CHECKING:
    from twipkit.params import RobotParams

__all__ = [
    "ComplementaryEstimator",
    "ComplementaryFilter",
    "TiltOdometryEstimator",
    "WheelOdometry",
    "complementary_coefficient",
    "complementary_time_constant",
    "tilt_from_accelerometer",
]


def tilt_from_accelerometer(accel_forward: np.ndarray, accel_up: np.ndarray) -> np.ndarray:
    """Static tilt from an accelerometer's specific force, rad.

    At rest tilted forward by phi the accelerometer reads ``accel_forward = -g sin(phi)``,
    ``accel_up = g cos(phi)`` (docs/internal-contracts.md), so ``phi = atan2(-accel_forward,
    accel_up)``. Any linear acceleration of the sensor corrupts it (the Arduino adaptive-PD paper,
    Fig. 2).

    Parameters
    ----------
    accel_forward, accel_up : array_like
        Specific force along the body's forward and up axes, m/s^2.

    Returns
    -------
    numpy.ndarray
        Tilt, rad, positive leaning forward.
    """
    return np.arctan2(-np.asarray(accel_forward, dtype=float),
                      np.asarray(accel_up, dtype=float))


def complementary_coefficient(*, tau: float, dt: float) -> float:
    """The Arduino adaptive-PD paper, eq. 2: ``a = tau / (tau + dt)`` (tau and dt in s)."""
    tau = check_number(tau, "complementary filter time constant tau (s)", positive=True)
    dt = check_number(dt, "sample period dt (s)", positive=True)
    return tau / (tau + dt)


def complementary_time_constant(*, a: float, dt: float) -> float:
    """Inverse of eq. 2: ``tau = a dt / (1 - a)``, s."""
    a = float(a)
    if not (math.isfinite(a) and 0 < a < 1):
        raise ConfigError(f"complementary filter coefficient a must be in (0, 1); got {a!r}")
    return a * check_number(dt, "sample period dt (s)", positive=True) / (1.0 - a)


class ComplementaryFilter:
    """The complementary filter for tilt (the Arduino adaptive-PD paper, section 3.1, eq. 2):
    its settings (the law runs compiled in the engine, as part of
    :class:`ComplementaryEstimator`).

    Give exactly one of ``a`` or ``tau``.

    Parameters
    ----------
    dt : float
        Sample period, s.
    a : float, optional
        Filter coefficient in (0, 1) (the Arduino adaptive-PD paper: 0.80).
    tau : float, optional
        Time constant, s; ``a = tau / (tau + dt)``.

    Notes
    -----
    On each robot's first tick the estimate is seeded with the absolute angle (the
    accelerometer's), as firmware does at power-up.
    """

    def __init__(self, *, dt: float, a: float | None = None, tau: float | None = None) -> None:
        self.dt = check_number(dt, "sample period dt (s)", positive=True)
        if (a is None) == (tau is None):
            raise ConfigError("give the complementary filter exactly one of a (coefficient) "
                              f"or tau (time constant, s); got a={a!r}, tau={tau!r}")
        if a is None:
            self.a = complementary_coefficient(tau=tau, dt=self.dt)
        else:
            self.a = float(a)
            if not (math.isfinite(self.a) and 0 < self.a < 1):
                raise ConfigError(f"complementary filter coefficient a must be in (0, 1); "
                                  f"got {a!r}")
        self.tau = complementary_time_constant(a=self.a, dt=self.dt)


class WheelOdometry:
    """Wheel encoders (angles relative to the body) to x, v, psi, psi_dot: the settings (the
    law runs compiled in the engine, as part of the tilt-filter estimators).

    Parameters
    ----------
    dt : float
        Sample period, s.
    wheel_radius : float
        R, m.
    half_track : float
        L, half the distance between the wheels, m.
    rate_tau : float, optional
        Time constant of the first-order low-pass on the differenced rates, s (smooths the
        encoders' quantisation); None or 0 for the raw difference.

    Notes
    -----
    Geometry (module docstring): ``x = R/2 (th_L + th_R) + R phi``, ``psi = R/(2L) (th_R -
    th_L)``. ``v`` differences the encoder part and adds ``R phi_dot`` (from the gyro) rather
    than differencing the tilt estimate. On the first tick the differenced rates are 0.
    """

    def __init__(self, *, dt: float, wheel_radius: float, half_track: float,
                 rate_tau: float | None = None) -> None:
        self.dt = check_number(dt, "sample period dt (s)", positive=True)
        self.radius = check_number(wheel_radius, "wheel_radius R (m)", positive=True)
        self.half_track = check_number(half_track, "half_track L (m)", positive=True)
        if rate_tau is None or rate_tau == 0:
            self.rate_tau = 0.0
        else:
            self.rate_tau = check_number(rate_tau, "rate_tau (s)", positive=True)
        # first-order low-pass y += beta (raw - y), the backward-Euler discretisation
        self.beta = self.dt / (self.rate_tau + self.dt)


class TiltOdometryEstimator(BuiltinEstimator):
    """Shared frame of the tilt-filter estimators: a tilt filter plus wheel odometry.

    Subclasses own ``self.filter``, the tilt filter's description (None: no tilt filter, as
    :class:`~twipkit.estimation.direct.DirectEstimator`). Everything else -- which
    measurements are read, the odometry's settings, resetting -- is here, once. The law
    runs compiled in the engine (:func:`twipkit.sim.engine.laws.tilt_odometry`:
    :class:`~twipkit.estimation.base.BuiltinEstimator`).

    Parameters
    ----------
    dt : float
        Sample period, s.
    tilt_source : {"accelerometer", "tilt"}
        Absolute angle fed to the filter: :func:`tilt_from_accelerometer` of ``accel_forward``
        and ``accel_up``, or an inclinometer's ``tilt``.
    wheel_radius, half_track : float, optional
        R and L, m; required with ``encoders=True``.
    encoders : bool
        True (default): read ``wheel_left`` and ``wheel_right`` for x, v, psi, psi_dot. False:
        those four entries of the estimate are 0 (psi_dot from ``gyro_yaw`` if
        ``yaw_rate="gyro"``); a balance-only PID reads only phi (and phi_dot).
    yaw_rate : {"encoders", "gyro"}
        psi_dot from differenced encoders or from ``gyro_yaw``.
    rate_tau : float, optional
        Low-pass time constant of the differenced encoder rates, s (:class:`WheelOdometry`).
    """

    filter: Any = None

    def __init__(self, *, dt: float,
                 tilt_source: Literal["accelerometer", "tilt"] = "accelerometer",
                 wheel_radius: float | None = None, half_track: float | None = None,
                 encoders: bool = True, yaw_rate: Literal["encoders", "gyro"] = "encoders",
                 rate_tau: float | None = None) -> None:
        super().__init__(dt=dt)
        if tilt_source not in ("accelerometer", "tilt"):
            raise ConfigError(f"tilt_source must be 'accelerometer' or 'tilt'; got "
                              f"{tilt_source!r}")
        if yaw_rate not in ("encoders", "gyro"):
            raise ConfigError(f"yaw_rate must be 'encoders' or 'gyro'; got {yaw_rate!r}")
        self.tilt_source = tilt_source
        self.yaw_rate = yaw_rate
        self.encoders = bool(encoders)
        self.odometry: WheelOdometry | None = None
        if self.encoders:
            if wheel_radius is None or half_track is None:
                raise ConfigError("wheel odometry needs wheel_radius and half_track (m); got "
                                  f"wheel_radius={wheel_radius!r}, half_track={half_track!r} "
                                  "(or pass encoders=False)")
            self.odometry = WheelOdometry(dt=self.dt, wheel_radius=wheel_radius,
                                          half_track=half_track, rate_tau=rate_tau)

    @property
    def required_measurements(self) -> tuple[str, ...]:
        """Measurement keys read by :meth:`update`."""
        keys = ["gyro_pitch"]
        keys += ["accel_forward", "accel_up"] if self.tilt_source == "accelerometer" else ["tilt"]
        if self.encoders:
            keys += ["wheel_left", "wheel_right"]
        if self.yaw_rate == "gyro":
            keys.append("gyro_yaw")
        return tuple(keys)

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        out = super().describe()
        out.update({"tilt_source": self.tilt_source, "encoders": self.encoders,
                    "yaw_rate": self.yaw_rate})
        if self.odometry is not None:
            out.update({"wheel_radius": self.odometry.radius,
                        "half_track": self.odometry.half_track,
                        "rate_tau": self.odometry.rate_tau})
        return out


class ComplementaryEstimator(TiltOdometryEstimator):
    """Full state estimate from the Arduino adaptive-PD robot's sensors.

    Complementary-filtered tilt, the gyro's tilt rate, wheel odometry; the sensor options are
    those of :class:`TiltOdometryEstimator`.

    Parameters
    ----------
    dt : float
        Sample period, s.
    a, tau : float, optional
        Complementary filter coefficient or time constant (s); exactly one (the Arduino adaptive-PD
        paper: a = 0.8).
    **options
        ``tilt_source``, ``wheel_radius``, ``half_track``, ``encoders``, ``yaw_rate``,
        ``rate_tau`` (:class:`TiltOdometryEstimator`).

    Notes
    -----
    ``phi_dot`` is the gyro reading itself (a gyro bias passes straight through; the
    Kalman filter in :mod:`twipkit.estimation.kalman` estimates it).
    """

    kind = "complementary"

    def __init__(self, *, dt: float, a: float | None = None, tau: float | None = None,
                 **options: Any) -> None:
        super().__init__(dt=dt, **options)
        self.filter = ComplementaryFilter(dt=self.dt, a=a, tau=tau)
        self.reset(1)

    @classmethod
    def from_params(cls, params: RobotParams, *, dt: float, a: float | None = None,
                    tau: float | None = None, **options: Any) -> ComplementaryEstimator:
        """Build from a :class:`twipkit.params.RobotParams` (its wheel radius and half track)."""
        return cls(dt=dt, a=a, tau=tau, wheel_radius=params.wheel_radius,
                   half_track=params.half_track, **options)

    @property
    def a(self) -> float:
        """Filter coefficient (eq. 2)."""
        return self.filter.a

    @property
    def tau(self) -> float:
        """Filter time constant, s."""
        return self.filter.tau

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        out = super().describe()
        out.update({"a": self.a, "tau": self.tau})
        return out
