"""The controller and actuator laws and the plant's RK4 over a block of lanes, compiled (numba).

The controller laws (state feedback in absolute or deviation form with integral action;
scheduling, nearest or linear; the PID family with its two-level switch, speed and yaw
loops) and the actuator laws (ideal; torque limit and first-order lag; the PWM driver's
duty quantisation, battery sag and dead zone) are written here once, as functions of one
robot's arrays (:func:`_control`, :func:`_actuate`, :func:`_set_request`), and run by the
one tick loop, :mod:`twipkit.sim.engine.kernel`'s, in every configuration.

The plant's lanes
-----------------
The tick loop keeps its robots in structure-of-arrays blocks of ``_W`` lanes (every quantity
of block ``b`` at ``S[b, row * _W + lane]``, so all offsets are compile-time constants from
one base pointer and LLVM's loop vectoriser needs no run-time alias checks). An RK4 substep
(:func:`_rk4_lanes`) runs over a block's lanes at once, the loop bodies straight-line
arithmetic: the four stages with the generated accelerations inlined
(``accelerations_sloped_at``: parameter-only subexpressions hoisted into per-robot
constants, one row each), a polynomial sin/cos (:func:`_sincos`, no libm call) and the fall
/ divergence checks as masks. Motor-voltage robots run through the torque model, their
wheel torques from the generated motor law (``wheel_torque_at`` of
:mod:`twipkit.model.generated.voltage`); the sloped form at slope 0 is the level-ground
model.

Numerics: ``fastmath={"nsz", "arcp", "contract", "afn"}``: fused multiply-adds and
reciprocal division change the rounding (results differ from the scalar oracles of the
tests at the 1e-14 relative level; the tests assert 1e-11 and 1e-9), but no
``nnan``/``ninf`` (the finiteness test that marks a diverged robot must stay) and no
``reassoc`` (the sums keep the order they are written in, and the Cody-Waite reduction of
sin/cos stays exact). ``cache=True`` stores the machine code beside this file, so only the
first run on a machine pays the compile.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.sim.engine import layout as L
from twipkit.sim.engine.elementary import sincos
from twipkit.sim.engine.jit import compiled_callers, inlined
from twipkit.sim.engine.layout import N_STATES

__all__ = ["NUMBA_AVAILABLE", "RampReference"]

import numba
from llvmlite.ir import Constant
from numba import njit, types
from numba.extending import intrinsic

from twipkit.model.generated import torque as _torque_gen
from twipkit.model.generated import voltage as _voltage_gen

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

NUMBA_AVAILABLE = True      # numba is a core dependency (kept for older imports)

_N_Y = N_STATES + 2
_FASTMATH = {"nsz", "arcp", "contract", "afn"}

# controller codes
_SF, _SCHED_NEAREST, _SCHED_LINEAR, _PID = (L.CTRL_SF, L.CTRL_SCHED_NEAREST,
                                            L.CTRL_SCHED_LINEAR, L.CTRL_PID)
# actuator codes
_IDEAL, _TORQUE, _PWM = L.ACT_IDEAL, L.ACT_TORQUE, L.ACT_PWM
# PID state columns (per robot)
_BI, _BD, _BPREV, _BPRIMED, _BSAT, _SI, _SD, _SPREV, _SPRIMED, _SSAT, _FAR, _COUNT, _TILT = \
    range(13)
_N_PID_STATE = 13
_N_PID_INTS = 7     # ci: speed loop, yaw loop, switching, switch on the reference, rate
#                     derivative, immediate indexing, conditional anti-windup


class RampReference:
    """A reference ``r(t) = start + rate * t``, shape (6,) or (N, 6), evaluated in the kernel.

    A plain callable works with :func:`~twipkit.sim.engine.simulate` too; this one costs no
    Python work per tick on the compiled path (the plain path calls it like any callable,
    and both get the same numbers).

    Parameters
    ----------
    start : array_like (6,) or (N, 6)
        The reference at t = 0, ``STATE_NAMES`` order, SI units.
    rate : array_like (6,) or (N, 6)
        Its rate of change, units per second (Muhammad et al. (2013)'s tracking run: ``x`` ramps at
        5 m/s).
    """

    def __init__(self, start: Any, rate: Any) -> None:
        from twipkit.errors import ConfigError

        self.start = np.asarray(start, dtype=float)
        self.rate = np.asarray(rate, dtype=float)
        for name, arr in (("start", self.start), ("rate", self.rate)):
            if arr.ndim not in (1, 2) or arr.shape[-1] != N_STATES or \
                    not np.all(np.isfinite(arr)):
                raise ConfigError(f"RampReference {name} must be finite, shape (6,) or (N, 6);"
                                  f" got shape {arr.shape}")

    def __call__(self, t: float) -> np.ndarray:
        """The reference at time ``t`` (s)."""
        return self.start + self.rate * t


# --------------------------------------------------------------------------- the laws

@intrinsic
def _borrow(typingctx: Any, arr: Any) -> Any:
    """The same array without its reference count (a NULL meminfo): valid while the
    caller's array lives (the whole kernel call). numba counts references to every array
    a function receives or slices, with an atomic instruction each; in the kernels' loops
    that costs more than the laws themselves (measured: 3x on the tick loop's actuator
    phase, a third of the whole run's time on one robot under ideal state feedback), and
    on a borrowed array the count is a test of NULL."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        # the struct value with its meminfo and parent fields set to NULL, in place (no
        # stack copy: LLVM's SROA pass took seconds of a cold compile to take apart one
        # such copy per borrowed array)
        model = context.data_model_manager[arr]
        value = args[0]
        for field in ("meminfo", "parent"):
            pos = model.get_field_position(field)
            value = builder.insert_value(value, Constant(value.type.elements[pos], None), pos)
        return value

    return arr(arr), codegen


if numba.config.DISABLE_JIT:      # the plain path (the same functions in Python)
    def _borrow(arr: Any) -> Any:
        return arr


# (forceinline, _actuate_pwm and _sign too: inlined into the actuator's lane loop, as they
# were where a compile inherited it from the inlined _actuate; jit.compiled_callers)
_current_voltage = njit(cache=True, fastmath=_FASTMATH, forceinline=True)(
    _voltage_gen.motor_current)
_RA = 15    # the armature resistance's place in a parameter row (PARAM_NAMES)

@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _rhs(CC: np.ndarray, ic: int, y: np.ndarray, ul: float, ur: float, fb: float,
         fl: float, fr: float, out: np.ndarray) -> None:
    """``out = y'`` for the 8-vector ``y`` (engine.plant_rhs for one robot); the plant's
    constants in row ic of CC (_plant_constants: the block layout with one lane)."""
    a0, a1, a2, dx, dy = _f_lane(CC, ic, 0, 1, y[1], y[2], y[3], y[4], y[5], ul, ur, fb,
                                 fl, fr)
    out[0] = y[1]
    out[1] = a0
    out[2] = y[3]
    out[3] = a1
    out[4] = y[5]
    out[5] = a2
    out[6] = dx
    out[7] = dy

@njit(cache=True, fastmath=_FASTMATH)
def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)

