"""Kalman filters: tilt with gyro bias, and a full-state observer on a linear model (LQG).

Tilt and gyro bias (two states, the gyro as the input, an absolute angle as the measurement)::

    phi(k) = phi(k-1) + dt (gyro(k) - b(k-1)) + w_phi     w_phi ~ N(0, dt^2 gyro_variance)
    b(k)   = b(k-1) + w_b                                 w_b   ~ N(0, dt bias_walk)
    z(k)   = phi(k) + n                                   n     ~ N(0, angle_variance)

Full-state observer: the continuous :class:`~twipkit.model.linear.LinearModel` is discretised
by zero-order hold at the estimator's dt (the command is held between ticks, as the simulator
and firmware hold it), and a steady-state (stationary gain) Kalman filter runs on it in
predictor-corrector form::

    x^-(k) = Ad x^+(k-1) + Bd (u(k-1) - u_op)       (the command held over the last tick)
    x^+(k) = x^-(k) + K (y(k) - C x^-(k)),    K = P C^T (C P C^T + R)^-1

with P the stabilising solution of the discrete algebraic Riccati equation. Measured outputs
follow from the sensors fitted (docs/internal-contracts.md):

=====================  ========  =========================================================
sensors                output    C row (the measurement)
=====================  ========  =========================================================
wheel_left+right       x         ``x - R phi`` = R/2 (th_L + th_R): encoders turn with the
                                 body, so their mean misses the R phi of the tilt
wheel_left+right       psi       ``psi`` = R/(2L) (th_R - th_L)
gyro_pitch             phi_dot   ``phi_dot``
gyro_yaw               psi_dot   ``psi_dot``
tilt, or accel_*       phi       ``phi`` (inclinometer, else atan2(-accel_forward, accel_up))
=====================  ========  =========================================================
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import scipy.linalg

from twipkit.errors import ConfigError, DesignError
from twipkit.estimation.base import BuiltinEstimator, check_sensor_names
from twipkit.estimation.complementary import (
    TiltOdometryEstimator,
)
from twipkit.model.linear import LinearModel, discretize_zoh, observability_report
from twipkit.names import N_STATES, STATE_INDEX, STATE_NAMES
from twipkit.validation import check_number

__all__ = [
    "KalmanTiltEstimator",
    "LinearKalmanObserver",
    "TiltBiasKalman",
    "encoder_variance",
    "odometry_variances",
    "outputs_for_sensors",
]


def encoder_variance(counts_per_rev: int) -> float:
    """Variance of an encoder's quantisation error, rad^2: ``(2 pi / counts)^2 / 12``."""
    counts = check_number(counts_per_rev, "counts_per_rev", positive=True)
    return (2.0 * math.pi / counts) ** 2 / 12.0


def odometry_variances(*, counts_per_rev: int, wheel_radius: float,
                       half_track: float) -> dict[str, float]:
    """Variances of the encoder outputs ``x`` (m^2) and ``psi`` (rad^2) from quantisation.

    With independent errors of variance s^2 per wheel: var(R/2 (th_L + th_R)) = R^2 s^2 / 2,
    var(R/(2L) (th_R - th_L)) = R^2 s^2 / (2 L^2).
    """
    s2 = encoder_variance(counts_per_rev)
    R = check_number(wheel_radius, "wheel_radius (m)", positive=True)
    L = check_number(half_track, "half_track (m)", positive=True)
    return {"x": R * R * s2 / 2.0, "psi": R * R * s2 / (2.0 * L * L)}


