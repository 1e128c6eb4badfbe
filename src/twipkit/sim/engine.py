"""The closed-loop simulator: a sampled controller on the continuous nonlinear plant.

One controller tick of period ``dt = controller.dt``, for all N robots at once::

    t_k = k dt
    readings = sensors.read(t_k, x, x')         # each sensor at its own rate, held between
    x_hat    = estimator.update(t_k, readings, u_cmd(k-1))   # or x itself (ideal sensing)
    u_req    = controller.step(t_k, x_hat, r(t_k))
    u_cmd    = u_req of tick k - delay_ticks     # computation delay; zeros before that
    actuator.set_request(u_cmd)
    repeat `substeps` times (h = dt / substeps):
        u = actuator.apply(x, h)                 # held over the substep (zero-order hold)
        d = disturbances at mid-substep          # held over the substep too
        x = RK4 step of x' = f(x, u, d, p)       # plus X' = v cos psi, Y' = v sin psi
        robots with |phi| > fall_limit -> "fallen", non-finite -> "diverged": frozen

The controller's command is therefore constant between ticks (zero-order hold), and with
``delay_ticks = k`` the plant receives, over ``[t_j, t_j+1)``, what the controller computed at
``t_{j-k}``. The loop is numpy over the batch: no Python work grows with N.

The plant part is kept in two pure functions of plain arrays -- :func:`plant_rhs` and
:func:`rk4_step` -- and the generated model code is plain arithmetic that numba compiles:
:func:`simulate` hands the configurations :mod:`twipkit.sim.compiled` covers to its compiled
loop (same result); user controllers keep this plain-Python path.

:func:`simulate_reference` runs the same tick loop with SciPy's adaptive ``solve_ivp``
(DOP853, rtol 1e-10) between ticks instead of RK4: the accuracy reference for tests.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from twipkit.control.base import Controller
from twipkit.errors import SimulationError
from twipkit.names import N_INPUTS, N_STATES, STATE_INDEX, STATE_NAMES
from twipkit.sim.actuators import Actuator, IdealActuator
from twipkit.sim.disturbances import ForceDisturbance, total_force
from twipkit.sim.reference import ReferenceLaw
from twipkit.sim.result import SimResult
from twipkit.sim.sensors import Sensor, SensorSuite, geometry_from_params

__all__ = ["default_substeps", "plant_rhs", "rk4_step", "simulate", "simulate_reference"]

_PHI = STATE_INDEX["phi"]
_V = STATE_INDEX["v"]
_PSI = STATE_INDEX["psi"]
_N_Y = N_STATES + 2           # integrated vector: the six states, then X, Y
MAX_SUBSTEP = 1e-3            # s: default RK4 substep bound (DESIGN.md: <= 1 ms)

Reference = Callable[[float], np.ndarray] | np.ndarray | Sequence[float] | None
Progress = Callable[[int, int], None]


def default_substeps(dt: float) -> int:
    """RK4 substeps per tick so that the substep is at most 1 ms."""
    return max(1, math.ceil(dt / MAX_SUBSTEP - 1e-9))


# --------------------------------------------------------------------------- plant kernels
def plant_rhs(model: Any, y: np.ndarray, u: np.ndarray, d: np.ndarray | None,
              params: np.ndarray | None) -> np.ndarray:
    """Time derivative of the integrated vector ``y = (x, v, psi, psi_dot, phi, phi_dot, X,
    Y)``, shape (N, 8), for the input ``u`` (N, 2) and disturbance ``d`` (N, 3) or None,
    both held. The plant is time-invariant given its inputs, so there is no ``t``."""
    x = y[:, :N_STATES]
    out = np.empty_like(y)
    out[:, :N_STATES] = model.state_derivative(x, u, d, params)
    v, psi = x[:, _V], x[:, _PSI]
    out[:, N_STATES] = v * np.cos(psi)
    out[:, N_STATES + 1] = v * np.sin(psi)
    return out


def rk4_step(f: Callable[[np.ndarray], np.ndarray], y: np.ndarray, h: float) -> np.ndarray:
    """One classical fourth-order Runge-Kutta step of ``y' = f(y)`` (inputs held)."""
    k1 = f(y)
    k2 = f(y + (0.5 * h) * k1)
    k3 = f(y + (0.5 * h) * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


# --------------------------------------------------------------------------- set-up helpers
def _batch_of(x0: np.ndarray, params: np.ndarray | None) -> int:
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


def _initial(x0: Any, batch: int) -> np.ndarray:
    x = np.asarray(x0, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != N_STATES:
        raise SimulationError(f"x0 must have shape (6,) or (N, 6) (states "
                              f"{', '.join(STATE_NAMES)}); got {np.shape(x0)}")
    if not np.all(np.isfinite(x)):
        raise SimulationError(f"x0 must be finite; got {x.tolist()}")
    return np.broadcast_to(x, (batch, N_STATES)).copy()


def _params(model: Any, params: Any, batch: int) -> np.ndarray | None:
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


def _reference_fn(reference: Reference, batch: int) -> Callable[[float], np.ndarray]:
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


def _check_reference(r: Any, batch: int) -> np.ndarray:
    arr = np.asarray(r, dtype=float)
    if arr.shape != (batch, N_STATES):
        raise SimulationError(f"a reference law must return shape ({batch}, 6); got "
                              f"{arr.shape}")
    return arr


def _suite(sensors: Any) -> SensorSuite | None:
    if sensors is None:
        return None
    if isinstance(sensors, SensorSuite):
        return sensors
    if isinstance(sensors, Sensor):
        return SensorSuite([sensors])
    if isinstance(sensors, dict):
        return SensorSuite(list(sensors.values()))
    return SensorSuite(list(sensors))


def _check_command(u: Any, batch: int) -> np.ndarray:
    arr = np.asarray(u, dtype=float)
    if arr.shape != (batch, N_INPUTS):
        raise SimulationError(f"controller.step must return shape ({batch}, {N_INPUTS}) (left, "
                              f"right per robot); got {arr.shape}")
    return arr


def _check_common(controller: Any, duration: Any, delay_ticks: Any, fall_limit: Any,
                  record_every: Any) -> tuple[float, int, int, float, int]:
    if not isinstance(controller, Controller):
        raise SimulationError(f"controller must be a twipkit Controller; got "
                              f"{type(controller).__name__}")
    dt = float(controller.dt)
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise SimulationError(f"duration must be a number of seconds; got {duration!r}"
                              ) from None
    if not (math.isfinite(duration) and duration > 0):
        raise SimulationError(f"duration must be positive seconds; got {duration!r}")
    if isinstance(delay_ticks, bool) or not isinstance(delay_ticks, (int, np.integer)) or \
            delay_ticks < 0:
        raise SimulationError(f"delay_ticks must be a non-negative integer; got "
                              f"{delay_ticks!r}")
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or \
            record_every < 1:
        raise SimulationError(f"record_every must be a positive integer; got {record_every!r}")
    limit = float(fall_limit)
    if not (0 < limit <= math.pi):
        raise SimulationError(f"fall_limit must be in (0, pi] rad; got {fall_limit!r}")
    # the run covers whole ticks: the last tick is at or just after `duration`
    n_ticks = max(1, math.ceil(duration / dt - 1e-9))
    return dt, n_ticks, int(delay_ticks), limit, int(record_every)


def _check_loads(disturbances: Sequence[ForceDisturbance], actuator: Actuator | None
                 ) -> tuple[tuple[ForceDisturbance, ...], Actuator]:
    """The disturbances as a tuple and the actuator (ideal if None), type-checked."""
    disturbances = tuple(disturbances)
    for dist in disturbances:
        if not isinstance(dist, ForceDisturbance):
            raise SimulationError(f"disturbances must be ForceDisturbance objects; got "
                                  f"{type(dist).__name__}")
    act = IdealActuator() if actuator is None else actuator
    if not isinstance(act, Actuator):
        raise SimulationError(f"actuator must be an Actuator; got {type(act).__name__}")
    return disturbances, act


def _record_ticks(n_ticks: int, record_every: int) -> np.ndarray:
    ticks = np.arange(0, n_ticks + 1, record_every)
    if ticks[-1] != n_ticks:
        ticks = np.append(ticks, n_ticks)
    return ticks


# --------------------------------------------------------------------------- the loop
class _Recorder:
    """Pre-allocated recording buffers (samples at selected ticks)."""

    def __init__(self, ticks: np.ndarray, dt: float, batch: int, keys: Sequence[str],
                 estimates: bool) -> None:
        T = len(ticks)
        self.ticks = ticks
        self.t = ticks * dt
        self.slot = {int(k): s for s, k in enumerate(ticks)}
        self.states = np.empty((batch, T, N_STATES))
        self.XY = np.empty((batch, T, 2))
        self.commands = np.empty((batch, T, N_INPUTS))
        self.requested = np.empty((batch, T, N_INPUTS))
        self.references = np.empty((batch, T, N_STATES))
        self.meas = {k: np.empty((batch, T)) for k in keys}
        self.est = {k: np.empty((batch, T)) for k in STATE_NAMES} if estimates else {}
        self.end_index = np.full(batch, -1)


def _run(model: Any, controller: Controller, *, duration: float, x0: Any,
         reference: Reference, delay_ticks: int, actuator: Actuator | None, sensors: Any,
         estimator: Any, disturbances: Sequence[ForceDisturbance], params: Any,
         fall_limit: float, record_every: int, progress: Progress | None,
         description: dict[str, Any] | None,
         advance: Callable[..., tuple[np.ndarray, np.ndarray]], substeps: int) -> SimResult:
    dt, n_ticks, delay, limit, every = _check_common(controller, duration, delay_ticks,
                                                     fall_limit, record_every)
    x0_arr = np.asarray(x0, dtype=float)
    p_arr = None if params is None else np.asarray(params, dtype=float)
    batch = _batch_of(x0_arr, p_arr)
    x = _initial(x0_arr, batch)
    p = _params(model, p_arr, batch)
    # a reference law (a path follower) is evaluated each tick from the state: see below
    law = reference if isinstance(reference, ReferenceLaw) else None
    ref_fn = _reference_fn(None if law is not None else reference, batch)
    if law is not None:
        law.reset(batch)
    suite = _suite(sensors)
    if estimator is not None and suite is None:
        raise SimulationError("an estimator needs sensors; give sensors=...")
    disturbances, act = _check_loads(disturbances, actuator)

    controller.reset(batch)
    act.reset(batch, model=model, params=p)
    if suite is not None:
        suite.reset(batch, dt=dt, geometry=geometry_from_params(model, p, batch))
    if estimator is not None:
        estimator.reset(batch)

    rec = _Recorder(_record_ticks(n_ticks, every), dt, batch,
                    suite.keys if suite is not None else (), estimator is not None)
    y = np.concatenate([x, np.zeros((batch, 2))], axis=1)
    status = np.array(["ok"] * batch, dtype=object)
    end_time = np.full(batch, n_ticks * dt)
    active = np.ones(batch, dtype=bool)
    started_fallen = np.abs(x[:, _PHI]) > limit
    status[started_fallen] = "fallen"
    end_time[started_fallen] = 0.0
    active &= ~started_fallen

    pending: deque[np.ndarray] = deque(np.zeros((batch, N_INPUTS)) for _ in range(delay))
    u_prev_cmd = np.zeros((batch, N_INPUTS))    # held over the previous interval
    u_prev_applied = np.zeros((batch, N_INPUTS))
    h = dt / substeps if substeps else dt
    report_every = max(1, n_ticks // 100)

    def rhs(yy: np.ndarray, u: np.ndarray, d: np.ndarray | None) -> np.ndarray:
        return plant_rhs(model, yy, u, d, p)

    def disturbance(t_mid: float) -> np.ndarray | None:
        # disturbances are held per substep at their mid-interval value: a step or pulse
        # switching on a substep boundary is then integrated exactly (no RK4 stage sees the
        # neighbouring substep's value)
        return total_force(disturbances, t_mid, batch) if disturbances else None

    with np.errstate(all="ignore"):     # a diverging robot is a status, not a warning
        for k in range(n_ticks + 1):
            t = k * dt
            xk = y[:, :N_STATES]
            readings: dict[str, np.ndarray] = {}
            if suite is not None:
                xdot = None
                if suite.needs_derivative:
                    # acceleration at t-, under the input and force held before this tick
                    d = disturbance(max(t - 0.5 * h, 0.0))
                    xdot = model.state_derivative(xk, u_prev_applied, d, p)
                readings = suite.read(t, xk, xdot)
            if estimator is not None:
                observation = np.asarray(estimator.update(t, readings, u_prev_cmd),
                                         dtype=float)
            else:
                observation = xk.copy()
            ref = ref_fn(t) if law is None else _check_reference(
                law(t, xk, y[:, N_STATES:]), batch)
            u_req = _check_command(controller.step(t, observation, ref), batch)
            if delay:
                pending.append(u_req)
                u_cmd = pending.popleft()
            else:
                u_cmd = u_req
            act.set_request(u_cmd)

            slot = rec.slot.get(k)
            if slot is not None:
                rec.states[:, slot] = xk
                rec.XY[:, slot] = y[:, N_STATES:]
                rec.requested[:, slot] = u_req
                rec.references[:, slot] = ref
                for key in rec.meas:
                    rec.meas[key][:, slot] = readings[key]
                if estimator is not None:
                    for j, name in enumerate(STATE_NAMES):
                        rec.est[name][:, slot] = observation[:, j]
                newly = (rec.end_index < 0) & ~active
                rec.end_index[newly] = slot

            if k == n_ticks:
                if slot is not None:
                    rec.commands[:, slot] = act.apply(xk, h)
                break
            y, u_first, u_last, active = advance(rhs, disturbance, t, y, act, h, substeps,
                                                 active, status, end_time, limit)
            if slot is not None:
                rec.commands[:, slot] = u_first
            u_prev_applied = u_last
            u_prev_cmd = u_cmd
            if progress is not None and (k + 1) % report_every == 0:
                progress(k + 1, n_ticks)
    if progress is not None:
        progress(n_ticks, n_ticks)

    end_index = np.where(rec.end_index < 0, len(rec.ticks) - 1, rec.end_index)
    desc: dict[str, Any] = dict(description or {})
    desc.setdefault("robot", getattr(model, "name", "?"))
    desc.setdefault("controller", controller.describe())
    if estimator is not None:
        desc.setdefault("estimator", estimator.describe())
    if suite is not None:
        desc.setdefault("sensors", suite.describe())
    desc.setdefault("actuator", act.describe())
    desc.setdefault("disturbances", [dd.describe() for dd in disturbances])
    desc.setdefault("delay_ticks", delay)
    return SimResult(
        t=rec.t, states=rec.states, X=rec.XY[:, :, 0].copy(), Y=rec.XY[:, :, 1].copy(),
        commands=rec.commands, requested=rec.requested, references=rec.references,
        measurements=rec.meas,
        estimates=rec.est, status=tuple(str(s) for s in status), end_time=end_time,
        end_index=end_index, input_unit=model.input_unit, dt=dt, record_every=every,
        substeps=substeps, fall_limit=limit, description=desc)


def _terminate(y_old: np.ndarray, y_new: np.ndarray, active: np.ndarray, status: np.ndarray,
               end_time: np.ndarray, t_end: float, limit: float) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """Freeze finished robots; mark newly fallen/diverged ones. Returns (y, active)."""
    bad = active & ~np.all(np.isfinite(y_new), axis=1)
    fell = active & ~bad & (np.abs(y_new[:, _PHI]) > limit)
    y_next = np.where(active[:, None] & ~bad[:, None], y_new, y_old)
    if bad.any() or fell.any():
        status[bad] = "diverged"
        status[fell] = "fallen"
        end_time[bad | fell] = t_end
        active = active & ~(bad | fell)
    return y_next, active


def _advance_rk4(rhs: Callable, disturbance: Callable, t: float, y: np.ndarray,
                 act: Actuator, h: float, substeps: int, active: np.ndarray,
                 status: np.ndarray, end_time: np.ndarray, limit: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    u_first = u = None
    for j in range(substeps):
        t_j = t + j * h
        u = act.apply(y[:, :N_STATES], h)
        if j == 0:
            u_first = u
        d = disturbance(t_j + 0.5 * h)
        y_new = rk4_step(lambda z, u=u, d=d: rhs(z, u, d), y, h)
        y, active = _terminate(y, y_new, active, status, end_time, t_j + h, limit)
    return y, u_first, u, active


def simulate(model: Any, controller: Controller, *, duration: float, x0: Any,
             reference: Reference = None, substeps: int | None = None, delay_ticks: int = 0,
             actuator: Actuator | None = None, sensors: Any = None, estimator: Any = None,
             disturbances: Sequence[ForceDisturbance] = (), params: Any = None,
             fall_limit: float = math.radians(80.0), record_every: int = 1,
             progress: Progress | None = None,
             description: dict[str, Any] | None = None, backend: str = "auto") -> SimResult:
    """Simulate N robots under a sampled controller (module docstring for the tick order).

    Parameters
    ----------
    model : TwipModel or LinearPlant
        The plant (:func:`twipkit.model.load_model`).
    controller : Controller
        Runs every ``controller.dt`` s; ``reset(N)`` is called first.
    duration : float
        Simulated time, s; rounded up to whole ticks.
    x0 : array_like (6,) or (N, 6)
        Initial state, ``STATE_NAMES`` order, SI units (one row per robot, or shared).
    reference : callable ``t -> (N, 6) or (6,)``, array_like (6,) or (N, 6), or ReferenceLaw
        Desired state at each tick (zero by default). A
        :class:`~twipkit.sim.reference.ReferenceLaw` (a path follower) is called each tick
        with the true state and position (this numpy loop runs it).
    substeps : int, optional
        RK4 substeps per tick; default: the fewest giving a substep <= 1 ms.
    delay_ticks : int
        Computation delay, whole ticks: the command computed at tick k is applied from tick
        k + delay_ticks (zeros before).
    actuator : Actuator, optional
        :class:`~twipkit.sim.actuators.TorqueActuator` or
        :class:`~twipkit.sim.actuators.PWMMotorDriver`; None: the plant gets the command.
    sensors : SensorSuite or sequence of Sensor, optional
        Fitted sensors; their readings are recorded and given to the estimator.
    estimator : Estimator, optional
        Turns readings into the controller's observation; without one the controller sees
        the true state (ideal sensing).
    disturbances : sequence of ForceDisturbance
        Forces on the body and wheels (:mod:`twipkit.sim.disturbances`), held over each
        substep at their mid-substep value (exact for switching times on substep
        boundaries, else the switch moves to the nearest one).
    params : array_like (19,) or (N, 19), optional
        Per-robot plant parameters (``PARAM_NAMES`` order); the model's own by default. Use
        :func:`~twipkit.sim.disturbances.varied_params` for mass/inertia scaling and slope.
    fall_limit : float
        |phi| (rad) beyond which a robot has fallen (default 80 deg).
    record_every : int
        Record every n-th tick (the final tick is always recorded).
    progress : callable ``(ticks_done, ticks_total) -> None``, optional
        Called about 100 times during the run.
    description : dict, optional
        Added to the result's description (scenario name, ...).
    backend : {"auto", "python"}
        ``"auto"``: the compiled loop of :mod:`twipkit.sim.compiled` when numba is installed
        and it covers the configuration (:func:`twipkit.sim.compiled.why_not`), else this
        module's numpy loop; ``"python"``: always the numpy loop. Same result either way.

    Returns
    -------
    SimResult
        Falling and divergence are statuses in the result, never exceptions.

    Raises
    ------
    SimulationError
        Inconsistent shapes or settings.
    """
    dt = float(controller.dt) if isinstance(controller, Controller) else 0.0
    if substeps is None:
        n_sub = default_substeps(dt) if dt > 0 else 1
    elif isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or \
            substeps < 1:
        raise SimulationError(f"substeps must be a positive integer; got {substeps!r}")
    else:
        n_sub = int(substeps)
    if backend not in ("auto", "python"):
        raise SimulationError(f"backend must be 'auto' or 'python'; got {backend!r}")
    if backend == "auto" and dt > 0 and not isinstance(reference, ReferenceLaw):
        from twipkit.sim import compiled

        if compiled.why_not(model, controller, actuator=actuator, sensors=sensors,
                            estimator=estimator) is None:
            return compiled.run(model, controller, duration=duration, x0=x0,
                                reference=reference, substeps=n_sub, delay_ticks=delay_ticks,
                                actuator=actuator, disturbances=disturbances, params=params,
                                fall_limit=fall_limit, record_every=record_every,
                                progress=progress, description=description)
    return _run(model, controller, duration=duration, x0=x0, reference=reference,
                delay_ticks=delay_ticks, actuator=actuator, sensors=sensors,
                estimator=estimator, disturbances=disturbances, params=params,
                fall_limit=fall_limit, record_every=record_every, progress=progress,
                description=description, advance=_advance_rk4, substeps=n_sub)


def simulate_reference(model: Any, controller: Controller, *, duration: float, x0: Any,
                       reference: Reference = None, delay_ticks: int = 0,
                       disturbances: Sequence[ForceDisturbance] = (), params: Any = None,
                       fall_limit: float = math.radians(80.0), rtol: float = 1e-10,
                       atol: float = 1e-12, method: str = "DOP853") -> SimResult:
    """The same sampled loop as :func:`simulate`, integrated adaptively between ticks.

    Ideal sensing and actuation only (stateful sensors and actuators are defined per
    substep). Each tick interval is integrated by :func:`scipy.integrate.solve_ivp` with the
    held command, split at disturbance switching times; falls are checked at the end of
    each tick. Use it to measure :func:`simulate`'s integration error.

    Parameters
    ----------
    rtol, atol : float
        solve_ivp tolerances (defaults 1e-10, 1e-12).
    method : str
        solve_ivp method (default ``"DOP853"``).

    Other parameters as :func:`simulate`.
    """
    from scipy.integrate import solve_ivp

    breaks = sorted({b for dd in disturbances for b in dd.breakpoints()})

    def advance(rhs: Callable, disturbance: Callable, t: float, y: np.ndarray,
                act: Actuator, h: float, substeps: int, active: np.ndarray,
                status: np.ndarray, end_time: np.ndarray, limit: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        u = act.apply(y[:, :N_STATES], h)
        shape = y.shape
        edges = [t] + [b for b in breaks if t < b < t + h] + [t + h]
        y_new = y
        for a, b in itertools.pairwise(edges):
            d = disturbance(0.5 * (a + b))    # constant between switching times
            sol = solve_ivp(lambda tt, z, d=d: rhs(z.reshape(shape), u, d).ravel(), (a, b),
                            y_new.ravel(), method=method, rtol=rtol, atol=atol)
            z = sol.y[:, -1] if sol.y.shape[1] else np.full(y.size, np.nan)
            y_new = z.reshape(shape)
        y_next, active = _terminate(y, y_new, active, status, end_time, t + h, limit)
        return y_next, u, u, active

    return _run(model, controller, duration=duration, x0=x0, reference=reference,
                delay_ticks=delay_ticks, actuator=None, sensors=None, estimator=None,
                disturbances=disturbances, params=params, fall_limit=fall_limit,
                record_every=1, progress=None, description={"integrator": f"solve_ivp "
                                                            f"{method} rtol={rtol:g}"},
                advance=advance, substeps=0)
