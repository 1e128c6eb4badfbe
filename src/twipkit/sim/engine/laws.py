"""The per-tick laws of sensors, estimators, LTI controllers and linear plants, compiled.

Each law is a numba function over one robot's plain arrays: its parameters (a row of
floats laid out by the offsets in :mod:`twipkit.sim.engine.layout`) and its state (a row it
updates in place; the sensor and estimator laws take the batch's state array and the
robot's row, and are inlined into the tick loop's loops over a block's lanes). The
compiled tick loop (:mod:`twipkit.sim.engine.kernel`) calls them; the Python classes in
:mod:`twipkit.sim.sensors`, :mod:`twipkit.estimation` and :mod:`twipkit.control.youla`
describe the law and produce these arrays.

Sensors (one of each kind at most, :class:`~twipkit.sim.sensors.SensorSuite` rules):

* sampling schedule (:func:`due`): a sensor samples at the first tick (or, for a sensor
  faster than the controller, the first RK4 substep boundary) at or after each due time,
  the due times ``t0 + m / rate_hz``; between samples its reading is held. A sensor faster
  than the controller gives the tick its latest sample (``readout = "latest"``,
  decimation) or the mean of its samples since the previous tick (``"mean"``, averaging;
  :func:`twipkit.sim.engine.kernel.readout_mean`);
* :func:`accelerometer`, :func:`gyro`, :func:`tilt_sensor`, :func:`encoders`: the models of
  :mod:`twipkit.sim.sensors` (its docstrings state the equations); noise enters as
  ``std * z`` with ``z`` a standard normal computed where the sensor samples, from its
  counter-based stream (:mod:`twipkit.sim.engine.rng`: Philox4x32-10 of the robot's key
  and the sample index, then Box-Muller).

Estimators: :func:`tilt_odometry` (complementary, direct, Kalman tilt with gyro bias; wheel
odometry: :func:`tilt_filter` of the tilt :func:`tilt_angle` reads), :func:`linear_observer`
(the steady-state Kalman filter of LQG).

Controllers: :func:`lti_controller` (a discrete state-space filter: the Q-parameterised
controller of the Q-parameterisation paper (2016), or any LTI law in that form),
:func:`playback` (a command table).

References: :func:`pure_pursuit` (the course follower of :mod:`twipkit.sim.course`; its
docstring states the law), :func:`pure_pursuit_batch` (the same over a batch, for callers
outside the tick loop).

Plant: :func:`linear_rhs` (``A x + B u + E d`` of a published linear model).

Disturbances: :func:`force` (the sum of the force steps, pulses and impulses of
:mod:`twipkit.sim.disturbances` acting at a time), :func:`forces` (the same for every robot,
for callers outside the tick loop: :func:`~twipkit.sim.engine.simulate_reference`,
:func:`~twipkit.sim.engine.offline.disturbance_forces`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from twipkit.sim.engine import layout as L
from twipkit.sim.engine.compiled import _borrow
from twipkit.sim.engine.elementary import atan2, sincos
from twipkit.sim.engine.jit import compiled_callers, inlined

FASTMATH = {"nsz", "arcp", "contract", "afn"}

# a sensor or estimator law, run per lane inside the tick loop's loops over a block:
# inlined by LLVM (jit.inlined: typed and lowered once, not at every call site as numba's
# inline="always" would; no call, no array views counted per lane); its scalar callers
# (offline, tests) call the same function. Inlined code takes its caller's flags: the
# callers that run these laws (kernel.sense, tilt_odometry_lanes, the offline steppers)
# are compiled without fastmath (LAW_FLAGS; "fastmath": False said explicitly, else a
# callee compiled for a fastmath caller inherits its flags), so that every operation is
# the IEEE one, the same in a SIMD lane as in a scalar one and in every caller (fused
# multiply-adds, which fastmath's "contract" allows, are chosen by the code generator and
# could differ between them)
_law = inlined(python={"error_model": "numpy"})
LAW_FLAGS = {"cache": True, "error_model": "numpy", "fastmath": False}


@_law
def clip(x: float, lo: float, hi: float) -> float:
    """min(max(x, lo), hi)."""
    return min(max(x, lo), hi)


# --------------------------------------------------------------------------- sampling
@_law
def due(t: float, next_due: float, period: float) -> tuple[bool, float]:
    """(sample now?, the next due time) at time ``t`` (s) for a sensor of ``period`` s.

    ``next_due = -inf`` before the first sample: the first sample is at the first point
    offered. Several due times may pass between points (a period that is not a multiple of
    the points' spacing); they are skipped, never bunched.
    """
    eps = 1e-9 * period
    if t >= next_due - eps:
        nd = t if next_due == -math.inf else next_due
        nd += period
        while nd <= t + eps:
            nd += period
        return True, nd
    return False, next_due


@_law
def lowpass(t: float, u: float, st: np.ndarray, row: int, base: int, tau: float) -> float:
    """First-order low-pass ``tau y' = u - y`` exact for an input linear between samples
    (first-order hold), starting settled on the first sample; ``tau = 0``: none, the
    input as it is, the state neither read nor written (a sensor's time constant is fixed
    for its run, so that state is never read; a caller passing the constant 0 gets
    straight-line code, so a loop over lanes around it vectorises).

    State ``st[base:base+4, row]`` (one row per field, layout.SS_*): y, the previous
    input, the previous time, primed (0/1).
    """
    if tau == 0.0:
        return u        # (no low-pass: its state is never read)
    if st[base + 3, row] == 0.0:
        y = u
    else:
        step = t - st[base + 2, row]
        a = math.exp(-step / tau)
        y0, u0 = st[base, row], st[base + 1, row]
        y = a * y0 + (1.0 - a) * u0 + (u - u0) * (1.0 - tau * (1.0 - a) / step)
    st[base, row] = y
    st[base + 1, row] = u
    st[base + 2, row] = t
    st[base + 3, row] = 1.0
    return y


# --------------------------------------------------------------------------- sensors
@_law
def accelerometer(x: Any, xdot: Any, c: np.ndarray, g: float, alpha: float,
                  std: float, z0: float, z1: float) -> tuple[float, float]:
    """Specific force (forward, up) in body axes, m/s^2, with bias, noise and range.

    ``x``: the state (indexed by layout.PHI, ...), ``xdot`` its derivative; ``c``: the
    sensor's config row (layout.ACC_*).
    """
    h = c[L.ACC_HEIGHT]
    w, psi, phi, pd = x[L.PSI_DOT], x[L.PSI], x[L.PHI], x[L.PHI_DOT]
    s, co = sincos(phi)
    s_a, c_a = sincos(alpha)
    c_psi = sincos(psi)[1]
    a_f = xdot[L.V] + h * (xdot[L.PHI_DOT] * co - (pd * pd + w * w) * s)
    a_u = -h * (xdot[L.PHI_DOT] * s + pd * pd * co)
    f_f = a_f + g * s_a * c_psi
    f_u = a_u + g * c_a
    fwd = f_f * co - f_u * s + c[L.ACC_BIAS_F] + std * z0
    up = f_f * s + f_u * co + c[L.ACC_BIAS_U] + std * z1
    rng = c[L.ACC_RANGE]
    return clip(fwd, -rng, rng), clip(up, -rng, rng)


@_law
def body_rates(x: Any) -> tuple[float, float]:
    """The body's (pitch, yaw) rates, rad/s, that :func:`gyro` senses: ``phi_dot`` and the
    yaw rate about the body's own axis, ``psi_dot cos(phi)``. Straight-line code: over a
    block's lanes it compiles to SIMD code."""
    return x[L.PHI_DOT], x[L.PSI_DOT] * sincos(x[L.PHI])[1]


@_law
def gyro(t: float, pitch_rate: float, yaw_rate: float, c: np.ndarray, tau: float,
         st: np.ndarray, row: int, std: float, z0: float, z1: float, z2: float,
         z3: float) -> tuple[float, float]:
    """(pitch, yaw) rates, rad/s: the low-passed body rates (:func:`body_rates`) plus bias
    (a random walk) and noise.

    ``tau``: the low-pass time constant, s (the config row's layout.GYRO_TAU, given apart
    so that a caller can pass a constant: tau 0, no low-pass, is straight-line code, and a
    loop over lanes around it vectorises). State ``st[:, row]``: layout.SS_GYRO_* (bias
    pitch/yaw, started, two low-pass states). Normals: the walk's two steps ``z0, z1``
    (from the second sample on), then pitch and yaw noise ``z2, z3``.
    """
    started = st[L.SS_GYRO_STARTED, row] != 0.0
    walk = c[L.GYRO_WALK]
    # (selects, not a branch: the same values, and no branch per lane)
    bp, by = st[L.SS_GYRO_BIAS, row], st[L.SS_GYRO_BIAS + 1, row]
    bp = bp + walk * z0 if started else bp
    by = by + walk * z1 if started else by
    st[L.SS_GYRO_BIAS, row] = bp
    st[L.SS_GYRO_BIAS + 1, row] = by
    st[L.SS_GYRO_STARTED, row] = 1.0
    p = lowpass(t, pitch_rate, st, row, L.SS_GYRO_LP, tau)
    y = lowpass(t, yaw_rate, st, row, L.SS_GYRO_LP + 4, tau)
    pitch = p + bp + std * z2
    yaw = y + by + std * z3
    rng = c[L.GYRO_RANGE]
    return clip(pitch, -rng, rng), clip(yaw, -rng, rng)


@_law
def true_tilt(x: Any, alpha: float) -> float:
    """The body's tilt from the true vertical, rad, on a slope of ``alpha`` rad (what
    :func:`tilt_sensor` senses). Straight-line code: over a block's lanes it compiles to
    SIMD code."""
    phi, psi = x[L.PHI], x[L.PSI]
    sa, ca = sincos(alpha)
    s_phi, c_phi = sincos(phi)
    c_psi = sincos(psi)[1]
    up_f = -ca * s_phi + sa * c_psi * c_phi
    up_u = ca * c_phi + sa * c_psi * s_phi
    return atan2(-up_f, up_u)


@_law
def tilt_sensor(t: float, tilt: float, c: np.ndarray, st: np.ndarray, row: int,
                std: float, z0: float) -> float:
    """Inclinometer reading, rad: the low-passed tilt from the true vertical
    (:func:`true_tilt`), noise, range; state ``st[:, row]`` (layout.SS_TILT_LP)."""
    y = lowpass(t, tilt, st, row, L.SS_TILT_LP, c[L.TILT_TAU])
    rng = c[L.TILT_RANGE]
    return clip(y + std * z0, -rng, rng)


@_law
def encoders(x: Any, q: float, R: float, half: float) -> tuple[float, float]:
    """Wheel angles relative to the body, rad, quantised down to whole counts of ``q``."""
    left = (x[L.X] - half * x[L.PSI]) / R - x[L.PHI]
    right = (x[L.X] + half * x[L.PSI]) / R - x[L.PHI]
    return math.floor(left / q) * q, math.floor(right / q) * q


# --------------------------------------------------------------------------- estimators
@_law
def tilt_odometry(m: np.ndarray, im: int, c: np.ndarray, st: np.ndarray, row: int,
                  out: np.ndarray, io: int) -> None:
    """The tilt-filter estimators: ``out[io]`` (6,) from the readings ``m[im]``
    (layout.M_*): :func:`tilt_filter` of the tilt :func:`tilt_angle` reads.

    Config ``c`` (layout.EC_*): the filter (complementary, direct, Kalman tilt), the tilt
    source, odometry on/off, yaw rate source; state ``st[row]`` (layout.ES_*).
    """
    angle = tilt_angle(c[L.EC_TILT_FROM_ACCEL] != 0.0, m[im, L.M_ACCEL_FORWARD],
                       m[im, L.M_ACCEL_UP], m[im, L.M_TILT])
    tilt_filter(angle, m, im, c, st, row, out, io)


@_law
def tilt_angle(from_accel: bool, forward: float, up: float, tilt: float) -> float:
    """The tilt a tilt filter reads, rad: from the accelerometer's specific force
    (forward, up) in body axes, ``atan2(-forward, up)``, or the tilt sensor's reading.
    Straight-line code (a select): over a block's lanes it compiles to SIMD code."""
    return atan2(-forward, up) if from_accel else tilt


@_law
def tilt_filter(angle: float, m: np.ndarray, im: int, c: np.ndarray, st: np.ndarray,
                row: int, out: np.ndarray, io: int) -> None:
    """:func:`tilt_odometry` given the tilt ``angle`` (rad) it reads."""
    dt = c[L.EC_DT]
    rate = m[im, L.M_GYRO_PITCH]
    kind = c[L.EC_FILTER]
    primed = st[row, L.ES_PRIMED] != 0.0
    if kind == L.FILTER_COMPLEMENTARY:
        a = c[L.EC_A]
        if primed:
            phi = a * (st[row, L.ES_PHI] + rate * dt) + (1.0 - a) * angle
        else:
            phi = angle
        phi_dot = rate
    elif kind == L.FILTER_KALMAN:
        if not primed:
            phi, bias = angle, 0.0
            st[row, L.ES_P00] = c[L.EC_P0_ANGLE]
            st[row, L.ES_P01] = 0.0
            st[row, L.ES_P10] = 0.0
            st[row, L.ES_P11] = c[L.EC_P0_BIAS]
        else:
            bias = st[row, L.ES_BIAS]
            pred = st[row, L.ES_PHI] + dt * (rate - bias)
            p00, p01 = st[row, L.ES_P00], st[row, L.ES_P01]
            p10, p11 = st[row, L.ES_P10], st[row, L.ES_P11]
            # P = F P F^T + Q with F = [[1, -dt], [0, 1]]
            a00 = p00 - dt * p10
            a01 = p01 - dt * p11
            q00 = (a00 - dt * a01) + c[L.EC_Q_ANGLE]
            q01 = a01
            q10 = p10 - dt * p11
            q11 = p11 + c[L.EC_Q_BIAS]
            s = q00 + c[L.EC_R_ANGLE]
            g0 = q00 / s
            g1 = q10 / s
            innovation = angle - pred
            phi = pred + g0 * innovation
            bias = bias + g1 * innovation
            st[row, L.ES_P00] = q00 - g0 * q00
            st[row, L.ES_P01] = q01 - g0 * q01
            st[row, L.ES_P10] = q10 - g1 * q00
            st[row, L.ES_P11] = q11 - g1 * q01
        st[row, L.ES_BIAS] = bias
        phi_dot = rate - bias
    else:   # direct: as read
        phi = angle
        phi_dot = rate
    st[row, L.ES_PHI] = phi
    st[row, L.ES_PRIMED] = 1.0
    for j in range(6):
        out[io, j] = 0.0
    out[io, L.PHI] = phi
    out[io, L.PHI_DOT] = phi_dot
    yaw_gyro = c[L.EC_YAW_GYRO] != 0.0
    if c[L.EC_ODOMETRY] != 0.0:
        R, half, beta = c[L.EC_R], c[L.EC_L], c[L.EC_BETA]
        wl, wr = m[im, L.M_WHEEL_LEFT], m[im, L.M_WHEEL_RIGHT]
        mean = 0.5 * R * (wl + wr)
        psi = R / (2.0 * half) * (wr - wl)
        raw_v = ((mean - st[row, L.ES_PREV_MEAN]) / dt if primed else 0.0) + R * phi_dot
        raw_w = (psi - st[row, L.ES_PREV_PSI]) / dt if primed else 0.0
        v = st[row, L.ES_V] + beta * (raw_v - st[row, L.ES_V]) if primed else raw_v
        w = st[row, L.ES_YAWRATE] + beta * (raw_w - st[row, L.ES_YAWRATE]) if primed \
            else raw_w
        st[row, L.ES_V] = v
        st[row, L.ES_YAWRATE] = w
        st[row, L.ES_PREV_MEAN] = mean
        st[row, L.ES_PREV_PSI] = psi
        out[io, L.X] = mean + R * phi
        out[io, L.V] = v
        out[io, L.PSI] = psi
        out[io, L.PSI_DOT] = m[im, L.M_GYRO_YAW] if yaw_gyro else w
    elif yaw_gyro:
        out[io, L.PSI_DOT] = m[im, L.M_GYRO_YAW]


@njit(**LAW_FLAGS)
def tilt_odometry_lanes(RD: np.ndarray, EC: np.ndarray, ES: np.ndarray, X: np.ndarray,
                        i0: int, nl: int, run: np.ndarray, Z: np.ndarray) -> None:
    """:func:`tilt_odometry` of robots i0 .. i0+nl-1 (``run[lane]``) into ``X[lane]``: the
    readings ``RD[i]``, the state ``ES[i]`` of robot i = i0 + lane (a block of the tick
    loop at once). The readings go into the scratch rows ``Z[1:4]`` (4, >= nl), the tilt
    into ``Z[0]``: :func:`tilt_angle` in one loop over those contiguous rows (SIMD: its
    arctangent was most of the estimator's time lane by lane), then :func:`tilt_filter`
    lane by lane."""
    RD, EC, ES, X, run = _borrow(RD), _borrow(EC), _borrow(ES), _borrow(X), _borrow(run)
    Z = _borrow(Z)
    # (robot indices unsigned: no wrap-around of a negative index, kernel._u)
    for lane in range(nl):
        i = np.uint64(i0 + lane)
        Z[1, lane] = RD[i, L.M_ACCEL_FORWARD]
        Z[2, lane] = RD[i, L.M_ACCEL_UP]
        Z[3, lane] = RD[i, L.M_TILT]
    from_accel = EC[L.EC_TILT_FROM_ACCEL] != 0.0
    for lane in range(nl):
        Z[0, lane] = tilt_angle(from_accel, Z[1, lane], Z[2, lane], Z[3, lane])
    for lane in range(nl):
        if run[lane]:
            i = np.uint64(i0 + lane)
            tilt_filter(Z[0, lane], RD, i, EC, ES, i, X, lane)


@njit(cache=True, fastmath=FASTMATH)
def linear_observer(m: np.ndarray, u_prev: np.ndarray, c: np.ndarray, outputs: np.ndarray,
                    Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray, K: np.ndarray,
                    x_op: np.ndarray, u_op: np.ndarray, st: np.ndarray, out: np.ndarray
                    ) -> None:
    """Steady-state Kalman filter on a linear model (predictor-corrector, the ``u`` held
    over the last tick); state ``st``: dx (6), then primed."""
    p = outputs.shape[0]
    y = np.empty(p)
    R, half = c[L.EC_R], c[L.EC_L]
    for r in range(p):
        code = outputs[r]
        if code == L.OUT_X:
            y[r] = 0.5 * R * (m[L.M_WHEEL_LEFT] + m[L.M_WHEEL_RIGHT])
        elif code == L.OUT_PSI:
            y[r] = R / (2.0 * half) * (m[L.M_WHEEL_RIGHT] - m[L.M_WHEEL_LEFT])
        elif code == L.OUT_PHI_DOT:
            y[r] = m[L.M_GYRO_PITCH]
        elif code == L.OUT_PSI_DOT:
            y[r] = m[L.M_GYRO_YAW]
        elif c[L.EC_TILT_FROM_ACCEL] != 0.0:
            y[r] = atan2(-m[L.M_ACCEL_FORWARD], m[L.M_ACCEL_UP])
        else:
            y[r] = m[L.M_TILT]
    prior = np.empty(6)
    if st[6] != 0.0:
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += st[j] * Ad[i, j]
            for j in range(2):
                acc += (u_prev[j] - u_op[j]) * Bd[i, j]
            prior[i] = acc
    else:
        for i in range(6):
            prior[i] = st[i]
        st[6] = 1.0
    innov = np.empty(p)
    for r in range(p):
        cx = 0.0
        cp = 0.0
        for j in range(6):
            cx += C[r, j] * x_op[j]
            cp += prior[j] * C[r, j]
        innov[r] = y[r] - cx - cp
    for i in range(6):
        acc = 0.0
        for r in range(p):
            acc += innov[r] * K[i, r]
        st[i] = prior[i] + acc
        out[i] = st[i] + x_op[i]


# --------------------------------------------------------------------------- controllers
@njit(cache=True, fastmath=FASTMATH)
def lti_controller(x: np.ndarray, r: np.ndarray, Ak: np.ndarray, Bk: np.ndarray,
                   Ck: np.ndarray, Dk: np.ndarray, e_idx: np.ndarray, init_idx: np.ndarray,
                   yaw_gain: np.ndarray, yaw_idx: np.ndarray, W: np.ndarray,
                   x_op: np.ndarray, u_op: np.ndarray, st: np.ndarray, u: np.ndarray) -> None:
    """A discrete state-space controller: ``e = x[e_idx] - r[e_idx]``, ``w_c = Ck xk + Dk
    e``, ``xk <- Ak xk + Bk e``, ``w_d = -yaw_gain (x - r)[yaw_idx]``, ``u = u_op + W [w_c,
    w_d]``. State ``st``: xk, then a flag: 1 until the first tick, which starts
    ``xk[:len(init_idx)]`` at ``(x - x_op)[init_idx]`` (a bumpless start) when init_idx
    is not empty."""
    nk = Ak.shape[0]
    ne = e_idx.shape[0]
    if st[nk] != 0.0:
        for j in range(init_idx.shape[0]):
            st[j] = x[init_idx[j]] - x_op[init_idx[j]]
        st[nk] = 0.0
    e = np.empty(ne)
    for j in range(ne):
        e[j] = x[e_idx[j]] - r[e_idx[j]]
    nc = Ck.shape[0]
    w = np.empty(nc + yaw_gain.shape[0])
    for i in range(nc):
        acc = 0.0
        for j in range(nk):
            acc += st[j] * Ck[i, j]
        for j in range(ne):
            acc += e[j] * Dk[i, j]
        w[i] = acc
    xn = np.empty(nk)
    for i in range(nk):
        acc = 0.0
        for j in range(nk):
            acc += st[j] * Ak[i, j]
        for j in range(ne):
            acc += e[j] * Bk[i, j]
        xn[i] = acc
    for i in range(nk):
        st[i] = xn[i]
    for i in range(yaw_gain.shape[0]):
        acc = 0.0
        for j in range(yaw_idx.shape[0]):
            acc += (x[yaw_idx[j]] - r[yaw_idx[j]]) * yaw_gain[i, j]
        w[nc + i] = -acc
    for c in range(2):
        acc = 0.0
        for j in range(w.shape[0]):
            acc += w[j] * W[c, j]
        u[c] = u_op[c] + acc


@njit(cache=True, fastmath=FASTMATH)
def playback(table: np.ndarray, row: int, k: int, u: np.ndarray) -> None:
    """Row ``k`` of a command table (the last row past the end)."""
    kk = min(max(k, 0), table.shape[1] - 1)
    u[0] = table[row, kk, 0]
    u[1] = table[row, kk, 1]


# --------------------------------------------------------------------------- references
@njit(cache=True, fastmath=FASTMATH)
def _mod(a: float, b: float) -> float:
    """``a mod b`` into [0, b) for b > 0: Python's float ``%`` (fmod, then the sign
    fixed), the same as ``np.mod``."""
    return a % b


@njit(cache=True, fastmath=FASTMATH)
def _leg_at(W: np.ndarray, s: float) -> int:
    """The leg holding arc length ``s`` (in [0, length]): the last leg starting at or
    before it, clamped to the legs."""
    legs = W.shape[0] - 1
    leg = 0
    while leg + 1 < legs and W[leg + 1, L.CW_START] <= s:
        leg += 1
    return leg


@njit(cache=True, fastmath=FASTMATH)
def pure_pursuit(y: np.ndarray, W: np.ndarray, c: np.ndarray, st: np.ndarray,
                 r: np.ndarray) -> None:
    """Pure pursuit of a course (:mod:`twipkit.sim.course` states the law): advance the
    robot's progress from its position ``y[6:8]``, then the reference ``r`` (6,).

    ``W``: the course table (layout.CW_*), ``c``: the config row (layout.CP_*), ``st``:
    the robot's state (layout.CS_*: the progress, m, laps adding).
    """
    legs = W.shape[0] - 1
    length = c[L.CP_LENGTH]
    loop = c[L.CP_LOOP] != 0.0
    ahead = c[L.CP_LOOKAHEAD]
    px, py = y[L.WORLD_X], y[L.WORLD_Y]
    progress = st[L.CS_PROGRESS]
    # progress: the nearest point on the current leg or the next ones, never backward
    if loop:
        s_in = _mod(progress, length)
        lap = math.floor((progress - s_in) / length + 0.5)
    else:
        s_in = min(max(progress, 0.0), length)
        lap = 0.0
    leg0 = _leg_at(W, s_in)
    best_s = progress
    best_d = math.inf
    for k in range(int(c[L.CP_WINDOW]) + 1):
        leg = leg0 + k
        wrap = 0.0
        if loop:
            wrap = float(leg // legs)
            leg = leg % legs
        elif k > 0 and leg >= legs:
            break
        ax, ay = W[leg, L.CW_X], W[leg, L.CW_Y]
        dx, dy = W[leg + 1, L.CW_X] - ax, W[leg + 1, L.CW_Y] - ay
        n = W[leg, L.CW_LEN]
        u = min(max(((px - ax) * dx + (py - ay) * dy) / (n * n), 0.0), 1.0)
        dist = math.hypot(px - ax - u * dx, py - ay - u * dy)
        if dist < best_d - 1e-12:
            best_d = dist
            best_s = (lap + wrap) * length + W[leg, L.CW_START] + u * n
    progress = max(progress, best_s)
    st[L.CS_PROGRESS] = progress
    # the goal point, lookahead further along the course
    sg = _mod(progress + ahead, length) if loop else min(max(progress + ahead, 0.0), length)
    g = _leg_at(W, sg)
    frac = (sg - W[g, L.CW_START]) / W[g, L.CW_LEN]
    gx = W[g, L.CW_X] + frac * (W[g + 1, L.CW_X] - W[g, L.CW_X])
    gy = W[g, L.CW_Y] + frac * (W[g + 1, L.CW_Y] - W[g, L.CW_Y])
    here = _mod(progress, length) if loop else min(max(progress, 0.0), length)
    speed = W[_leg_at(W, here), L.CW_SPEED]
    psi = y[L.PSI]
    alpha = _mod(math.atan2(gy - py, gx - px) - psi + math.pi, 2.0 * math.pi) - math.pi
    x_ref = y[L.X]
    if not loop:
        remaining = length - progress
        # brake over the distance a linear ramp from the leg's speed takes BRAKE_TIME
        braking = max(ahead, 0.5 * speed * c[L.CP_BRAKE_TIME])
        speed = speed * min(max(remaining / braking, 0.0), 1.0)
        if remaining < c[L.CP_DONE]:
            # the end: stop, hold the heading, a distance reference at the end point
            # (signed along the last leg, so an overshoot is driven back)
            ex, ey = W[legs, L.CW_X], W[legs, L.CW_Y]
            n = W[legs - 1, L.CW_LEN]
            lx, ly = (ex - W[legs - 1, L.CW_X]) / n, (ey - W[legs - 1, L.CW_Y]) / n
            x_ref = x_ref + ((ex - px) * lx + (ey - py) * ly)
            alpha = 0.0
            speed = 0.0
    for j in range(L.N_STATES):
        r[j] = 0.0
    r[L.X] = x_ref
    r[L.V] = speed
    r[L.PSI] = psi + alpha
    r[L.PSI_DOT] = speed * 2.0 * math.sin(alpha) / ahead


@njit(cache=True, fastmath=FASTMATH)
def pure_pursuit_batch(Y: np.ndarray, W: np.ndarray, c: np.ndarray, S: np.ndarray,
                       R: np.ndarray) -> None:
    """:func:`pure_pursuit` for every robot: ``Y`` (N, 8) states and positions, ``S``
    (N, CS_WIDTH) their follower states, ``R`` (N, 6) the references."""
    for i in range(Y.shape[0]):
        pure_pursuit(Y[i], W, c, S[i], R[i])


# --------------------------------------------------------------------------- plant
@njit(cache=True, fastmath=FASTMATH)
def linear_rhs(A: np.ndarray, B: np.ndarray, E: np.ndarray, y: np.ndarray, ul: float,
               ur: float, fb: float, fl: float, fr: float, out: np.ndarray) -> None:
    """``x' = A x + B u + E d`` for a published linear model, then X', Y'."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += y[j] * A[i, j]
        acc += ul * B[i, 0] + ur * B[i, 1]
        acc += fb * E[i, 0] + fl * E[i, 1] + fr * E[i, 2]
        out[i] = acc
    out[6] = y[1] * math.cos(y[2])
    out[7] = y[1] * math.sin(y[2])


# --------------------------------------------------------------------------- disturbances
@njit(cache=True, fastmath=FASTMATH)
def force(d_start: np.ndarray, d_end: np.ndarray, d_vec: np.ndarray, d_mag: np.ndarray,
          col: int, t: float, f: np.ndarray) -> None:
    """The disturbance input ``f`` (3,) (f_body, f_left, f_right, N) at time ``t`` (s): the
    sum over the forces m active at t (``d_start[m] <= t < d_end[m]``) of their magnitude
    ``d_mag[m, col]`` (column ``col``: the robot's, or 0 for a magnitude shared by all)
    times their application vector ``d_vec[m]`` (:func:`twipkit.sim.disturbances.
    application_vector`); the arrays of :func:`twipkit.sim.engine.run`'s set-up."""
    f[0] = 0.0
    f[1] = 0.0
    f[2] = 0.0
    for m in range(d_start.shape[0]):
        if d_start[m] <= t < d_end[m]:
            mag = d_mag[m, col]
            f[0] = f[0] + mag * d_vec[m, 0]
            f[1] = f[1] + mag * d_vec[m, 1]
            f[2] = f[2] + mag * d_vec[m, 2]


@njit(cache=True, fastmath=FASTMATH)
def forces(d_start: np.ndarray, d_end: np.ndarray, d_vec: np.ndarray, d_mag: np.ndarray,
           t: float, F: np.ndarray) -> None:
    """:func:`force` for every robot: ``F`` (N, 3) at time ``t`` (s)."""
    s_d = 1 if d_mag.shape[1] > 1 else 0
    for i in range(F.shape[0]):
        force(d_start, d_end, d_vec, d_mag, i * s_d, t, F[i])


compiled_callers(globals(), entries=("pure_pursuit_batch", "forces"))   # (jit.py)
