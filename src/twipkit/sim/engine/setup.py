"""Validation and set-up shared by the engine's loop and its compiled kernels."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from twipkit.control.base import Controller
from twipkit.errors import SimulationError
from twipkit.model.plant import Plant
from twipkit.names import N_INPUTS, N_STATES, STATE_NAMES
from twipkit.sim.actuators import Actuator, IdealActuator
from twipkit.sim.disturbances import ForceDisturbance
from twipkit.sim.sensors import Sensor, SensorSuite

Reference = Callable[[float], np.ndarray] | np.ndarray | Sequence[float] | None
Progress = Callable[[int, int], None]


def batch_of(x0: np.ndarray, params: np.ndarray | None) -> int:
    """The number of robots x0 (6,)/(N, 6) and params (n,)/(N, n) agree on."""
    sizes = {1}
    if x0.ndim == 2:
        sizes.add(x0.shape[0])
    if params is not None and params.ndim == 2:
        sizes.add(params.shape[0])
    sizes.discard(1)
    if len(sizes) > 1:
        raise SimulationError(f"x0 and params give different numbers of robots: "
                              f"{sorted(sizes)}; give one row each or a single shared row")
    return sizes.pop() if sizes else 1


def initial(x0: Any, batch: int) -> np.ndarray:
    """x0 as a finite (batch, 6) array."""
    x = np.asarray(x0, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != N_STATES or x.shape[0] not in (1, batch):
        raise SimulationError(f"x0 must have shape (6,) or (N, 6) with N = {batch} (states "
                              f"{', '.join(STATE_NAMES)}); got {np.shape(x0)}")
    if not np.all(np.isfinite(x)):
        raise SimulationError(f"x0 must be finite; got {x.tolist()}")
    return np.broadcast_to(x, (batch, N_STATES)).copy()


def plant_params(model: Plant, params: Any, batch: int) -> np.ndarray | None:
    """Per-robot parameter rows (batch, n), or None for the model's own."""
    if params is None:
        return None
    if getattr(model, "params", None) is None:
        raise SimulationError(f"robot {model.name!r} is a published linear model; it has no "
                              "physical parameters to vary")
    p = np.asarray(params, dtype=float)
    n = model.param_vector().shape[0]
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != n:
        raise SimulationError(f"params must have shape ({n},) or (N, {n}) (PARAM_NAMES "
                              f"order); got {np.shape(params)}")
    if not np.all(np.isfinite(p)):
        raise SimulationError("params must be finite")
    return np.broadcast_to(p, (batch, n)).copy()


def reference_fn(reference: Reference, batch: int) -> Callable[[float], np.ndarray]:
    """The reference as a function of t returning (batch, 6)."""
    def check(r: Any, where: str) -> np.ndarray:
        arr = np.asarray(r, dtype=float)
        if arr.shape not in ((N_STATES,), (batch, N_STATES)):
            raise SimulationError(f"reference{where} must have shape (6,) or ({batch}, 6); "
                                  f"got {arr.shape}")
        return np.broadcast_to(arr, (batch, N_STATES))

    if reference is None:
        zero = np.zeros((batch, N_STATES))
        return lambda t: zero
    if callable(reference):
        return lambda t: check(reference(t), f"({t:g})")
    const = check(reference, "")
    return lambda t: const


def suite(sensors: Any) -> SensorSuite | None:
    """Sensors as a SensorSuite (None: ideal sensing)."""
    if sensors is None:
        return None
    if isinstance(sensors, SensorSuite):
        return sensors
    if isinstance(sensors, Sensor):
        return SensorSuite([sensors])
    if isinstance(sensors, dict):
        return SensorSuite(list(sensors.values()))
    return SensorSuite(list(sensors))


def check_command(u: Any, batch: int, what: str = "controller.step must return") -> np.ndarray:
    """A (batch, 2) command."""
    arr = np.asarray(u, dtype=float)
    if arr.shape != (batch, N_INPUTS):
        raise SimulationError(f"{what} shape ({batch}, {N_INPUTS}) (left, right per robot); "
                              f"got {arr.shape}")
    return arr