@njit(cache=True, fastmath=_FASTMATH)
def _pid_step(st: np.ndarray, base: int, e: float, use_rate: bool, rate: float,
              kp: float, ki: float, kd: float, dt: float, limit: float,
              immediate: bool, conditional: bool) -> float:
    """One discrete PID tick (the Arduino adaptive-PD paper, eq. 3-6, with the output
    limit and, if ``conditional``, conditional integration: :class:`DiscretePID`'s
    docstring) for one robot; state columns st[base:base+5]."""
    integral0 = st[base]
    previous = st[base + 2] if st[base + 3] != 0.0 else e
    newest = (e - previous) / dt
    if not immediate:
        integral = integral0
        derivative = st[base + 1] if not use_rate else rate
    else:
        integral = integral0 + dt * e
        derivative = newest if not use_rate else rate
    u_unsat = kp * e + ki * integral + kd * derivative
    candidate = integral0 + dt * e
    saturated = abs(u_unsat) > limit
    if conditional and saturated and ki * e * u_unsat > 0.0:
        candidate = integral0
    if conditional and immediate:
        u_unsat = kp * e + ki * candidate + kd * derivative
    st[base] = candidate
    st[base + 1] = newest
    st[base + 2] = e
    st[base + 3] = 1.0
    st[base + 4] = 1.0 if saturated else 0.0
    return _clip(u_unsat, -limit, limit)

# a law the tick loop runs in its loops over a block's lanes: inlined there (no call, no
# array views counted per lane); its other callers (_control, the offline steppers) run the
# same function
_lane_law = inlined(python={"fastmath": _FASTMATH})