# ---------------------------------------------------------------------------- tilt + bias
class TiltBiasKalman:
    """Batch Kalman filter for tilt and gyro bias (states phi, b).

    Parameters
    ----------
    dt : float
        Sample period, s.
    gyro_variance : float
        Variance of one gyro sample's white noise, (rad/s)^2.
    bias_walk : float
        Intensity of the gyro bias random walk, (rad/s)^2 per s: the bias variance grows by
        ``bias_walk * dt`` each tick. Must be positive (a zero value freezes the bias
        estimate once converged).
    angle_variance : float
        Variance of the absolute tilt measurement (accelerometer angle or inclinometer), rad^2.
        For an accelerometer, include the body's linear acceleration as "noise".
    initial_angle_variance : float
        Prior variance of phi at the first tick, rad^2 (default (10 deg)^2).
    initial_bias_variance : float
        Prior variance of b, (rad/s)^2 (default (5 deg/s)^2).

    Notes
    -----
    The settings of the filter; the law runs compiled in the engine, as part of
    :class:`KalmanTiltEstimator`. Its first tick seeds phi with the measured angle and b
    with 0.
    """

    def __init__(self, *, dt: float, gyro_variance: float, bias_walk: float,
                 angle_variance: float, initial_angle_variance: float = (10 * math.pi / 180) ** 2,
                 initial_bias_variance: float = (5 * math.pi / 180) ** 2) -> None:
        self.dt = check_number(dt, "sample period dt (s)", positive=True)
        self.gyro_variance = check_number(gyro_variance, "gyro_variance ((rad/s)^2)",
                                          non_negative=True)
        self.bias_walk = check_number(bias_walk, "bias_walk ((rad/s)^2/s)", positive=True)
        self.angle_variance = check_number(angle_variance, "angle_variance (rad^2)",
                                           positive=True)
        self.P0 = np.diag([
            check_number(initial_angle_variance, "initial_angle_variance", non_negative=True),
            check_number(initial_bias_variance, "initial_bias_variance", non_negative=True)])
        dt = self.dt
        self.F = np.array([[1.0, -dt], [0.0, 1.0]])
        self.Q = np.diag([dt * dt * self.gyro_variance, dt * self.bias_walk])


class KalmanTiltEstimator(TiltOdometryEstimator):
    """Full state estimate: Kalman tilt and gyro bias, bias-corrected tilt rate, odometry.

    Parameters
    ----------
    dt : float
        Sample period, s.
    gyro_variance, bias_walk, angle_variance : float
        Noise model, see :class:`TiltBiasKalman` ((rad/s)^2, (rad/s)^2/s, rad^2).
    **options
        ``tilt_source``, ``wheel_radius``, ``half_track``, ``encoders``, ``yaw_rate``,
        ``rate_tau`` (:class:`~twipkit.estimation.complementary.TiltOdometryEstimator`).

    Notes
    -----
    ``phi_dot`` is reported as ``gyro_pitch - b_hat``.
    """

    kind = "kalman_tilt"

    def __init__(self, *, dt: float, gyro_variance: float, bias_walk: float,
                 angle_variance: float, **options: Any) -> None:
        super().__init__(dt=dt, **options)
        self.filter = TiltBiasKalman(dt=self.dt, gyro_variance=gyro_variance,
                                     bias_walk=bias_walk, angle_variance=angle_variance)
        self.reset(1)

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        out = super().describe()
        out.update({"gyro_variance": self.filter.gyro_variance,
                    "bias_walk": self.filter.bias_walk,
                    "angle_variance": self.filter.angle_variance})
        return out


# ---------------------------------------------------------------------------- full state
def outputs_for_sensors(sensors: Iterable[str]) -> tuple[tuple[str, ...], dict[str, str]]:
    """Measured outputs (state names, STATE_NAMES order) from the fitted sensors.

    Returns the outputs and, for ``phi``, which source is used (``"tilt"`` or
    ``"accelerometer"``) under key ``"phi"``.
    """
    sensors = set(check_sensor_names(sensors, what="observer sensors"))
    outputs: set[str] = set()
    source: dict[str, str] = {}
    wheels = {"wheel_left", "wheel_right"} & sensors
    if len(wheels) == 1:
        raise ConfigError("the observer needs both wheel encoders for x and psi; got only "
                          f"{sorted(wheels)}")
    if wheels:
        outputs |= {"x", "psi"}
    if "gyro_pitch" in sensors:
        outputs.add("phi_dot")
    if "gyro_yaw" in sensors:
        outputs.add("psi_dot")
    accel = {"accel_forward", "accel_up"} & sensors
    if "tilt" in sensors:
        outputs.add("phi")
        source["phi"] = "tilt"
    elif len(accel) == 2:
        outputs.add("phi")
        source["phi"] = "accelerometer"
    elif accel:
        raise ConfigError("an accelerometer tilt needs both accel_forward and accel_up; got "
                          f"only {sorted(accel)}")
    if not outputs:
        raise ConfigError(f"the observer needs at least one sensor; got {sorted(sensors)}")
    return tuple(name for name in STATE_NAMES if name in outputs), source


