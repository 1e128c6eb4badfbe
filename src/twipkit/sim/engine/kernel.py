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
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np
from numba import njit

from twipkit.sim.engine import compiled as C
from twipkit.sim.engine import jit, laws, rng
from twipkit.sim.engine import layout as L
from twipkit.sim.engine.compiled import _actuate, _borrow, _control, _record_slot, _set_request
from twipkit.sim.engine.jit import compiled_callers, inlined, kernel_defined
from twipkit.sim.engine.laws import FASTMATH

BLOCK = C._W
"""Lanes per block of the tick loop (:func:`tick_range`): the plant's RK4 runs over a
block's robots at once."""


@inlined()
def _u(i: int) -> np.uint64:
    """An array index as unsigned. numba wraps a negative signed index around (a select on
    each index), so an index ``i0 + lane`` that LLVM cannot prove non-negative makes the
    loads of a loop over the lanes gathers; an unsigned index is used as it is (measured:
    a loop reading two rows of a (8, 4096) array, 0.57 against 0.09 ns per lane)."""
    return np.uint64(i)


@njit(**laws.LAW_FLAGS)
def sense(t: float, fast_only: bool, YX: np.ndarray, b: int, W: int, xd0: int, i0: int,
          nl: int, run: np.ndarray, SC: np.ndarray, SR: np.ndarray, SS: np.ndarray,
          RD: np.ndarray, NK: np.ndarray, NS: np.ndarray, Z: np.ndarray, ZU: np.ndarray,
          now: np.ndarray) -> None:
    """Sample the sensors due at ``t`` (only the fast ones at a substep boundary) of robots
    i0 .. i0+nl-1 (lane ``l`` is robot ``i0 + l``; ``run[l]`` False: skipped) into their
    held readings ``RD[i]``, sensor by sensor, each over the lanes at once.

    The lanes' states are ``YX[b, j * W + l]`` (row j of the integrated vector) and their
    derivatives ``YX[b, xd0 + j * W + l]`` (the tick loop's block array; a caller with
    robots in rows passes them transposed, W the number of robots). The per-robot sensor
    arrays ``SR``, ``SS``, ``NK``, ``NS`` have one row per field, the robots along it
    (layout.py: robot i's settings ``SR[:, i]``, state ``SS[:, i]``), so that each loop
    below over the lanes reads contiguous memory. A noisy sensor's normals come for every
    lane at once from its keys ``NK[s, :, i]`` and sample indices ``NS[s, i]``
    (:func:`~twipkit.sim.engine.rng.normals_lanes`, into the scratch ``Z`` (12, >= nl):
    rows 0-3, the normals; 4-11, a law's values; ``ZU`` (4, >= nl) uint64, the
    generator's); ``NS[s, i]`` counts the sample. A fast sensor whose readout is the mean
    adds its sample to the sums in ``SS[:, i]`` instead (:func:`readout_mean` turns them
    into the tick's reading). ``now`` (>= nl,) bool: scratch."""
    # borrowed (no reference counts: the caller's arrays live for the call); a count per
    # array a lane's law receives is a call in the loop, which stops it vectorising. Robot
    # indices are unsigned (_u): a signed one gets numba's wrap-around of negative indices,
    # a select per lane, which makes every load and store of a loop over the lanes a
    # gather or scatter
    YX, run, SC, SR, SS = _borrow(YX), _borrow(run), _borrow(SC), _borrow(SR), _borrow(SS)
    RD, NK, NS, Z, ZU = _borrow(RD), _borrow(NK), _borrow(NS), _borrow(Z), _borrow(ZU)
    now = _borrow(now)
    for s in range(L.N_SENSOR_KINDS):
        c = SC[s]
        if c[L.SC_PRESENT] == 0.0 or (fast_only and c[L.SC_FAST] == 0.0):
            continue
        period = c[L.SC_PERIOD]
        some = False
        # the lanes due: once for the block when its robots share their next due time
        # (robots that run together sample together), else lane by lane
        col = L.SS_NEXT_DUE + s
        nd0 = SS[col, i0]
        same = True
        every = True        # every lane runs and is due (then no lane tests below)
        for lane in range(nl):
            same = same & ((SS[col, _u(i0 + lane)] == nd0) | (not run[lane]))
            every = every & run[lane]
        if same:
            d, nd = laws.due(t, nd0, period)
            every = every & d
            for lane in range(nl):
                now[lane] = d & run[lane]
                some = some | now[lane]
                SS[col, _u(i0 + lane)] = nd if now[lane] else SS[col, _u(i0 + lane)]
        else:
            every = False
            for lane in range(nl):
                d = False
                if run[lane]:
                    d, SS[col, _u(i0 + lane)] = laws.due(t, SS[col, _u(i0 + lane)], period)
                now[lane] = d
                some = some or d
        if not some:
            continue
        if c[L.SC_NOISY] != 0.0:
            rng.normals_lanes(NK, NS, s, i0, nl, Z, ZU, 3 if s == L.S_GYRO else 1)
        elif s != L.S_ENC:      # (the encoders take no normals)
            for lane in range(nl):
                Z[0, lane] = Z[1, lane] = Z[2, lane] = Z[3, lane] = 0.0
        if every:
            for lane in range(nl):
                NS[s, _u(i0 + lane)] += 1
        else:
            for lane in range(nl):
                if now[lane]:
                    NS[s, _u(i0 + lane)] += 1
        m0 = L.SENSOR_FIRST_KEY[s]
        two = L.SENSOR_N_KEYS[s] == 2
        mean = c[L.SC_MEAN] != 0.0 and c[L.SC_FAST] != 0.0
        # the readings straight into RD, without a test per lane, when every lane samples
        # and the readout is the latest sample
        direct = every and not mean
        # the law over the lanes due, one loop per kind (no branch on the kind per lane)
        if s == L.S_ACC:
            # a stateless law over every lane in one branch-free loop (SIMD), then the
            # samples of the lanes due
            for lane in range(nl):
                i = _u(i0 + lane)
                o = xd0 + lane
                y = _six(YX, b, lane, W)
                xdot = _six(YX, b, o, W)
                Z[7, lane], Z[8, lane] = laws.accelerometer(y, xdot, c, SR[L.SR_G, i],
                                                            SR[L.SR_ALPHA, i],
                                                            SR[L.SR_ACC_STD, i],
                                                            Z[0, lane], Z[1, lane])
            _pairs_out(direct, now, SS, RD, i0, nl, s, m0, two, mean, Z, 7)
        elif s == L.S_GYRO:
            # a law with state: what it senses over every lane in one branch-free loop
            # (SIMD), then the law, over every lane at once (SIMD) when every lane samples
            # and there is no low-pass (its time constant passed as the constant 0: the
            # law is straight-line code), else lane by lane for the lanes due
            for lane in range(nl):
                Z[4, lane], Z[5, lane] = laws.body_rates(_six(YX, b, lane, W))
            tau = c[L.GYRO_TAU]
            if direct and tau == 0.0:
                for lane in range(nl):
                    i = _u(i0 + lane)
                    RD[i, m0], RD[i, m0 + 1] = laws.gyro(
                        t, Z[4, lane], Z[5, lane], c, 0.0, SS, i, SR[L.SR_GYRO_STD, i],
                        Z[0, lane], Z[1, lane], Z[2, lane], Z[3, lane])
            else:
                for lane in range(nl):
                    if now[lane]:
                        i = _u(i0 + lane)
                        a, bb = laws.gyro(t, Z[4, lane], Z[5, lane], c, tau, SS, i,
                                          SR[L.SR_GYRO_STD, i], Z[0, lane], Z[1, lane],
                                          Z[2, lane], Z[3, lane])
                        _store(SS, RD, i, s, m0, two, mean, a, bb)
        elif s == L.S_TILT:
            # as the gyro
            for lane in range(nl):
                Z[5, lane] = laws.true_tilt(_six(YX, b, lane, W),
                                            SR[L.SR_ALPHA, _u(i0 + lane)])
            for lane in range(nl):
                if now[lane]:
                    i = _u(i0 + lane)
                    a = laws.tilt_sensor(t, Z[5, lane], c, SS, i, SR[L.SR_TILT_STD, i],
                                         Z[0, lane])
                    _store(SS, RD, i, s, m0, two, mean, a, 0.0)
        else:
            # stateless too: as the accelerometer
            counts = c[L.ENC_Q]
            for lane in range(nl):
                i = _u(i0 + lane)
                y = _six(YX, b, lane, W)
                Z[6, lane], Z[7, lane] = laws.encoders(y, counts, SR[L.SR_ENC_R, i],
                                                       SR[L.SR_ENC_L, i])
            _pairs_out(direct, now, SS, RD, i0, nl, s, m0, two, mean, Z, 6)