@_lane_law
def _state_feedback(x: np.ndarray, r: np.ndarray, st: np.ndarray, K: np.ndarray,
                    Nr: np.ndarray, x_op: np.ndarray, u_op: np.ndarray, Ki: np.ndarray,
                    int_idx: np.ndarray, dt: float, u: np.ndarray) -> None:
    """State feedback ``u = u_op - K (x - x_op) + Nr (r - x_op) - Ki z`` with the integral
    ``z`` of ``(x - r)[int_idx]`` (state ``st``, stepped after the output)."""
    nz = int_idx.shape[0]
    for c in range(2):
        uc = _sf_output(x, r, K, Nr, x_op, u_op, c)
        if nz:
            kz = 0.0
            for m in range(nz):
                kz += st[m] * Ki[c, m]
            uc = uc - kz
        u[c] = uc
    for m in range(nz):
        j = int_idx[m]
        st[m] = st[m] + dt * (x[j] - r[j])


@_lane_law
def _sf_output(x: Any, r: Any, K: np.ndarray, Nr: np.ndarray, x_op: np.ndarray,
               u_op: np.ndarray, c: int) -> float:
    """Input ``c`` of :func:`_state_feedback` before its integral action: ``u_op[c] -
    K[c] (x - x_op) + Nr[c] (r - x_op)`` (``x``, ``r``: arrays or tuples; the block
    kernel, which runs no integral action, runs this part alone)."""
    kx = 0.0
    nr = 0.0
    for j in range(6):
        kx += (x[j] - x_op[j]) * K[c, j]
        nr += (r[j] - x_op[j]) * Nr[c, j]
    return u_op[c] - kx + nr


@njit(cache=True, fastmath=_FASTMATH)
def _control(code: int, x: np.ndarray, r: np.ndarray, st: np.ndarray, K: np.ndarray,
             Nr: np.ndarray, x_op: np.ndarray, u_op: np.ndarray, Ki: np.ndarray,
             int_idx: np.ndarray, Ks: np.ndarray, Ns: np.ndarray, prem: np.ndarray,
             grid_phi: np.ndarray, grid_rate: np.ndarray, grid_index: np.ndarray,
             cf: np.ndarray, ci: np.ndarray, dt: float, u: np.ndarray,
             complete: bool | None) -> None:
    """One controller tick for one robot: ``u`` (2,) from observation x, reference r
    (``complete`` None: the tick kernel's core build, without the PID family:
    :func:`twipkit.sim.engine.kernel.tick_kernel`)."""
    if code == _SF:
        _state_feedback(x, r, st, K, Nr, x_op, u_op, Ki, int_idx, dt, u)
    elif code == _SCHED_NEAREST:
        phi, rate = x[4], x[5]
        best = 0
        dbest = np.inf
        for m in range(prem.shape[0]):
            a = (phi - prem[m, 0]) / cf[0]
            b = (rate - prem[m, 1]) / cf[1]
            d2 = a * a + b * b
            if d2 < dbest:
                dbest = d2
                best = m
        for c in range(2):
            kx = 0.0
            nr = 0.0
            for j in range(6):
                kx += Ks[best, c, j] * x[j]
                nr += Ns[best, c, j] * r[j]
            u[c] = -kx + nr
    elif code == _SCHED_LINEAR:
        i0, wp = _bracket(grid_phi, x[4])
        j0, wr = _bracket(grid_rate, x[5])
        i1 = min(i0 + 1, grid_phi.shape[0] - 1)
        j1 = min(j0 + 1, grid_rate.shape[0] - 1)
        a, b = grid_index[i0, j0], grid_index[i0, j1]
        c2, d = grid_index[i1, j0], grid_index[i1, j1]
        w00 = (1 - wp) * (1 - wr)
        w01 = (1 - wp) * wr
        w10 = wp * (1 - wr)
        w11 = wp * wr
        for c in range(2):
            kx = 0.0
            nr = 0.0
            for j in range(6):
                kk = w00 * Ks[a, c, j] + w01 * Ks[b, c, j] + w10 * Ks[c2, c, j] + \
                    w11 * Ks[d, c, j]
                nn = w00 * Ns[a, c, j] + w01 * Ns[b, c, j] + w10 * Ns[c2, c, j] + \
                    w11 * Ns[d, c, j]
                kx += kk * x[j]
                nr += nn * r[j]
            u[c] = -kx + nr
    elif complete is not None:
        _pid_control(x, r, st, cf, ci, dt, u)

@njit(cache=True, fastmath=_FASTMATH)
def _bracket(grid: np.ndarray, value: float) -> tuple[int, float]:
    n = grid.shape[0]
    if n == 1:
        return 0, 0.0
    # the last i0 <= n - 2 with grid[i0] <= value (0 below the grid): a plain loop, not
    # np.searchsorted, whose generic implementation costs a second of compilation
    i0 = 0
    while i0 < n - 2 and grid[i0 + 1] <= value:
        i0 += 1
    w = (value - grid[i0]) / (grid[i0 + 1] - grid[i0])
    return i0, _clip(w, 0.0, 1.0)

