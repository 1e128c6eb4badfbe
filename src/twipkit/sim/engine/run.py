"""Set-up of the compiled tick loop: law objects to arrays, the noise keys, chunks.

:func:`why_not` says whether the compiled engine runs a configuration (None) or why not (a
law it has no compiled form of: a user's own controller, estimator, sensor or actuator
class, or an option without a compiled form); :func:`run` runs it and returns the
:class:`~twipkit.sim.result.SimResult`. The numbers agree with the readable scalar
oracles of the tests to rounding (tests/test_engine_conformance.py states the bounds).

Random streams: every noisy sensor's standard normals are computed inside the compiled
loop where it samples, from a counter-based generator (:mod:`twipkit.sim.engine.rng`:
Philox4x32-10 of the robot's key, the sensor's stream and the sample index). So a run is
reproducible bit for bit from its seeds, no noise is drawn or held in Python, and robot
i's noise does not depend on the rest of the batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.errors import SimulationError
from twipkit.sim.engine import codes, setup
from twipkit.sim.engine import compiled as C
from twipkit.sim.engine import layout as L
from twipkit.sim.engine.jit import plain_array
from twipkit.sim.result import SimResult

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

__all__ = ["run", "why_not"]

_STATE_NAMES = ("x", "v", "psi", "psi_dot", "phi", "phi_dot")
_MEAS_NAMES = ("accel_forward", "accel_up", "gyro_pitch", "gyro_yaw", "tilt", "wheel_left",
               "wheel_right")
_STATUS_NAMES = np.array(L.STATUS, dtype=object)   # status code -> name (one gather: a
#                                                    Python loop took 1.6 ms per 10,000)
_CHUNK_VALUES = 2 ** 22     # most tabulated reference values held for one chunk of ticks
_PARALLEL_WORK = 4096       # robot-substeps below which a call runs on one thread


# --------------------------------------------------------------------------- law codes
# one table says which class and option maps to which code (twipkit.sim.engine.codes)
_controller_code = codes.controller_code
_sensor_kind = codes.sensor_code
_estimator_code = codes.estimator_code
why_not = codes.why_not


# --------------------------------------------------------------------------- arrays
def _f64(a: Any) -> np.ndarray:
    """``a`` as the compiled kernels take a real array: C-contiguous float64 (no copy
    where it is one already)."""
    return np.ascontiguousarray(a, dtype=np.float64)


def _i64(a: Any) -> np.ndarray:
    """``a`` as the compiled kernels take an index or integer array: C-contiguous int64."""
    return np.ascontiguousarray(a, dtype=np.int64)


# Placeholders. The tick kernel has one compiled signature (jit.plain_array), so it takes
# every law's arrays on every call, whichever laws the configuration runs; a law that does
# not run gets these in place of its own. No law of that configuration reads them and none
# writes them, so one set serves every session; their dtype and number of dimensions are
# the signature's (a shape that is read is noted).
_NO_LTI = {     # the Q-parameterised (LTI) controller's and the playback's, for other laws
    "Ak": np.zeros((0, 0)), "Bk": np.zeros((0, 0)), "Ck": np.zeros((0, 0)),
    "Dk": np.zeros((0, 0)), "e_idx": np.zeros(0, dtype=np.int64),
    "init_idx": np.zeros(0, dtype=np.int64), "yaw_gain": np.zeros((0, 0)),
    "yaw_idx": np.zeros(0, dtype=np.int64), "Wt": np.zeros((2, 0)),
    "table": np.zeros((1, 1, 2))}
_NO_OBSERVER = {    # the linear observer's, for the other estimators
    "outputs": np.zeros(0, dtype=np.int64), "Ad": np.zeros((6, 6)), "Bd": np.zeros((6, 2)),
    "Cm": np.zeros((0, 6)), "Kg": np.zeros((6, 0)), "ox_op": np.zeros(6),
    "ou_op": np.zeros(2)}
_NO_PLANT_ROWS = np.zeros((1, 1))                 # a linear plant's parameters, constants
_NO_LINEAR = (np.zeros((6, 6)), np.zeros((6, 2)), np.zeros((6, 3)))   # A, B, E: nonlinear
_ZERO_E = np.zeros((6, 3))  # a linear model without a disturbance input (read: zero rows)
_NO_REF_ROWS = np.zeros((1, 1, L.N_STATES))      # ref_a or ref_b where no law reads them
# (ref_b's second size is read: 1 lets the state feedback run its rows in SIMD)
_NO_COURSE = (np.zeros((2, L.CW_WIDTH)), np.zeros(L.CP_WIDTH))        # CW, CP
_NO_COMMANDS = np.zeros((1, L.N_INPUTS))          # the commands of a call given none
_ALL_ROBOTS = np.ones(1, dtype=np.int64)          # the selection of a call over every robot
_NO_MEAS_RECORD = np.empty((1, 1, L.N_MEAS))      # records of a session that keeps no
_NO_EST_RECORD = np.empty((1, 1, L.N_STATES))     # measurements (the kernel writes none)


# --------------------------------------------------------------------------- controllers
def _lti_arrays(code: int, controller: Any) -> dict[str, Any]:
    out: dict[str, Any] = dict(_NO_LTI, n_state=0)
    if code == L.CTRL_LTI:
        from twipkit.control.youla import DRIVE_INDEX, WHEEL_TRANSFORM, YAW_INDEX

        d = controller.design
        out.update(Ak=_f64(d.Ak), Bk=_f64(d.Bk), Ck=_f64(d.Ck), Dk=_f64(d.Dk),
                   e_idx=_i64(controller._out),
                   init_idx=_i64(DRIVE_INDEX if controller.initial_estimate ==
                                 "observation" else []),
                   yaw_gain=_f64(np.atleast_2d(d.yaw_gain)), yaw_idx=_i64(YAW_INDEX),
                   Wt=_f64(WHEEL_TRANSFORM), n_state=d.Ak.shape[0] + 1)
    elif code == L.CTRL_PLAYBACK:
        out["table"] = controller.table
    return out


def _controller_setup(code: int, controller: Any, batch: int) -> tuple[dict[str, Any],
                                                                      np.ndarray]:
    base = C._controller_arrays(code, controller)     # dummies for the codes it lacks
    lti = _lti_arrays(code, controller)
    width = max(base["n_state"], lti["n_state"], 1)
    cst = np.zeros((batch, width))
    if code == L.CTRL_LTI:
        cst[:, lti["n_state"] - 1] = 1.0        # the first tick starts the filter's state
        base = dict(base, x_op=_f64(controller._x_op).copy(),
                    u_op=_f64(controller._u_op).copy())
    base.update(lti)
    return base, cst


# --------------------------------------------------------------------------- sensors
def _level(value: Any, batch: int) -> np.ndarray:
    """A sensor's noise level (one, or one per robot) for each of ``batch`` robots (a
    read-only view: the caller copies it into the sensors' array)."""
    return np.broadcast_to(_f64(value), (batch,))