@inlined()
def _six(YX: np.ndarray, b: int, o: int, W: int) -> tuple:
    """The six values of block ``b``'s rows 0-5 at column ``o`` of each (the block layout:
    row j of a lane at ``j * W + o``): a lane's state, or its derivative's with ``o``
    offset to the derivative rows."""
    return (YX[b, _u(o)], YX[b, _u(W + o)], YX[b, _u(2 * W + o)], YX[b, _u(3 * W + o)],
            YX[b, _u(4 * W + o)], YX[b, _u(5 * W + o)])


@inlined()
def _store(SS: np.ndarray, RD: np.ndarray, i: int, s: int, m0: int, two: bool, mean: bool,
           a: float, b: float) -> None:
    """A sample of sensor s (its values a, b) as robot i's reading, or into the sums
    ``SS[:, i]`` of a fast sensor whose readout is the mean."""
    if mean:
        SS[L.SS_SUM + m0, i] += a
        if two:
            SS[L.SS_SUM + m0 + 1, i] += b
        SS[L.SS_COUNT + s, i] += 1.0
    else:
        RD[i, m0] = a
        if two:
            RD[i, m0 + 1] = b


@inlined()
def _pairs_out(direct: bool, now: np.ndarray, SS: np.ndarray, RD: np.ndarray, i0: int,
               nl: int, s: int, m0: int, two: bool, mean: bool, Z: np.ndarray,
               row: int) -> None:
    """A stateless law's two readings of each lane (rows ``row`` and ``row + 1`` of ``Z``)
    as the robots' samples: straight into ``RD`` where every lane samples and the readout
    is the latest (``direct``: no test per lane), else through :func:`_store` for the lanes
    due (``now``)."""
    if direct:
        for lane in range(nl):
            RD[_u(i0 + lane), m0] = Z[row, lane]
            RD[_u(i0 + lane), m0 + 1] = Z[row + 1, lane]
    else:
        for lane in range(nl):
            if now[lane]:
                _store(SS, RD, _u(i0 + lane), s, m0, two, mean, Z[row, lane],
                       Z[row + 1, lane])


@njit(**laws.LAW_FLAGS)
def readout_mean(SC: np.ndarray, SS: np.ndarray, RD: np.ndarray, i0: int, nl: int,
                 run: np.ndarray) -> None:
    """At a tick: each fast sensor whose readout is the mean reads the mean of its samples
    since the previous tick (this tick's included), and its sums start again; robots
    i0 .. i0+nl-1 (``run[lane]``; their sums and counts ``SS[:, i]``)."""
    SC, SS, RD, run = _borrow(SC), _borrow(SS), _borrow(RD), _borrow(run)
    for s in range(L.N_SENSOR_KINDS):
        c = SC[s]
        if c[L.SC_PRESENT] == 0.0 or c[L.SC_MEAN] == 0.0 or c[L.SC_FAST] == 0.0:
            continue
        m0 = L.SENSOR_FIRST_KEY[s]
        for lane in range(nl):
            i = _u(i0 + lane)
            n = SS[L.SS_COUNT + s, i]
            if not run[lane] or n == 0.0:
                continue
            for j in range(L.SENSOR_N_KEYS[s]):
                RD[i, m0 + j] = SS[L.SS_SUM + m0 + j, i] / n
                SS[L.SS_SUM + m0 + j, i] = 0.0
            SS[L.SS_COUNT + s, i] = 0.0