@njit(cache=True, fastmath=_FASTMATH)
def _pid_control(x: np.ndarray, r: np.ndarray, st: np.ndarray, cf: np.ndarray,
                 ci: np.ndarray, dt: float, u: np.ndarray) -> None:
    """PIDBalanceController.step for one robot (cf/ci layout: _pid_config)."""
    apr, cpo, out_lim = cf[0], cf[1], cf[2]
    kp0, ki0, kd0 = cf[3], cf[4], cf[5]
    fkp, fki, fkd, enter, leave = cf[6], cf[7], cf[8], cf[9], cf[10]
    skp, ski, s_err_lim, s_tilt_lim = cf[11], cf[12], cf[13], cf[14]
    ykp, ykd = cf[15], cf[16]
    has_speed, has_yaw, switching = ci[0] != 0, ci[1] != 0, ci[2] != 0
    # run-time values, not literals: _pid_step is then compiled once for both loops
    # (numba specialises a callee on literal arguments)
    speed_base, balance_base, no_rate = ci.shape[0] * 0 + _SI, ci.shape[0] * 0 + _BI, \
        ci.shape[0] < 0
    sig_ref, use_rate, immediate = ci[3] != 0, ci[4] != 0, ci[5] != 0
    conditional = ci[6] != 0
    phi_r = r[4]
    if has_speed:
        err = _clip(r[1] - x[1], -s_err_lim, s_err_lim)
        phi_r = phi_r + _pid_step(st, speed_base, err, no_rate, 0.0, skp, ski, 0.0, dt,
                                  s_tilt_lim, immediate, conditional)
    st[_TILT] = phi_r
    error = (phi_r - x[4]) * apr
    rate = (r[5] - x[5]) * apr if use_rate else 0.0
    kp, ki, kd = kp0, ki0, kd0
    if switching:
        signal = phi_r if sig_ref else phi_r - x[4]
        s = abs(signal)
        far_old = st[_FAR] != 0.0
        far = s > leave if far_old else s > enter
        if far != far_old:
            st[_COUNT] += 1.0
        st[_FAR] = 1.0 if far else 0.0
        if far:
            kp, ki, kd = fkp, fki, fkd
    u_b = _pid_step(st, balance_base, error, use_rate, rate, kp, ki, kd, dt, out_lim,
                    immediate,
                    conditional)
    drive = -u_b
    u_yaw = 0.0
    if has_yaw:
        u_yaw = ykp * (r[2] - x[2]) * apr + ykd * (r[3] - x[3]) * apr
    u[0] = _clip(drive - u_yaw, -out_lim, out_lim) * cpo
    u[1] = _clip(drive + u_yaw, -out_lim, out_lim) * cpo

@_lane_law
def _actuate(code: int, voltage: bool, y: np.ndarray, req_duty: np.ndarray,
             ast: np.ndarray, af: np.ndarray, p: np.ndarray, u: np.ndarray,
             complete: bool | None) -> None:
    """Actuator.apply for one robot: ``u`` (2,) over the next substep (``complete``
    None: the tick kernel's core build, without the PWM driver:
    :func:`twipkit.sim.engine.kernel.tick_kernel`)."""
    if code == _IDEAL:
        u[0] = req_duty[0]
        u[1] = req_duty[1]
    elif code == _TORQUE:
        lim, lag, decay, t_over_h, one_minus = af[0], af[1], af[2], af[3], af[4]
        for c in range(2):
            target = _clip(req_duty[c], -lim, lim)
            if lag == 0.0:
                u[c] = target
            else:
                tau = ast[c]
                u[c] = target + (tau - target) * t_over_h * one_minus
                ast[c] = target + (tau - target) * decay
    elif complete is not None:
        _actuate_pwm(voltage, y, req_duty, ast, af, p, u)

@njit(cache=True, fastmath=_FASTMATH)
def _steady(code: int, af: np.ndarray) -> bool:
    """Whether :func:`_actuate`'s output is the same at every substep of a tick: the
    ideal actuator and the torque limit without lag (no state, no dependence on the
    plant's state)."""
    return code == _IDEAL or (code == _TORQUE and af[1] == 0.0)

