"""The engine's compiled laws on inputs of one's own: an estimator on given readings, a
controller on given observations.

* :func:`estimate_offline` feeds recorded (or made-up) sensor readings, tick by tick, to an
  estimator and returns its estimates: the same compiled law functions
  (:func:`~twipkit.sim.engine.laws.tilt_odometry`,
  :func:`~twipkit.sim.engine.laws.linear_observer`) the tick loop runs inside
  :func:`~twipkit.sim.engine.simulate`, with the same array set-up. For filter studies on
  logged data, and for comparing an estimator with firmware on the same readings.
* :class:`EstimatorSteps` steps an estimator's compiled law one tick at a time (a closed
  loop of one's own feeds it readings that depend on its last estimate).
* :class:`ControllerSteps` steps a built-in controller's compiled law (state feedback,
  scheduling, the PID family, Q-parameterised/LTI, playback: the code the tick kernel
  runs) one tick at a time on observations from elsewhere: another simulator (MuJoCo), a
  plant of one's own, a test. The controller classes themselves only describe their law.
* :class:`ActuatorSteps` runs an actuator's compiled law (torque limit and lag, the PWM
  driver's duty, battery sag, dead zone and decay) on requests and states of one's own.
* :class:`SensorSteps` samples a robot's sensors (the compiled accelerometer, gyro, tilt
  sensor and encoder laws, with the engine's noise streams) at times and states of one's
  own; a sensor faster than the controller also takes the states at the RK4 substep
  boundaries between ticks, where the engine samples it too.
* :func:`disturbance_forces` evaluates the compiled force law
  (:func:`~twipkit.sim.engine.laws.force`) of a set of disturbances at a time.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numba import njit

from twipkit.errors import SimulationError
from twipkit.sim.engine import codes, laws
from twipkit.sim.engine import layout as L
from twipkit.sim.engine.compiled import _actuate, _control, _set_request
from twipkit.sim.engine.kernel import readout_mean, sense
from twipkit.sim.engine.laws import FASTMATH

__all__ = ["ActuatorSteps", "ControllerSteps", "EstimatorSteps", "SensorSteps",
           "disturbance_forces", "estimate_offline"]


@njit(**laws.LAW_FLAGS)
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
                laws.tilt_odometry(RD[i], k, EC, ES, i, out[i], k)
            else:
                laws.linear_observer(RD[i, k], U[i, k], EC, outputs, Ad, Bd, Cm, Kg, ox_op,
                                     ou_op, ES[i], out[i, k])


@njit(cache=True, fastmath=FASTMATH)
def control_ticks(code: int, X: np.ndarray, R: np.ndarray, k0: int, dt: float,
                  cst: np.ndarray, K: np.ndarray, Nr: np.ndarray, x_op: np.ndarray,
                  u_op: np.ndarray, Ki: np.ndarray, int_idx: np.ndarray, Ks: np.ndarray,
                  Ns: np.ndarray, prem: np.ndarray, grid_phi: np.ndarray,
                  grid_rate: np.ndarray, grid_index: np.ndarray, cf: np.ndarray,
                  ci: np.ndarray, Ak: np.ndarray, Bk: np.ndarray, Ck: np.ndarray,
                  Dk: np.ndarray, e_idx: np.ndarray, init_idx: np.ndarray,
                  yaw_gain: np.ndarray, yaw_idx: np.ndarray, Wt: np.ndarray,
                  table: np.ndarray, U: np.ndarray) -> None:
    """Every robot's controller over ticks k0 .. k0+T-1: ``U[i, k]`` (2,) from the
    observation ``X[i, k]`` and reference ``R[i, k]``, the law's state in ``cst[i]``; the
    controller arrays of :func:`twipkit.sim.engine.run`'s set-up, dispatched as the tick
    kernel dispatches them."""
    s_t = 1 if table.shape[0] > 1 else 0
    for i in range(X.shape[0]):
        st = cst[i]
        for k in range(X.shape[1]):
            if code == L.CTRL_LTI:
                laws.lti_controller(X[i, k], R[i, k], Ak, Bk, Ck, Dk, e_idx, init_idx,
                                    yaw_gain, yaw_idx, Wt, x_op, u_op, st, U[i, k])
            elif code == L.CTRL_PLAYBACK:
                laws.playback(table, i * s_t, k0 + k, U[i, k])
            else:
                _control(code, X[i, k], R[i, k], st, K, Nr, x_op, u_op, Ki, int_idx, Ks, Ns,
                         prem, grid_phi, grid_rate, grid_index, cf, ci, dt, U[i, k], True)


class ControllerSteps:
    """A built-in controller's compiled law, stepped one tick at a time on observations of
    one's own (the :class:`~twipkit.control.base.Controller` protocol: ``reset``, ``step``).

    Each :meth:`step` runs the law the tick kernel runs inside
    :func:`~twipkit.sim.engine.simulate` (the same compiled functions on the same arrays),
    so a controller driven here against another simulator behaves as in twipkit's own
    loop. The law's state (integrators, filters, the PID's memory) lives
    in this object, not in the controller, which stays a description.

    Parameters
    ----------
    controller : Controller
        A built-in controller (:mod:`twipkit.control`, or one built by
        :func:`twipkit.control.factory.build_controller`).
    batch : int
        Number of robots N.

    Raises
    ------
    SimulationError
        A controller without a compiled law (one's own class: call its ``step``), or a
        bad batch.

    Examples
    --------
    Muhammad et al. (2013)'s conventional gains on a robot tilted 0.1 rad forward: the
    wheels drive forward (positive torques) to catch it.

    >>> import numpy as np
    >>> from twipkit.model import load_model
    >>> from twipkit.control.factory import build_controller
    >>> ctrl = build_controller(load_model("muhammad2013"), {"kind": "conventional"}, 0.01)
    >>> steps = ControllerSteps(ctrl)
    >>> u = steps.step(0.0, np.array([[0, 0, 0, 0, 0.1, 0]]), np.zeros((1, 6)))
    >>> u.shape, bool(np.all(u > 0))
    ((1, 2), True)
    """

    def __init__(self, controller: Any, batch: int = 1) -> None:
        from twipkit.control.base import Controller

        if not isinstance(controller, Controller):
            raise SimulationError(f"controller must be a Controller (twipkit.control); got "
                                  f"{type(controller).__name__}")
        code, reason = codes.controller_code(controller)
        if code is None:
            raise SimulationError(f"ControllerSteps runs built-in controllers' compiled "
                                  f"laws; {reason} (call its own step)")
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise SimulationError(f"batch must be a positive integer; got {batch!r}")
        self.controller, self.code, self.batch = controller, int(code), int(batch)
        self.dt = controller.dt
        self.reset(self.batch)

    def reset(self, batch: int | None = None) -> None:
        """The law's state back to its start (integrators, filters, memory), for ``batch``
        robots (the same number by default)."""
        from twipkit.sim.engine.run import _controller_setup

        if batch is not None:
            if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or \
                    batch < 1:
                raise SimulationError(f"batch must be a positive integer; got {batch!r}")
            self.batch = int(batch)
        self.controller.reset(self.batch)
        self._arrays, self._state = _controller_setup(self.code, self.controller, self.batch)

    def step(self, t: float, observation: Any, reference: Any = None) -> np.ndarray:
        """One tick: the command (N, 2) for the observation (N, 6) (or (6,) for every
        robot) and the reference (N, 6) or (6,) (zero by default); ``STATE_NAMES``
        order, SI units; the command in the robot's input unit (N m or V), before the
        actuator. ``t`` (s) is the tick's time, for the protocol's sake: the laws count
        ticks: the playback reads row ``round(t / dt)`` of its table."""
        from twipkit.control.base import check_step_arrays

        n = self.batch
        obs, ref = check_step_arrays(observation, np.zeros(L.N_STATES) if reference is None
                                     else reference, 0)
        if obs.shape[0] == 1 and n > 1:
            obs = np.broadcast_to(obs, (n, L.N_STATES))
        if ref.shape[0] == 1 and n > 1:
            ref = np.broadcast_to(ref, (n, L.N_STATES))
        if obs.shape != (n, L.N_STATES) or ref.shape != (n, L.N_STATES):
            raise SimulationError(f"observation and reference must have shape ({n}, 6) for "
                                  f"the {n} robots; got {obs.shape} and {ref.shape}")
        X = np.ascontiguousarray(obs, dtype=float).reshape(n, 1, L.N_STATES)
        R = np.ascontiguousarray(ref, dtype=float).reshape(n, 1, L.N_STATES)
        U = np.zeros((n, 1, L.N_INPUTS))
        c = self._arrays
        k = round(float(t) / self.dt)
        control_ticks(self.code, X, R, k, self.dt, self._state, c["K"], c["Nr"],
                      c["x_op"], c["u_op"], c["Ki"], c["int_idx"], c["Ks"], c["Ns"],
                      c["prem"], c["grid_phi"], c["grid_rate"], c["grid_index"], c["cf"],
                      c["ci"], c["Ak"], c["Bk"], c["Ck"], c["Dk"], c["e_idx"],
                      c["init_idx"], c["yaw_gain"], c["yaw_idx"], c["Wt"], c["table"], U)
        return U[:, 0]


class EstimatorSteps:
    """A built-in estimator's compiled law, stepped one tick at a time on readings of one's
    own (the :class:`~twipkit.estimation.base.Estimator` protocol: ``reset``, ``update``).

    Each :meth:`update` runs the law the tick kernel runs inside
    :func:`~twipkit.sim.engine.simulate` (the same compiled functions on the same arrays);
    the law's state lives here, the estimator stays a description. For a whole recorded
    series at once, :func:`estimate_offline` is simpler.

    Parameters
    ----------
    estimator : Estimator
        A built-in estimator (:mod:`twipkit.estimation`).
    batch : int
        Number of robots N.
    keys : sequence of str, optional
        The measurement keys the readings will have (default: those the estimator reads).

    Raises
    ------
    SimulationError
        An estimator without a compiled law (one's own class: call its ``update``).
    """

    def __init__(self, estimator: Any, batch: int = 1, keys: Any = None) -> None:
        from twipkit.estimation.base import Estimator

        if not isinstance(estimator, Estimator):
            raise SimulationError(f"estimator must be an Estimator (twipkit.estimation); got "
                                  f"{type(estimator).__name__}")
        code, _, reason = codes.estimator_code(estimator)
        if code is None:
            raise SimulationError(f"EstimatorSteps runs built-in estimators' compiled laws; "
                                  f"{reason} (call its own update)")
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise SimulationError(f"batch must be a positive integer; got {batch!r}")
        self.estimator, self.batch, self.dt = estimator, int(batch), estimator.dt
        self.keys = tuple(estimator.required_measurements if keys is None else keys)
        self.reset()

    def reset(self) -> None:
        """The law's state back to its start (the filters unprimed, as after ``reset``)."""
        from twipkit.sim.engine.run import _estimator_setup

        self._arrays = _estimator_setup(self.estimator, _Keys(self.keys), self.batch)

    def update(self, t: float, measurements: Mapping[str, Any],
               command: Any = None) -> np.ndarray:
        """One tick: the estimate (N, 6) from this tick's readings (key -> (N,), SI units)
        and the command (N, 2) held over the interval ending now (zeros by default);
        ``t`` (s) for the protocol's sake (the laws count ticks)."""
        from twipkit.estimation.base import check_command, check_measurements
        from twipkit.sim.engine.run import _MEAS_NAMES

        n = self.batch
        m = check_measurements(measurements, self.estimator.required_measurements, n)
        u = check_command(command, n)
        RD = np.zeros((n, 1, L.N_MEAS))
        for key, value in m.items():
            RD[:, 0, _MEAS_NAMES.index(key)] = value
        U = np.ascontiguousarray(np.asarray(u, dtype=float).reshape(n, 1, L.N_INPUTS))
        out = np.zeros((n, 1, L.N_STATES))
        a = self._arrays
        estimate_ticks(a["code"], RD, U, a["EC"], a["ES"], a["outputs"], a["Ad"], a["Bd"],
                       a["Cm"], a["Kg"], a["ox_op"], a["ou_op"], out)
        return out[:, 0]


@njit(cache=True, fastmath=FASTMATH)
def latch_requests(code: int, REQ: np.ndarray, af: np.ndarray, LAT: np.ndarray) -> None:
    """Every robot's actuator latch at a tick: the request, or the PWM duty."""
    for i in range(REQ.shape[0]):
        _set_request(code, REQ[i], af, LAT[i])


@njit(cache=True, fastmath=FASTMATH)
def actuate_substep(code: int, voltage: bool, Y: np.ndarray, LAT: np.ndarray,
                    AST: np.ndarray, af: np.ndarray, P: np.ndarray, U: np.ndarray) -> None:
    """Every robot's actuator output ``U[i]`` over the next substep at state ``Y[i]`` (8,),
    its state in ``AST[i]`` (lag torques; the PWM driver's last voltages and supply)."""
    s_p = 1 if P.shape[0] > 1 else 0
    for i in range(Y.shape[0]):
        _actuate(code, voltage, Y[i], LAT[i], AST[i], af, P[i * s_p], U[i], True)


class ActuatorSteps:
    """A built-in actuator's compiled law on requests and states of one's own.

    :meth:`set_request` latches a tick's request (a PWM driver turns it into its duty),
    :meth:`apply` gives the plant input over the next RK4 substep of ``h`` s at a state:
    the functions the tick kernel runs, on the same arrays (``twipkit.sim.actuators``'
    docstrings state the laws).

    Parameters
    ----------
    actuator : Actuator or None
        :class:`~twipkit.sim.actuators.TorqueActuator`, :class:`~twipkit.sim.actuators.
        PWMMotorDriver` (None: ideal).
    model : TwipModel or LinearPlant
        The plant it drives (its input unit; a PWM driver needs its motor).
    batch : int
        Number of robots N.
    h : float
        Substep, s (the lag is exact for it).
    params : array_like (N, 19), optional
        Per-robot plant parameters (the model's own by default).
    """

    def __init__(self, actuator: Any, model: Any, *, batch: int = 1, h: float,
                 params: Any = None) -> None:
        from twipkit.sim.actuators import IdealActuator
        from twipkit.sim.engine.compiled import _actuator_arrays

        act = IdealActuator() if actuator is None else actuator
        # the engine's own refusal (a class it has no law of; a PWM driver on a published
        # linear plant, which has no motor parameters for it to read)
        reason = codes.why_not(model, None, actuator=act)
        if reason is not None:
            raise SimulationError(f"ActuatorSteps runs built-in actuators' compiled laws; "
                                  f"{reason}")
        code, _ = codes.actuator_code(act)
        n = int(batch)
        p = None if params is None else np.ascontiguousarray(params, dtype=float)
        act.reset(n, model=model, params=p)
        self.actuator, self.code, self.batch, self.h = act, int(code), n, float(h)
        self.voltage = model.input_unit == "V"
        self.P = p if p is not None else np.ascontiguousarray(model.param_vector()[None, :],
                                                              dtype=float)
        self.af, self.ast = _actuator_arrays(self.code, act, self.h, n)
        self.latched = np.zeros((n, L.N_INPUTS))

    def _rows(self, value: Any, width: int, what: str) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        if a.ndim == 1:
            a = np.broadcast_to(a, (self.batch, a.shape[0]))
        if a.shape != (self.batch, width):
            raise SimulationError(f"{what} must have shape ({self.batch}, {width}); got "
                                  f"{a.shape}")
        return np.ascontiguousarray(a)

    def duty(self, request: Any) -> np.ndarray:
        """What the actuator latches for a request (N, 2) (or (2,) for every robot) without
        latching it: the PWM driver's duty in [-1, 1] (rounded half away from zero to its
        levels), else the request itself."""
        out = np.zeros((self.batch, L.N_INPUTS))
        latch_requests(self.code, self._rows(request, L.N_INPUTS, "request"), self.af, out)
        return out

    def set_request(self, request: Any) -> None:
        """Latch a tick's request (N, 2) (or (2,) for every robot), robot input unit (N m
        or V)."""
        latch_requests(self.code, self._rows(request, L.N_INPUTS, "request"), self.af,
                       self.latched)

    def apply(self, x: Any) -> np.ndarray:
        """The plant input (N, 2) over the next substep from the state ``x`` (N, 6) (or
        (6,) for every robot)."""
        y = np.zeros((self.batch, L.N_Y))
        y[:, :L.N_STATES] = self._rows(x, L.N_STATES, "state")
        u = np.zeros((self.batch, L.N_INPUTS))
        actuate_substep(self.code, self.voltage, y, self.latched, self.ast, self.af, self.P,
                        u)
        return u

    @property
    def supply_voltage(self) -> np.ndarray:
        """A PWM driver's battery voltage under load (N,), V."""
        return self.ast[:, 2].copy()


def disturbance_forces(disturbances: Any, t: float, batch: int = 1) -> np.ndarray:
    """The disturbance input (batch, 3) (f_body, f_left, f_right, N) of ``disturbances``
    at time ``t`` (s): the compiled force law the tick loop runs
    (:func:`~twipkit.sim.engine.laws.force`), on the engine's own arrays.

    Parameters
    ----------
    disturbances : sequence of ForceDisturbance
        Force steps, pulses, impulses (:mod:`twipkit.sim.disturbances`).
    t : float
        Time, s.
    batch : int
        Number of robots N (a per-robot magnitude must have N values).

    Raises
    ------
    SimulationError
        Per-robot magnitudes whose number is not ``batch``.

    Examples
    --------
    An impulse of 3 N s over 5 ms is a 600 N pulse on the body:

    >>> from twipkit.sim.disturbances import force_impulse
    >>> kick = force_impulse(start=0.2, impulse=3.0, duration=0.005)
    >>> disturbance_forces([kick], 0.201).round(9).tolist()
    [[600.0, 0.0, 0.0]]
    """
    from twipkit.sim.engine.run import _disturbance_arrays

    if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
        raise SimulationError(f"batch must be a positive integer; got {batch!r}")
    F = np.zeros((int(batch), 3))
    laws.forces(*_disturbance_arrays(tuple(disturbances), int(batch)), float(t), F)
    return F


@njit(**laws.LAW_FLAGS)
def sense_rows(t_prev: float, h: float, t: float, YS: np.ndarray, XDS: np.ndarray,
               Y: np.ndarray, XD: np.ndarray, SC: np.ndarray, SR: np.ndarray,
               SS: np.ndarray, RD: np.ndarray, NK: np.ndarray, NS: np.ndarray) -> None:
    """Every robot's sensors over one tick, in the tick kernel's order: at each RK4
    substep boundary ``t_prev + (j + 1) h`` the sensors faster than the controller that are
    due sample the state ``YS[i, j]`` (8,) (derivative ``XDS[i, j]``), then at the tick
    ``t`` every sensor due samples ``Y[i]`` (derivative ``XD[i]``) and the mean readout
    closes the tick: the kernel's :func:`~twipkit.sim.engine.kernel.sense` and
    :func:`~twipkit.sim.engine.kernel.readout_mean`, into the held readings ``RD[i]``
    (layout.M_* order), on the arrays of :func:`twipkit.sim.engine.run`'s sensor set-up.
    The robots are the kernel's lanes: each point samples them all at once (robots are
    independent, so the order across robots does not matter)."""
    n = Y.shape[0]
    m = YS.shape[1]
    YX = np.empty((1, 2 * L.N_Y * n))       # the kernel's layout: row q of robot i at q n + i
    run = np.ones(n, dtype=np.bool_)
    now = np.empty(n, dtype=np.bool_)
    Z = np.zeros((12, n))
    ZU = np.zeros((4, n), dtype=np.uint64)
    for j in range(m + 1):
        tick = j == m
        for i in range(n):
            for q in range(L.N_Y):
                YX[0, q * n + i] = Y[i, q] if tick else YS[i, j, q]
                YX[0, (L.N_Y + q) * n + i] = XD[i, q] if tick else XDS[i, j, q]
        tj = t if tick else t_prev + (j + 1) * h
        # only the fast sensors between ticks (a run-time bool, as the kernel passes it)
        sense(tj, not tick, YX, 0, n, L.N_Y * n, 0, n, run, SC, SR, SS, RD, NK, NS, Z, ZU,
              now)
    readout_mean(SC, SS, RD, 0, n, run)


class SensorSteps:
    """A robot's sensors sampled at times and states of one's own: the compiled sensor
    laws the tick kernel runs (:func:`~twipkit.sim.engine.laws.accelerometer`,
    :func:`~twipkit.sim.engine.laws.gyro`, :func:`~twipkit.sim.engine.laws.tilt_sensor`,
    :func:`~twipkit.sim.engine.laws.encoders`, each on its schedule
    :func:`~twipkit.sim.engine.laws.due`, through the kernel's
    :func:`~twipkit.sim.engine.kernel.sense` and
    :func:`~twipkit.sim.engine.kernel.readout_mean`), on the engine's own array set-up,
    with the same noise: a sensor's k-th sample here takes the normals its k-th sample
    takes inside :func:`~twipkit.sim.engine.simulate` (:mod:`twipkit.sim.sensors`, "Random
    streams").

    Each :meth:`read` is one controller tick: every sensor due at ``t`` samples, the others
    hold their last reading. The sensors' state (gyro bias walk, low-pass filters, sample
    counters, a mean readout's sums) lives here; the sensor objects stay descriptions.

    A sensor faster than the controller (period below ``dt``: a 1 kHz IMU under a 200 Hz
    loop) also samples, inside :func:`~twipkit.sim.engine.simulate`, at the RK4 substep
    boundaries between ticks, ``t_{k-1} + j dt / substeps`` for ``j = 1 .. substeps - 1``;
    each of those samples advances its noise stream, bias walk and filters, and a
    ``readout="mean"`` sensor reads the mean of them and the tick's. The states at those
    boundaries are not in a run's recorded states (ticks only), so :meth:`read` takes them
    as ``substep_states`` (and ``substep_xdot`` for an accelerometer), and refuses a tick
    without them, naming the sensor and its rate, rather than read a quietly different
    number. With them, the readings are the engine's to rounding (tested against
    :func:`~twipkit.sim.engine.simulate` with a 1 kHz IMU under a 200 Hz loop).

    Parameters
    ----------
    sensors : Sensor, sequence of Sensor or SensorSuite
        The sensors (:mod:`twipkit.sim.sensors`), at most one of each kind.
    model : TwipModel or LinearPlant
        The robot (gravity, slope, wheel radius and half track; per-robot ``params``).
    dt : float
        The controller period, s: the sample period of a sensor with ``rate_hz=None``, and
        the spacing of the reads when a sensor is faster than it.
    batch : int
        Number of robots N.
    params : array_like (19,) or (N, 19), optional
        Per-robot plant parameters (the model's own by default).
    substeps : int, optional
        RK4 substeps per tick of the run the states come from (default: the engine's, the
        fewest giving a substep <= 1 ms, :func:`~twipkit.sim.engine.default_substeps`): a
        sensor faster than the controller samples at the ``substeps - 1`` boundaries
        between ticks, so each :meth:`read` after the first needs that many substep
        states.

    Raises
    ------
    ConfigError
        Settings the sensors refuse for this robot and batch (per-robot seeds or levels of
        another length, an accelerometer on a model without physical parameters, ...).
    SimulationError
        A bad batch or substeps.

    Examples
    --------
    Encoders of 1024 counts per revolution (the Arduino adaptive-PD paper) on Muhammad et
    al. (2013)'s robot rolled 5 cm forward, upright: each wheel turned 0.05 / R rad,
    read as whole counts.

    >>> import numpy as np
    >>> from twipkit.model import load_model
    >>> from twipkit.sim.sensors import WheelEncoders
    >>> model = load_model("muhammad2013")
    >>> steps = SensorSteps(WheelEncoders(rate_hz=None, counts_per_rev=1024), model,
    ...                     dt=0.01)
    >>> r = steps.read(0.0, np.array([0.05, 0, 0, 0, 0, 0]))
    >>> counts = r["wheel_left"] / (2 * np.pi / 1024)
    >>> float(counts[0]) == float(np.floor(0.05 / model.params.wheel_radius / (2 * np.pi)
    ...                                    * 1024))
    True

    A 1 kHz gyro averaged over each tick of a 200 Hz loop (``readout="mean"``) with 5
    substeps: the tick at 5 ms reads the mean of the samples at 1, 2, 3, 4 and 5 ms, so
    the four states between the ticks come with it (here a pitch rate rising 0.1 rad/s
    per ms):

    >>> from twipkit.sim.sensors import Gyro
    >>> gyro = SensorSteps(Gyro(rate_hz=1000.0, readout="mean"), model, dt=0.005,
    ...                    substeps=5)
    >>> rate = lambda ms: np.array([0, 0, 0, 0, 0, 0.1 * ms])
    >>> float(gyro.read(0.0, rate(0))["gyro_pitch"][0])
    0.0
    >>> between = np.array([rate(ms) for ms in (1, 2, 3, 4)])
    >>> round(float(gyro.read(0.005, rate(5), substep_states=between)["gyro_pitch"][0]),
    ...       12)
    0.3
    """

    def __init__(self, sensors: Any, model: Any, *, dt: float, batch: int = 1,
                 params: Any = None, substeps: int | None = None) -> None:
        from twipkit.sim.engine import setup
        from twipkit.validation import check_number

        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise SimulationError(f"batch must be a positive integer; got {batch!r}")
        self.suite = setup.suite(sensors)
        if self.suite is None or not self.suite.sensors:
            raise SimulationError("SensorSteps needs at least one sensor; got none")
        self.model, self.batch = model, int(batch)
        self.dt = check_number(dt, "dt (s)", positive=True)
        self.substeps = setup.check_substeps(substeps, self.dt)
        self.params = None if params is None else np.ascontiguousarray(
            np.broadcast_to(np.asarray(params, dtype=float), (self.batch, 19)))
        self.reset()

    @property
    def keys(self) -> tuple[str, ...]:
        """The measurement keys the readings have, in sensor order."""
        return self.suite.keys

    def reset(self) -> None:
        """Every sensor back to its start: filters unprimed, gyro bias at its initial
        value, the noise at each sensor's first sample (a Generator seed: a fresh key); the
        next :meth:`read` is the first tick."""
        from twipkit.sim.engine.run import _sensor_setup

        SC, SR, SS, NK, need_xdot, _ = _sensor_setup(self.suite, self.model, self.params,
                                                     self.batch, self.dt)
        self._SC, self._SR, self._SS, self._NK = SC, SR, SS, NK
        self._NS = np.zeros((L.N_SENSOR_KINDS, self.batch), dtype=np.int64)
        self._RD = np.zeros((self.batch, L.N_MEAS))
        self.needs_derivative = bool(need_xdot)
        # the sensors faster than the controller (the set-up's SC_FAST): they sample between
        # ticks too
        self._fast = [s for s in self.suite.sensors if s.period < self.dt * (1.0 - 1e-9)]
        self._t_prev: float | None = None

    def _rows(self, value: Any, what: str) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        if a.ndim == 1:
            a = np.broadcast_to(a, (self.batch, a.shape[0]))
        if a.shape != (self.batch, L.N_STATES) or not np.all(np.isfinite(a)):
            raise SimulationError(f"{what} must be finite, of shape ({self.batch}, 6) or "
                                  f"(6,); got {a.shape}")
        return a

    def _substep_rows(self, value: Any, what: str, m: int) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        if a.ndim == 2:
            a = np.broadcast_to(a, (self.batch, *a.shape))
        if a.shape != (self.batch, m, L.N_STATES) or not np.all(np.isfinite(a)):
            raise SimulationError(f"{what} must be finite, of shape ({self.batch}, {m}, 6) "
                                  f"or ({m}, 6) (the {m} RK4 substep boundaries between "
                                  f"ticks, substeps = {self.substeps}); got {a.shape}")
        return a

    def _fast_names(self) -> str:
        return ", ".join(f"the {s.name} ({1.0 / s.period:g} Hz, readout {s.readout!r})"
                         for s in self._fast)

    def read(self, t: float, x: Any, xdot: Any = None, *, substep_states: Any = None,
             substep_xdot: Any = None) -> dict[str, np.ndarray]:
        """One controller tick: the readings (key -> (N,), SI units) at time ``t`` (s), the
        sensors due then sampling the state ``x`` (N, 6) (or (6,) for every robot;
        ``STATE_NAMES`` order); ``xdot`` (N, 6) its time derivative, which an
        accelerometer needs (the body's linear acceleration; inside
        :func:`~twipkit.sim.engine.simulate`, under the input held before the tick).

        ``substep_states`` (N, substeps - 1, 6) (or (substeps - 1, 6) for every robot):
        the states at the RK4 substep boundaries ``t - dt + j dt / substeps``, j = 1 ..
        substeps - 1, since the previous tick, where the sensors faster than the
        controller sample first (the others ignore them); ``substep_xdot`` their
        derivatives (under the input applied over the substep just ended), for a fast
        accelerometer. Required on every read after the first when a sensor is faster
        than the controller (and ``substeps > 1``), and the reads then come ``dt`` apart
        (to rounding: within 1e-9 dt, inclusive); never on the first read (the run starts
        at it).

        Raises
        ------
        SimulationError
            States of the wrong shape or not finite; a missing ``xdot`` for an
            accelerometer; for a sensor faster than the controller, missing substep states
            (naming the sensor and its rate), reads not ``dt`` apart, or substep states on
            the first read.
        """
        from twipkit.sim.engine.run import _MEAS_NAMES

        n = self.batch
        Y = np.zeros((n, L.N_Y))
        Y[:, :L.N_STATES] = self._rows(x, "state x")
        XD = np.zeros((n, L.N_Y))
        if xdot is not None:
            XD[:, :L.N_STATES] = self._rows(xdot, "derivative xdot")
        elif self.needs_derivative:
            raise SimulationError("the accelerometer needs the state derivative; give "
                                  "xdot (N, 6)")
        t = float(t)
        m = self.substeps - 1
        between = bool(self._fast) and m > 0 and self._t_prev is not None
        if self._fast and m > 0 and self._t_prev is None and substep_states is not None:
            raise SimulationError("substep_states on the first read: the run starts at it, "
                                  "with no substep boundaries before it")
        if between:
            gap = t - self._t_prev
            if abs(gap - self.dt) > 1e-9 * self.dt:
                raise SimulationError(
                    f"{self._fast_names()} sample(s) faster than the ticks (dt = "
                    f"{self.dt:g} s): read every tick, dt apart; got t = {t:g} s after "
                    f"t = {self._t_prev:g} s")
            if substep_states is None:
                raise SimulationError(
                    f"{self._fast_names()} sample(s) faster than the ticks (dt = "
                    f"{self.dt:g} s): inside simulate it samples at the {m} RK4 substep "
                    f"boundaries between ticks too (substeps = {self.substeps}), so a read "
                    f"from the tick states alone would differ; give those states as "
                    f"substep_states ({n}, {m}, 6)")
        YS = np.zeros((n, m if substep_states is not None else 0, L.N_Y))
        XDS = np.zeros_like(YS)
        if substep_states is not None:
            YS[:, :, :L.N_STATES] = self._substep_rows(substep_states, "substep_states", m)
            fast_acc = any(s.needs_derivative for s in self._fast)
            if substep_xdot is not None:
                XDS[:, :, :L.N_STATES] = self._substep_rows(substep_xdot, "substep_xdot", m)
            elif fast_acc and m > 0:
                raise SimulationError("the accelerometer samples between ticks and needs "
                                      f"the state derivative there; give substep_xdot "
                                      f"({n}, {m}, 6)")
        t_prev = t if self._t_prev is None else self._t_prev
        sense_rows(t_prev, self.dt / self.substeps, t, YS, XDS, Y, XD, self._SC, self._SR,
                   self._SS, self._RD, self._NK, self._NS)
        self._t_prev = t
        return {key: self._RD[:, _MEAS_NAMES.index(key)].copy() for key in self.keys}

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro's present bias (pitch, yaw) (N, 2), rad/s: its initial bias plus the
        random walk so far."""
        return self._SS[L.SS_GYRO_BIAS:L.SS_GYRO_BIAS + 2].T.copy()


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