_MIN_ROBOTS_PER_THREAD = 32     # a smaller share is not worth a thread hand-off
_POOL: list[ThreadPoolExecutor] = []
_READY: set[bool | None] = set()     # the builds this process has run (compiled or loaded)


def _threads() -> int:
    """Threads a call may use: numba's setting (NUMBA_NUM_THREADS, numba.set_num_threads)."""
    return numba.get_num_threads()


def _bounds(n: int, threads: int) -> list[int]:
    """Robot ranges of ``threads`` threads, split at block boundaries (``BLOCK`` lanes)."""
    n_blocks = -(-n // BLOCK)
    return [min(n, (n_blocks * j // threads) * BLOCK) for j in range(threads + 1)]


def complete_build(ints: np.ndarray) -> bool | None:
    """The build of the tick kernel a configuration runs on (its law codes ``ints``, the
    kernel's ``ints``): None, the *core* build, or True, the *complete* one.

    Both are :func:`tick_range`, compiled from the same source for its last argument
    ``complete`` None or True. Under None numba's branch pruning (a condition on an
    argument typed None is decided before typing) takes out the laws the core build
    leaves out, so they are never typed, lowered or optimised in its compile: the
    published linear plants, the LTI controller (Youla, any discrete state-space
    controller), the PID family, the LQG observer, the course follower and the PWM
    driver. The core build holds the rest: the generated plant, state feedback (fixed or
    scheduled gains, integral action), given and recorded commands, the tilt estimators,
    every sensor, the ideal and torque-limited actuators. It is about a fifth less code
    to compile, which is what a first run on an empty cache waits for
    (benchmarks/README.md, "Two builds"). A configuration always runs on the same build,
    so the same file gives the same numbers, bit for bit, wherever it runs.
    """
    plant, ref_kind, ctrl, act, est = ints[0], ints[2], ints[3], ints[4], ints[6]
    core = (plant == L.PLANT_NONLINEAR and ref_kind != L.REF_COURSE
            and ctrl not in (L.CTRL_PID, L.CTRL_LTI) and act != L.ACT_PWM
            and est != L.EST_OBSERVER)
    return None if core else True


def _announce(complete: bool | None) -> None:
    """Tell this process's background compile, if it started one, which build it runs
    first (:data:`twipkit.sim.engine.jit.BUILD_FILE`)."""
    if jit._started != [0]:
        return
    path = jit.lock_path(tick_range)
    if path is None:
        return
    try:
        with open(jit.build_file(os.path.dirname(path), os.getpid()), "w",
                  encoding="utf-8") as f:
            f.write("core" if complete is None else "complete")
    except OSError:     # (the background compile then takes the core build's laws)
        pass


def work_arrays() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The work arrays of one :func:`tick_range` call (each thread's its own), zeros:
    ``fw`` float64 (a robot's RK4 vectors, then a block's lane rows), ``bw`` bool (the
    lanes that run, the lanes due) and ``uw`` uint64 (the noise generator's words).

    Made here rather than in the compiled code: an allocation per call costs nothing
    beside a call, and ``np.zeros`` in the tick kernel would compile numba's allocation
    overloads (one per dtype, about 0.7 s, never cached) in every process that compiles it,
    on the path of the first run on an empty cache."""
    n_y, n_x, n_u, W = L.N_Y, L.N_STATES, L.N_INPUTS, BLOCK
    return (np.zeros(8 * n_y + n_x + n_u + W * (n_x + 2 * n_u + 3 + 12)),
            np.zeros(2 * W, dtype=np.bool_), np.zeros(4 * W, dtype=np.uint64))


def tick_kernel(*args: Any, threads: int | None = None) -> None:
    """:func:`tick_range` over every robot, the robots shared among ``threads`` threads
    (by default ``numba.get_num_threads()``) in whole blocks (each robot's run is
    independent of the others, so the result does not depend on the split), on the build
    the configuration's laws need (:func:`complete_build`).

    The compiled code is serial and releases the GIL (``nogil``); the threads are Python's.
    A numba ``prange`` over the robots would compile the whole tick loop a second time as a
    parallel kernel, which doubles a cold compile for no speed.
    """
    complete = complete_build(args[7])     # (ints)
    n = args[8].shape[0]        # y_all
    threads = min(_threads() if threads is None else threads, n // _MIN_ROBOTS_PER_THREAD,
                  -(-n // BLOCK))
    if threads <= 1 or complete not in _READY:
        # (the first call of a build compiles it: alone)
        if not _READY:
            _announce(complete)
        tick_range(0, n, *args, *work_arrays(), complete)
        _READY.add(complete)
        return
    if not _POOL or _POOL[0]._max_workers < threads - 1:
        _POOL[:] = [ThreadPoolExecutor(max_workers=threads - 1,
                                       thread_name_prefix="twipkit-engine")]
    bounds = _bounds(n, threads)
    futures = [_POOL[0].submit(tick_range, bounds[j], bounds[j + 1], *args, *work_arrays(),
                               complete)
               for j in range(1, threads)]
    tick_range(bounds[0], bounds[1], *args, *work_arrays(), complete)
    for f in futures:
        f.result()


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _rk4_linear(S: np.ndarray, b: int, nl: int, A: np.ndarray, B: np.ndarray,
                E: np.ndarray, h: float, limit: float, t_end: float, y: np.ndarray,
                tmp: np.ndarray, k1v: np.ndarray, k2v: np.ndarray, k3v: np.ndarray,
                k4v: np.ndarray) -> None:
    """One RK4 substep of a published linear plant for lanes 0 .. nl-1 of block b (the
    block layout of :func:`_rk4_lanes`), lane by lane; the same operations and the same
    fall / divergence rules."""
    W = BLOCK
    for lane in range(nl):
        if S[b, C._RALIVE * W + lane] == 0.0:
            continue
        for j in range(L.N_Y):
            y[j] = S[b, j * W + lane]
        ul = S[b, C._RUCMD * W + lane]
        ur = S[b, (C._RUCMD + 1) * W + lane]
        fb = S[b, C._RF * W + lane]
        fl = S[b, (C._RF + 1) * W + lane]
        fr = S[b, (C._RF + 2) * W + lane]
        laws.linear_rhs(A, B, E, y, ul, ur, fb, fl, fr, k1v)
        for j in range(L.N_Y):
            tmp[j] = y[j] + (0.5 * h) * k1v[j]
        laws.linear_rhs(A, B, E, tmp, ul, ur, fb, fl, fr, k2v)
        for j in range(L.N_Y):
            tmp[j] = y[j] + (0.5 * h) * k2v[j]
        laws.linear_rhs(A, B, E, tmp, ul, ur, fb, fl, fr, k3v)
        for j in range(L.N_Y):
            tmp[j] = y[j] + h * k3v[j]
        laws.linear_rhs(A, B, E, tmp, ul, ur, fb, fl, fr, k4v)
        finite = True
        for j in range(L.N_Y):
            tmp[j] = y[j] + (h / 6.0) * (k1v[j] + 2.0 * (k2v[j] + k3v[j]) + k4v[j])
            if not math.isfinite(tmp[j]):
                finite = False
        if not finite:
            S[b, C._RALIVE * W + lane] = 0.0
            S[b, C._RSTATUS * W + lane] = float(L.DIVERGED)
            S[b, C._REND * W + lane] = t_end
            continue
        if abs(tmp[L.PHI]) > limit:
            S[b, C._RALIVE * W + lane] = 0.0
            S[b, C._RSTATUS * W + lane] = float(L.FALLEN)
            S[b, C._REND * W + lane] = t_end
        for j in range(L.N_Y):
            S[b, j * W + lane] = tmp[j]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _derivative(plant: int, S: np.ndarray, b: int, nl: int, A: np.ndarray, B: np.ndarray,
                E: np.ndarray, y: np.ndarray, out: np.ndarray, XD: np.ndarray,
                unused: np.ndarray, complete: bool | None) -> None:
    """``y'`` of lanes 0 .. nl-1 of block b under the block's input and force rows into
    ``XD`` (8 rows): the generated model over the lanes at once (the RK4's first stage,
    :func:`twipkit.sim.engine.compiled._stage_lanes`), or the linear one lane by lane."""
    W = BLOCK
    if complete is None or plant != L.PLANT_LINEAR:
        C._stage_lanes(S, b, nl, 0.0, unused, XD)
        return
    for lane in range(nl):
        for j in range(L.N_Y):
            y[j] = S[b, j * W + lane]
        laws.linear_rhs(A, B, E, y, S[b, C._RUCMD * W + lane],
                        S[b, (C._RUCMD + 1) * W + lane], S[b, C._RF * W + lane],
                        S[b, (C._RF + 1) * W + lane], S[b, (C._RF + 2) * W + lane], out)
        for j in range(L.N_Y):
            XD[j * W + lane] = out[j]


# (numba's inlining, not jit.inlined: compiled on its own and inlined by LLVM, its loop gave
# some robots' commands another last bit in another lane of the block, measured:
# tests/test_robustness.py's chunk sizes 7 and 50; a robot's numbers must not depend on it)
@njit(inline="always", fastmath=FASTMATH, error_model="numpy")
def _sf_row(X1: np.ndarray, T1: np.ndarray, UQ1: np.ndarray, nl: int, t: float, row: int,
            ramp: bool, ref_a: np.ndarray, ref_b: np.ndarray, K: np.ndarray, Nr: np.ndarray,
            x_op: np.ndarray, u_op: np.ndarray) -> None:
    """The state-feedback law without integral action (:func:`~twipkit.sim.engine.
    compiled._sf_output`, :func:`~twipkit.sim.engine.compiled._state_feedback`'s) of
    lanes 0 .. nl-1: the estimates ``X1[lane * 6 + j]`` into the requests ``UQ1[lane * 2 +
    c]``, under the batch's reference (row ``row`` of ``ref_a``, plus ``ref_b t`` for a
    ramp): the estimates into lane-contiguous rows of the scratch ``T1`` (>= 8 * BLOCK),
    the law over every lane in one loop on those rows alone (SIMD), then the requests."""
    W = BLOCK
    for lane in range(nl):
        for j in range(L.N_STATES):
            T1[j * W + lane] = X1[lane * L.N_STATES + j]
    if ramp:
        r = (ref_a[0, 0, 0] + ref_b[0, 0, 0] * t, ref_a[0, 0, 1] + ref_b[0, 0, 1] * t,
             ref_a[0, 0, 2] + ref_b[0, 0, 2] * t, ref_a[0, 0, 3] + ref_b[0, 0, 3] * t,
             ref_a[0, 0, 4] + ref_b[0, 0, 4] * t, ref_a[0, 0, 5] + ref_b[0, 0, 5] * t)
    else:
        r = (ref_a[row, 0, 0], ref_a[row, 0, 1], ref_a[row, 0, 2], ref_a[row, 0, 3],
             ref_a[row, 0, 4], ref_a[row, 0, 5])
    for lane in range(nl):
        x = (T1[lane], T1[W + lane], T1[2 * W + lane], T1[3 * W + lane], T1[4 * W + lane],
             T1[5 * W + lane])
        T1[6 * W + lane] = C._sf_output(x, r, K, Nr, x_op, u_op, 0)
        T1[7 * W + lane] = C._sf_output(x, r, K, Nr, x_op, u_op, 1)
    for lane in range(nl):
        UQ1[2 * lane] = T1[6 * W + lane]
        UQ1[2 * lane + 1] = T1[7 * W + lane]


# (a piece of tick_range: compiled on its own, inlined by LLVM; tick_range's docstring)
@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _decide(b, i0, nl, k, t, slot, run, S, X, UQ, UC, y, r, U, sf_lanes, ref_kind, ref_a,
            ref_b, s_a, s_b, ref_k0, CW, CP, CS, given, cmd, ctrl, cst, K, Nr, x_op, u_op, Ki,
            int_idx, Ks, Ns, prem, grid_phi, grid_rate, grid_index, cf, ci, dt, Ak, Bk, Ck, Dk,
            e_idx, init_idx, yaw_gain, yaw_idx, Wt, table, s_t, table_k0, decide, delay, pend,
            pend_pos, act, voltage, af, latched, ast, P, s_p, n_ticks, record_meas, RD,
            rec_states, rec_xy, rec_cmd, rec_req, rec_ref, rec_meas, rec_est, end_slot,
            u_prev_cmd, u_prev_app, complete):
    """One tick's reference, controller (or the given commands), delay, actuator latch and record
    of lanes 0 .. nl-1 of block b (robots i0 ..) at tick k (time t, record slot slot):
    tick_range's arguments and work arrays of the same names."""
    W = BLOCK
    RA = C._RALIVE * W
    for lane in range(nl):
        if not run[lane]:
            continue
        i = i0 + lane
        x = X[lane]
        u_req = UQ[lane]
        u_cmd = UC[lane]
        # the reference (with sf_lanes only for the record)
        ia = i * s_a
        if sf_lanes and slot < 0:
            pass
        elif complete is not None and ref_kind == L.REF_COURSE:
            for j in range(L.N_Y):
                y[j] = S[b, j * W + lane]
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
        elif sf_lanes:
            pass       # (_sf_row above)
        elif complete is not None and ctrl == L.CTRL_LTI:
            laws.lti_controller(x, r, Ak, Bk, Ck, Dk, e_idx, init_idx, yaw_gain,
                                yaw_idx, Wt, x_op, u_op, cst[i], u_req)
        elif ctrl == L.CTRL_PLAYBACK:
            laws.playback(table, i * s_t, k - table_k0, u_req)
        elif ctrl == L.CTRL_SF:
            # inlined here (the lane loop's hot law); _control runs the same one
            C._state_feedback(x, r, cst[i], K, Nr, x_op, u_op, Ki, int_idx, dt,
                              u_req)
        else:
            _control(ctrl, x, r, cst[i], K, Nr, x_op, u_op, Ki, int_idx, Ks, Ns, prem,
                     grid_phi, grid_rate, grid_index, cf, ci, dt, u_req, complete)
        if decide == 1:
            continue   # the request only (UREQ)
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
        lat = latched[i]
        _set_request(act, u_cmd, af, lat)
        if slot >= 0:
            for j in range(L.N_STATES):
                rec_states[i, slot, j] = S[b, j * W + lane]
                rec_ref[i, slot, j] = r[j]
            rec_xy[i, slot, 0] = S[b, L.WORLD_X * W + lane]
            rec_xy[i, slot, 1] = S[b, L.WORLD_Y * W + lane]
            rec_req[i, slot, 0] = u_req[0]
            rec_req[i, slot, 1] = u_req[1]
            if record_meas:
                for j in range(L.N_MEAS):
                    rec_meas[i, slot, j] = RD[i, j]
                for j in range(L.N_STATES):
                    rec_est[i, slot, j] = x[j]
            if end_slot[i] < 0 and S[b, RA + lane] == 0.0:
                end_slot[i] = slot
        if decide == 2:
            # the input is held over the tick: the caller integrates the plant
            if slot >= 0:
                rec_cmd[i, slot, 0] = lat[0]
                rec_cmd[i, slot, 1] = lat[1]
            u_prev_app[i, 0] = lat[0]
            u_prev_app[i, 1] = lat[1]
            u_prev_cmd[i, 0] = u_cmd[0]
            u_prev_cmd[i, 1] = u_cmd[1]
        elif k == n_ticks and slot >= 0:
            if act == L.ACT_PWM:    # (the only actuator law that reads the state)
                for j in range(L.N_Y):
                    y[j] = S[b, j * W + lane]
            _actuate(act, voltage, y, lat, ast[i], af, P[i * s_p], U, complete)
            rec_cmd[i, slot, 0] = U[0]
            rec_cmd[i, slot, 1] = U[1]


# (a piece of tick_range: compiled on its own, inlined by LLVM; tick_range's docstring)
@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _lanes_in(b, i0, nl, every_robot, sel, run, S, F, X, UQ, y_all, active, status, end_time,
              XH, UREQ):
    """Robots i0 .. i0+nl-1 into the lanes of block b: their states, status and end times into the
    block array S, their latest estimates and requests into the lanes' rows X, UQ, the force
    rows zeroed; run[lane]: the robot runs in this call."""
    W = BLOCK
    RA, RF = C._RALIVE * W, C._RF * W
    for lane in range(nl):
        i = i0 + lane
        run[lane] = every_robot or sel[i] != 0
        for j in range(L.N_Y):
            S[b, j * W + lane] = y_all[i, j]
        S[b, RA + lane] = float(active[i]) if run[lane] else 0.0
        S[b, C._RSTATUS * W + lane] = float(status[i])
        S[b, C._REND * W + lane] = end_time[i]
        for j in range(3):
            F[lane, j] = 0.0
            S[b, RF + j * W + lane] = 0.0
        for j in range(L.N_STATES):
            X[lane, j] = XH[i, j]
        UQ[lane, 0] = UREQ[i, 0]
        UQ[lane, 1] = UREQ[i, 1]


# (a piece of tick_range: compiled on its own, inlined by LLVM; tick_range's docstring)
@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _lanes_out(b, i0, nl, run, S, X, UQ, y_all, active, status, end_time, XH, UREQ):
    """The lanes of block b back into robots i0 .. i0+nl-1 (those that ran: run[lane]), as
    _lanes_in took them."""
    W = BLOCK
    RA = C._RALIVE * W
    for lane in range(nl):
        if not run[lane]:
            continue
        i = i0 + lane
        for j in range(L.N_Y):
            y_all[i, j] = S[b, j * W + lane]
        active[i] = 1 if S[b, RA + lane] != 0.0 else 0
        status[i] = int(S[b, C._RSTATUS * W + lane])
        end_time[i] = S[b, C._REND * W + lane]
        for j in range(L.N_STATES):
            XH[i, j] = X[lane, j]
        UREQ[i, 0] = UQ[lane, 0]
        UREQ[i, 1] = UQ[lane, 1]


# (a piece of tick_range: compiled on its own, inlined by LLVM; tick_range's docstring)
@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _estimate(b, i0, nl, observe, run, S, est, RD, EC, ES, X, Z, outputs, Ad, Bd, Cm, Kg,
              ox_op, ou_op, u_prev_cmd, complete):
    """The estimator of lanes 0 .. nl-1 of block b (robots i0 ..) on their readings at a tick
    (observe: not a call's resumed first tick), into their estimates X: tick_range's arguments
    and work arrays of the same names."""
    W = BLOCK
    if est == L.EST_TILT:
        if observe:
            laws.tilt_odometry_lanes(RD, EC, ES, X, i0, nl, run, Z)
    elif est != L.EST_GIVEN:    # EST_GIVEN: XH, written by the caller
        for lane in range(nl):
            if not run[lane]:
                continue
            i = i0 + lane
            x = X[lane]
            if complete is not None and est == L.EST_OBSERVER:
                if observe:
                    laws.linear_observer(RD[i], u_prev_cmd[i], EC, outputs, Ad, Bd,
                                         Cm, Kg, ox_op, ou_op, ES[i], x)
            else:
                for j in range(L.N_STATES):
                    x[j] = S[b, j * W + lane]


# (a piece of tick_range: compiled on its own, inlined by LLVM; tick_range's docstring)
@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _held_inputs(b, i0, nl, t, h, run, S, F, forces, d_start, d_end, d_vec, d_mag, s_d,
                 u_prev_app):
    """The inputs held before tick t (the actuator's last output, the forces half a substep h
    before) into the input rows of block b's lanes 0 .. nl-1 (robots i0 ..), for the derivative
    an accelerometer senses at the tick: tick_range's arguments and work arrays of the same
    names."""
    W = BLOCK
    RU, RF = C._RUCMD * W, C._RF * W
    for lane in range(nl):
        if run[lane]:
            i = i0 + lane
            S[b, RU + lane] = u_prev_app[i, 0]
            S[b, RU + W + lane] = u_prev_app[i, 1]
            if forces:      # (else the force rows hold zeros)
                f = F[lane]
                laws.force(d_start, d_end, d_vec, d_mag, i * s_d,
                           max(t - 0.5 * h, 0.0), f)
                for j in range(3):
                    S[b, RF + j * W + lane] = f[j]


# (a piece of tick_range: compiled on its own, inlined by LLVM; tick_range's docstring)
@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=True)
def _substep_inputs(b, i0, nl, t_mid, first, steady, slot, run, S, F, y, U, act, voltage,
                    latched, ast, af, P, s_p, forces, d_start, d_end, d_vec, d_mag, s_d,
                    rec_cmd, u_prev_app, complete):
    """The actuator's output over a substep (asked again at each substep unless steady) and the
    forces at its midpoint t_mid, lane by lane into the input rows of block b's lanes 0 .. nl-1
    (robots i0 ..); first: the tick's first substep (its output recorded in slot slot):
    tick_range's arguments and work arrays of the same names."""
    W = BLOCK
    RA, RU, RF = C._RALIVE * W, C._RUCMD * W, C._RF * W
    again = first or not steady
    for lane in range(nl):
        if not run[lane]:
            continue
        i = i0 + lane
        if again:
            if act == L.ACT_PWM:    # (the only actuator law reading the state)
                for j in range(L.N_Y):
                    y[j] = S[b, j * W + lane]
            _actuate(act, voltage, y, latched[i], ast[i], af, P[i * s_p], U, complete)
            if first and slot >= 0:
                rec_cmd[i, slot, 0] = U[0]
                rec_cmd[i, slot, 1] = U[1]
            u_prev_app[i, 0] = U[0]
            u_prev_app[i, 1] = U[1]
            S[b, RU + lane] = U[0]
            S[b, RU + W + lane] = U[1]
        if forces and S[b, RA + lane] != 0.0:
            f = F[lane]
            laws.force(d_start, d_end, d_vec, d_mag, i * s_d, t_mid, f)
            S[b, RF + lane] = f[0]
            S[b, RF + W + lane] = f[1]
            S[b, RF + 2 * W + lane] = f[2]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", nogil=True)
def tick_range(lo, hi, k0, k1, n_ticks, dt, substeps, h, limit, ints, y_all, P, CC, A, B,
               E,
                active, status, end_time, end_slot, ref_a, ref_b, ref_k0, CW, CP, CS,
                cst, K, Nr, x_op, u_op, Ki, int_idx, Ks, Ns, prem, grid_phi, grid_rate,
                grid_index, cf, ci, Ak, Bk, Ck, Dk, e_idx, init_idx, yaw_gain, yaw_idx,
                Wt, table, table_k0, ast, latched, af, pend, pend_pos, d_start, d_end,
                d_vec, d_mag, SC, SR, SS, RD, NK, NS, EC, ES, outputs, Ad, Bd, Cm, Kg,
                ox_op, ou_op, u_prev_cmd, u_prev_app, rec_states, rec_xy, rec_cmd,
                rec_req, rec_ref, rec_meas, rec_est, XH, UREQ, cmd, sel, S, fw, bw, uw,
                complete):
    """Ticks k0 .. k1-1 (and the final tick n_ticks if k1 > n_ticks) of robots lo .. hi-1.

    Robots run in blocks of ``BLOCK`` lanes (lo a multiple of it), the time loop outside:
    at each tick the per-tick laws run lane by lane (the same scalar law functions for
    every robot), and each RK4 substep of the generated plant runs over the block's lanes
    at once
    (:func:`twipkit.sim.engine.compiled._rk4_lanes`: structure of arrays in the block
    array ``S`` (n_blocks, rows * BLOCK), its constant rows filled by the caller, SIMD over
    the lanes). A robot's numbers do not depend on its block or lane.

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

    ``complete``: None, the core build, or True, the complete build (:func:`complete_build`:
    under None the laws only the complete build holds are pruned before typing, here, in
    the pieces, :func:`~twipkit.sim.engine.compiled._control` and
    :func:`~twipkit.sim.engine.compiled._actuate`).

    ``XH`` (N, 6) and ``UREQ`` (N, 2) hold the latest estimate and request across calls;
    ``NK`` (kinds, ``NK_WIDTH``, N) uint64 each robot's noise keys, ``NS`` (kinds, N) the
    samples each sensor has taken, ``SR``, ``SS`` the sensors' settings and state, one row
    per field (:func:`sense`); ``sel`` (N,) int, or (1,) for every
    robot: the robots this call runs. ``fw``, ``bw``, ``uw``: the call's work arrays
    (:func:`work_arrays`).

    The lane loops of a tick are pieces of their own (:func:`_lanes_in`,
    :func:`_held_inputs`, :func:`_estimate`, :func:`_decide`, :func:`_substep_inputs`,
    :func:`_lanes_out`): each compiled on its own (cached, with ``forceinline``: LLVM puts
    it back into this loop, so the machine code is the loop's as if written here, the same
    numbers) so that the first compile on an empty cache types and lowers a few small
    functions, which the background compile shares (:mod:`twipkit.sim.engine.warm`),
    instead of one large one in this process (numba's typing of one function grows faster
    than its length). Measured on the first run's compile (``TWIPKIT_PRECOMPILE=0``, CPU):
    this function's own part 8.8-9.3 s -> 5.3 s, all compiles 23.1-24.3 s -> 20.0 s. A
    piece that calls a large compiled law (``sense``, the RK4 stages) would add that law's
    LLVM passes again in its own compile: those calls stay here.
    """
    # every array borrowed for the call (_borrow): no reference counting below
    CW, CP, CS = _borrow(CW), _borrow(CP), _borrow(CS)
    ints, y_all, P, CC = _borrow(ints), _borrow(y_all), _borrow(P), _borrow(CC)
    A, B, E, active = _borrow(A), _borrow(B), _borrow(E), _borrow(active)
    status, end_time, end_slot = _borrow(status), _borrow(end_time), _borrow(end_slot)
    ref_a, ref_b, cst, K = _borrow(ref_a), _borrow(ref_b), _borrow(cst), _borrow(K)
    Nr, x_op, u_op, Ki = _borrow(Nr), _borrow(x_op), _borrow(u_op), _borrow(Ki)
    int_idx, Ks, Ns, prem = _borrow(int_idx), _borrow(Ks), _borrow(Ns), _borrow(prem)
    grid_phi, grid_rate = _borrow(grid_phi), _borrow(grid_rate)
    grid_index, cf, ci, Ak = _borrow(grid_index), _borrow(cf), _borrow(ci), _borrow(Ak)
    Bk, Ck, Dk, e_idx = _borrow(Bk), _borrow(Ck), _borrow(Dk), _borrow(e_idx)
    init_idx, yaw_gain, yaw_idx = _borrow(init_idx), _borrow(yaw_gain), _borrow(yaw_idx)
    Wt, table, ast, latched = _borrow(Wt), _borrow(table), _borrow(ast), _borrow(latched)
    af, pend, pend_pos = _borrow(af), _borrow(pend), _borrow(pend_pos)
    d_start, d_end, d_vec = _borrow(d_start), _borrow(d_end), _borrow(d_vec)
    d_mag, SC, SR, SS = _borrow(d_mag), _borrow(SC), _borrow(SR), _borrow(SS)
    RD, NK, NS, EC, ES = _borrow(RD), _borrow(NK), _borrow(NS), _borrow(EC), _borrow(ES)
    outputs, Ad, Bd, Cm = _borrow(outputs), _borrow(Ad), _borrow(Bd), _borrow(Cm)
    Kg, ox_op, ou_op = _borrow(Kg), _borrow(ox_op), _borrow(ou_op)
    u_prev_cmd, u_prev_app = _borrow(u_prev_cmd), _borrow(u_prev_app)
    rec_states, rec_xy, rec_cmd = _borrow(rec_states), _borrow(rec_xy), _borrow(rec_cmd)
    rec_req, rec_ref, rec_meas = _borrow(rec_req), _borrow(rec_ref), _borrow(rec_meas)
    rec_est, XH, UREQ, cmd = _borrow(rec_est), _borrow(XH), _borrow(UREQ), _borrow(cmd)
    sel, S = _borrow(sel), _borrow(S)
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
    s_a = 1 if ref_a.shape[1] > 1 else 0
    s_b = 1 if ref_b.shape[1] > 1 else 0
    s_d = 1 if d_mag.shape[1] > 1 else 0
    s_t = 1 if table.shape[0] > 1 else 0
    forces = d_start.shape[0] > 0
    W = BLOCK
    steady = C._steady(act, af)
    # the work arrays (:func:`work_arrays`), borrowed like the rest; per lane where a
    # lane's value lasts over the call
    n_y, n_x, n_u = L.N_Y, L.N_STATES, L.N_INPUTS
    fb, bb, ZU = _borrow(fw), _borrow(bw), _borrow(_borrow(uw).reshape((4, W)))
    run, now = bb[0:W], bb[W:2 * W]
    y, ys, tmp = fb[0:n_y], fb[2 * n_y:3 * n_y], fb[3 * n_y:4 * n_y]
    k1v, k2v, k3v = fb[4 * n_y:5 * n_y], fb[5 * n_y:6 * n_y], fb[6 * n_y:7 * n_y]
    k4v = fb[7 * n_y:8 * n_y]
    o = 8 * n_y
    r, U = fb[o:o + n_x], fb[o + n_x:o + n_x + n_u]
    o += n_x + n_u
    # (X1, UQ1: the same lane rows flat, every offset a constant: _sf_row's loop)
    X1, X = fb[o:o + W * n_x], _borrow(fb[o:o + W * n_x].reshape((W, n_x)))
    o += W * n_x
    UQ1, UQ = fb[o:o + W * n_u], _borrow(fb[o:o + W * n_u].reshape((W, n_u)))
    o += W * n_u
    UC = _borrow(fb[o:o + W * n_u].reshape((W, n_u)))
    o += W * n_u
    F = _borrow(fb[o:o + W * 3].reshape((W, 3)))
    o += W * 3
    # a sample's normals per lane, scratch (sense); Z1: the same flat (_sf_row)
    Z1, Z = fb[o:o + 12 * W], _borrow(fb[o:o + 12 * W].reshape((12, W)))
    n8 = L.N_Y * W
    # state feedback without integral action under a reference shared by the batch (the
    # common case): the law over every lane of a block in one loop (_sf_row: SIMD)
    sf_lanes = ctrl == L.CTRL_SF and not given and int_idx.shape[0] == 0 and \
        ref_kind != L.REF_COURSE and s_a == 0 and s_b == 0
    for b in range(lo // W, (hi + W - 1) // W):
        i0 = b * W
        nl = min(W, hi - i0)
        # a derivative for the sensors: in the first RK4 stage's rows (free between
        # substeps); K4: the last stage's rows, not read (see _derivative)
        XD = S[b, C._RK * W:C._RK * W + n8]
        K4 = S[b, C._RK * W + 3 * n8:C._RK * W + 4 * n8]
        # the block's robots into the lanes
        _lanes_in(b, i0, nl, every_robot, sel, run, S, F, X, UQ, y_all, active, status,
                  end_time, XH, UREQ)
        for k in range(k0, last):
            t = k * dt
            observe = not (resume and k == k0)
            if sensors and observe and need_xdot:
                # the derivative at the tick under the input held before it (the
                # accelerometer's), every lane at once
                _held_inputs(b, i0, nl, t, h, run, S, F, forces, d_start,
                             d_end, d_vec, d_mag, s_d, u_prev_app)
                _derivative(plant, S, b, nl, A, B, E, ys, tmp, XD, K4, complete)
            # the sensors due at the tick, each over the lanes at once (the derivative
            # under the input held before it), then the estimator
            if sensors and observe:
                # k < 0 is False: a run-time bool, so sense compiles once for both calls
                sense(t, k < 0, S, b, W, C._RK * W, i0, nl, run, SC, SR, SS, RD, NK, NS,
                      Z, ZU, now)
                if fast:
                    readout_mean(SC, SS, RD, i0, nl, run)
            _estimate(b, i0, nl, observe, run, S, est, RD, EC, ES, X, Z, outputs,
                      Ad, Bd, Cm, Kg, ox_op, ou_op, u_prev_cmd, complete)
            if k == k1:
                break      # the closing observation only
            slot = _record_slot(k, every, n_ticks, n_slots)
            if sf_lanes:
                _sf_row(X1, Z1, UQ1, nl, t, k - ref_k0 if ref_kind == L.REF_TABLE else 0,
                        ref_kind == L.REF_RAMP, ref_a, ref_b, K, Nr, x_op, u_op)
            # the reference, the controller (or the given commands), the delay and the
            # actuator's latch, lane by lane, and the record; decide 1 stops after the
            # controller, 2 after the latch (the caller integrates the plant); at the last
            # tick the final input is recorded
            _decide(b, i0, nl, k, t, slot, run, S, X, UQ, UC, y, r, U, sf_lanes,
                    ref_kind, ref_a, ref_b, s_a, s_b, ref_k0, CW, CP, CS, given,
                    cmd, ctrl, cst, K, Nr, x_op, u_op, Ki, int_idx, Ks, Ns, prem,
                    grid_phi, grid_rate, grid_index, cf, ci, dt, Ak, Bk, Ck, Dk,
                    e_idx, init_idx, yaw_gain, yaw_idx, Wt, table, s_t, table_k0,
                    decide, delay, pend, pend_pos, act, voltage, af, latched, ast,
                    P, s_p, n_ticks, record_meas, RD, rec_states, rec_xy, rec_cmd,
                    rec_req, rec_ref, rec_meas, rec_est, end_slot, u_prev_cmd,
                    u_prev_app, complete)
            if decide != 0 or k == n_ticks:
                break
            for jj in range(substeps):
                t_j = t + jj * h
                t_mid = t_j + 0.5 * h
                first = jj == 0
                # the actuator's output over the substep and the forces at its midpoint,
                # lane by lane, into the block's input rows; an actuator whose output is
                # the same at every substep of a tick (no state, no dependence on the
                # plant's state) is asked once per tick
                _substep_inputs(b, i0, nl, t_mid, first, steady, slot, run, S,
                                F, y, U, act, voltage, latched, ast, af, P,
                                s_p, forces, d_start, d_end, d_vec, d_mag, s_d,
                                rec_cmd, u_prev_app, complete)
                # the plant over the substep, every lane at once
                if complete is not None and plant == L.PLANT_LINEAR:
                    _rk4_linear(S, b, nl, A, B, E, h, limit, t_j + h, ys, tmp, k1v, k2v,
                                k3v, k4v)
                else:
                    C._rk4_lanes(S, b, nl, h, limit, t_j + h)
                # a sensor faster than the controller samples at substep boundaries
                if fast and jj + 1 < substeps:
                    t_next = t + (jj + 1) * h
                    if need_xdot:
                        _derivative(plant, S, b, nl, A, B, E, ys, tmp, XD, K4, complete)
                    sense(t_next, fast, S, b, W, C._RK * W, i0, nl, run, SC, SR, SS, RD,
                          NK, NS, Z, ZU, now)
            for lane in range(nl):
                if run[lane]:
                    i = i0 + lane
                    u_prev_cmd[i, 0] = UC[lane, 0]
                    u_prev_cmd[i, 1] = UC[lane, 1]
        # the lanes back into the robots
        _lanes_out(b, i0, nl, run, S, X, UQ, y_all, active, status, end_time, XH, UREQ)


compiled_callers(globals(), entries=("tick_range",))   # (twipkit.sim.engine.jit)
if not numba.config.DISABLE_JIT:
    kernel_defined(tick_range)      # an empty cache: its compile starts now, in background