def _sensor_setup(suite: Any, model: Plant, p: np.ndarray | None, batch: int,
                  dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool,
                                      bool]:
    """(SC, SR, SS, NK the noise keys, needs the derivative, has a fast sensor): SR, SS
    and NK one row per field, the robots along it (layout.py)."""
    from twipkit.sim.engine.rng import stream_keys
    from twipkit.sim.sensors import geometry_from_params

    SC = np.zeros((L.N_SENSOR_KINDS, L.SC_WIDTH))
    SR = np.zeros((L.SR_WIDTH, batch))
    SS = np.zeros((L.SS_WIDTH, batch))
    SS[L.SS_NEXT_DUE:L.SS_NEXT_DUE + L.N_SENSOR_KINDS] = -math.inf
    NK = np.zeros((L.N_SENSOR_KINDS, L.NK_WIDTH, batch), dtype=np.uint64)
    if suite is None:
        return SC, SR, SS, NK, False, False
    geometry = geometry_from_params(model, p, batch)
    suite.reset(batch, dt=dt, geometry=geometry)
    inf = math.inf
    fast = False
    if "gravity" in geometry:
        SR[L.SR_G] = geometry["gravity"]
        SR[L.SR_ALPHA] = geometry["slope"]
    for sensor in suite.sensors:
        kind, _ = _sensor_kind(sensor)
        c = SC[kind]
        c[L.SC_PRESENT] = 1.0
        c[L.SC_PERIOD] = sensor.period
        c[L.SC_FAST] = 1.0 if sensor.period < dt * (1.0 - 1e-9) else 0.0
        c[L.SC_MEAN] = 1.0 if sensor.readout == "mean" else 0.0
        fast |= bool(c[L.SC_FAST])
        if kind == L.S_ACC:
            c[L.ACC_HEIGHT] = sensor.mount_height
            c[L.ACC_BIAS_F], c[L.ACC_BIAS_U] = sensor.bias
            c[L.ACC_RANGE] = inf if sensor.range is None else sensor.range
            SR[L.SR_ACC_STD] = _level(sensor.noise_std, batch)
        elif kind == L.S_GYRO:
            c[L.GYRO_WALK] = sensor.bias_random_walk * math.sqrt(sensor.period)
            c[L.GYRO_TAU] = 0.0 if sensor.bandwidth_hz is None else \
                1.0 / (2.0 * math.pi * sensor.bandwidth_hz)
            c[L.GYRO_RANGE] = inf if sensor.range is None else sensor.range
            SR[L.SR_GYRO_STD] = _level(sensor.noise_std, batch)
            SS[L.SS_GYRO_BIAS:L.SS_GYRO_BIAS + 2] = np.asarray(sensor.bias0, float)[:, None]
        elif kind == L.S_TILT:
            c[L.TILT_TAU] = 0.0 if sensor.bandwidth_hz is None else \
                1.0 / (2.0 * math.pi * sensor.bandwidth_hz)
            c[L.TILT_RANGE] = inf if sensor.range is None else sensor.range
            SR[L.SR_TILT_STD] = _level(sensor.resolution, batch)
        else:
            c[L.ENC_Q] = sensor.step
            SR[L.SR_ENC_R] = sensor._R
            SR[L.SR_ENC_L] = sensor._L
        if kind != L.S_ENC:
            # the sensor's stream (twipkit.sim.engine.rng): computed where it samples
            noisy = np.any(SR[(L.SR_ACC_STD, L.SR_GYRO_STD, L.SR_TILT_STD)[kind]] != 0.0)
            if kind == L.S_GYRO:
                noisy = noisy or c[L.GYRO_WALK] != 0.0
            c[L.SC_NOISY] = 1.0 if noisy else 0.0
            if noisy:
                NK[kind] = stream_keys(sensor.seed, batch).T
    return SC, SR, SS, NK, suite.needs_derivative, fast


