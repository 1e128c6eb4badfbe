"""The closed-loop tick loop: a sampled controller on the continuous nonlinear plant.

One controller tick of period ``dt = controller.dt``, for all N robots at once::

    t_k = k dt
    readings = sensors at t_k (x, x')            # each sensor at its own rate, held between
    x_hat    = estimator(readings, u_cmd(k-1))   # or x itself (ideal sensing)
    u_req    = controller(x_hat, r(t_k))         # or the commands given
    u_cmd    = u_req of tick k - delay_ticks     # computation delay; zeros before that
    actuator latches u_cmd
    repeat `substeps` times (h = dt / substeps):
        u = actuator output over the substep     # held over it (zero-order hold)
        d = disturbances at mid-substep          # held over the substep too
        x = RK4 step of x' = f(x, u, d, p)       # plus X' = v cos psi, Y' = v sin psi
        robots with |phi| > fall_limit -> "fallen", non-finite -> "diverged": frozen

The controller's command is therefore constant between ticks (zero-order hold), and with
``delay_ticks = k`` the plant receives, over ``[t_j, t_j+1)``, what the controller computed at
``t_{j-k}``.

Every law of that loop runs compiled, in one tick loop (:mod:`twipkit.sim.engine.kernel`,
the tick kernel, with the controller, actuator and plant laws of
:mod:`twipkit.sim.engine.compiled`), each written once in :mod:`twipkit.sim.engine.laws` and
its neighbours. A controller, estimator or reference law of one's own (a
:class:`~twipkit.control.base.Controller`, :class:`~twipkit.estimation.base.Estimator` or
:class:`~twipkit.sim.reference.ReferenceLaw` subclass: its ``step``/``update``/call) runs in
Python once per tick between kernel calls (:class:`_PythonTicks`), everything else still
compiled. :func:`simulate` runs a whole run; :class:`Stepper` hands the loop to callers that
drive the plant from outside (environments, software in the loop, identification);
:func:`simulate_reference` runs the same laws with SciPy's adaptive ``solve_ivp`` (DOP853,
rtol 1e-10) between ticks instead of RK4: the accuracy reference for tests. To debug the
engine's own code as plain Python, run with the environment variable ``NUMBA_DISABLE_JIT=1``
(the same functions, not compiled: slow, the same numbers to rounding)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from twipkit.control.base import Controller
from twipkit.errors import SimulationError
from twipkit.model.plant import Plant
from twipkit.sim.actuators import Actuator
from twipkit.sim.disturbances import ForceDisturbance
from twipkit.sim.engine import laws, setup
from twipkit.sim.engine.layout import N_INPUTS, N_STATES
from twipkit.sim.engine.plant import plant_rhs
from twipkit.sim.engine.setup import Progress, Reference
from twipkit.sim.reference import ReferenceLaw
from twipkit.sim.result import SimResult

__all__ = ["Stepper", "simulate", "simulate_reference"]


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
    sensors : SensorSuite, sequence of Sensor or dict of name to Sensor, optional
        Fitted sensors (a dict's values, as ``build_sensors`` gives them); their readings
        are recorded and given to the estimator.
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
    backend : {"auto"}
        The only engine: every law compiled, run by one tick loop
        (:mod:`twipkit.sim.engine.kernel`); a controller, an estimator or a reference law
        without a compiled form (one's own class, a firmware wrapper; the course follower
        is compiled) is called in Python once per tick between kernel calls, everything
        else compiled. An actuator, sensor or plant the
        engine has no compiled form of is an error that says why. :attr:`SimResult.kernel`
        says what ran (``"compiled"``, ``"compiled+python controller"``, ``"compiled+python
        estimator"``, ``"compiled+python reference"``).
        The older numpy loop (``"python"``) is gone: to debug the engine's own code as
        plain Python, run with ``NUMBA_DISABLE_JIT=1``.

    Returns
    -------
    SimResult
        Falling and divergence are statuses in the result, never exceptions.

    Raises
    ------
    SimulationError
        Inconsistent shapes or settings.
    """
    if backend != "auto":
        raise SimulationError(f"backend must be 'auto' (the compiled engine; the numpy loop "
                              f"'python' was removed: to run the engine as plain Python for "
                              f"debugging, set NUMBA_DISABLE_JIT=1); got {backend!r}")
    from twipkit.sim.engine import codes, run

    dt, *_ = setup.check_common(controller, duration, delay_ticks, fall_limit, record_every)
    n_sub = setup.check_substeps(substeps, dt)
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
    return run.run(model, controller, duration=duration, x0=x0, reference=reference,
                   substeps=n_sub, delay_ticks=delay_ticks, actuator=actuator,
                   sensors=sensors, estimator=estimator, disturbances=disturbances,
                   params=params, fall_limit=fall_limit, record_every=record_every,
                   progress=progress, description=description)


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

    Returns
    -------
    SimResult
        As :func:`simulate`'s; its ``kernel`` is ``"compiled laws+solve_ivp DOP853"`` (the
        method's name), with ``+python controller`` after ``compiled laws`` for a
        controller without a compiled law.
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
                d = None
                if s.disturbances:      # the kernel's force law, at the piece's midpoint
                    d = np.zeros((s.batch, 3))
                    laws.forces(*s.d, 0.5 * (a + b), d)
                sol = solve_ivp(lambda tt, z, d=d, u=u: plant_rhs(model, z.reshape(shape), u,
                                                                  d, s.p).ravel(),
                                (a, b), y_new.ravel(), method=method, rtol=rtol, atol=atol)
                # solve_ivp's y holds the start at least: the state reached, finite or
                # not (accept() then marks a non-finite robot "diverged")
                y_new = sol.y[:, -1].reshape(shape)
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
        if x0 is not None:                  # reset(x0): the robots stay those built
            args["x0"], args["batch"] = x0, self._s.batch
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
        # the kernel's observation at this tick: the estimate, or under ideal sensing the
        # state (each call closes on it; resample writes it for restarted robots)
        obs = s.state["XH"]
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
