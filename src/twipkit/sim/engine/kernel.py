"""The compiled tick loop: every robot's whole run in scalar code, one law code per part.

:func:`tick_kernel` runs the tick order of :mod:`twipkit.sim.engine.loop` for ticks
``k0 .. k1-1`` of every robot (the robots shared among threads), dispatching on integer law
codes (:mod:`twipkit.sim.engine.layout`): the plant (generated nonlinear equations or a
published linear model), sensors (each at its own rate, faster than the controller too:
sampled at RK4 substep boundaries, the controller reading the latest sample), the estimator,
the controller, the computation delay, the actuator and the force disturbances. One kernel
serves every combination (the codes are run-time values), so its machine code is compiled
once and cached (``cache=True``) whatever the scenario. :mod:`twipkit.sim.engine.run`
builds its arrays.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np
from numba import njit

from twipkit.sim.engine import laws, rng
from twipkit.sim.engine import layout as L
from twipkit.sim.engine.compiled import _actuate, _control, _record_slot, _rhs, _set_request
from twipkit.sim.engine.laws import FASTMATH


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def plant_rhs(code: int, CC: np.ndarray, ic: int, A: np.ndarray, B: np.ndarray,
              E: np.ndarray, y: np.ndarray, ul: float, ur: float, fb: float, fl: float,
              fr: float, out: np.ndarray) -> None:
    """``out = y'`` (8,) for one robot: the generated model (constants row ic of CC) or
    the linear one."""
    if code == L.PLANT_LINEAR:
        laws.linear_rhs(A, B, E, y, ul, ur, fb, fl, fr, out)
    else:
        _rhs(CC, ic, y, ul, ur, fb, fl, fr, out)


@njit(cache=True, fastmath=FASTMATH)
def sense(t: float, fast_only: bool, y: np.ndarray, xdot: np.ndarray, SC: np.ndarray,
          sr: np.ndarray, ss: np.ndarray, rd: np.ndarray, nk: np.ndarray, ns: np.ndarray,
          z: np.ndarray) -> None:
    """Sample the sensors due at ``t`` (only the fast ones at a substep boundary) into the
    held readings ``rd``. A noisy sensor's normals are computed from its key row ``nk[s]``
    and sample index ``ns[s]`` (:func:`~twipkit.sim.engine.rng.normals4`, into the scratch
    ``z`` (4,)); ``ns[s]`` counts the sample. A fast sensor whose readout is the mean adds
    its sample to the sums in ``ss`` instead (:func:`readout_mean` turns them into the
    tick's reading)."""
    for s in range(L.N_SENSOR_KINDS):
        c = SC[s]
        if c[L.SC_PRESENT] == 0.0 or (fast_only and c[L.SC_FAST] == 0.0):
            continue
        now, ss[L.SS_NEXT_DUE + s] = laws.due(t, ss[L.SS_NEXT_DUE + s], c[L.SC_PERIOD])
        if not now:
            continue
        if c[L.SC_NOISY] != 0.0:
            rng.normals4(nk[s, L.NK_KEY0], nk[s, L.NK_KEY1], ns[s], s, nk[s, L.NK_ROBOT], z)
        else:
            z[0] = z[1] = z[2] = z[3] = 0.0
        ns[s] += 1
        b = 0.0
        if s == L.S_ACC:
            a, b = laws.accelerometer(y, xdot, c, sr[L.SR_G], sr[L.SR_ALPHA],
                                      sr[L.SR_ACC_STD], z[0], z[1])
        elif s == L.S_GYRO:
            a, b = laws.gyro(t, y, c, ss, sr[L.SR_GYRO_STD], z)
        elif s == L.S_TILT:
            a = laws.tilt_sensor(t, y, c, ss, sr[L.SR_ALPHA], sr[L.SR_TILT_STD], z[0])
        else:
            a, b = laws.encoders(y, c[L.ENC_Q], sr[L.SR_ENC_R], sr[L.SR_ENC_L])
        m0 = L.SENSOR_FIRST_KEY[s]
        two = L.SENSOR_N_KEYS[s] == 2
        if c[L.SC_MEAN] != 0.0 and c[L.SC_FAST] != 0.0:
            ss[L.SS_SUM + m0] += a
            if two:
                ss[L.SS_SUM + m0 + 1] += b
            ss[L.SS_COUNT + s] += 1.0
        else:
            rd[m0] = a
            if two:
                rd[m0 + 1] = b


@njit(cache=True, fastmath=FASTMATH)
def readout_mean(SC: np.ndarray, ss: np.ndarray, rd: np.ndarray) -> None:
    """At a tick: each fast sensor whose readout is the mean reads the mean of its samples
    since the previous tick (this tick's included), and its sums start again."""
    for s in range(L.N_SENSOR_KINDS):
        c = SC[s]
        n = ss[L.SS_COUNT + s]
        if c[L.SC_PRESENT] == 0.0 or c[L.SC_MEAN] == 0.0 or c[L.SC_FAST] == 0.0 or n == 0.0:
            continue
        m0 = L.SENSOR_FIRST_KEY[s]
        for j in range(L.SENSOR_N_KEYS[s]):
            rd[m0 + j] = ss[L.SS_SUM + m0 + j] / n
            ss[L.SS_SUM + m0 + j] = 0.0
        ss[L.SS_COUNT + s] = 0.0


@njit(cache=True, fastmath=FASTMATH)
def _force(d_start: np.ndarray, d_end: np.ndarray, d_vec: np.ndarray, d_mag: np.ndarray,
           col: int, t_mid: float, f: np.ndarray) -> None:
    f[0] = 0.0
    f[1] = 0.0
    f[2] = 0.0
    for m in range(d_start.shape[0]):
        if d_start[m] <= t_mid < d_end[m]:
            mag = d_mag[m, col]
            f[0] = f[0] + mag * d_vec[m, 0]
            f[1] = f[1] + mag * d_vec[m, 1]
            f[2] = f[2] + mag * d_vec[m, 2]


_MIN_ROBOTS_PER_THREAD = 32     # a smaller share is not worth a thread hand-off
_POOL: list[ThreadPoolExecutor] = []


def _threads() -> int:
    """Threads a call may use: numba's setting (NUMBA_NUM_THREADS, numba.set_num_threads)."""
    return numba.get_num_threads()


def tick_kernel(*args: Any) -> None:
    """:func:`tick_range` over every robot, the robots shared among
    ``numba.get_num_threads()`` threads (each robot's run is independent of the others, so
    the result does not depend on the split).

    The compiled code is serial and releases the GIL (``nogil``); the threads are Python's.
    A numba ``prange`` over the robots would compile the whole tick loop a second time as a
    parallel kernel, which doubles a cold compile for no speed.
    """
    n = args[8].shape[0]        # y_all
    threads = min(_threads(), n // _MIN_ROBOTS_PER_THREAD)
    if threads <= 1 or not tick_range.signatures:   # (the first call compiles: alone)
        tick_range(0, n, *args)
        return
    if not _POOL or _POOL[0]._max_workers < threads - 1:
        _POOL[:] = [ThreadPoolExecutor(max_workers=threads - 1,
                                       thread_name_prefix="twipkit-engine")]
    bounds = [n * j // threads for j in range(threads + 1)]
    futures = [_POOL[0].submit(tick_range, bounds[j], bounds[j + 1], *args)
               for j in range(1, threads)]
    tick_range(bounds[0], bounds[1], *args)
    for f in futures:
        f.result()


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", nogil=True)
def tick_range(lo, hi, k0, k1, n_ticks, dt, substeps, h, limit, ints, y_all, P, CC, A, B,
               E,
                active, status, end_time, end_slot, ref_a, ref_b, ref_k0, CW, CP, CS,
                cst, K, Nr, x_op, u_op, Ki, int_idx, Ks, Ns, prem, grid_phi, grid_rate,
                grid_index, cf, ci, Ak, Bk, Ck, Dk, e_idx, init_idx, yaw_gain, yaw_idx,
                Wt, table, table_k0, ast, latched, af, pend, pend_pos, d_start, d_end,
                d_vec, d_mag, SC, SR, SS, RD, NK, NS, EC, ES, outputs, Ad, Bd, Cm, Kg,
                ox_op, ou_op, u_prev_cmd, u_prev_app, rec_states, rec_xy, rec_cmd,
                rec_req, rec_ref, rec_meas, rec_est, XH, UREQ, cmd, sel):
    """Ticks k0 .. k1-1 (and the final tick n_ticks if k1 > n_ticks) of robots lo .. hi-1.

    ``ints``: the law codes and switches (:mod:`twipkit.sim.engine.run`, ``_INT_*``); the
    last three say how the call joins the previous one:

    * ``resume``: the sensors and the estimator at k0 ran in the previous call (its
      ``end``): their readings ``RD`` and estimate ``XH`` are used, nothing is sampled
      twice;
    * ``end``: after the last tick, the sensors and estimator run at k1 (the readings and
      estimate a caller sees at the new time, the next call's ``resume``);
    * ``given``: ``cmd`` (N, 2) is the request at every tick, in place of the controller
      (then through the delay and the actuator as the controller's would be);
    * ``decide``: 1, the call stops at k0 once the controller has decided (its state
      stepped, the request in ``UREQ``), before the delay, the actuator and the plant; 2,
      it stops after the delay and the actuator's latch, the tick recorded (the caller
      integrates the plant over the tick under ``latched``, an ideal actuator's input).

    The reference (``ref_kind``, ``L.REF_*``): constant ``ref_a``, a ramp ``ref_a + ref_b
    t``, the rows ``ref_a[k - ref_k0]`` a caller tabulated, or the course follower
    (:func:`~twipkit.sim.engine.laws.pure_pursuit`: the course ``CW``, its config ``CP``,
    the robots' progress ``CS``, evaluated at each tick from the true position).

    ``XH`` (N, 6) and ``UREQ`` (N, 2) hold the latest estimate and request across calls;
    ``NK`` (N, kinds, ``NK_WIDTH``) uint64 each robot's noise keys, ``NS`` (N, kinds) the
    samples each sensor has taken (:func:`sense`); ``sel`` (N,) int, or (1,) for every
    robot: the robots this call runs.
    """
    plant, voltage, ref_kind, ctrl, act, delay, est = ints[0], ints[1] != 0, ints[2], \
        ints[3], ints[4], ints[5], ints[6]
    sensors, need_xdot, fast, every, record_meas = ints[7] != 0, ints[8] != 0, \
        ints[9] != 0, ints[10], ints[11] != 0
    resume, end, given, decide = ints[12] != 0, ints[13] != 0, ints[14] != 0, ints[15]
    every_robot = sel.shape[0] != y_all.shape[0]
    last = min(k1, n_ticks + 1)
    if end and k1 <= n_ticks:
        last = k1 + 1      # the observation at k1 closes the call
    n_slots = rec_states.shape[1]
    s_p = 1 if P.shape[0] > 1 else 0
    s_c = 1 if CC.shape[0] > 1 else 0
    s_a = 1 if ref_a.shape[1] > 1 else 0
    s_b = 1 if ref_b.shape[1] > 1 else 0
    s_d = 1 if d_mag.shape[1] > 1 else 0
    s_t = 1 if table.shape[0] > 1 else 0
    for i in range(lo, hi):
        if not every_robot and sel[i] == 0:
            continue
        p = P[i * s_p]
        ic = i * s_c
        y = y_all[i].copy()
        ynew = np.empty(L.N_Y)
        tmp = np.empty(L.N_Y)
        k1v = np.empty(L.N_Y)
        k2v = np.empty(L.N_Y)
        k3v = np.empty(L.N_Y)
        k4v = np.empty(L.N_Y)
        xdot = np.zeros(L.N_Y)
        x = np.empty(L.N_STATES)
        r = np.empty(L.N_STATES)
        u_req = np.empty(L.N_INPUTS)
        u_cmd = np.empty(L.N_INPUTS)
        u = np.empty(L.N_INPUTS)
        f = np.zeros(3)
        zs = np.zeros(4)
        lat = latched[i]
        st = cst[i]
        ac = ast[i]
        upa = u_prev_app[i]
        upc = u_prev_cmd[i]
        rd = RD[i]
        alive = active[i] != 0
        for j in range(L.N_STATES):
            x[j] = XH[i, j]
        u_req[0] = UREQ[i, 0]
        u_req[1] = UREQ[i, 1]
        for k in range(k0, last):
            t = k * dt
            observe = not (resume and k == k0)
            # sensors at the tick (the derivative under the input held before it)
            if sensors and observe:
                if need_xdot:
                    _force(d_start, d_end, d_vec, d_mag, i * s_d, max(t - 0.5 * h, 0.0), f)
                    plant_rhs(plant, CC, ic, A, B, E, y, upa[0], upa[1], f[0], f[1], f[2],
                              xdot)
                # k < 0 is False: a run-time bool, so sense compiles once for both calls
                sense(t, k < 0, y, xdot, SC, SR[i], SS[i], rd, NK[i], NS[i], zs)
                if fast:
                    readout_mean(SC, SS[i], rd)
            # the observation
            if est == L.EST_TILT:
                if observe:
                    laws.tilt_odometry(rd, EC, ES[i], x)
            elif est == L.EST_OBSERVER:
                if observe:
                    laws.linear_observer(rd, upc, EC, outputs, Ad, Bd, Cm, Kg, ox_op,
                                         ou_op, ES[i], x)
            elif est == L.EST_GIVEN:
                pass       # XH, written by the caller
            else:
                for j in range(L.N_STATES):
                    x[j] = y[j]
            if k == k1:
                break      # the closing observation only
            # the reference
            ia = i * s_a
            if ref_kind == L.REF_COURSE:
                laws.pure_pursuit(y, CW, CP, CS[i], r)
            elif ref_kind == L.REF_RAMP:
                ib = i * s_b
                for j in range(L.N_STATES):
                    r[j] = ref_a[0, ia, j] + ref_b[0, ib, j] * t
            else:
                row = k - ref_k0 if ref_kind == L.REF_TABLE else 0
                for j in range(L.N_STATES):
                    r[j] = ref_a[row, ia, j]
            # the controller
            if given:
                u_req[0] = cmd[i, 0]
                u_req[1] = cmd[i, 1]
            elif ctrl == L.CTRL_LTI:
                laws.lti_controller(x, r, Ak, Bk, Ck, Dk, e_idx, init_idx, yaw_gain,
                                    yaw_idx, Wt, x_op, u_op, st, u_req)
            elif ctrl == L.CTRL_PLAYBACK:
                laws.playback(table, i * s_t, k - table_k0, u_req)
            else:
                _control(ctrl, x, r, st, K, Nr, x_op, u_op, Ki, int_idx, Ks, Ns, prem,
                         grid_phi, grid_rate, grid_index, cf, ci, dt, u_req)
            if decide == 1:
                break      # the request only (UREQ)
            # computation delay
            if delay:
                pos = pend_pos[i]
                u_cmd[0] = pend[i, pos, 0]
                u_cmd[1] = pend[i, pos, 1]
                pend[i, pos, 0] = u_req[0]
                pend[i, pos, 1] = u_req[1]
                pend_pos[i] = (pos + 1) % delay
            else:
                u_cmd[0] = u_req[0]
                u_cmd[1] = u_req[1]
            _set_request(act, u_cmd, af, lat)
            slot = _record_slot(k, every, n_ticks, n_slots)
            if slot >= 0:
                for j in range(L.N_STATES):
                    rec_states[i, slot, j] = y[j]
                    rec_ref[i, slot, j] = r[j]
                rec_xy[i, slot, 0] = y[6]
                rec_xy[i, slot, 1] = y[7]
                rec_req[i, slot, 0] = u_req[0]
                rec_req[i, slot, 1] = u_req[1]
                if record_meas:
                    for j in range(L.N_MEAS):
                        rec_meas[i, slot, j] = rd[j]
                    for j in range(L.N_STATES):
                        rec_est[i, slot, j] = x[j]
                if end_slot[i] < 0 and not alive:
                    end_slot[i] = slot
            if decide == 2:
                # the input is held over the tick: the caller integrates the plant
                if slot >= 0:
                    rec_cmd[i, slot, 0] = lat[0]
                    rec_cmd[i, slot, 1] = lat[1]
                upa[0] = lat[0]
                upa[1] = lat[1]
                upc[0] = u_cmd[0]
                upc[1] = u_cmd[1]
                break
            if k == n_ticks:
                if slot >= 0:
                    _actuate(act, voltage, y, lat, ac, af, p, u)
                    rec_cmd[i, slot, 0] = u[0]
                    rec_cmd[i, slot, 1] = u[1]
                break
            for jj in range(substeps):
                t_j = t + jj * h
                _actuate(act, voltage, y, lat, ac, af, p, u)
                if jj == 0 and slot >= 0:
                    rec_cmd[i, slot, 0] = u[0]
                    rec_cmd[i, slot, 1] = u[1]
                upa[0] = u[0]
                upa[1] = u[1]
                if alive:
                    _force(d_start, d_end, d_vec, d_mag, i * s_d, t_j + 0.5 * h, f)
                    # classical RK4, the same operations as plant.rk4_step
                    plant_rhs(plant, CC, ic, A, B, E, y, u[0], u[1], f[0], f[1], f[2], k1v)
                    for j in range(L.N_Y):
                        tmp[j] = y[j] + (0.5 * h) * k1v[j]
                    plant_rhs(plant, CC, ic, A, B, E, tmp, u[0], u[1], f[0], f[1], f[2], k2v)
                    for j in range(L.N_Y):
                        tmp[j] = y[j] + (0.5 * h) * k2v[j]
                    plant_rhs(plant, CC, ic, A, B, E, tmp, u[0], u[1], f[0], f[1], f[2], k3v)
                    for j in range(L.N_Y):
                        tmp[j] = y[j] + h * k3v[j]
                    plant_rhs(plant, CC, ic, A, B, E, tmp, u[0], u[1], f[0], f[1], f[2], k4v)
                    finite = True
                    for j in range(L.N_Y):
                        ynew[j] = y[j] + (h / 6.0) * (k1v[j] + 2.0 * (k2v[j] + k3v[j])
                                                      + k4v[j])
                        if not math.isfinite(ynew[j]):
                            finite = False
                    if not finite:
                        alive = False
                        status[i] = L.DIVERGED
                        end_time[i] = t_j + h
                    else:
                        if abs(ynew[L.PHI]) > limit:
                            alive = False
                            status[i] = L.FALLEN
                            end_time[i] = t_j + h
                        for j in range(L.N_Y):
                            y[j] = ynew[j]
                # a sensor faster than the controller samples at substep boundaries
                if fast and jj + 1 < substeps:
                    if need_xdot:
                        plant_rhs(plant, CC, ic, A, B, E, y, u[0], u[1], f[0], f[1], f[2],
                                  xdot)
                    sense(t + (jj + 1) * h, fast, y, xdot, SC, SR[i], SS[i], rd, NK[i],
                          NS[i], zs)
            upc[0] = u_cmd[0]
            upc[1] = u_cmd[1]
        active[i] = 1 if alive else 0
        for j in range(L.N_Y):
            y_all[i, j] = y[j]
        for j in range(L.N_STATES):
            XH[i, j] = x[j]
        UREQ[i, 0] = u_req[0]
        UREQ[i, 1] = u_req[1]