def check_controller(controller: Any) -> float:
    """The controller's period dt, s, after checking it is a Controller."""
    if not isinstance(controller, Controller):
        raise SimulationError(f"controller must be a twipkit Controller; got "
                              f"{type(controller).__name__}")
    return float(controller.dt)


def check_timing(delay_ticks: Any, fall_limit: Any) -> tuple[int, float]:
    """(delay_ticks, fall_limit) validated."""
    if isinstance(delay_ticks, bool) or not isinstance(delay_ticks, (int, np.integer)) or \
            delay_ticks < 0:
        raise SimulationError(f"delay_ticks must be a non-negative integer; got "
                              f"{delay_ticks!r}")
    limit = float(fall_limit)
    if not (0 < limit <= math.pi):
        raise SimulationError(f"fall_limit must be in (0, pi] rad; got {fall_limit!r}")
    return int(delay_ticks), limit


def check_common(controller: Any, duration: Any, delay_ticks: Any, fall_limit: Any,
                 record_every: Any) -> tuple[float, int, int, float, int]:
    """(dt, n_ticks, delay, fall limit, record_every) of a simulate() call."""
    dt = check_controller(controller)
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise SimulationError(f"duration must be a number of seconds; got {duration!r}"
                              ) from None
    if not (math.isfinite(duration) and duration > 0):
        raise SimulationError(f"duration must be positive seconds; got {duration!r}")
    delay, limit = check_timing(delay_ticks, fall_limit)
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or \
            record_every < 1:
        raise SimulationError(f"record_every must be a positive integer; got {record_every!r}")
    # the run covers whole ticks: the last tick is at or just after `duration`
    n_ticks = max(1, math.ceil(duration / dt - 1e-9))
    return dt, n_ticks, delay, limit, int(record_every)


def check_substeps(substeps: Any, dt: float) -> int:
    """RK4 substeps per tick: the given positive int, or the default for dt."""
    from twipkit.sim.engine.plant import default_substeps

    if substeps is None:
        return default_substeps(dt) if dt > 0 else 1
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or \
            substeps < 1:
        raise SimulationError(f"substeps must be a positive integer; got {substeps!r}")
    return int(substeps)


def check_loads(disturbances: Sequence[ForceDisturbance], actuator: Actuator | None
                ) -> tuple[tuple[ForceDisturbance, ...], Actuator]:
    """The disturbances as a tuple (type-checked) and the actuator (ideal if None)."""
    disturbances = tuple(disturbances)
    for dist in disturbances:
        if not isinstance(dist, ForceDisturbance):
            raise SimulationError(f"disturbances must be ForceDisturbance objects; got "
                                  f"{type(dist).__name__}")
    # the actuator's type is why_not's to refuse: every caller asks it first (a class it
    # has no compiled law of, built-in or not, never gets here)
    return disturbances, IdealActuator() if actuator is None else actuator


def record_ticks(n_ticks: int, record_every: int) -> np.ndarray:
    """The recorded ticks: every record_every-th and the last."""
    ticks = np.arange(0, n_ticks + 1, record_every)
    if ticks[-1] != n_ticks:
        ticks = np.append(ticks, n_ticks)
    return ticks


def describe_run(description: dict[str, Any] | None, *, model: Plant, controller: Any,
                 estimator: Any, suite: SensorSuite | None, actuator: Actuator,
                 disturbances: Sequence[ForceDisturbance], delay: int) -> dict[str, Any]:
    """A run's description: the caller's entries first, then what ran (robot, controller,
    estimator, sensors, actuator, disturbances, delay), each part's own ``describe()``."""
    desc: dict[str, Any] = dict(description or {})
    desc.setdefault("robot", model.name)        # every Plant has a name
    if controller is not None:
        desc.setdefault("controller", controller.describe())
    if estimator is not None:
        desc.setdefault("estimator", estimator.describe())
    if suite is not None:
        desc.setdefault("sensors", suite.describe())
    desc.setdefault("actuator", actuator.describe())
    desc.setdefault("disturbances", [dd.describe() for dd in disturbances])
    desc.setdefault("delay_ticks", delay)
    return desc