class LinearKalmanObserver(BuiltinEstimator):
    """Steady-state discrete Kalman filter on a linear model: the "E" of LQG.

    Parameters
    ----------
    model : LinearModel
        Continuous model (A, B), discretised by zero-order hold at ``dt``; for a Jacobian
        model the estimate is ``x_op + dx`` and the command enters as ``u - u_op``.
    dt : float
        Sample period, s.
    sensors : sequence of str
        Measurement keys fitted, e.g. ``("wheel_left", "wheel_right", "gyro_pitch",
        "tilt")``; they choose the outputs (module docstring table).
    process_covariance : numpy.ndarray (6, 6) or mapping of state name to variance
        Discrete process noise covariance Q added per tick, in state units squared (m^2,
        (m/s)^2, rad^2, (rad/s)^2); a mapping gives the diagonal (missing names 0).
    measurement_variance : mapping of output name to variance
        Variance of each output's measurement: ``x`` m^2 (of R/2 (th_L + th_R), see
        :func:`odometry_variances`), ``psi`` rad^2, ``phi`` rad^2, ``phi_dot`` and
        ``psi_dot`` (rad/s)^2. One entry for every output, no others.
    wheel_radius, half_track : float, optional
        R and L, m; required with encoders (a published linear model has no geometry).
    initial_state : numpy.ndarray (6,), optional
        Estimate before the first measurement (default: the operating point).

    Raises
    ------
    DesignError
        The outputs leave the model unobservable, or the Riccati equation has no stabilising
        solution (e.g. process noise that cannot reach a marginal mode).

    Attributes
    ----------
    outputs : tuple of str
        Measured outputs, STATE_NAMES order.
    Ad, Bd, C : numpy.ndarray
        Discrete model and output matrix.
    gain : numpy.ndarray (6, p)
        Stationary Kalman gain K.
    covariance : numpy.ndarray (6, 6)
        Stationary a-priori error covariance P.
    poles : numpy.ndarray
        Eigenvalues of the estimation error dynamics ``(I - K C) Ad`` (inside the unit circle).
    """

    kind = "linear_kalman"

    def __init__(self, *, model: LinearModel, dt: float, sensors: Sequence[str],
                 process_covariance: np.ndarray | Mapping[str, float],
                 measurement_variance: Mapping[str, float], wheel_radius: float | None = None,
                 half_track: float | None = None,
                 initial_state: np.ndarray | None = None) -> None:
        super().__init__(dt=dt)
        for attr in ("A", "B", "operating_input", "state_vector"):
            if not hasattr(model, attr):
                raise ConfigError(f"model must be a LinearModel; got {type(model).__name__}")
        self.model = model
        self.sensors = check_sensor_names(sensors, what="observer sensors")
        self.outputs, self._source = outputs_for_sensors(self.sensors)
        n = N_STATES
        uses_encoders = "x" in self.outputs
        if uses_encoders:
            if wheel_radius is None or half_track is None:
                raise ConfigError("encoder outputs need wheel_radius and half_track (m); got "
                                  f"wheel_radius={wheel_radius!r}, half_track={half_track!r}")
            self.wheel_radius = check_number(wheel_radius, "wheel_radius (m)", positive=True)
            self.half_track = check_number(half_track, "half_track (m)", positive=True)
        else:
            self.wheel_radius = self.half_track = None
        C = np.zeros((len(self.outputs), n))
        for row, name in enumerate(self.outputs):
            C[row, STATE_INDEX[name]] = 1.0
            if name == "x":
                C[row, STATE_INDEX["phi"]] = -self.wheel_radius   # encoders turn with the body
        self.C = C
        self.Ad, self.Bd = discretize_zoh(model.A, model.B, self.dt)
        # the sampled pair is the one the observer runs on; it cannot be observable when the
        # continuous pair is not (an unobservable eigenvector v of A, C v = 0, is one of
        # Ad = exp(A dt) too), so this one test covers both
        rank = observability_report(self.Ad, C).rank
        if rank < n:
            raise DesignError(
                f"the state observer cannot be designed: measuring {list(self.outputs)} "
                f"(from sensors {list(self.sensors)}) leaves the model of "
                f"{getattr(model, 'robot', '?')!r} unobservable (observability rank {rank} of "
                f"{n}); add sensors that measure the missing states (encoders give x and psi, "
                "a tilt sensor or accelerometer phi, gyros the rates)")
        self.Q = self._process(process_covariance)
        self.R = self._measurement(measurement_variance)
        try:
            P = scipy.linalg.solve_discrete_are(self.Ad.T, C.T, self.Q, self.R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise DesignError(f"the observer's Riccati equation has no stabilising solution "
                              f"for outputs {list(self.outputs)} ({exc}); give every state "
                              "some process variance") from None
        S = C @ P @ C.T + self.R
        self.covariance = P
        self.gain = np.linalg.solve(S, C @ P).T          # K = P C^T S^-1
        self.poles = np.linalg.eigvals((np.eye(n) - self.gain @ C) @ self.Ad)
        if not np.all(np.isfinite(self.gain)) or np.max(np.abs(self.poles)) >= 1.0:
            raise DesignError(f"the observer for outputs {list(self.outputs)} is not stable "
                              f"(largest |pole| {np.max(np.abs(self.poles)):.6g})")
        self._x_op = model.state_vector()
        self._u_op = np.asarray(model.operating_input, dtype=float)
        if initial_state is None:
            self._initial = np.zeros(n)
        else:
            init = np.asarray(initial_state, dtype=float)
            if init.shape != (n,) or not np.all(np.isfinite(init)):
                raise ConfigError(f"initial_state must be {n} finite numbers in STATE_NAMES "
                                  f"order; got shape {init.shape}")
            self._initial = init - self._x_op
        self.reset(1)

    def _process(self, value: np.ndarray | Mapping[str, float]) -> np.ndarray:
        n = N_STATES
        if isinstance(value, Mapping):
            unknown = [name for name in value if name not in STATE_INDEX]
            if unknown:
                raise ConfigError(f"process_covariance names must be state names "
                                  f"{list(STATE_NAMES)}; got unknown {unknown}")
            Q = np.zeros((n, n))
            for name, var in value.items():
                Q[STATE_INDEX[name], STATE_INDEX[name]] = check_number(
                    var, f"process variance of {name!r}", non_negative=True)
            return Q
        Q = np.asarray(value, dtype=float)
        if Q.shape != (n, n) or not np.all(np.isfinite(Q)):
            raise ConfigError(f"process_covariance must be a finite ({n}, {n}) matrix or a "
                              f"mapping of state name to variance; got shape {Q.shape}")
        if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(0.5 * (Q + Q.T))) < -1e-12 * (
                1.0 + np.max(np.abs(Q))):
            raise ConfigError("process_covariance must be symmetric positive semi-definite; "
                              f"got eigenvalues {np.linalg.eigvals(Q)}")
        return 0.5 * (Q + Q.T)

    def _measurement(self, value: Mapping[str, float]) -> np.ndarray:
        if not isinstance(value, Mapping):
            raise ConfigError("measurement_variance must be a mapping of output name to "
                              f"variance for {list(self.outputs)}; got {type(value).__name__}")
        missing = [name for name in self.outputs if name not in value]
        extra = [name for name in value if name not in self.outputs]
        if missing or extra:
            raise ConfigError(f"measurement_variance needs exactly the outputs "
                              f"{list(self.outputs)}; missing {missing}, not measured {extra}")
        return np.diag([check_number(value[name], f"measurement variance of {name!r}",
                                     positive=True) for name in self.outputs])

    @property
    def required_measurements(self) -> tuple[str, ...]:
        """Measurement keys read by :meth:`update`."""
        keys: list[str] = []
        if "x" in self.outputs:
            keys += ["wheel_left", "wheel_right"]
        if "phi_dot" in self.outputs:
            keys.append("gyro_pitch")
        if "psi_dot" in self.outputs:
            keys.append("gyro_yaw")
        if "phi" in self.outputs:
            keys += ["tilt"] if self._source["phi"] == "tilt" else ["accel_forward", "accel_up"]
        return tuple(keys)

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings: outputs, gain and error poles."""
        out = super().describe()
        out.update({"outputs": list(self.outputs), "gain": self.gain.tolist(),
                    "poles": [[float(p.real), float(p.imag)] for p in self.poles]})
        return out