# --------------------------------------------------------------------------- estimators
def _estimator_setup(estimator: Any, suite: Any, batch: int) -> dict[str, Any]:
    from twipkit.estimation.base import check_measurements

    code, filt, _ = _estimator_code(estimator)
    EC = np.zeros(L.EC_WIDTH)
    out: dict[str, Any] = dict(_NO_OBSERVER, code=code, EC=EC,
                               ES=np.zeros((batch, L.ES_WIDTH)))
    if estimator is None:
        return out
    # (every caller has the sensors' keys here: Session refuses an estimator without
    # sensors, the offline steppers give their readings' keys)
    estimator.reset(batch)
    # the estimator's own check: every measurement it reads must come from a fitted sensor
    check_measurements({key: np.zeros(batch) for key in suite.keys},
                       estimator.required_measurements, batch)
    EC[L.EC_DT] = estimator.dt
    if code == L.EST_TILT:
        EC[L.EC_TILT_FROM_ACCEL] = 1.0 if estimator.tilt_source == "accelerometer" else 0.0
        EC[L.EC_FILTER] = filt
        EC[L.EC_YAW_GYRO] = 1.0 if estimator.yaw_rate == "gyro" else 0.0
        odo = estimator.odometry
        if odo is not None:
            EC[L.EC_ODOMETRY] = 1.0
            EC[L.EC_R], EC[L.EC_L], EC[L.EC_BETA] = odo.radius, odo.half_track, odo.beta
        if filt == L.FILTER_COMPLEMENTARY:
            EC[L.EC_A] = estimator.filter.a
        elif filt == L.FILTER_KALMAN:
            kf = estimator.filter
            EC[L.EC_P0_ANGLE], EC[L.EC_P0_BIAS] = kf.P0[0, 0], kf.P0[1, 1]
            EC[L.EC_Q_ANGLE], EC[L.EC_Q_BIAS] = kf.Q[0, 0], kf.Q[1, 1]
            EC[L.EC_R_ANGLE] = kf.angle_variance
    else:
        EC[L.EC_TILT_FROM_ACCEL] = 1.0 if estimator._source.get("phi") == "accelerometer" \
            else 0.0
        EC[L.EC_R] = estimator.wheel_radius or 0.0
        EC[L.EC_L] = estimator.half_track or 0.0
        ES = np.zeros((batch, max(L.ES_WIDTH, 7)))
        ES[:, :6] = estimator._initial
        out.update(ES=ES, outputs=_i64([_STATE_NAMES.index(o) for o in estimator.outputs]),
                   Ad=_f64(estimator.Ad), Bd=_f64(estimator.Bd), Cm=_f64(estimator.C),
                   Kg=_f64(estimator.gain), ox_op=_f64(estimator._x_op).copy(),
                   ou_op=_f64(estimator._u_op).copy())
    return out


# --------------------------------------------------------------------------- the run
UNBOUNDED = 2 ** 62
"""``n_ticks`` of a :class:`Session` without an end (the Stepper's)."""


