"""An estimator run on given readings: the engine's compiled estimator law, offline.

:func:`estimate_offline` feeds recorded (or made-up) sensor readings, tick by tick, to an
estimator, and returns its estimates: the same compiled law functions
(:func:`~twipkit.sim.engine.laws.tilt_odometry`, :func:`~twipkit.sim.engine.laws.linear_observer`)
the tick loop runs inside :func:`~twipkit.sim.engine.simulate`, with the same array set-up.
For filter studies on logged data, and for comparing an estimator with firmware on the
same readings.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numba import njit

from twipkit.errors import SimulationError
from twipkit.sim.engine import codes, laws
from twipkit.sim.engine import layout as L
from twipkit.sim.engine.laws import FASTMATH

__all__ = ["estimate_offline"]


@njit(cache=True, fastmath=FASTMATH)
def estimate_ticks(code: int, RD: np.ndarray, U: np.ndarray, EC: np.ndarray,
                   ES: np.ndarray, outputs: np.ndarray, Ad: np.ndarray, Bd: np.ndarray,
                   Cm: np.ndarray, Kg: np.ndarray, ox_op: np.ndarray, ou_op: np.ndarray,
                   out: np.ndarray) -> None:
    """Every robot's estimator over every tick: ``out[i, k]`` (6,) from the readings
    ``RD[i, k]`` (layout.M_* order) and the command ``U[i, k]`` held before tick k, the
    estimator's state in ``ES[i]`` (the arrays of :func:`twipkit.sim.engine.run`'s
    estimator set-up, as the tick kernel gets them)."""
    for i in range(RD.shape[0]):
        for k in range(RD.shape[1]):
            if code == L.EST_TILT:
                laws.tilt_odometry(RD[i, k], EC, ES[i], out[i, k])
            else:
                laws.linear_observer(RD[i, k], U[i, k], EC, outputs, Ad, Bd, Cm, Kg, ox_op,
                                     ou_op, ES[i], out[i, k])


class _Keys:
    """What the estimator set-up reads of a sensor suite: the keys the readings have."""

    def __init__(self, keys: tuple[str, ...]) -> None:
        self.keys = keys


def estimate_offline(estimator: Any, readings: Mapping[str, Any],
                     commands: Any = None) -> np.ndarray:
    """Run ``estimator`` on given sensor readings; its state estimate at every tick.

    Tick k is at ``t = k * estimator.dt``; the estimator is reset for the N robots first
    and starts fresh at tick 0, as in :func:`~twipkit.sim.engine.simulate`. A built-in
    estimator runs its compiled
    law (the code :func:`~twipkit.sim.engine.simulate` runs); an estimator of one's own
    (an :class:`~twipkit.estimation.base.Estimator` subclass without a compiled law) has
    its ``reset`` and ``update`` called once per tick instead.

    Parameters
    ----------
    estimator : Estimator
        The estimator (:mod:`twipkit.estimation`, or one built by
        :func:`twipkit.control.factory.build_estimator`).
    readings : mapping of str to array_like (T,) or (N, T)
        The readings at each tick, one series per measurement key
        (:data:`twipkit.estimation.base.MEASUREMENT_NAMES`, in their units: m/s^2, rad/s,
        rad); every key the estimator reads must be there, all of the same shape: T ticks,
        for one robot or N.
    commands : array_like (T, 2) or (N, T, 2), optional
        The command held over the interval ending at each tick (the previous tick's,
        robot input unit: N m or V; zeros for tick 0), for estimators that use a model
        (the LQG observer); zeros by default.

    Returns
    -------
    numpy.ndarray (T, 6) or (N, T, 6)
        The estimates, ``STATE_NAMES`` order, SI units; (T, 6) for readings of shape (T,).

    Raises
    ------
    SimulationError
        Readings of mixed or bad shapes, not finite, missing a key the estimator reads,
        or commands of the wrong shape.

    Examples
    --------
    The complementary filter of the Arduino adaptive-PD paper (a = 0.98, no encoders) on a
    robot held still at 0.1 rad:

    >>> import numpy as np
    >>> from twipkit.estimation.complementary import ComplementaryEstimator
    >>> est = ComplementaryEstimator(dt=0.01, a=0.98, encoders=False)
    >>> g, phi = 9.81, 0.1
    >>> x = estimate_offline(est, {"accel_forward": np.full(50, -g * np.sin(phi)),
    ...                            "accel_up": np.full(50, g * np.cos(phi)),
    ...                            "gyro_pitch": np.zeros(50)})
    >>> x.shape, round(float(x[-1, 4]), 12)
    ((50, 6), 0.1)
    """
    from twipkit.estimation.base import Estimator
    from twipkit.sim.engine.run import _MEAS_NAMES, _estimator_setup

    if not isinstance(estimator, Estimator):
        raise SimulationError(f"estimator must be an Estimator (twipkit.estimation); got "
                              f"{type(estimator).__name__}")
    if not isinstance(readings, Mapping) or not readings:
        raise SimulationError("readings must be a non-empty dict of measurement key -> "
                              "array (T,) or (N, T)")
    unknown = sorted(set(readings) - set(_MEAS_NAMES))
    if unknown:
        raise SimulationError(f"readings has unknown keys {unknown}; measurement keys are "
                              f"{list(_MEAS_NAMES)}")
    series = {key: np.asarray(value, dtype=float) for key, value in readings.items()}
    shapes = {value.shape for value in series.values()}
    shape = shapes.pop()
    if shapes or len(shape) not in (1, 2) or shape[-1] < 1:
        raise SimulationError(f"readings must all have one shape, (T,) or (N, T) with T >= 1;"
                              f" got {sorted({k: v.shape for k, v in series.items()}.items())}")
    if not all(np.all(np.isfinite(v)) for v in series.values()):
        raise SimulationError("readings must be finite")
    one = len(shape) == 1
    n, T = (1, shape[0]) if one else shape
    missing = [key for key in estimator.required_measurements if key not in series]
    if missing:
        raise SimulationError(f"estimator {type(estimator).__name__} reads {missing}; the "
                              f"readings have {sorted(series)}")
    U = np.zeros((n, T, L.N_INPUTS))
    if commands is not None:
        u = np.asarray(commands, dtype=float)
        want = (T, L.N_INPUTS) if one else (n, T, L.N_INPUTS)
        if u.shape != want or not np.all(np.isfinite(u)):
            raise SimulationError(f"commands must be finite, of shape {want}; got {u.shape}")
        U[:] = u
    code, _, _ = codes.estimator_code(estimator)
    if code is None:                # one's own estimator: its Python update, tick by tick
        estimator.reset(n)
        out = np.empty((n, T, L.N_STATES))
        for k in range(T):
            xhat = np.asarray(estimator.update(k * estimator.dt, {key: v.reshape(n, T)[:, k]
                                                        for key, v in series.items()},
                                          U[:, k]), dtype=float)
            if xhat.shape != (n, L.N_STATES):
                raise SimulationError(f"estimator.update must return shape ({n}, 6); got "
                                      f"{xhat.shape}")
            out[:, k] = xhat
        return out[0] if one else out
    RD = np.zeros((n, T, L.N_MEAS))
    for key, value in series.items():
        RD[:, :, _MEAS_NAMES.index(key)] = value.reshape(n, T)
    arrays = _estimator_setup(estimator, _Keys(tuple(series)), n)
    out = np.zeros((n, T, L.N_STATES))
    estimate_ticks(arrays["code"], RD, U, arrays["EC"], arrays["ES"], arrays["outputs"],
                   arrays["Ad"], arrays["Bd"], arrays["Cm"], arrays["Kg"], arrays["ox_op"],
                   arrays["ou_op"], out)
    return out[0] if one else out
