"""The one estimator interface: sensor measurements in, state estimate out.

An estimator is a discrete-time system that runs at a fixed rate (docs/internal-contracts.md)::

    est.reset(batch=N)                             # clear internal state for N robots
    x_hat = est.update(t, measurements, command)   # once per tick

* ``measurements``: ``dict[str, numpy.ndarray]``, each array shape (N,), keys from
  :data:`MEASUREMENT_NAMES` (present only if that sensor is fitted; units in the contract).
* ``command``: shape (N, 2), the (left, right) command in the robot's input unit that was held
  over the interval ending at ``t`` (the previous controller tick's output; zeros on the first
  tick). Estimators that do not use a model ignore it.
* returns: shape (N, 6), the state estimate in :data:`twipkit.STATE_NAMES` order, SI units.

That protocol is for estimators of one's own (the engine calls their ``update`` once per
tick). The built-in estimators (:class:`BuiltinEstimator`: complementary, Kalman tilt,
direct, the LQG observer) describe their law and the arrays it needs; the law exists once,
compiled, in :mod:`twipkit.sim.engine`: ``simulate`` and the ``Stepper`` run it,
``twipkit.sim.engine.estimate_offline(estimator, readings)`` runs it on a recorded series and
``twipkit.sim.engine.EstimatorSteps(estimator, batch=N).update(t, measurements, command)``
a tick at a time.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from twipkit.errors import ConfigError, SimulationError
from twipkit.names import N_INPUTS

__all__ = ["MEASUREMENT_NAMES", "MEASUREMENT_UNITS", "BuiltinEstimator", "Estimator",
           "check_command",
           "check_measurements", "check_sensor_names"]

MEASUREMENT_UNITS: dict[str, str] = {
    "accel_forward": "m/s^2",
    "accel_up": "m/s^2",
    "gyro_pitch": "rad/s",
    "gyro_yaw": "rad/s",
    "tilt": "rad",
    "wheel_left": "rad",
    "wheel_right": "rad",
}
"""Units of each measurement key (docs/internal-contracts.md, "Measurements")."""

MEASUREMENT_NAMES: tuple[str, ...] = tuple(MEASUREMENT_UNITS)
"""Every measurement key a sensor may provide."""


def check_sensor_names(names: Iterable[str], *, what: str = "sensors") -> tuple[str, ...]:
    """Validate a list of measurement keys; returns it as a tuple."""
    names = tuple(names)
    unknown = [name for name in names if name not in MEASUREMENT_UNITS]
    if unknown:
        raise ConfigError(f"{what} must be measurement names from {list(MEASUREMENT_NAMES)}; "
                          f"got unknown {unknown}")
    return names


def check_measurements(measurements: Mapping[str, Any], required: Iterable[str],
                       batch: int) -> dict[str, np.ndarray]:
    """Validate the measurements an estimator needs.

    Parameters
    ----------
    measurements : mapping of str to array_like
        The tick's measurements.
    required : iterable of str
        Keys this estimator reads.
    batch : int
        Number of robots the estimator was reset for.

    Returns
    -------
    dict of str to numpy.ndarray
        The required keys as float arrays of shape (batch,).
    """
    if not isinstance(measurements, Mapping):
        raise ConfigError(f"measurements must be a dict of sensor name -> array (N,); got "
                          f"{type(measurements).__name__}")
    required = tuple(required)
    missing = [name for name in required if name not in measurements]
    if missing:
        raise ConfigError(f"estimator needs measurements {list(required)}; missing {missing} "
                          f"(given {sorted(measurements)})")
    out: dict[str, np.ndarray] = {}
    for name in required:
        value = np.asarray(measurements[name], dtype=float)
        if value.ndim == 0:
            value = np.full(batch, float(value))
        if value.shape != (batch,):
            raise ConfigError(f"measurement {name!r} must have shape ({batch},) (one value per "
                              f"robot); got {value.shape}")
        out[name] = value
    return out


def check_command(command: ArrayLike | None, batch: int) -> np.ndarray:
    """Validate a (batch, 2) command; None means zeros."""
    if command is None:
        return np.zeros((batch, N_INPUTS))
    u = np.asarray(command, dtype=float)
    if u.ndim == 1 and u.shape[0] == N_INPUTS:
        u = np.broadcast_to(u, (batch, N_INPUTS))
    if u.shape != (batch, N_INPUTS):
        raise ConfigError(f"command must have shape ({batch}, {N_INPUTS}) (left, right per "
                          f"robot); got {u.shape}")
    return u


class Estimator(ABC):
    """Base class of discrete-time state estimators.

    Attributes
    ----------
    dt : float
        Sample period, s; :meth:`update` is called once every ``dt``.
    kind : str
        Short name of the estimator kind.
    batch : int
        Number of robots since the last :meth:`reset`.
    """

    kind: str = "estimator"

    def __init__(self, *, dt: float) -> None:
        try:
            ok = bool(np.isfinite(dt) and dt > 0)
        except TypeError:
            ok = False
        if not ok:
            raise ConfigError(f"estimator sample period dt must be a positive number of "
                              f"seconds; got {dt!r}")
        self.dt = float(dt)
        self.batch = 0

    @property
    def required_measurements(self) -> tuple[str, ...]:
        """Measurement keys :meth:`update` reads."""
        return ()

    def reset(self, batch: int = 1) -> None:
        """Clear internal state (filters, memory) for ``batch`` robots."""
        if int(batch) < 1:
            raise ConfigError(f"batch must be a positive number of robots; got {batch}")
        self.batch = int(batch)

    @abstractmethod
    def update(self, t: float, measurements: Mapping[str, np.ndarray],
               command: np.ndarray | None) -> np.ndarray:
        """One tick at time ``t`` (s); returns the (N, 6) state estimate."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready description of the estimator's settings."""
        return {"kind": self.kind, "dt": self.dt,
                "measurements": list(self.required_measurements)}


class BuiltinEstimator(Estimator):
    """Base class of the built-in estimators: a validated description of a law that the
    engine runs compiled (module docstring); it has no per-tick code of its own."""

    def update(self, t: float, measurements: Mapping[str, np.ndarray],
               command: np.ndarray | None) -> np.ndarray:
        """Not here: the law runs compiled (module docstring).

        Raises
        ------
        SimulationError
            Always, naming ``twipkit.sim.engine.EstimatorSteps`` and
            ``estimate_offline``, which run this estimator's compiled law.
        """
        raise SimulationError(f"{type(self).__name__} describes a compiled law and has no "
                              f"update of its own: run it with twipkit.sim.engine.simulate "
                              f"or Stepper, on recorded readings with "
                              f"twipkit.sim.engine.estimate_offline(estimator, readings), or "
                              f"a tick at a time with twipkit.sim.engine.EstimatorSteps("
                              f"estimator, batch=N).update(t, measurements, command)")