class Session:
    """The compiled loop's arrays for one batch, advanced a call of ticks at a time.

    :func:`run` and the :class:`~twipkit.sim.engine.Stepper` both drive one: each
    :meth:`advance` is one :func:`~twipkit.sim.engine.kernel.tick_kernel` call (the
    sensors' noise computed inside it, :mod:`twipkit.sim.engine.rng`).

    Parameters
    ----------
    model, controller, x0, reference, substeps, delay, actuator, sensors, estimator,
    disturbances, params, limit
        As for :func:`~twipkit.sim.engine.simulate` (validated by the caller). The
        controller may be None, or one without a compiled law: then every call gives the
        commands (``advance(commands=...)``).
    dt : float
        Tick period, s.
    n_ticks : int
        The run's last tick (:data:`UNBOUNDED`: none).
    every : int
        Record every n-th tick (``record=False``: nothing is recorded).
    batch : int, optional
        Robots, where x0 and params give one row.
    """

    def __init__(self, model: Plant, controller: Any, *, dt: float, n_ticks: int, x0: Any,
                 reference: Any, substeps: int, delay: int, actuator: Any, sensors: Any,
                 estimator: Any, disturbances: Sequence[Any], params: Any, limit: float,
                 every: int = 1, record: bool = True, batch: int | None = None) -> None:
        from twipkit.model.dynamics import LinearPlant
        from twipkit.sim.reference import ReferenceLaw

        x0_arr = np.asarray(x0, dtype=float)
        p_arr = None if params is None else np.asarray(params, dtype=float)
        n = setup.batch_of(x0_arr, p_arr)
        if batch is not None and batch != n:
            if n != 1:
                raise SimulationError(f"batch = {batch} robots, but x0/params give {n}")
            n = batch
        self.model, self.controller, self.estimator = model, controller, estimator
        self.batch, self.dt, self.n_ticks, self.substeps = n, float(dt), n_ticks, substeps
        self.delay, self.limit, self.every = delay, limit, every
        x = setup.initial(x0_arr, n)
        p = setup.plant_params(model, p_arr, n)
        self.p = p
        self.disturbances, act = setup.check_loads(disturbances, actuator)
        self.act = act
        self.suite = suite = setup.suite(sensors)
        if estimator is not None and suite is None:
            raise SimulationError("an estimator needs sensors; give sensors=...")
        code = None
        if controller is not None:
            code, _ = _controller_code(controller)
            controller.reset(n)
        self.compiled_controller = code is not None
        act.reset(n, model=model, params=p)

        linear = isinstance(model, LinearPlant)
        self.h = h = dt / substeps
        # every caller has asked why_not first, so the actuator has a compiled law
        act_code, _ = codes.actuator_code(act)
        carr, cst = _controller_setup(-1 if code is None else code, controller, n)
        self.carr = carr
        af, ast = C._actuator_arrays(act_code, act, h, n)
        self.af = af
        if linear:
            self.P = self.CC = _NO_PLANT_ROWS
            self.A, self.B = _f64(model.linear.A), _f64(model.linear.B)
            self.E = _ZERO_E if model.linear.E is None else _f64(model.linear.E)
        else:
            self.P = _f64(model.param_vector()[None, :] if p is None else p)
            self.CC = C._plant_constants(model, self.P)
            self.A, self.B, self.E = _NO_LINEAR
        self.S = _plant_block(self.CC, n)
        SC, SR, SS, NK, need_xdot, fast = _sensor_setup(suite, model, p, n, dt)
        self.SC, self.SR, self.NK = SC, SR, NK
        # each sensor's samples taken (its noise counter): not law state, so a restarted
        # robot's stream runs on (reset_robots)
        self.NS = np.zeros((L.N_SENSOR_KINDS, n), dtype=np.int64)
        self.python_estimator = estimator is not None and \
            _estimator_code(estimator)[0] is None
        if self.python_estimator:
            # run in Python between ticks (its estimate written into XH)
            from twipkit.estimation.base import check_measurements

            estimator.reset(n)       # with a suite: an estimator without one is refused above
            check_measurements({key: np.zeros(n) for key in suite.keys},
                               estimator.required_measurements, n)
            est = _estimator_setup(None, suite, n)
            est["code"] = L.EST_GIVEN
        else:
            est = _estimator_setup(estimator, suite, n)
        self.est = est

        # recording
        self.record_meas = record and suite is not None
        if record:
            self.ticks = setup.record_ticks(n_ticks, every)
            T = len(self.ticks)
        else:
            self.ticks, T, every = np.zeros(1, dtype=np.int64), 1, UNBOUNDED
        self.rec_states = np.empty((n, T, L.N_STATES))
        self.rec_xy = np.empty((n, T, 2))
        self.rec_cmd = np.empty((n, T, L.N_INPUTS))
        self.rec_req = np.empty((n, T, L.N_INPUTS))
        self.rec_ref = np.empty((n, T, L.N_STATES))
        if self.record_meas:
            self.rec_meas = np.empty((n, T, L.N_MEAS))
            self.rec_est = np.empty((n, T, L.N_STATES))
        else:
            self.rec_meas, self.rec_est = _NO_MEAS_RECORD, _NO_EST_RECORD
        self.end_slot = np.full(n, -1, dtype=np.int64)

        # the per-robot state of every law, and its fresh values (reset_robots)
        self.y = np.zeros((n, L.N_Y))
        self.status = np.zeros(n, dtype=np.int64)
        self.end_time = np.empty(n)                 # place() below sets every robot's
        self.active = np.ones(n, dtype=np.int64)
        self.state = {
            "cst": cst, "ast": ast, "latched": np.zeros((n, L.N_INPUTS)),
            "pend": np.zeros((n, max(delay, 1), L.N_INPUTS)),
            "pend_pos": np.zeros(n, dtype=np.int64), "SS": SS, "RD": np.zeros((n, L.N_MEAS)),
            "ES": est["ES"], "u_prev_cmd": np.zeros((n, L.N_INPUTS)),
            "u_prev_app": np.zeros((n, L.N_INPUTS)), "XH": np.zeros((n, L.N_STATES)),
            "UREQ": np.zeros((n, L.N_INPUTS)), "CS": np.zeros((n, L.CS_WIDTH))}
        self.fresh = {key: value.copy() for key, value in self.state.items()}
        self.place(np.full(n, True), x, 0.0)

        self.d = _disturbance_arrays(self.disturbances, n)
        self.CW, self.CP = _NO_COURSE
        self.reference = reference
        python_law = isinstance(reference, ReferenceLaw) and \
            codes.reference_code(reference)[0] is None
        if python_law or (controller is not None and code is None):
            # the caller evaluates the reference per tick (advance(ref=...)): a reference
            # law of one's own, or any reference under a controller run in Python (which
            # needs it before the kernel call)
            self.ref_kind, self.ref_a, self.ref_b = L.REF_TABLE, None, _NO_REF_ROWS
            self.ref_fn, self.ref_width, self.ref_check = None, n, None
            self.ref_given = True
        else:
            (self.ref_kind, self.ref_a, self.ref_b, self.ref_fn, self.ref_width,
             self.ref_check) = _reference_setup(reference, n)
            self.ref_given = False
            if self.ref_kind == L.REF_COURSE:
                self.CW, self.CP = reference.arrays()
        # calls: bounded by the tabulated reference
        per_tick = L.N_STATES * self.ref_width if self.ref_kind == L.REF_TABLE else 0
        self.chunk = UNBOUNDED if not per_tick else max(1, _CHUNK_VALUES // per_tick)
        self.ints = _i64([L.PLANT_LINEAR if linear else L.PLANT_NONLINEAR,
                          int(model.input_unit == "V"), self.ref_kind,
                          L.CTRL_SF if code is None else code, act_code, delay, est["code"],
                          int(suite is not None), int(need_xdot), int(fast), every,
                          int(self.record_meas), 0, 0, 0, 0])
        self.k = 0
        # the kernel's read-only inputs as its one compiled signature takes them: a law's
        # array given read-only or strided would otherwise compile the kernel anew
        # (jit.plain_array); the arrays the kernel writes are this session's own
        self.carr = {k: plain_array(v) for k, v in self.carr.items()}
        self.est = {k: v if k == "ES" else plain_array(v) for k, v in self.est.items()}
        for name in ("P", "CC", "A", "B", "E", "af", "SC", "SR", "NK", "CW", "CP"):
            setattr(self, name, plain_array(getattr(self, name)))
        self.d = tuple(plain_array(a) for a in self.d)

    # ----------------------------------------------------------------- state
    def place(self, mask: np.ndarray, x: np.ndarray, t: float) -> None:
        """Robots ``mask`` at states ``x`` (one row each) with fresh law state, at time t."""
        # every robot (a run's start): a slice, not a gather (10,000 robots: 6 ms -> 1 ms)
        rows = slice(None) if mask.all() else np.flatnonzero(mask)
        for key, value in self.state.items():
            if key == "SS":     # (one row per field, the robots along it: layout.py)
                value[:, rows] = self.fresh[key][:, rows]
            else:
                value[rows] = self.fresh[key][rows]
        self.y[rows] = np.concatenate([x, np.zeros((x.shape[0], 2))], axis=1)
        fallen = np.abs(x[:, L.PHI]) > self.limit
        self.status[rows] = np.where(fallen, L.FALLEN, L.OK)
        self.end_time[rows] = np.where(fallen, t, math.inf if self.n_ticks == UNBOUNDED
                                       else self.n_ticks * self.dt)
        self.active[rows] = (~fallen).astype(np.int64)

    # ----------------------------------------------------------------- calls
    def decide(self, ref_rows: np.ndarray | None = None) -> np.ndarray:
        """The built-in controller's request (N, 2) at the present tick, its state stepped
        once, nothing else advanced (``ref_rows`` (1, N, 6): a reference the caller
        evaluated)."""
        self.call(self.k, self.k + 1, resume=True, end=False, ref_rows=ref_rows,
                  decide=1)
        return self.state["UREQ"].copy()

    def hold(self, commands: np.ndarray | None = None,
             ref_rows: np.ndarray | None = None) -> np.ndarray:
        """The present tick up to the plant: the request (the controller's, or
        ``commands``) through the delay into an ideal actuator, the tick recorded; returns
        the input (N, 2) held over the tick. :meth:`accept` closes the tick."""
        if self.ints[4] != L.ACT_IDEAL:
            raise SimulationError("an externally integrated tick needs an ideal actuator "
                                  "(a lag or a PWM driver changes the input within it)")
        self.call(self.k, self.k + 1, resume=True, end=False, commands=commands,
                  ref_rows=ref_rows, decide=2)
        return self.state["latched"].copy()

    def accept(self, y_new: np.ndarray) -> None:
        """Close the tick :meth:`hold` began with the plant's state (N, 8) at its end
        (integrated by the caller): running robots with a non-finite state are
        "diverged" (kept at their last state), those past the fall limit "fallen"
        (frozen there); then the sensors and the estimator at the new tick."""
        # (N, 8) from the callers (Stepper.accept checks the user's shapes first)
        y_new = _f64(y_new)
        t_end = (self.k + 1) * self.dt
        run_ = self.active != 0
        bad = run_ & ~np.all(np.isfinite(y_new), axis=1)
        fell = run_ & ~bad & (np.abs(y_new[:, L.PHI]) > self.limit)
        take = run_ & ~bad
        self.y[take] = y_new[take]
        self.status[bad] = L.DIVERGED
        self.status[fell] = L.FALLEN
        self.end_time[bad | fell] = t_end
        self.active[bad | fell] = 0
        self.k += 1
        self.call(self.k, self.k, resume=False, end=True)

    def call(self, k0: int, k1: int, *, resume: bool, end: bool,
             commands: np.ndarray | None = None, ref_rows: np.ndarray | None = None,
             select: np.ndarray | None = None, decide: int = 0) -> None:
        """One kernel call over ticks k0 .. k1-1 (:func:`tick_kernel` for ``resume``,
        ``end``, ``commands``; ``ref_rows`` (k1-k0, N, 6): the reference the caller
        evaluated; ``select`` (N,) bool: only these robots)."""
        ints = self.ints.copy()
        ints[12], ints[13], ints[14] = int(resume), int(end), int(commands is not None)
        ints[15] = int(decide)
        ref_a, ref_k0 = self.ref_a, 0
        if self.ref_kind == L.REF_TABLE:
            if ref_rows is not None:
                ref_a, ref_k0 = ref_rows, k0
            elif self.ref_given:
                ref_a = np.zeros((max(k1 - k0, 1), self.batch, L.N_STATES))
                ref_k0 = k0
            else:
                ref_a = _tabulate(self.ref_fn, self.ref_check, k0,
                                  max(min(k1, self.n_ticks + 1), k0 + 1), self.dt,
                                  self.ref_width)
                ref_k0 = k0
        # a small call runs on this thread alone: waking the worker threads costs more
        # than the work (milliseconds on a loaded machine)
        work = (self.batch if select is None else 1) * max(k1 - k0, 1) * self.substeps
        self._kernel(int(k0), int(k1), ints, plain_array(ref_a), int(ref_k0),
                     None if commands is None else plain_array(commands), select,
                     1 if work < _PARALLEL_WORK else None)

    def _kernel(self, k0: int, k1: int, ints: np.ndarray, ref_a: np.ndarray, ref_k0: int,
                commands: np.ndarray | None, select: np.ndarray | None,
                threads: int | None = None) -> None:
        from twipkit.sim.engine.kernel import tick_kernel

        st, c, d = self.state, self.carr, self.d
        est = self.est
        tick_kernel(k0, k1, int(self.n_ticks), float(self.dt), int(self.substeps),
                    float(self.h), float(self.limit), ints,
                    self.y, self.P, self.CC, self.A, self.B, self.E, self.active,
                    self.status, self.end_time, self.end_slot, ref_a,
                    plain_array(self.ref_b), ref_k0,
                    self.CW, self.CP, st["CS"],
                    st["cst"], c["K"], c["Nr"], c["x_op"], c["u_op"], c["Ki"], c["int_idx"],
                    c["Ks"], c["Ns"], c["prem"], c["grid_phi"], c["grid_rate"],
                    c["grid_index"], c["cf"], c["ci"], c["Ak"], c["Bk"], c["Ck"], c["Dk"],
                    c["e_idx"], c["init_idx"], c["yaw_gain"], c["yaw_idx"], c["Wt"],
                    c["table"], 0, st["ast"], st["latched"], self.af, st["pend"],
                    st["pend_pos"], d[0], d[1], d[2], d[3], self.SC, self.SR, st["SS"],
                    st["RD"], self.NK, self.NS, est["EC"], st["ES"], est["outputs"], est["Ad"],
                    est["Bd"], est["Cm"], est["Kg"], est["ox_op"], est["ou_op"],
                    st["u_prev_cmd"], st["u_prev_app"], self.rec_states, self.rec_xy,
                    self.rec_cmd, self.rec_req, self.rec_ref, self.rec_meas, self.rec_est,
                    st["XH"], st["UREQ"], _NO_COMMANDS if commands is None else commands,
                    _ALL_ROBOTS if select is None else
                    select.astype(np.int64), self.S, threads=threads)

    def resample(self, mask: np.ndarray) -> None:
        """Robots ``mask`` sample every sensor and estimate again at the present tick
        (restarted robots), with the normals of each sensor's latest sample (its sample
        index stepped back by one, then counted again): no stream moves, so a restarted
        robot's noise runs on where it was and nobody else's changes."""
        if self.suite is None:
            # no sensors, so no estimator: the observation is the state (what the kernel's
            # closing observation would do, without a kernel call)
            self.state["XH"][mask] = self.y[mask, :L.N_STATES]
            return
        nd = self.state["SS"][L.SS_NEXT_DUE:L.SS_NEXT_DUE + L.N_SENSOR_KINDS]
        kept = nd[:, mask].copy()
        counts = self.NS[:, mask].copy()
        nd[:, mask] = -math.inf
        self.NS[:, mask] = np.maximum(counts - 1, 0)
        self.call(self.k, self.k, resume=False, end=True, select=mask)
        nd[:, mask] = kept
        self.NS[:, mask] = counts

    def advance(self, ticks: int, commands: np.ndarray | None = None) -> None:
        """``ticks`` ticks from the present one, closing on the observation at the new
        present tick (as many kernel calls as the tabulated reference's chunk bounds; a
        reference evaluated in Python goes tick by tick through :meth:`call` instead)."""
        done = 0
        while done < ticks:
            m = min(ticks - done, self.chunk)
            self.call(self.k, self.k + m, resume=True, end=True, commands=commands)
            self.k += m
            done += m

    # ----------------------------------------------------------------- results
    def result(self, description: dict[str, Any] | None, kernel: str) -> SimResult:
        """The recorded run as a :class:`SimResult` (of a run with an end: ``end_time`` is
        the run's end for a robot still running, :meth:`place` sets it)."""
        dt = self.dt
        T = len(self.ticks)
        end_index = np.where(self.end_slot < 0, T - 1, self.end_slot)
        measurements: dict[str, np.ndarray] = {}
        estimates: dict[str, np.ndarray] = {}
        if self.suite is not None:
            for key in self.suite.keys:
                measurements[key] = self.rec_meas[:, :, _MEAS_NAMES.index(key)].copy()
            if self.estimator is not None:
                for j, name in enumerate(_STATE_NAMES):
                    estimates[name] = self.rec_est[:, :, j].copy()
        desc = setup.describe_run(description, model=self.model, controller=self.controller,
                                  estimator=self.estimator, suite=self.suite,
                                  actuator=self.act, disturbances=self.disturbances,
                                  delay=self.delay)
        return SimResult(
            t=self.ticks * dt, states=self.rec_states, X=self.rec_xy[:, :, 0].copy(),
            Y=self.rec_xy[:, :, 1].copy(), commands=self.rec_cmd, requested=self.rec_req,
            references=self.rec_ref, measurements=measurements, estimates=estimates,
            status=tuple(_STATUS_NAMES[self.status].tolist()),
            end_time=self.end_time.copy(),
            end_index=end_index, input_unit=self.model.input_unit, dt=dt,
            record_every=self.every, substeps=self.substeps, fall_limit=self.limit,
            description=desc, kernel=kernel)


def session_for_run(model: Plant, controller: Any, *, duration: float, x0: Any,
                    reference: Any, substeps: int, delay_ticks: int, actuator: Any,
                    sensors: Any, estimator: Any, disturbances: Sequence[Any], params: Any,
                    fall_limit: float, record_every: int) -> Session:
    """The :class:`Session` of a whole run with :func:`~twipkit.sim.engine.simulate`'s
    arguments, checked (duration, delay, fall limit, recording) as ``simulate`` checks them."""
    dt, n_ticks, delay, limit, every = setup.check_common(controller, duration, delay_ticks,
                                                          fall_limit, record_every)
    return Session(model, controller, dt=dt, n_ticks=n_ticks, x0=x0, reference=reference,
                   substeps=substeps, delay=delay, actuator=actuator, sensors=sensors,
                   estimator=estimator, disturbances=disturbances, params=params, limit=limit,
                   every=every)


def run(model: Plant, controller: Any, *, duration: float, x0: Any, reference: Any,
        substeps: int, delay_ticks: int, actuator: Any, sensors: Any, estimator: Any,
        disturbances: Sequence[Any], params: Any, fall_limit: float, record_every: int,
        progress: Any, description: dict[str, Any] | None) -> SimResult:
    """The compiled :func:`~twipkit.sim.engine.simulate` (same arguments). Call it only
    where :func:`why_not` returns None."""
    s = session_for_run(model, controller, duration=duration, x0=x0, reference=reference,
                        substeps=substeps, delay_ticks=delay_ticks, actuator=actuator,
                        sensors=sensors, estimator=estimator, disturbances=disturbances,
                        params=params, fall_limit=fall_limit, record_every=record_every)
    n_ticks = s.n_ticks
    chunk = min(s.chunk, n_ticks + 1)
    if progress is not None:
        chunk = min(chunk, max(1, (n_ticks + 1) // 100))
    k0 = 0
    with np.errstate(all="ignore"):
        while k0 <= n_ticks:
            k1 = min(k0 + chunk, n_ticks + 1)
            s.call(k0, k1, resume=False, end=False)
            k0 = k1
            if progress is not None:
                progress(min(k1, n_ticks), n_ticks)
    return s.result(description, "compiled")


def _plant_block(CC: np.ndarray, batch: int) -> np.ndarray:
    """The tick loop's block array (n_blocks, rows * BLOCK): the plant's constant rows
    (``CC``, one row per robot or one for all) laid out lane by lane
    (:mod:`twipkit.sim.engine.compiled`'s block layout); the loop fills the other rows."""
    W = C._W
    n_blocks = -(-batch // W)
    rows = C._N_ROWS
    S = np.zeros((n_blocks, rows, W))
    if CC.shape[1] > C._RV:
        lanes = np.zeros((n_blocks * W, CC.shape[1] - C._RV))
        lanes[:batch] = np.broadcast_to(CC[:, C._RV:], (batch, CC.shape[1] - C._RV))
        S[:, C._RV:CC.shape[1], :] = lanes.reshape(n_blocks, W, -1).transpose(0, 2, 1)
    return np.ascontiguousarray(S.reshape(n_blocks, rows * W))


def _disturbance_arrays(disturbances: Sequence[Any], batch: int) -> tuple[np.ndarray, ...]:
    n_d = len(disturbances)
    d_start = _f64([dd.start for dd in disturbances])
    d_end = _f64([dd.start + dd.duration for dd in disturbances])
    d_vec = _f64([dd.vector for dd in disturbances]).reshape(n_d, 3)
    # magnitudes: one column shared by the batch, or one per robot (none: (0, 1))
    sizes = {dd._mag.shape[0] for dd in disturbances}
    width = batch if sizes - {1} else 1
    for size in sizes - {1, batch}:
        raise SimulationError(f"a disturbance with per-robot magnitudes has {size} "
                              f"values; the batch has {batch} robots")
    d_mag = np.empty((n_d, width))
    for m, dd in enumerate(disturbances):
        d_mag[m] = np.broadcast_to(dd._mag, (width,))
    return d_start, d_end, d_vec, d_mag


def _reference_setup(reference: Any, batch: int) -> tuple:
    """(kind, a, b, callable, width, check): kinds ``L.REF_*``, constant, ramp, tabulated
    callable, or the compiled course follower (its arrays: ``CourseFollower.arrays``)."""
    ref_b = _NO_REF_ROWS
    if codes.reference_code(reference)[0] == L.REF_COURSE:
        return L.REF_COURSE, _NO_REF_ROWS, ref_b, None, 1, None
    if reference is None or not callable(reference):
        const = setup.reference_fn(reference, batch)(0.0)
        const = const[:1] if np.all(const == const[:1]) else const
        return 0, _f64(const)[None], ref_b, None, 1, None
    if isinstance(reference, C.RampReference):
        ref_a = _f64(np.atleast_2d(reference.start))[None]
        ref_b = _f64(np.atleast_2d(reference.rate))[None]
        for arr in (ref_a, ref_b):
            if arr.shape[1] not in (1, batch):
                raise SimulationError(f"reference must have shape (6,) or ({batch}, 6); got "
                                      f"{arr.shape[1:]}")       # the shape given
        return 1, ref_a, ref_b, None, 1, None
    check = setup.reference_fn(reference, batch)
    first = _f64(reference(0.0))        # (its shape: one row for all, or one per robot)
    width = 1 if first.shape == (L.N_STATES,) else batch
    return 2, None, ref_b, reference if width == 1 else check, width, check


def _tabulate(fn: Any, check: Any, k0: int, k1: int, dt: float, width: int) -> np.ndarray:
    table = np.empty((k1 - k0, width, L.N_STATES))
    for k in range(k0, k1):
        value = fn(k * dt)
        if width == 1:
            value = _f64(value)
            if value.shape != (L.N_STATES,):
                value = check(k * dt)     # raises the engine's message
        table[k - k0] = value
    return table