@njit(cache=True, fastmath=_FASTMATH, forceinline=True)
def _actuate_pwm(voltage: bool, y: np.ndarray, req_duty: np.ndarray, ast: np.ndarray,
                 af: np.ndarray, p: np.ndarray, u: np.ndarray) -> None:
    """The PWM driver's part of :func:`_actuate` (a function of its own, so that the
    small rest inlines into the tick loop's lane loops)."""
    # the PWM driver (twipkit.sim.actuators.PWMMotorDriver's docstring has the laws)
    v_batt, r_int, dead, coast = af[0], af[1], af[2], af[5] != 0.0
    emf_l = emf_r = 0.0
    ra = p[_RA]
    if coast:
        # back-EMF of each motor: motor_current(x, u = 0) = -e / R_a (generated)
        i0l, i0r = _current_voltage(y[1], y[3], y[5], 0.0, 0.0, p[0], p[1], p[2], p[3],
                                    p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11],
                                    p[12], p[13], p[14], p[15], p[16], p[17], p[18])
        emf_l, emf_r = -ra * i0l, -ra * i0r
    if r_int > 0.0 and voltage:
        if coast:   # the supply only sees the on-time current
            cl = (_sign(req_duty[0]) * ast[2] - emf_l) / ra
            cr = (_sign(req_duty[1]) * ast[2] - emf_r) / ra
        else:
            cl, cr = _current_voltage(y[1], y[3], y[5], ast[0], ast[1], p[0], p[1],
                                      p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9],
                                      p[10], p[11], p[12], p[13], p[14], p[15], p[16],
                                      p[17], p[18])
        i_batt = req_duty[0] * cl + req_duty[1] * cr
        ast[2] = max(v_batt - r_int * i_batt, 0.0)
    supply = ast[2]
    for c in range(2):
        duty = req_duty[c]
        if dead > 0.0 and abs(duty * supply) < dead:
            duty = 0.0
        if coast:
            emf = emf_l if c == 0 else emf_r
            i_on = (_sign(duty) * supply - emf) / ra
            # off-time: no current, unless the back-EMF exceeds the supply and drives
            # current through the freewheel diodes back into the battery
            i_off = _sign(emf) * max(abs(emf) - supply, 0.0) / ra
            a = emf + ra * (abs(duty) * i_on + (1.0 - abs(duty)) * i_off)
        else:
            a = duty * supply
        ast[c] = a
        u[c] = a

