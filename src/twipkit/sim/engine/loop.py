"""The closed-loop tick loop: a sampled controller on the continuous nonlinear plant.

One controller tick of period ``dt = controller.dt``, for all N robots at once::

    t_k = k dt
    readings = sensors.read(t_k, x, x')         # each sensor at its own rate, held between
    x_hat    = estimator.update(t_k, readings, u_cmd(k-1))   # or x itself (ideal sensing)
    u_req    = controller.step(t_k, x_hat, r(t_k))           # or the commands given
    u_cmd    = u_req of tick k - delay_ticks     # computation delay; zeros before that
    actuator.set_request(u_cmd)
    repeat `substeps` times (h = dt / substeps):
        u = actuator.apply(x, h)                 # held over the substep (zero-order hold)
        d = disturbances at mid-substep          # held over the substep too
        x = RK4 step of x' = f(x, u, d, p)       # plus X' = v cos psi, Y' = v sin psi
        robots with |phi| > fall_limit -> "fallen", non-finite -> "diverged": frozen

The controller's command is therefore constant between ticks (zero-order hold), and with
``delay_ticks = k`` the plant receives, over ``[t_j, t_j+1)``, what the controller computed at
``t_{j-k}``.

The loop state is one object, :class:`_Loop`, advanced a tick at a time: :func:`simulate`
makes one, advances it over every tick and packages a :class:`SimResult`;
:class:`Stepper` hands it to callers that drive the plant from outside (environments,
software in the loop, identification). :func:`simulate_reference` runs the same loop with
SciPy's adaptive ``solve_ivp`` (DOP853, rtol 1e-10) between ticks instead of RK4: the
accuracy reference for tests.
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
from twipkit.model.plant import Plant
from twipkit.sim.actuators import Actuator
from twipkit.sim.disturbances import ForceDisturbance, total_force
from twipkit.sim.engine import setup
from twipkit.sim.engine.layout import N_INPUTS, N_STATES, PHI
from twipkit.sim.engine.plant import plant_rhs, rk4_step
from twipkit.sim.engine.setup import Progress, Reference
from twipkit.sim.reference import ReferenceLaw
from twipkit.sim.result import SimResult
from twipkit.sim.sensors import geometry_from_params

__all__ = ["Stepper", "simulate", "simulate_reference"]

_STATE_NAMES = ("x", "v", "psi", "psi_dot", "phi", "phi_dot")

Advance = Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


# --------------------------------------------------------------------------- termination
def _terminate(y_old: np.ndarray, y_new: np.ndarray, active: np.ndarray, status: np.ndarray,
               end_time: np.ndarray, t_end: float, limit: float) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """Freeze finished robots; mark newly fallen/diverged ones. Returns (y, active)."""
    bad = active & ~np.all(np.isfinite(y_new), axis=1)
    fell = active & ~bad & (np.abs(y_new[:, PHI]) > limit)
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
    """One tick of RK4 substeps; returns (y, first substep's input, last's, active)."""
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


# --------------------------------------------------------------------------- the loop state
class _Loop:
    """The state of the tick loop for N robots, advanced one tick at a time.

    A tick is split in two so that a caller can look in between: :meth:`observe` (sensors
    and estimator at ``t_k``, once per tick) and :meth:`decide` (the controller's command,
    or one given, through the delay into the actuator), then :meth:`integrate` carries the
    plant over ``[t_k, t_k+1)``.
    """

    def __init__(self, model: Plant, controller: Controller | None, *, dt: float, x0: Any,
                 reference: Reference, delay: int, actuator: Actuator | None, sensors: Any,
                 estimator: Any, disturbances: Sequence[ForceDisturbance], params: Any,
                 limit: float, substeps: int, advance: Advance, batch: int | None = None,
                 end_ticks: int | None = None) -> None:
        self.model, self.controller, self.dt = model, controller, float(dt)
        x0_arr = np.asarray(x0, dtype=float)
        p_arr = None if params is None else np.asarray(params, dtype=float)
        n = setup.batch_of(x0_arr, p_arr)
        if batch is not None and batch != n:
            if n != 1:
                raise SimulationError(f"batch = {batch} robots, but x0/params give {n}")
            n = batch
        self.batch = n
        self.p = setup.plant_params(model, p_arr, n)
        self._x0 = setup.initial(x0_arr, n)
        # a reference law (a path follower) is evaluated each tick from the state
        self.law = reference if isinstance(reference, ReferenceLaw) else None
        self.ref_fn = setup.reference_fn(None if self.law is not None else reference, n)
        self.suite = setup.suite(sensors)
        self.estimator = estimator
        if estimator is not None and self.suite is None:
            raise SimulationError("an estimator needs sensors; give sensors=...")
        self.disturbances, self.act = setup.check_loads(disturbances, actuator)
        self.delay, self.limit, self.substeps = delay, limit, substeps
        self.h = dt / substeps if substeps else dt
        self._advance = advance
        self._end_ticks = end_ticks
        self.reset()

    # ----------------------------------------------------------------- set-up
    def reset(self, x0: Any = None) -> None:
        """Back to tick 0 at ``x0`` (the initial state given at set-up by default)."""
        n = self.batch
        x = self._x0 if x0 is None else setup.initial(x0, n)
        if self.controller is not None:
            self.controller.reset(n)
        self.act.reset(n, model=self.model, params=self.p)
        if self.suite is not None:
            self.suite.reset(n, dt=self.dt, geometry=geometry_from_params(self.model, self.p,
                                                                         n))
        if self.estimator is not None:
            self.estimator.reset(n)
        if self.law is not None:
            self.law.reset(n)
        self.k = 0
        self.y = np.concatenate([x, np.zeros((n, 2))], axis=1)
        self.status = np.array(["ok"] * n, dtype=object)
        self.end_time = np.full(n, math.inf)
        fallen = np.abs(x[:, PHI]) > self.limit
        self.status[fallen] = "fallen"
        self.end_time[fallen] = 0.0
        self.active = ~fallen
        self.pending: deque[np.ndarray] = deque(np.zeros((n, N_INPUTS))
                                                for _ in range(self.delay))
        self.u_prev_cmd = np.zeros((n, N_INPUTS))       # held over the previous interval
        self.u_prev_applied = np.zeros((n, N_INPUTS))
        self.u_req = np.zeros((n, N_INPUTS))
        self.u_cmd = np.zeros((n, N_INPUTS))
        self.u_first = np.zeros((n, N_INPUTS))
        self.ref = self.ref_fn(0.0)
        self.readings: dict[str, np.ndarray] = {}
        self.observation: np.ndarray | None = None
        self._observed_at = -1

    def reset_robots(self, mask: np.ndarray, x0: Any) -> None:
        """Robots ``mask`` restart at ``x0`` (one row each) at the present tick (the batch's
        clock runs on); their held commands and delay line are cleared."""
        x = np.asarray(x0, dtype=float).reshape(-1, N_STATES)
        self.y[mask] = np.concatenate([x, np.zeros((x.shape[0], 2))], axis=1)
        fallen = np.abs(x[:, PHI]) > self.limit
        self.status[mask] = np.where(fallen, "fallen", "ok")
        self.end_time[mask] = np.where(fallen, self.t, math.inf)
        self.active[mask] = ~fallen
        for queued in self.pending:
            queued[mask] = 0.0
        for held in (self.u_prev_cmd, self.u_prev_applied, self.u_req, self.u_cmd):
            held[mask] = 0.0

    @property
    def t(self) -> float:
        """Time of the present tick, s."""
        return self.k * self.dt

    def _disturbance(self, t_mid: float) -> np.ndarray | None:
        # disturbances are held per substep at their mid-interval value: a step or pulse
        # switching on a substep boundary is then integrated exactly (no RK4 stage sees the
        # neighbouring substep's value)
        if not self.disturbances:
            return None
        return total_force(self.disturbances, t_mid, self.batch)

    def _rhs(self, yy: np.ndarray, u: np.ndarray, d: np.ndarray | None) -> np.ndarray:
        return plant_rhs(self.model, yy, u, d, self.p)

    # ----------------------------------------------------------------- one tick
    def observe(self) -> np.ndarray:
        """Sensors and estimator at ``t_k`` (once per tick); returns the observation."""
        if self._observed_at == self.k:
            return self.observation
        t = self.t
        xk = self.y[:, :N_STATES]
        readings: dict[str, np.ndarray] = {}
        if self.suite is not None:
            xdot = None
            if self.suite.needs_derivative:
                # acceleration at t-, under the input and force held before this tick
                d = self._disturbance(max(t - 0.5 * self.h, 0.0))
                xdot = self.model.state_derivative(xk, self.u_prev_applied, d, self.p)
            readings = self.suite.read(t, xk, xdot)
        if self.estimator is not None:
            observation = np.asarray(self.estimator.update(t, readings, self.u_prev_cmd),
                                     dtype=float)
        else:
            observation = xk.copy()
        self.readings, self.observation, self._observed_at = readings, observation, self.k
        return observation

    def decide(self, commands: np.ndarray | None = None) -> None:
        """The request at ``t_k`` (the controller's, or ``commands``) into the actuator."""
        observation = self.observe()
        if self.law is None:
            self.ref = self.ref_fn(self.t)
        else:
            ref = np.asarray(self.law(self.t, self.y[:, :N_STATES], self.y[:, N_STATES:]),
                             dtype=float)
            if ref.shape != (self.batch, N_STATES):
                raise SimulationError(f"a reference law must return shape ({self.batch}, 6); "
                                      f"got {ref.shape}")
            self.ref = ref
        if commands is None:
            if self.controller is None:
                raise SimulationError("no controller: give the commands (N, 2) to advance")
            u_req = setup.check_command(self.controller.step(self.t, observation, self.ref),
                                        self.batch)
        else:
            u_req = commands
        if self.delay:
            self.pending.append(u_req)
            u_cmd = self.pending.popleft()
        else:
            u_cmd = u_req
        self.act.set_request(u_cmd)
        self.u_req, self.u_cmd = u_req, u_cmd

    def integrate(self) -> None:
        """Carry the plant from ``t_k`` to ``t_k+1`` under the request :meth:`decide` set."""
        self.y, u_first, u_last, self.active = self._advance(
            self._rhs, self._disturbance, self.t, self.y, self.act, self.h, self.substeps,
            self.active, self.status, self.end_time, self.limit)
        self.u_first = u_first
        self.u_prev_applied = u_last
        self.u_prev_cmd = self.u_cmd
        self.k += 1

    def final_input(self) -> np.ndarray:
        """The input the actuator would apply right after the last tick (recorded)."""
        return self.act.apply(self.y[:, :N_STATES], self.h)

    # ----------------------------------------------------------------- description
    def describe(self, description: dict[str, Any] | None) -> dict[str, Any]:
        """The run's description (what ran, with the caller's entries first)."""
        return setup.describe_run(description, model=self.model, controller=self.controller,
                                  estimator=self.estimator, suite=self.suite,
                                  actuator=self.act, disturbances=self.disturbances,
                                  delay=self.delay)


# --------------------------------------------------------------------------- recording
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
        self.est = {k: np.empty((batch, T)) for k in _STATE_NAMES} if estimates else {}
        self.end_index = np.full(batch, -1)

    def tick(self, slot: int, loop: _Loop) -> None:
        """Record the tick just decided into ``slot``."""
        self.states[:, slot] = loop.y[:, :N_STATES]
        self.XY[:, slot] = loop.y[:, N_STATES:]
        self.requested[:, slot] = loop.u_req
        self.references[:, slot] = loop.ref
        for key in self.meas:
            self.meas[key][:, slot] = loop.readings[key]
        if loop.estimator is not None:
            for j, name in enumerate(_STATE_NAMES):
                self.est[name][:, slot] = loop.observation[:, j]
        newly = (self.end_index < 0) & ~loop.active
        self.end_index[newly] = slot


def _run(loop: _Loop, n_ticks: int, every: int, progress: Progress | None,
         description: dict[str, Any] | None) -> SimResult:
    """Advance ``loop`` over ``n_ticks`` ticks, recording every ``every``-th; the result."""
    rec = _Recorder(setup.record_ticks(n_ticks, every), loop.dt, loop.batch,
                    loop.suite.keys if loop.suite is not None else (),
                    loop.estimator is not None)
    report_every = max(1, n_ticks // 100)
    with np.errstate(all="ignore"):     # a diverging robot is a status, not a warning
        for k in range(n_ticks + 1):
            loop.decide()
            slot = rec.slot.get(k)
            if slot is not None:
                rec.tick(slot, loop)
            if k == n_ticks:
                if slot is not None:
                    rec.commands[:, slot] = loop.final_input()
                break
            loop.integrate()
            if slot is not None:
                rec.commands[:, slot] = loop.u_first
            if progress is not None and (k + 1) % report_every == 0:
                progress(k + 1, n_ticks)
    if progress is not None:
        progress(n_ticks, n_ticks)
    end_time = np.where(np.isinf(loop.end_time), n_ticks * loop.dt, loop.end_time)
    end_index = np.where(rec.end_index < 0, len(rec.ticks) - 1, rec.end_index)
    return SimResult(
        t=rec.t, states=rec.states, X=rec.XY[:, :, 0].copy(), Y=rec.XY[:, :, 1].copy(),
        commands=rec.commands, requested=rec.requested, references=rec.references,
        measurements=rec.meas, estimates=rec.est,
        status=tuple(str(s) for s in loop.status), end_time=end_time,
        end_index=end_index, input_unit=loop.model.input_unit, dt=loop.dt,
        record_every=every, substeps=loop.substeps, fall_limit=loop.limit,
        description=loop.describe(description), kernel="numpy")


# --------------------------------------------------------------------------- public API
def simulate(model: Plant, controller: Controller, *, duration: float, x0: Any,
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
        :class:`~twipkit.sim.reference.ReferenceLaw` (a path follower) is evaluated each
        tick from the true state and position: the course follower
        (:class:`~twipkit.sim.course.CourseFollower`) compiled in the tick loop, a law of
        one's own in Python between kernel calls (``SimResult.kernel`` says which).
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
        ``"auto"``: the compiled engine, every law compiled: the block kernel for ideal
        state feedback, else the tick kernel (:mod:`twipkit.sim.engine.kernel`); a
        controller, an estimator or a reference law without a compiled form (one's own
        class, a firmware wrapper; the course follower is compiled) is called in Python
        once per tick between kernel calls, everything else compiled. An actuator, sensor
        or plant the engine has no compiled form of is an error that says why.
        ``"python"``: the older numpy loop, kept only as the tests' second opinion while
        they move to the scalar oracles (it goes away; to debug the engine's own code as
        plain Python run with ``NUMBA_DISABLE_JIT=1``).
        :attr:`SimResult.kernel` says what ran (``"compiled-block"``, ``"compiled"``,
        ``"compiled+python controller"``, ``"compiled+python estimator"``,
        ``"compiled+python reference"``, or ``"numpy"``).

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
    n_sub = setup.check_substeps(substeps, dt)
    if backend not in ("auto", "python"):
        raise SimulationError(f"backend must be 'auto' or 'python'; got {backend!r}")
    if backend == "auto":
        from twipkit.sim.engine import codes, compiled, run

        setup.check_common(controller, duration, delay_ticks, fall_limit, record_every)
        reason = run.why_not(model, None, actuator=actuator, sensors=sensors)
        if reason is not None:
            raise SimulationError(f"the engine cannot run this configuration: {reason} (the "
                                  "plant, actuator and sensors must be built-in laws; a "
                                  "controller, estimator or reference law of one's own "
                                  "runs in Python between ticks)")
        law = isinstance(reference, ReferenceLaw)
        if (law and codes.reference_code(reference)[0] is None) or run.why_not(
                model, controller) is not None or run.why_not(
                model, None, sensors=sensors, estimator=estimator) is not None:
            # a controller, estimator or reference law without a compiled law: called in
            # Python once per tick, every other law compiled
            return _run_python_parts(model, controller, duration=duration, x0=x0,
                                     reference=reference, substeps=n_sub,
                                     delay_ticks=delay_ticks, actuator=actuator,
                                     sensors=sensors, estimator=estimator,
                                     disturbances=disturbances, params=params,
                                     fall_limit=fall_limit, record_every=record_every,
                                     progress=progress, description=description)
        if not law and compiled.why_not(model, controller, actuator=actuator,
                                        sensors=sensors, estimator=estimator) is None:
            # ideal sensing: the block kernel where it applies (None: it does not)
            res = compiled.run(model, controller, duration=duration, x0=x0,
                               reference=reference, substeps=n_sub,
                               delay_ticks=delay_ticks, actuator=actuator,
                               disturbances=disturbances, params=params,
                               fall_limit=fall_limit, record_every=record_every,
                               progress=progress, description=description)
            if res is not None:
                return res
        return run.run(model, controller, duration=duration, x0=x0, reference=reference,
                       substeps=n_sub, delay_ticks=delay_ticks, actuator=actuator,
                       sensors=sensors, estimator=estimator, disturbances=disturbances,
                       params=params, fall_limit=fall_limit, record_every=record_every,
                       progress=progress, description=description)
    dt, n_ticks, delay, limit, every = setup.check_common(controller, duration, delay_ticks,
                                                          fall_limit, record_every)
    loop = _Loop(model, controller, dt=dt, x0=x0, reference=reference, delay=delay,
                 actuator=actuator, sensors=sensors, estimator=estimator,
                 disturbances=disturbances, params=params, limit=limit, substeps=n_sub,
                 advance=_advance_rk4)
    return _run(loop, n_ticks, every, progress, description)


def _run_python_parts(model: Plant, controller: Controller, *, duration: float, x0: Any,
                      reference: Reference, substeps: int, delay_ticks: int,
                      actuator: Actuator | None, sensors: Any, estimator: Any,
                      disturbances: Sequence[ForceDisturbance], params: Any,
                      fall_limit: float, record_every: int, progress: Progress | None,
                      description: dict[str, Any] | None) -> SimResult:
    """:func:`simulate` with the controller and/or the reference law in Python: one kernel
    call per tick, the Python part between them (``SimResult.kernel`` says which)."""
    from twipkit.sim.engine.run import session_for_run

    s = session_for_run(model, controller, duration=duration, x0=x0, reference=reference,
                        substeps=substeps, delay_ticks=delay_ticks, actuator=actuator,
                        sensors=sensors, estimator=estimator, disturbances=disturbances,
                        params=params, fall_limit=fall_limit, record_every=record_every)
    n_ticks = s.n_ticks
    ticker = _PythonTicks(s)
    report_every = max(1, n_ticks // 100)
    with np.errstate(all="ignore"):
        s.call(0, 0, resume=False, end=True)
        ticker.estimate()
        for k in range(n_ticks + 1):
            ticker.tick(None)
            if progress is not None and k < n_ticks and (k + 1) % report_every == 0:
                progress(k + 1, n_ticks)
    if progress is not None:
        progress(n_ticks, n_ticks)
    parts = ["compiled"]
    if ticker.python_estimator:
        parts.append("python estimator")
    if ticker.python_controller:
        parts.append("python controller")
    if ticker.law is not None:
        parts.append("python reference")
    return s.result(description, "+".join(parts))


def simulate_reference(model: Plant, controller: Controller, *, duration: float, x0: Any,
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

    from twipkit.sim.engine.run import Session

    dt, n_ticks, delay, limit, _ = setup.check_common(controller, duration, delay_ticks,
                                                      fall_limit, 1)
    s = Session(model, controller, dt=dt, n_ticks=n_ticks, x0=x0, reference=reference,
                substeps=1, delay=delay, actuator=None, sensors=None, estimator=None,
                disturbances=disturbances, params=params, limit=limit)
    ticker = _PythonTicks(s)
    breaks = sorted({b for dd in s.disturbances for b in dd.breakpoints()})
    shape = s.y.shape
    with np.errstate(all="ignore"):
        s.call(0, 0, resume=False, end=True)
        for k in range(n_ticks + 1):
            # the engine's laws decide the tick (controller, delay, ideal actuator) ...
            u = ticker.hold(None)
            if k == n_ticks:
                break
            # ... and SciPy carries the plant over it, split at disturbance switches
            t = k * dt
            edges = [t] + [b for b in breaks if t < b < t + dt] + [t + dt]
            y_new = s.y.copy()
            for a, b in itertools.pairwise(edges):
                d = None if not s.disturbances else total_force(s.disturbances, 0.5 * (a + b),
                                                                s.batch)
                sol = solve_ivp(lambda tt, z, d=d, u=u: plant_rhs(model, z.reshape(shape), u,
                                                                  d, s.p).ravel(),
                                (a, b), y_new.ravel(), method=method, rtol=rtol, atol=atol)
                z = sol.y[:, -1] if sol.y.shape[1] else np.full(y_new.size, np.nan)
                y_new = z.reshape(shape)
            s.accept(y_new)
    parts = ["compiled laws", f"solve_ivp {method}"]
    if ticker.python_controller:
        parts.insert(1, "python controller")
    return s.result({"integrator": f"solve_ivp {method} rtol={rtol:g}"}, "+".join(parts))


class Stepper:
    """Drive the plant tick by tick, with commands from outside or from a controller.

    The same tick loop as :func:`simulate` (module docstring), advanced on request, on the
    compiled tick kernel (:mod:`twipkit.sim.engine.kernel`): for Gymnasium environments,
    software-in-the-loop firmware and system identification. Each :meth:`advance` is one
    kernel call over its ticks (a built-in controller, or the commands given, held over
    them); a controller without a compiled law (a user's own, a firmware wrapper) or a
    :class:`~twipkit.sim.reference.ReferenceLaw` is called in Python once per tick, every
    other law still compiled. The readings and estimate at :attr:`t` are sampled once: the
    next advance starts from them.

    Parameters
    ----------
    model : TwipModel or LinearPlant
        The plant.
    controller : Controller, optional
        Computes the command when :meth:`advance` is given none (None: commands must be
        given at every advance).
    dt : float, optional
        Tick period, s; the controller's by default (required without a controller; if both
        are given they must agree).
    batch : int
        Number of robots N (x0 and params may instead give N rows).
    x0 : array_like (6,) or (N, 6)
        Initial state, ``STATE_NAMES`` order, SI units.
    actuator, sensors, estimator, disturbances, params, substeps, delay_ticks, fall_limit,
    reference
        As for :func:`simulate`. The delay applies to given commands as to the
        controller's: a command given at tick k reaches the actuator at tick
        k + delay_ticks. The controller, actuator, sensors and estimator objects describe
        the laws; give each Stepper (and each concurrent run) its own all the same (a
        controller run in Python holds its state).

    Attributes
    ----------
    t : float
        Present time, s (a whole number of ticks).
    state : numpy.ndarray (N, 6)
        True state at ``t``.
    XY : numpy.ndarray (N, 2)
        World position at ``t``, m.
    readings : dict of str to numpy.ndarray (N,)
        The sensors' held readings at ``t`` (empty without sensors).
    estimate : numpy.ndarray (N, 6) or None
        The estimator's output at ``t`` (None without an estimator).
    requested : numpy.ndarray (N, 2)
        The command requested at the last tick advanced (given or computed), before delay
        and actuator; zeros before the first advance.
    applied : numpy.ndarray (N, 2)
        The plant input over the last substep of the last tick advanced.
    status : numpy.ndarray (N,) of str
        ``"ok"``, ``"fallen"`` or ``"diverged"``; a finished robot stays frozen.
    active : numpy.ndarray (N,) of bool
        True while a robot's status is ``"ok"``.

    Examples
    --------
    Ten ticks of 10 ms with a small forward torque on both wheels, no controller:

    >>> from twipkit.model import load_model
    >>> s = Stepper(load_model("muhammad2013"), dt=0.01, x0=[0, 0, 0, 0, 0.0, 0])
    >>> s.advance([0.1, 0.1], ticks=10)
    >>> round(s.t, 9), s.status.tolist(), bool(s.state[0, 1] > 0)
    (0.1, ['ok'], True)
    """

    def __init__(self, model: Plant, controller: Controller | None = None, *,
                 dt: float | None = None, batch: int = 1, x0: Any,
                 actuator: Actuator | None = None, sensors: Any = None, estimator: Any = None,
                 disturbances: Sequence[ForceDisturbance] = (), params: Any = None,
                 substeps: int | None = None, delay_ticks: int = 0,
                 fall_limit: float = math.radians(80.0), reference: Reference = None) -> None:
        if controller is not None:
            c_dt = setup.check_controller(controller)
            if dt is not None and not math.isclose(float(dt), c_dt, rel_tol=1e-12):
                raise SimulationError(f"dt = {dt!r} s disagrees with the controller's period "
                                      f"{c_dt!r} s; give one or make them agree")
            dt = c_dt
        if dt is None:
            raise SimulationError("give dt (s) or a controller (whose period is the tick)")
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise SimulationError(f"dt must be a positive number of seconds; got {dt!r}"
                                  ) from None
        if not (math.isfinite(dt) and dt > 0):
            raise SimulationError(f"dt must be a positive number of seconds; got {dt!r}")
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise SimulationError(f"batch must be a positive integer; got {batch!r}")
        delay, limit = setup.check_timing(delay_ticks, fall_limit)
        reason = _unsupported(model, actuator, sensors, estimator)
        if reason is not None:
            raise SimulationError(f"the engine cannot run this configuration: {reason}")
        self._args = dict(model=model, controller=controller, dt=dt, x0=x0,
                          reference=reference, substeps=setup.check_substeps(substeps, dt),
                          delay=delay, actuator=actuator, sensors=sensors,
                          estimator=estimator, disturbances=disturbances, params=params,
                          limit=limit, batch=None if batch == 1 else int(batch))
        self._start(None)

    def _start(self, x0: Any) -> None:
        from twipkit.sim.engine.run import UNBOUNDED, Session

        args = dict(self._args)
        if x0 is not None:
            args["x0"] = x0
            if args["batch"] is None:
                args["batch"] = setup.batch_of(np.asarray(self._args["x0"], dtype=float),
                                               None if args["params"] is None else
                                               np.asarray(args["params"], dtype=float))
        self._s = Session(n_ticks=UNBOUNDED, record=False, **args)
        self._ticker = _PythonTicks(self._s)
        self._held = False
        with np.errstate(all="ignore"):
            self._s.call(0, 0, resume=False, end=True)      # the readings at t = 0
            self._ticker.estimate()

    @property
    def batch(self) -> int:
        """Number of robots N."""
        return self._s.batch

    @property
    def dt(self) -> float:
        """Tick period, s."""
        return self._s.dt

    def reset(self, x0: Any = None) -> None:
        """Back to t = 0: every law's state fresh (sensor streams re-seeded, controller,
        estimator, actuator and delay line cleared).

        Parameters
        ----------
        x0 : array_like (6,) or (N, 6), optional
            New initial state; the one given at construction by default.
        """
        self._start(x0)

    def reset_robots(self, robots: Any, x0: Any) -> None:
        """Restart some robots at new states, now (per-robot episodes: environments).

        The batch's clock runs on (timed disturbances and each sensor's sampling schedule
        follow it). Everything else of a restarted robot starts afresh: its controller's
        state (integrators, filters), the actuator's lag and the PWM driver's battery
        state, the estimator, the delay line, the held commands, the sensors' filters and
        bias; its sensors are sampled again at the new state and its estimator restarted
        on them, so its next ticks are those of a fresh robot started at ``x0`` (a
        sensor that is due then, tested). The re-sampling reuses the normals of each
        sensor's latest sample: no noise stream moves, so the other robots' noise is the
        same as without the restart. A controller run in Python (not a built-in law) is
        reset by the caller.

        Parameters
        ----------
        robots : array_like (N,) of bool
            Which robots restart.
        x0 : array_like (k, 6)
            Their states, one row per restarting robot (``STATE_NAMES`` order, SI units).
        """
        s = self._s
        mask = np.asarray(robots, dtype=bool)
        if mask.shape != (s.batch,):
            raise SimulationError(f"robots must be a boolean mask of shape "
                                  f"({s.batch},); got {mask.shape}")
        x = np.asarray(x0, dtype=float)
        if x.shape != (int(mask.sum()), N_STATES) or not np.all(np.isfinite(x)):
            raise SimulationError(f"x0 must be finite, one row of 6 per restarting robot "
                                  f"({int(mask.sum())}, 6); got {x.shape}")
        if not mask.any():
            return
        s.place(mask, x, self.t)
        with np.errstate(all="ignore"):
            s.resample(mask)

    def advance(self, commands: Any = None, ticks: int = 1) -> None:
        """Advance ``ticks`` ticks.

        Parameters
        ----------
        commands : array_like (N, 2) or (2,), optional
            The request held over every one of these ticks, robot input unit (N m or V),
            in place of the controller's output (through delay and actuator as that would
            be). None: the controller computes each tick's command.
        ticks : int
            Number of ticks (>= 1).
        """
        if isinstance(ticks, bool) or not isinstance(ticks, (int, np.integer)) or ticks < 1:
            raise SimulationError(f"ticks must be a positive integer; got {ticks!r}")
        s = self._s
        if self._held:
            raise SimulationError("a tick begun with hold() is open: close it with accept()")
        u = None
        if commands is not None:
            u = self._commands(commands)
        elif s.controller is None:
            raise SimulationError("this Stepper has no controller: give commands (N, 2)")
        with np.errstate(all="ignore"):
            if self._ticker.needed(u):
                for _ in range(int(ticks)):
                    self._ticker.tick(u)
            else:
                s.advance(int(ticks), commands=u)

    def command(self) -> np.ndarray:
        """The controller's request (N, 2) at :attr:`t`, from the estimate (or state) and
        the reference there, without advancing; the controller's state steps once, as at a
        tick (give it to :meth:`advance` next to run that tick: firmware-side additions
        such as an excitation go on top).

        Raises
        ------
        SimulationError
            Without a controller.
        """
        s = self._s
        if s.controller is None:
            raise SimulationError("this Stepper has no controller to ask for a command")
        with np.errstate(all="ignore"):
            return self._ticker.command()

    def hold(self, commands: Any = None) -> np.ndarray:
        """Begin a tick whose plant a caller integrates: the request (the controller's, or
        ``commands``) through the delay into the actuator, which must be ideal; returns the
        plant input (N, 2) held over ``[t, t + dt)``. Close the tick with :meth:`accept`.

        For an accuracy reference (:func:`simulate_reference` integrates with SciPy this
        way) or a plant of one's own.
        """
        s = self._s
        u = None if commands is None else self._commands(commands)
        if u is None and s.controller is None:
            raise SimulationError("this Stepper has no controller: give commands (N, 2)")
        with np.errstate(all="ignore"):
            out = self._ticker.hold(u)
        self._held = True
        return out

    def accept(self, state: Any, XY: Any) -> None:
        """Close the tick :meth:`hold` began with the state (N, 6) and world position
        (N, 2) the caller integrated to ``t + dt``: a running robot whose state is not
        finite becomes "diverged" (kept at its last state), one past the fall limit
        "fallen"; then the sensors and the estimator sample at the new :attr:`t`."""
        if not self._held:
            raise SimulationError("accept() closes a tick that hold() began; call hold()")
        s = self._s
        x = np.asarray(state, dtype=float)
        xy = np.asarray(XY, dtype=float)
        if x.shape != (s.batch, N_STATES) or xy.shape != (s.batch, 2):
            raise SimulationError(f"state must have shape ({s.batch}, 6) and XY "
                                  f"({s.batch}, 2); got {x.shape} and {xy.shape}")
        self._held = False
        with np.errstate(all="ignore"):
            s.accept(np.concatenate([x, xy], axis=1))
            self._ticker.estimate()

    def _commands(self, commands: Any) -> np.ndarray:
        s = self._s
        u = np.asarray(commands, dtype=float)
        if u.shape == (N_INPUTS,):
            u = np.broadcast_to(u, (s.batch, N_INPUTS))
        u = setup.check_command(u, s.batch, "commands must have")
        if not np.all(np.isfinite(u)):
            raise SimulationError("commands must be finite")
        return np.ascontiguousarray(u, dtype=float)

    @property
    def t(self) -> float:
        """Present time, s."""
        return self._s.k * self._s.dt

    @property
    def state(self) -> np.ndarray:
        """True state (N, 6) at :attr:`t`."""
        return self._s.y[:, :N_STATES].copy()

    @property
    def XY(self) -> np.ndarray:
        """World position (N, 2) at :attr:`t`, m."""
        return self._s.y[:, N_STATES:].copy()

    @property
    def readings(self) -> dict[str, np.ndarray]:
        """Held sensor readings at :attr:`t`, key -> (N,)."""
        from twipkit.sim.engine.run import _MEAS_NAMES

        s = self._s
        if s.suite is None:
            return {}
        rd = s.state["RD"]
        return {key: rd[:, _MEAS_NAMES.index(key)].copy() for key in s.suite.keys}

    @property
    def estimate(self) -> np.ndarray | None:
        """The estimator's state estimate (N, 6) at :attr:`t`, or None."""
        if self._s.estimator is None:
            return None
        return self._s.state["XH"].copy()

    @property
    def requested(self) -> np.ndarray:
        """The request (N, 2) of the last tick advanced."""
        return self._s.state["UREQ"].copy()

    @property
    def applied(self) -> np.ndarray:
        """The plant input (N, 2) over the last substep of the last tick advanced."""
        return self._s.state["u_prev_app"].copy()

    @property
    def status(self) -> np.ndarray:
        """Per robot ``"ok"``, ``"fallen"`` or ``"diverged"``, (N,) str."""
        from twipkit.sim.engine.layout import STATUS

        return np.array([STATUS[c] for c in self._s.status])

    @property
    def active(self) -> np.ndarray:
        """(N,) bool: still running."""
        return self._s.active.astype(bool)

    @property
    def end_time(self) -> np.ndarray:
        """(N,) s: when each finished robot stopped (inf while it runs)."""
        return self._s.end_time.copy()


class _PythonTicks:
    """The per-tick Python part of a compiled session: a controller without a compiled law
    and/or a ReferenceLaw, called once per tick between kernel calls of one tick."""

    def __init__(self, session: Any) -> None:
        self.s = session
        self.law = session.reference if session.ref_given and isinstance(
            session.reference, ReferenceLaw) else None
        if self.law is not None:
            self.law.reset(session.batch)
            self.ref_fn = None
        else:
            self.ref_fn = setup.reference_fn(session.reference if session.ref_given else None,
                                             session.batch)
        self.python_controller = session.controller is not None and \
            not session.compiled_controller
        self.python_estimator = session.python_estimator

    def needed(self, commands: np.ndarray | None) -> bool:
        """Whether ticks with these commands need Python between them."""
        return self.python_estimator or (
            self.s.ref_given and (self.law is not None or commands is None))

    def estimate(self) -> None:
        """A Python estimator's update at the present tick, on the readings the kernel
        sampled there and the command held before it, into XH (the kernel's estimate)."""
        if not self.python_estimator or self.s.k > self.s.n_ticks:
            return
        from twipkit.sim.engine.run import _MEAS_NAMES

        s = self.s
        rd = s.state["RD"]
        readings = {key: rd[:, _MEAS_NAMES.index(key)].copy() for key in s.suite.keys}
        xhat = np.asarray(s.estimator.update(s.k * s.dt, readings,
                                             s.state["u_prev_cmd"].copy()), dtype=float)
        if xhat.shape != (s.batch, N_STATES):
            raise SimulationError(f"estimator.update must return shape ({s.batch}, 6); got "
                                  f"{xhat.shape}")
        s.state["XH"][:] = xhat

    def reference(self) -> np.ndarray:
        """The reference (N, 6) at the present tick."""
        s = self.s
        t = s.k * s.dt
        if self.law is None:
            return np.ascontiguousarray(self.ref_fn(t), dtype=float)
        ref = np.asarray(self.law(t, s.y[:, :N_STATES], s.y[:, N_STATES:]), dtype=float)
        if ref.shape != (s.batch, N_STATES):
            raise SimulationError(f"a reference law must return shape ({s.batch}, 6); "
                                  f"got {ref.shape}")
        return np.ascontiguousarray(ref)

    def command(self) -> np.ndarray:
        """The controller's request at the present tick (its state steps once)."""
        if self.python_controller:
            return self._python_step(self.reference())
        # a compiled controller: one kernel call that decides and stops before the plant
        return self.s.decide(self.reference()[None] if self.s.ref_given else None)

    def _python_step(self, ref: np.ndarray) -> np.ndarray:
        s = self.s
        t = s.k * s.dt
        obs = s.state["XH"] if s.estimator is not None else s.y[:, :N_STATES]
        u = setup.check_command(s.controller.step(t, obs.copy(), ref), s.batch)
        return np.ascontiguousarray(u, dtype=float)

    def hold(self, commands: np.ndarray | None) -> np.ndarray:
        """The present tick up to the plant (Session.hold), the Python parts first; the
        input (N, 2) held over it."""
        s = self.s
        ref = self.reference() if s.ref_given else None
        if commands is None and self.python_controller:
            commands = self._python_step(ref)
        return s.hold(commands, None if ref is None else ref[None])

    def tick(self, commands: np.ndarray | None) -> None:
        """One tick: the Python parts, then the kernel for the rest."""
        s = self.s
        ref = self.reference()
        if commands is None and self.python_controller:
            commands = self._python_step(ref)
        s.call(s.k, s.k + 1, resume=True, end=True, commands=commands, ref_rows=ref[None])
        s.k += 1
        self.estimate()


def _unsupported(model: Plant, actuator: Any, sensors: Any, estimator: Any) -> str | None:
    """Why the compiled engine cannot run these laws at all (None: it can; the controller
    and the reference may always run in Python)."""
    from twipkit.sim.engine import run

    return run.why_not(model, None, actuator=actuator, sensors=sensors)