@njit(cache=True, fastmath=_FASTMATH, forceinline=True)
def _sign(x: float) -> float:
    """numpy.sign for a float: -1, 0 or 1."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)

@inlined()
def _record_slot(k: int, every: int, n_ticks: int, n_slots: int) -> int:
    """Recording slot of tick k: every ``every``-th tick and the last one; else -1."""
    if k % every == 0:
        return k // every
    if k == n_ticks:
        return n_slots - 1
    return -1

@_lane_law
def _set_request(code: int, req: np.ndarray, af: np.ndarray, out: np.ndarray) -> None:
    """What the actuator latches at a tick: the request, or the PWM duty."""
    if code != _PWM:
        out[0] = req[0]
        out[1] = req[1]
        return
    v_nom, levels = af[3], af[4]
    for c in range(2):
        duty = _clip(req[c] / v_nom, -1.0, 1.0)
        if levels > 0.0:
            sgn = 1.0 if duty > 0 else (-1.0 if duty < 0 else 0.0)
            duty = sgn * np.floor(abs(duty) * levels + 0.5) / levels
        out[c] = duty


# --------------------------------------------------------------------------- the plant's lanes
# The tick kernel (twipkit.sim.engine.kernel) runs robots in structure-of-arrays blocks of _W
# lanes: block b is the row S[b], its quantity q (a state, a flag, a constant) for lane l at
# S[b, q * _W + l]. Every offset is a compile-time constant from one base pointer, so LLVM's
# loop vectoriser proves the lanes independent without run-time alias checks, and the inner
# loops over lanes (the RK4 stages below) run in SIMD registers.
_W = 32
# rows 0-7: x, v, psi, psi_dot, phi, phi_dot, X, Y (the state of L.N_Y entries)
_RALIVE = 8         # 1.0 while the robot runs, 0.0 once fallen or diverged (a mask)
_RSTATUS = 9        # status code as a float
_REND = 10          # end time
_RUCMD = 11         # 2 rows: the plant's input over the substep (wheel torques or voltages)
_RF = 13            # 3 rows: the force disturbances over the substep (fb, fl, fr)
_RV = 16            # the motor law's constants (generated TORQUE_CONSTANTS of the voltage
#                     model; zeros for a torque-input robot)
_RVOLT = _RV + len(_voltage_gen.TORQUE_CONSTANTS)   # 1.0: motor voltages in, 0.0: torques
_RC = _RVOLT + 1    # the generated constants (CONSTANTS_SLOPED order)
_RK = _RC + len(_torque_gen.CONSTANTS_SLOPED)  # 32 rows: the four RK4 stages' derivatives
_N_ROWS = _RK + 4 * _N_Y

_inline = inlined(python={"fastmath": _FASTMATH, "error_model": "numpy"})
_acc_sloped = _inline(_torque_gen.accelerations_sloped_at)
_motor_torque = _inline(_voltage_gen.wheel_torque_at)     # the motor law (generated)

_sincos = sincos       # (sin x, cos x) without a libm call (elementary.sincos)

@_inline
def _f_lane(S: np.ndarray, b: int, lane: int, W: int, v: float, psi: float, w: float,
            phi: float, pd: float, ul: float, ur: float, fb: float, fl: float,
            fr: float) -> tuple[float, float, float, float, float]:
    """(v', psi_dot', phi_dot', X', Y') of one lane, its constants at S[b, q * W + lane]
    (rows _RV, _RC); the scalar kernel calls it with W = 1 on one robot's row."""
    s_phi, c_phi = _sincos(phi)
    s_psi, c_psi = _sincos(psi)
    # motor voltages -> wheel torques by the generated motor law; torque inputs as given
    # (a select, no branch: the lanes stay vectorised)
    ml, mr = _motor_torque(v, w, pd, ul, ur, S, b, _RV * W + lane, W)
    volt = S[b, _RVOLT * W + lane] != 0.0
    tl = ml if volt else ul
    tr = mr if volt else ur
    a0, a1, a2 = _acc_sloped(s_psi, c_psi, s_phi, c_phi, v, w, pd, tl, tr, fb, fl, fr, S,
                             b, _RC * W + lane, W)
    return a0, a1, a2, v * c_psi, v * s_psi

@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _stage_lanes(S: np.ndarray, b: int, nl: int, c: float, kin: np.ndarray,
                 kout: np.ndarray) -> None:
    """One RK4 stage over lanes 0 .. nl-1 of block b: the derivative at ``y + c k`` (``y``
    the state rows, ``k`` the 8 rows of ``kin``; ``c = 0``: at ``y`` itself) into the 8
    rows of ``kout`` (``kin`` and ``kout``: other rows of the block, each its own view, so
    that every offset within one is a constant and the loop vectorises), under the input
    and force rows. The right-hand side is inlined once: it compiles once for the four
    stages."""
    W = _W
    first = c == 0.0
    for lane in range(nl):
        y1 = S[b, 1 * W + lane]
        y2 = S[b, 2 * W + lane]
        y3 = S[b, 3 * W + lane]
        y4 = S[b, 4 * W + lane]
        y5 = S[b, 5 * W + lane]
        # y + c k (the stage's point); the first stage takes y as it is (the loads are
        # unconditional and the choice a select: a branch around a load stops the loop
        # from vectorising)
        q1 = kin[1 * W + lane]
        q2 = kin[2 * W + lane]
        q3 = kin[3 * W + lane]
        q4 = kin[4 * W + lane]
        q5 = kin[5 * W + lane]
        v = y1 if first else y1 + c * q1
        psi = y2 if first else y2 + c * q2
        w = y3 if first else y3 + c * q3
        phi = y4 if first else y4 + c * q4
        pd = y5 if first else y5 + c * q5
        a0, a1, a2, dx, dy = _f_lane(S, b, lane, W, v, psi, w, phi, pd,
                                     S[b, _RUCMD * W + lane], S[b, (_RUCMD + 1) * W + lane],
                                     S[b, _RF * W + lane], S[b, (_RF + 1) * W + lane],
                                     S[b, (_RF + 2) * W + lane])
        kout[0 * W + lane] = v
        kout[1 * W + lane] = a0
        kout[2 * W + lane] = w
        kout[3 * W + lane] = a1
        kout[4 * W + lane] = pd
        kout[5 * W + lane] = a2
        kout[6 * W + lane] = dx
        kout[7 * W + lane] = dy

@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _rk4_lanes(S: np.ndarray, b: int, nl: int, h: float, limit: float,
               t_end: float) -> None:
    """One classical RK4 substep (the same operations as engine.rk4_step) of lanes 0 ..
    nl-1 of block b, stage by stage (:func:`_stage_lanes`, the stages in rows _RK), then
    the fall / divergence masks (no branches: the loop vectorises)."""
    W = _W
    hh = 0.5 * h
    n8 = _N_Y * W
    k1 = S[b, _RK * W:_RK * W + n8]
    k2 = S[b, _RK * W + n8:_RK * W + 2 * n8]
    k3 = S[b, _RK * W + 2 * n8:_RK * W + 3 * n8]
    k4 = S[b, _RK * W + 3 * n8:_RK * W + 4 * n8]
    _stage_lanes(S, b, nl, 0.0, k4, k1)      # (k4: not read at c = 0)
    _stage_lanes(S, b, nl, hh, k1, k2)
    _stage_lanes(S, b, nl, hh, k2, k3)
    _stage_lanes(S, b, nl, h, k3, k4)
    h6 = h / 6.0
    inf = math.inf
    for lane in range(nl):
        alive = S[b, _RALIVE * W + lane] != 0.0
        n0 = S[b, 0 * W + lane] + h6 * (k1[0 * W + lane] + 2.0 * (
            k2[0 * W + lane] + k3[0 * W + lane]) + k4[0 * W + lane])
        n1 = S[b, 1 * W + lane] + h6 * (k1[1 * W + lane] + 2.0 * (
            k2[1 * W + lane] + k3[1 * W + lane]) + k4[1 * W + lane])
        n2 = S[b, 2 * W + lane] + h6 * (k1[2 * W + lane] + 2.0 * (
            k2[2 * W + lane] + k3[2 * W + lane]) + k4[2 * W + lane])
        n3 = S[b, 3 * W + lane] + h6 * (k1[3 * W + lane] + 2.0 * (
            k2[3 * W + lane] + k3[3 * W + lane]) + k4[3 * W + lane])
        n4 = S[b, 4 * W + lane] + h6 * (k1[4 * W + lane] + 2.0 * (
            k2[4 * W + lane] + k3[4 * W + lane]) + k4[4 * W + lane])
        n5 = S[b, 5 * W + lane] + h6 * (k1[5 * W + lane] + 2.0 * (
            k2[5 * W + lane] + k3[5 * W + lane]) + k4[5 * W + lane])
        n6 = S[b, 6 * W + lane] + h6 * (k1[6 * W + lane] + 2.0 * (
            k2[6 * W + lane] + k3[6 * W + lane]) + k4[6 * W + lane])
        n7 = S[b, 7 * W + lane] + h6 * (k1[7 * W + lane] + 2.0 * (
            k2[7 * W + lane] + k3[7 * W + lane]) + k4[7 * W + lane])
        finite = (abs(n0) < inf) & (abs(n1) < inf) & (abs(n2) < inf) & (abs(n3) < inf) & \
            (abs(n4) < inf) & (abs(n5) < inf) & (abs(n6) < inf) & (abs(n7) < inf)
        ok = alive & finite
        fell = ok & (abs(n4) > limit)
        bad = alive & ~finite
        S[b, 0 * W + lane] = n0 if ok else S[b, 0 * W + lane]
        S[b, 1 * W + lane] = n1 if ok else S[b, 1 * W + lane]
        S[b, 2 * W + lane] = n2 if ok else S[b, 2 * W + lane]
        S[b, 3 * W + lane] = n3 if ok else S[b, 3 * W + lane]
        S[b, 4 * W + lane] = n4 if ok else S[b, 4 * W + lane]
        S[b, 5 * W + lane] = n5 if ok else S[b, 5 * W + lane]
        S[b, 6 * W + lane] = n6 if ok else S[b, 6 * W + lane]
        S[b, 7 * W + lane] = n7 if ok else S[b, 7 * W + lane]
        S[b, _RALIVE * W + lane] = 1.0 if ok & ~fell else 0.0
        st = S[b, _RSTATUS * W + lane]
        S[b, _RSTATUS * W + lane] = 2.0 if bad else (1.0 if fell else st)
        te = S[b, _REND * W + lane]
        S[b, _REND * W + lane] = t_end if bad | fell else te

# --------------------------------------------------------------------------- set-up
def _controller_arrays(code: int, controller: Any) -> dict[str, Any]:
    """The kernel's controller arrays (dummies where unused) and its state columns."""
    z2 = np.zeros((2, 6))
    out: dict[str, Any] = {
        "K": z2, "Nr": z2, "x_op": np.zeros(6), "u_op": np.zeros(2),
        "Ki": np.zeros((2, 0)), "int_idx": np.zeros(0, dtype=np.int64),
        "Ks": np.zeros((1, 2, 6)), "Ns": np.zeros((1, 2, 6)), "prem": np.zeros((1, 2)),
        "grid_phi": np.zeros(1), "grid_rate": np.zeros(1),
        "grid_index": np.zeros((1, 1), dtype=np.int64), "cf": np.zeros(17),
        "ci": np.zeros(_N_PID_INTS, dtype=np.int64), "n_state": 0}
    if code == _SF:
        d = controller.design
        out.update(K=np.ascontiguousarray(d.K, dtype=float),
                   Nr=np.ascontiguousarray(d.N, dtype=float),
                   x_op=np.asarray(controller._x_op, dtype=float).copy(),
                   u_op=np.asarray(controller._u_op, dtype=float).copy(),
                   Ki=np.ascontiguousarray(d.K_integral, dtype=float).reshape(2, -1),
                   int_idx=np.asarray(controller._int_index, dtype=np.int64).reshape(-1),
                   n_state=len(controller._int_index))
    elif code in (_SCHED_NEAREST, _SCHED_LINEAR):
        s = controller.schedule
        out.update(Ks=np.ascontiguousarray(s.K, dtype=float),
                   Ns=np.ascontiguousarray(s.N, dtype=float),
                   prem=np.ascontiguousarray(s.premises, dtype=float))
        cf = np.zeros(17)
        cf[:2] = s.scales
        out["cf"] = cf
        if code == _SCHED_LINEAR:
            phis, rates, index = s.grid()
            out.update(grid_phi=np.ascontiguousarray(phis, dtype=float),
                       grid_rate=np.ascontiguousarray(rates, dtype=float),
                       grid_index=np.ascontiguousarray(index, dtype=np.int64))
    elif code == _PID:
        out["cf"], out["ci"] = _pid_config(controller)
        out["n_state"] = _N_PID_STATE
    return out


def _pid_config(ctrl: Any) -> tuple[np.ndarray, np.ndarray]:
    from twipkit.control.pid import TwoLevelSchedule

    units = ctrl.units
    inf = math.inf
    lim = inf if units.output_limit is None else float(units.output_limit)
    bal = ctrl.balance
    near = bal.near if isinstance(bal, TwoLevelSchedule) else bal
    far = bal.far if isinstance(bal, TwoLevelSchedule) else bal
    sl, yl = ctrl.speed_loop, ctrl.yaw_loop
    cf = np.array([
        units.angle_per_rad, units.command_per_output, lim,
        near.kp, near.ki, near.kd, far.kp, far.ki, far.kd,
        bal.enter_far if isinstance(bal, TwoLevelSchedule) else inf,
        bal.exit_far if isinstance(bal, TwoLevelSchedule) else inf,
        0.0 if sl is None else sl.kp, 0.0 if sl is None else sl.ki,
        inf if sl is None else sl.error_limit,
        inf if sl is None or sl.tilt_limit is None else sl.tilt_limit,
        0.0 if yl is None else yl.kp, 0.0 if yl is None else yl.kd], dtype=float)
    ci = np.array([sl is not None, yl is not None, isinstance(bal, TwoLevelSchedule),
                   isinstance(bal, TwoLevelSchedule) and bal.signal == "reference",
                   ctrl.derivative == "rate", ctrl.indexing == "immediate",
                   ctrl.anti_windup == "conditional"], dtype=np.int64)
    return cf, ci


def _actuator_arrays(code: int, act: Any, h: float, batch: int) -> tuple[np.ndarray,
                                                                        np.ndarray]:
    af = np.zeros(6)
    ast = np.zeros((batch, 3))
    if code == _TORQUE:
        af[0] = math.inf if act.torque_limit is None else act.torque_limit
        T = act.time_constant
        af[1] = T
        if T > 0.0:
            decay = math.exp(-h / T)
            af[2], af[3], af[4] = decay, T / h, 1.0 - decay
    elif code == _PWM:
        af[0], af[1], af[2] = act.battery_voltage, act.internal_resistance, act.deadzone
        af[3] = act.nominal_voltage
        af[4] = 0.0 if act.levels is None else float(act.levels)
        af[5] = 1.0 if act.decay == "coast" else 0.0
        ast[:, 2] = act.battery_voltage
    return af, ast


def _plant_constants(model: Plant, P: np.ndarray) -> np.ndarray:
    """Per-robot plant constants (rows of P), shape (len(P), _RC + n): the generated motor
    law's TORQUE_CONSTANTS at _RV (motor-voltage robots), the voltage flag at _RVOLT and the
    generated CONSTANTS_SLOPED at _RC (the block layout with one lane;
    accelerations_sloped at slope 0 is the level-ground model)."""
    consts = _torque_gen.constants_sloped(*P.T)
    out = np.zeros((P.shape[0], _RC + len(consts)))
    if model.input_unit == "V":
        for j, c in enumerate(_voltage_gen.torque_constants(*P.T)):
            out[:, _RV + j] = c
        out[:, _RVOLT] = 1.0
    for j, c in enumerate(consts):
        out[:, _RC + j] = c
    return out


# the laws above are compiled for compiled callers only (twipkit.sim.engine.jit)
compiled_callers(globals())
