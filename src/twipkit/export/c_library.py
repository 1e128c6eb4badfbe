"""C99 source of a scenario's controller and estimator, generated from the design objects.

Nothing here designs anything: every constant is read from the arrays the engine's laws use
(a :class:`~twipkit.control.state_feedback.StateFeedbackController`'s ``design.K``, a
:class:`~twipkit.estimation.kalman.LinearKalmanObserver`'s ``Ad``, ``gain`` ...), and each
law is written out in C in the same order of operations as its Python ``step``/``update``,
so a double build agrees with the engine to rounding (tests/test_export_firmware.py).

The generated library (``twip_controller.h`` / ``twip_controller.c``)::

    twip_state s;                       /* all memory: no malloc, no globals */
    twip_init(&s);
    twip_step(&s, readings, reference, command);    /* once every TWIP_DT seconds */

``readings`` holds the estimator's measurements (the header lists their order and units;
with no estimator, the six states themselves), ``reference`` the six reference states,
``command`` receives (left, right) in the robot's input unit. ``twip_step`` is
``twip_update_estimate`` followed by ``twip_control``; the two halves are public too (the
software-in-the-loop tests call them separately to compare the estimate). Tunable gains live
in ``s.p[]`` (``twip_set_param`` refuses values outside the bounds written beside them).

Only ``sin``/``cos``/``atan2``/``sqrt`` (``f`` variants for float) may come from libm; the
laws here need ``atan2`` alone (the accelerometer's tilt) and ``fabs`` is written out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.estimation.base import MEASUREMENT_UNITS
from twipkit.names import INPUT_NAMES, STATE_INDEX, STATE_NAMES, STATE_UNITS

__all__ = ["CLibrary", "generate_library", "reading_names"]

_DRIVE = [STATE_INDEX[s] for s in ("x", "v", "phi", "phi_dot")]
_YAW = [STATE_INDEX[s] for s in ("psi", "psi_dot")]
_MEAS_ORDER = tuple(MEASUREMENT_UNITS)


@dataclass(frozen=True)
class Param:
    """A tunable constant kept in ``twip_state.p`` (RAM), with the bounds it may be set to."""

    name: str
    value: float
    low: float
    high: float
    unit: str
    source: str


@dataclass
class _Builder:
    """Collects the pieces of the C file while the laws are written out."""

    precision: str
    consts: list[str] = field(default_factory=list)
    state: list[str] = field(default_factory=list)
    init: list[str] = field(default_factory=list)
    funcs: list[str] = field(default_factory=list)
    params: list[Param] = field(default_factory=list)
    sync: dict[str, Any] | None = None

    # ---------------------------------------------------------------- literals
    def lit(self, value: float) -> str:
        """A C literal of ``twip_real`` for a finite number (round-trip digits)."""
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(f"a firmware constant must be finite; got {v!r}")
        if self.precision == "double":
            text = repr(v)
            if "e" not in text and "." not in text:
                text += ".0"
            return text
        text = str(np.float32(v))          # shortest digits that round-trip in float32
        if "e" not in text and "." not in text:
            text += ".0"
        return text + "f"

    def scalar(self, name: str, value: float, unit: str, source: str) -> str:
        """A ``#define`` constant with its unit and source; returns the name."""
        self.consts.append(f"/* {source} [{unit}] */\n#define {name} ({self.lit(value)})")
        return name

    def array(self, name: str, values: Any, unit: str, source: str) -> str:
        """A read-only array (flash on AVR) with its shape, unit and source; returns the name.

        Matrices are stored row-major; element (i, j) of an (n, m) array is ``name[i*m + j]``.
        """
        arr = np.asarray(values, dtype=float)
        flat = arr.ravel()
        shape = "x".join(str(d) for d in arr.shape)
        body = ",\n    ".join(", ".join(self.lit(v) for v in flat[i:i + 4])
                              for i in range(0, flat.size, 4))
        self.consts.append(f"/* {source}; shape {shape}, row-major [{unit}] */\n"
                           f"static const twip_real {name}[{flat.size}] TWIP_ROM = {{\n"
                           f"    {body}\n}};")
        return name

    def param(self, name: str, value: float, unit: str, source: str, *,
              low: float | None = None, high: float | None = None) -> str:
        """A tunable constant; default bounds: same sign, at most twice the design value."""
        v = float(value)
        lo = min(0.0, 2.0 * v) if low is None else float(low)
        hi = max(0.0, 2.0 * v) if high is None else float(high)
        self.params.append(Param(name, v, lo, hi, unit, source))
        return f"s->p[TWIP_P_{name.upper()}]"


def _rd(array: str, index: str) -> str:
    return f"TWIP_RD({array}[{index}])"


def reading_names(estimator: Any) -> tuple[str, ...]:
    """The inputs of the generated ``twip_step``: the estimator's measurements (fixed order)
    or, with no estimator (ideal sensing), the six states."""
    if estimator is None:
        return tuple(STATE_NAMES)
    need = set(estimator.required_measurements)
    return tuple(name for name in _MEAS_ORDER if name in need)


# ============================================================================ estimators
def _estimator(b: _Builder, estimator: Any, readings: Sequence[str], dt: float) -> str:
    """C body of ``twip_update_estimate`` (writes s->xhat) for the scenario's estimator."""
    from twipkit.estimation.complementary import TiltOdometryEstimator
    from twipkit.estimation.kalman import KalmanTiltEstimator, LinearKalmanObserver

    R = {name: f"r[TWIP_R_{name.upper()}]" for name in readings}
    if estimator is None:
        return "\n".join(f"    s->xhat[{i}] = {R[n]};" for i, n in enumerate(STATE_NAMES))
    if isinstance(estimator, LinearKalmanObserver):
        return _observer(b, estimator, R)
    if not isinstance(estimator, TiltOdometryEstimator) or type(estimator).__name__ not in (
            "ComplementaryEstimator", "DirectEstimator", "KalmanTiltEstimator"):
        raise ConfigError(f"estimator kind {getattr(estimator, 'kind', type(estimator).__name__)!r}"
                          f" has no C form; exportable: complementary, kalman, direct, observer")
    lines = []
    if estimator.tilt_source == "accelerometer":
        lines.append(f"    const twip_real angle = TWIP_ATAN2(-{R['accel_forward']}, "
                     f"{R['accel_up']});   /* atan2(-accel_forward, accel_up), rad */")
    else:
        lines.append(f"    const twip_real angle = {R['tilt']};   /* inclinometer, rad */")
    lines.append(f"    const twip_real gyro = {R['gyro_pitch']};")
    kind = type(estimator).__name__
    if kind == "ComplementaryEstimator":
        a = b.param("comp_a", estimator.filter.a, "1",
                    f"complementary filter coefficient a = tau/(tau+dt), tau = "
                    f"{estimator.filter.tau:.6g} s (the Arduino adaptive-PD robot, eq. 2)",
                    low=0.0, high=0.999)
        b.state.append("twip_real comp_est;   /* complementary tilt estimate, rad */")
        b.state.append("unsigned char comp_primed;")
        b.init.append("s->comp_est = 0; s->comp_primed = 0;")
        lines += [
            "    if (s->comp_primed) {",
            f"        s->comp_est = {a} * (s->comp_est + gyro * TWIP_DT) + "
            f"((twip_real)1.0 - {a}) * angle;",
            "    } else {",
            "        s->comp_est = angle;   /* seeded with the accelerometer's angle */",
            "    }",
            "    s->comp_primed = 1;",
            "    const twip_real phi = s->comp_est;",
            "    const twip_real phi_dot = gyro;",
        ]
    elif kind == "DirectEstimator":
        lines += ["    const twip_real phi = angle;", "    const twip_real phi_dot = gyro;"]
    else:
        assert isinstance(estimator, KalmanTiltEstimator)
        f = estimator.filter
        b.scalar("TWIP_KF_Q00", f.Q[0, 0], "rad^2", "tilt Kalman process noise dt^2 "
                 "gyro_variance")
        b.scalar("TWIP_KF_Q11", f.Q[1, 1], "(rad/s)^2", "tilt Kalman bias walk dt bias_walk")
        b.scalar("TWIP_KF_RV", f.angle_variance, "rad^2", "tilt Kalman angle_variance")
        b.scalar("TWIP_KF_F01", f.F[0, 1], "s", "tilt Kalman transition F[0,1] = -dt")
        one, zero = b.lit(1.0), b.lit(0.0)
        b.state.append("twip_real kf_angle, kf_bias;   /* rad, rad/s */")
        b.state.append("twip_real kf_P[4];   /* covariance, row-major */")
        b.state.append("unsigned char kf_primed;")
        b.init.append("s->kf_angle = 0; s->kf_bias = 0; s->kf_primed = 0;")
        b.init.append(f"s->kf_P[0] = {b.lit(f.P0[0, 0])}; s->kf_P[1] = {b.lit(f.P0[0, 1])}; "
                      f"s->kf_P[2] = {b.lit(f.P0[1, 0])}; s->kf_P[3] = {b.lit(f.P0[1, 1])};"
                      "   /* prior (10 deg)^2, (5 deg/s)^2 */")
        lines += [
            "    if (!s->kf_primed) {",
            "        s->kf_angle = angle; s->kf_bias = 0; s->kf_primed = 1;",
            "    } else {",
            "        const twip_real ph = s->kf_angle + TWIP_DT * (gyro - s->kf_bias);",
            "        const twip_real *P = s->kf_P;",
            "        /* F P, then (F P) F^T + Q, F = [[1, -dt], [0, 1]] */",
            f"        const twip_real a00 = {one} * P[0] + TWIP_KF_F01 * P[2];",
            f"        const twip_real a01 = {one} * P[1] + TWIP_KF_F01 * P[3];",
            f"        const twip_real a10 = {zero} * P[0] + {one} * P[2];",
            f"        const twip_real a11 = {zero} * P[1] + {one} * P[3];",
            f"        const twip_real p00 = (a00 * {one} + a01 * TWIP_KF_F01) + TWIP_KF_Q00;",
            f"        const twip_real p01 = (a00 * {zero} + a01 * {one}) + {zero};",
            f"        const twip_real p10 = (a10 * {one} + a11 * TWIP_KF_F01) + {zero};",
            f"        const twip_real p11 = (a10 * {zero} + a11 * {one}) + TWIP_KF_Q11;",
            "        const twip_real sv = p00 + TWIP_KF_RV;",
            "        const twip_real g0 = p00 / sv, g1 = p10 / sv;",
            "        const twip_real innovation = angle - ph;",
            "        s->kf_angle = ph + g0 * innovation;",
            "        s->kf_bias = s->kf_bias + g1 * innovation;",
            "        s->kf_P[0] = p00 - g0 * p00; s->kf_P[1] = p01 - g0 * p01;",
            "        s->kf_P[2] = p10 - g1 * p00; s->kf_P[3] = p11 - g1 * p01;",
            "    }",
            "    const twip_real phi = s->kf_angle;",
            "    const twip_real phi_dot = gyro - s->kf_bias;",
        ]
    lines.append(f"    s->xhat[{STATE_INDEX['phi']}] = phi;")
    lines.append(f"    s->xhat[{STATE_INDEX['phi_dot']}] = phi_dot;")
    odo = estimator.odometry
    gyro_yaw = R.get("gyro_yaw") if estimator.yaw_rate == "gyro" else None
    if odo is not None:
        half_r = b.scalar("TWIP_ODO_HALF_R", 0.5 * odo.radius, "m", "odometry R/2, R = wheel "
                          "radius of the robot")
        rr = b.scalar("TWIP_ODO_R", odo.radius, "m", "odometry wheel radius R")
        kpsi = b.scalar("TWIP_ODO_K_PSI", odo.radius / (2.0 * odo.half_track), "1",
                        f"odometry R/(2L), half track L = {odo.half_track:g} m")
        beta = b.scalar("TWIP_ODO_BETA", odo.beta, "1", f"odometry rate low-pass dt/(tau+dt), "
                        f"tau = {odo.rate_tau:g} s")
        b.state.append("twip_real odo_prev_mean, odo_prev_psi, odo_v, odo_psi_dot;"
                       "   /* m, rad, m/s, rad/s */")
        b.state.append("unsigned char odo_primed;")
        b.init.append("s->odo_prev_mean = 0; s->odo_prev_psi = 0; s->odo_v = 0; "
                      "s->odo_psi_dot = 0; s->odo_primed = 0;")
        wl, wr = R["wheel_left"], R["wheel_right"]
        lines += [
            f"    const twip_real mean = {half_r} * ({wl} + {wr});   /* R/2 (th_L + th_R), m */",
            f"    const twip_real psi = {kpsi} * ({wr} - {wl});",
            f"    const twip_real raw_v = (s->odo_primed ? (mean - s->odo_prev_mean) / TWIP_DT "
            f": (twip_real)0.0) + {rr} * phi_dot;",
            "    const twip_real raw_psi_dot = s->odo_primed ? (psi - s->odo_prev_psi) / TWIP_DT"
            " : (twip_real)0.0;",
            f"    s->odo_v = s->odo_primed ? s->odo_v + {beta} * (raw_v - s->odo_v) : raw_v;",
            f"    s->odo_psi_dot = s->odo_primed ? s->odo_psi_dot + {beta} * (raw_psi_dot - "
            "s->odo_psi_dot) : raw_psi_dot;",
            "    s->odo_prev_mean = mean; s->odo_prev_psi = psi; s->odo_primed = 1;",
            f"    s->xhat[0] = mean + {rr} * phi;   /* x = R/2 (th_L + th_R) + R phi */",
            "    s->xhat[1] = s->odo_v;",
            "    s->xhat[2] = psi;",
            f"    s->xhat[3] = {gyro_yaw if gyro_yaw else 's->odo_psi_dot'};",
        ]
    else:
        lines += ["    s->xhat[0] = 0; s->xhat[1] = 0; s->xhat[2] = 0;",
                  f"    s->xhat[3] = {gyro_yaw if gyro_yaw else '0'};"]
    return "\n".join(lines)


def _observer(b: _Builder, est: Any, R: dict[str, str]) -> str:
    """The steady-state Kalman observer (LQG): predict with the held command, correct."""
    p = len(est.outputs)
    Ad = b.array("TWIP_OBS_AD", est.Ad, "state units", "observer Ad = e^(A dt) (ZOH of the "
                 "upright linear model)")
    Bd = b.array("TWIP_OBS_BD", est.Bd, "state unit per input unit", "observer Bd (ZOH)")
    C = b.array("TWIP_OBS_C", est.C, "1, m/rad", f"observer output matrix, outputs "
                f"{', '.join(est.outputs)}")
    G = b.array("TWIP_OBS_K", est.gain, "state unit per output unit", "stationary Kalman gain "
                "K = P C^T (C P C^T + R)^-1")
    cx = b.array("TWIP_OBS_CXOP", est.C @ est._x_op, "output units", "C x_op")
    xop = b.array("TWIP_OBS_XOP", est._x_op, "state units", "operating point x_op")
    uop = b.array("TWIP_OBS_UOP", est._u_op, "input unit", "operating input u_op")
    x0 = b.array("TWIP_OBS_DX0", est._initial, "state units", "initial deviation estimate")
    b.state.append("twip_real obs_dx[6];   /* deviation estimate x - x_op */")
    b.state.append("unsigned char obs_primed;")
    b.init.append(f"{{ int i; for (i = 0; i < 6; ++i) s->obs_dx[i] = {_rd(x0, 'i')}; }}"
                  " s->obs_primed = 0;")
    ys = []
    for name in est.outputs:
        if name == "x":
            ys.append(f"{b.lit(0.5 * est.wheel_radius)} * ({R['wheel_left']} + "
                      f"{R['wheel_right']})")
        elif name == "psi":
            ys.append(f"{b.lit(est.wheel_radius / (2.0 * est.half_track))} * "
                      f"({R['wheel_right']} - {R['wheel_left']})")
        elif name == "phi_dot":
            ys.append(R["gyro_pitch"])
        elif name == "psi_dot":
            ys.append(R["gyro_yaw"])
        elif est._source["phi"] == "tilt":
            ys.append(R["tilt"])
        else:
            ys.append(f"TWIP_ATAN2(-{R['accel_forward']}, {R['accel_up']})")
    lines = [f"    twip_real y[{p}], prior[6], inn[{p}];",
             "    int i, j;"]
    lines += [f"    y[{k}] = {expr};" for k, expr in enumerate(ys)]
    lines += [
        "    if (s->obs_primed) {",
        "        for (i = 0; i < 6; ++i) {",
        "            twip_real acc = 0, acc2 = 0;",
        f"            for (j = 0; j < 6; ++j) acc += s->obs_dx[j] * {_rd(Ad, 'i*6 + j')};",
        f"            for (j = 0; j < 2; ++j) acc2 += (s->u_prev[j] - {_rd(uop, 'j')}) * "
        f"{_rd(Bd, 'i*2 + j')};",
        "            prior[i] = acc + acc2;",
        "        }",
        "    } else {",
        "        for (i = 0; i < 6; ++i) prior[i] = s->obs_dx[i];",
        "        s->obs_primed = 1;",
        "    }",
        f"    for (i = 0; i < {p}; ++i) {{",
        "        twip_real acc = 0;",
        f"        for (j = 0; j < 6; ++j) acc += prior[j] * {_rd(C, 'i*6 + j')};",
        f"        inn[i] = (y[i] - {_rd(cx, 'i')}) - acc;",
        "    }",
        "    for (i = 0; i < 6; ++i) {",
        "        twip_real acc = 0;",
        f"        for (j = 0; j < {p}; ++j) acc += inn[j] * {_rd(G, f'i*{p} + j')};",
        "        s->obs_dx[i] = prior[i] + acc;",
        f"        s->xhat[i] = s->obs_dx[i] + {_rd(xop, 'i')};",
        "    }",
    ]
    return "\n".join(lines)


# ============================================================================ controllers
def _controller(b: _Builder, controller: Any) -> str:
    from twipkit.control.pid import PIDBalanceController
    from twipkit.control.scheduled import ScheduledController
    from twipkit.control.state_feedback import StateFeedbackController
    from twipkit.control.youla import QParamController

    exact = type(controller)
    if exact is StateFeedbackController:
        return _state_feedback(b, controller)
    if exact is ScheduledController:
        return _scheduled(b, controller)
    if exact is PIDBalanceController:
        return _pid(b, controller)
    if exact is QParamController:
        return _qparam(b, controller)
    raise ConfigError(f"controller {type(controller).__name__} (kind "
                      f"{getattr(controller, 'kind', '?')!r}) has no C form; exportable: "
                      "pole-placement, lqr, state-feedback, conventional, scheduled, qparam, pid")


def _state_feedback(b: _Builder, c: Any) -> str:
    d = c.design
    src = f"{d.method} design on the {d.model.method} model of {d.model.robot!r}"
    xop = np.asarray(c._x_op, dtype=float)
    uop = np.asarray(c._u_op, dtype=float)
    K = [[b.param(f"K_{INPUT_NAMES[i]}_{STATE_NAMES[j]}", d.K[i, j],
                  f"{'input unit'} per {STATE_UNITS[STATE_NAMES[j]]}", f"K[{i},{j}]: {src}")
          for j in range(6)] for i in range(2)]
    N = [[b.param(f"N_{INPUT_NAMES[i]}_{STATE_NAMES[j]}", d.N[i, j],
                  f"input unit per {STATE_UNITS[STATE_NAMES[j]]}",
                  f"N[{i},{j}]: reference gain ({d.reference_scaling})") for j in range(6)]
         for i in range(2)]
    ints = [STATE_INDEX[s] for s in d.integral_states]
    Ki = [[b.param(f"Ki_{INPUT_NAMES[i]}_{d.integral_states[j]}", d.K_integral[i, j],
                   f"input unit per ({STATE_UNITS[d.integral_states[j]]} s)",
                   f"K_integral[{i},{j}]: integral action on {d.integral_states[j]}")
           for j in range(len(ints))] for i in range(2)]
    lines = ["    const twip_real *x = s->xhat;"]
    for k in range(6):
        b.scalar(f"TWIP_SF_XOP{k}", xop[k], STATE_UNITS[STATE_NAMES[k]],
                 f"operating point {STATE_NAMES[k]} ({d.form} form)")
    for i in range(2):
        b.scalar(f"TWIP_SF_UOP{i}", uop[i], "input unit", f"operating input {INPUT_NAMES[i]}")
        kx = " + ".join(f"(x[{j}] - TWIP_SF_XOP{j}) * {K[i][j]}" for j in range(6))
        nr = " + ".join(f"(ref[{j}] - TWIP_SF_XOP{j}) * {N[i][j]}" for j in range(6))
        lines.append(f"    u[{i}] = (TWIP_SF_UOP{i} - ({kx})) + ({nr});")
    if ints:
        b.state.append(f"twip_real z[{len(ints)}];   /* integral states "
                       f"{', '.join(d.integral_states)}, state unit s */")
        b.init.append(f"{{ int i; for (i = 0; i < {len(ints)}; ++i) s->z[i] = 0; }}")
        for i in range(2):
            kz = " + ".join(f"s->z[{j}] * {Ki[i][j]}" for j in range(len(ints)))
            lines.append(f"    u[{i}] = u[{i}] - ({kz});")
        for j, idx in enumerate(ints):
            lines.append(f"    s->z[{j}] = s->z[{j}] + TWIP_DT * (x[{idx}] - ref[{idx}]);")
    return "\n".join(lines)


def _scheduled(b: _Builder, c: Any) -> str:
    sch = c.schedule
    n = sch.premises.shape[0]
    K = b.array("TWIP_SCH_K", sch.K.reshape(n, 12), "input unit per state unit",
                f"scheduled gains K_i (2x6 each, {n} premise points): decoupled pole placement "
                "on each sector model (Muhammad et al. 2013)")
    N = b.array("TWIP_SCH_N", sch.N.reshape(n, 12), "input unit per state unit",
                "scheduled reference gains N_i (eq. 21)")
    lines = ["    const twip_real *x = s->xhat;",
             "    const twip_real phi = x[4], rate = x[5];",
             "    twip_real k[12], nn[12];",
             "    int i, j;"]
    if c.interpolation == "nearest":
        P = b.array("TWIP_SCH_PREMISES", sch.premises, "rad, rad/s", "premise points "
                    "(phi_i, phi_dot_i)")
        b.scalar("TWIP_SCH_S0", sch.scales[0], "rad", "nearest-point distance scale of phi")
        b.scalar("TWIP_SCH_S1", sch.scales[1], "rad/s", "distance scale of phi_dot")
        lines += [
            "    int best = 0;",
            "    twip_real best_d2 = 0;",
            f"    for (i = 0; i < {n}; ++i) {{",
            f"        const twip_real a = (phi - {_rd(P, 'i*2')}) / TWIP_SCH_S0;",
            f"        const twip_real c = (rate - {_rd(P, 'i*2 + 1')}) / TWIP_SCH_S1;",
            "        const twip_real d2 = a * a + c * c;",
            "        if (i == 0 || d2 < best_d2) { best = i; best_d2 = d2; }",
            "    }",
            "    for (j = 0; j < 12; ++j) {",
            f"        k[j] = {_rd(K, 'best*12 + j')};",
            f"        nn[j] = {_rd(N, 'best*12 + j')};",
            "    }",
        ]
    else:
        phis, rates, index = sch.grid()
        Gp = b.array("TWIP_SCH_PHIS", phis, "rad", "tilt grid of the schedule")
        Gr = b.array("TWIP_SCH_RATES", rates, "rad/s", "tilt-rate grid")
        b.consts.append("/* premise index of grid point (phi_i, rate_j) */\n"
                        f"static const unsigned char TWIP_SCH_INDEX[{index.size}] TWIP_ROM = "
                        f"{{{', '.join(str(int(v)) for v in index.ravel())}}};")
        if n > 255:
            raise ConfigError("a schedule of more than 255 points has no C form here")
        nr = rates.size

        def bracket(grid: str, size: int, v: str, name: str) -> list[str]:
            if size == 1:
                return [f"    const int {name}0 = 0; const twip_real w{name} = 0;"]
            return [
                f"    int {name}0 = 0;",
                f"    for (i = 0; i < {size}; ++i) if ({_rd(grid, 'i')} <= {v}) {name}0 = i;",
                f"    if ({name}0 > {size - 2}) {name}0 = {size - 2};",
                f"    twip_real w{name} = ({v} - {_rd(grid, f'{name}0')}) / "
                f"({_rd(grid, f'{name}0 + 1')} - {_rd(grid, f'{name}0')});",
                f"    if (w{name} < 0) w{name} = 0;",
                f"    if (w{name} > 1) w{name} = 1;",
            ]

        lines += bracket(Gp, phis.size, "phi", "p") + bracket(Gr, rates.size, "rate", "r")
        lines += [
            f"    const int p1 = p0 + 1 < {phis.size} ? p0 + 1 : {phis.size - 1};",
            f"    const int r1 = r0 + 1 < {rates.size} ? r0 + 1 : {rates.size - 1};",
            f"    const int i00 = TWIP_RD_U8(TWIP_SCH_INDEX[p0*{nr} + r0]), "
            f"i01 = TWIP_RD_U8(TWIP_SCH_INDEX[p0*{nr} + r1]);",
            f"    const int i10 = TWIP_RD_U8(TWIP_SCH_INDEX[p1*{nr} + r0]), "
            f"i11 = TWIP_RD_U8(TWIP_SCH_INDEX[p1*{nr} + r1]);",
            "    const twip_real c00 = (1 - wp) * (1 - wr), c01 = (1 - wp) * wr;",
            "    const twip_real c10 = wp * (1 - wr), c11 = wp * wr;",
            "    for (j = 0; j < 12; ++j) {",
            f"        k[j] = ((c00 * {_rd(K, 'i00*12 + j')} + c01 * {_rd(K, 'i01*12 + j')}) + "
            f"c10 * {_rd(K, 'i10*12 + j')}) + c11 * {_rd(K, 'i11*12 + j')};",
            f"        nn[j] = ((c00 * {_rd(N, 'i00*12 + j')} + c01 * {_rd(N, 'i01*12 + j')}) "
            f"+ c10 * {_rd(N, 'i10*12 + j')}) + c11 * {_rd(N, 'i11*12 + j')};",
            "    }",
        ]
    lines += [
        "    for (i = 0; i < 2; ++i) {",
        "        twip_real kx = 0, nr = 0;",
        "        for (j = 0; j < 6; ++j) { kx += k[i*6 + j] * x[j]; nr += nn[i*6 + j] * ref[j]; }",
        "        u[i] = -kx + nr;   /* u = -K x + N r (eq. 13, absolute form) */",
        "    }",
    ]
    return "\n".join(lines)


def _pid_function(b: _Builder, name: str, pid: Any) -> None:
    """A static C function for one :class:`~twipkit.control.pid.DiscretePID` (eq. 3-6)."""
    b.state.append(f"twip_real {name}_i, {name}_d, {name}_prev;   /* e_i, stored e_d, e(k-1) */")
    b.state.append(f"unsigned char {name}_primed;")
    b.init.append(f"s->{name}_i = 0; s->{name}_d = 0; s->{name}_prev = 0; s->{name}_primed = 0;")
    paper = pid.indexing == "paper"
    lim = pid.output_limit
    lines = [
        f"static twip_real {name}_step(twip_state *s, twip_real e, int has_rate, twip_real rate,",
        "                              twip_real kp, twip_real ki, twip_real kd)",
        "{",
        f"    const twip_real previous = s->{name}_primed ? s->{name}_prev : e;",
        "    const twip_real newest = (e - previous) / TWIP_DT;      /* eq. 5 */",
    ]
    if paper:
        lines += [f"    const twip_real integral = s->{name}_i;                  /* e_i(k) */",
                  f"    const twip_real derivative = has_rate ? rate : s->{name}_d;"]
    else:
        lines += [f"    const twip_real integral = s->{name}_i + TWIP_DT * e;    /* e_i(k+1) */",
                  "    const twip_real derivative = has_rate ? rate : newest;"]
    lines += ["    twip_real u = kp * e + ki * integral + kd * derivative;   /* eq. 6 */",
              f"    twip_real candidate = s->{name}_i + TWIP_DT * e;          /* eq. 4 */"]
    if lim is not None:
        L = b.lit(lim)
        lines.append(f"    const int saturated = (u > {L}) || (u < -{L});")
        if pid.anti_windup == "conditional":
            lines += ["    if (saturated && (ki * e * u > 0)) {   /* conditional integration */",
                      f"        candidate = s->{name}_i;"]
            if not paper:
                lines.append("        u = kp * e + ki * candidate + kd * derivative;")
            lines.append("    }")
        lines += ["    (void)saturated;",
                  f"    if (u > {L}) u = {L};", f"    if (u < -{L}) u = -{L};"]
    lines += [f"    s->{name}_i = candidate;", f"    s->{name}_d = newest;",
              f"    s->{name}_prev = e;", f"    s->{name}_primed = 1;",
              "    (void)has_rate; (void)rate;",
              "    return u;", "}"]
    b.funcs.append("\n".join(lines))


def _pid(b: _Builder, c: Any) -> str:
    from twipkit.control.pid import TwoLevelSchedule

    units = c.units
    apr = b.scalar("TWIP_PID_ANGLE_PER_RAD", units.angle_per_rad, f"{units.angle_unit}/rad",
                   f"controller angle units ({units.name})")
    cpo = b.scalar("TWIP_PID_COMMAND_PER_OUTPUT", units.command_per_output,
                   f"input unit per {units.output_unit}", "output scaling (V per PWM count "
                   "= battery / 255 for PWM units)")
    out_unit = units.output_unit
    err_unit = units.angle_unit
    _pid_function(b, "bal", c._balance_pid)
    lines = ["    const twip_real *x = s->xhat;",
             f"    twip_real phi_r = ref[{STATE_INDEX['phi']}];"]
    if c._speed_pid is not None:
        sl = c.speed_loop
        _pid_function(b, "spd", c._speed_pid)
        el = b.scalar("TWIP_SPD_ERROR_LIMIT", sl.error_limit, "m/s", "speed loop error limit "
                      "block (the Arduino adaptive-PD robot, Fig. 17)")
        skp = b.param("speed_kp", sl.kp, "rad per m/s", "speed loop kp")
        ski = b.param("speed_ki", sl.ki, "rad per m", "speed loop ki")
        lines += [
            "    twip_real speed_error = ref[1] - x[1];",
            f"    if (speed_error > {el}) speed_error = {el};",
            f"    if (speed_error < -{el}) speed_error = -{el};",
            f"    phi_r = phi_r + spd_step(s, speed_error, 0, 0, {skp}, {ski}, 0);",
        ]
    b.state.append("twip_real tilt_reference;   /* rad, this tick's phi_r */")
    b.init.append("s->tilt_reference = 0;")
    lines += ["    s->tilt_reference = phi_r;",
              f"    const twip_real error = (phi_r - x[4]) * {apr};   /* eq. 3 */"]
    if c.derivative == "rate":
        lines.append(f"    const twip_real rate = (ref[5] - x[5]) * {apr};")
        has_rate, rate = "1", "rate"
    else:
        has_rate, rate = "0", "0"
    bal = c.balance
    if isinstance(bal, TwoLevelSchedule):
        src = "two-level adaptive PD (the Arduino adaptive-PD robot)"
        g = {}
        for level in ("near", "far"):
            gains = getattr(bal, level)
            for k, unit in (("kp", f"{out_unit}/{err_unit}"), ("ki", f"{out_unit}/({err_unit} s)"),
                            ("kd", f"{out_unit}/({err_unit}/s)")):
                g[level, k] = b.param(f"{level}_{k}", getattr(gains, k), unit,
                                      f"{src}, {level} set: {gains.note or 'given'}")
        enter = b.scalar("TWIP_SW_ENTER_FAR", bal.enter_far, "rad", "switch near -> far above")
        leave = b.scalar("TWIP_SW_EXIT_FAR", bal.exit_far, "rad", "switch far -> near at or "
                         "below")
        b.state.append("unsigned char far;   /* 1 while the far gain set is active */")
        b.init.append("s->far = 0;")
        signal = "phi_r" if bal.signal == "reference" else "phi_r - x[4]"
        lines += [
            f"    twip_real sig = {signal};",
            "    if (sig < 0) sig = -sig;",
            f"    s->far = s->far ? (sig > {leave}) : (sig > {enter});",
            f"    const twip_real kp = s->far ? {g['far', 'kp']} : {g['near', 'kp']};",
            f"    const twip_real ki = s->far ? {g['far', 'ki']} : {g['near', 'ki']};",
            f"    const twip_real kd = s->far ? {g['far', 'kd']} : {g['near', 'kd']};",
        ]
    else:
        src = f"balance PID gains: {bal.note or 'given'}"
        kp = b.param("bal_kp", bal.kp, f"{out_unit}/{err_unit}", src)
        ki = b.param("bal_ki", bal.ki, f"{out_unit}/({err_unit} s)", src)
        kd = b.param("bal_kd", bal.kd, f"{out_unit}/({err_unit}/s)", src)
        lines += [f"    const twip_real kp = {kp};", f"    const twip_real ki = {ki};",
                  f"    const twip_real kd = {kd};"]
    lines += [f"    const twip_real u_balance = bal_step(s, error, {has_rate}, {rate}, kp, ki, "
              "kd);",
              "    const twip_real drive = -u_balance;   /* leaning forward -> drive forward */"]
    if c.yaw_loop is not None:
        ykp = b.param("yaw_kp", c.yaw_loop.kp, f"{out_unit}/{err_unit}", "yaw loop kp")
        ykd = b.param("yaw_kd", c.yaw_loop.kd, f"{out_unit}/({err_unit}/s)", "yaw loop kd")
        lines.append(f"    const twip_real u_yaw = {ykp} * (ref[2] - x[2]) * {apr} + "
                     f"{ykd} * (ref[3] - x[3]) * {apr};")
    else:
        lines.append("    const twip_real u_yaw = 0;")
    lines += ["    u[0] = drive - u_yaw;", "    u[1] = drive + u_yaw;"]
    if units.output_limit is not None:
        L = b.scalar("TWIP_PID_OUTPUT_LIMIT", units.output_limit, out_unit, "wheel output "
                     "saturation")
        lines += [f"    if (u[0] > {L}) u[0] = {L};", f"    if (u[0] < -{L}) u[0] = -{L};",
                  f"    if (u[1] > {L}) u[1] = {L};", f"    if (u[1] < -{L}) u[1] = -{L};"]
    lines += [f"    u[0] = u[0] * {cpo};", f"    u[1] = u[1] * {cpo};"]
    return "\n".join(lines)


def _qparam(b: _Builder, c: Any) -> str:
    d = c.design
    nk = d.Ak.shape[0]
    ne = len(c._out)
    Ak = b.array("TWIP_Q_AK", d.Ak, "1", "Q-parameterised controller realisation Ak "
                 "(observer + Q, the Q-parameterisation paper, 2016)")
    Bk = b.array("TWIP_Q_BK", d.Bk, "state per output unit", "Bk")
    Ck = b.array("TWIP_Q_CK", d.Ck, "N m per state", "Ck (common-mode torque)")
    Dk = b.array("TWIP_Q_DK", d.Dk, "N m per output unit", "Dk")
    xop = np.asarray(c._x_op, dtype=float)
    uop = np.asarray(c._u_op, dtype=float)
    for k in range(6):
        b.scalar(f"TWIP_Q_XOP{k}", xop[k], STATE_UNITS[STATE_NAMES[k]],
                 f"operating point {STATE_NAMES[k]}")
    for i in range(2):
        b.scalar(f"TWIP_Q_UOP{i}", uop[i], "input unit", f"operating input {INPUT_NAMES[i]}")
    yg = d.yaw_gain
    b.scalar("TWIP_Q_YAW0", yg[0, 0], "N m/rad", "yaw gain on psi")
    b.scalar("TWIP_Q_YAW1", yg[0, 1], "N m s/rad", "yaw gain on psi_dot")
    # first field after p[]: the software-in-the-loop tests read it (manifest "sync")
    b.state.insert(0, f"twip_real qk[{nk}];   /* controller state (xhat deviation, x_Q) */")
    b.sync = {"field": "qk", "size": nk}
    b.state.append("unsigned char q_fresh;")
    fresh = "1" if c.initial_estimate == "observation" else "0"
    b.init.append(f"{{ int i; for (i = 0; i < {nk}; ++i) s->qk[i] = 0; }} s->q_fresh = {fresh};")
    outs = ", ".join(str(i) for i in c._out)
    lines = [
        "    const twip_real *x = s->xhat;",
        f"    static const unsigned char out_index[{ne}] = {{{outs}}};",
        f"    twip_real e[{ne}], nxt[{nk}], uc = 0, uce = 0;",
        "    int i, j;",
        "    if (s->q_fresh) {   /* bumpless start: xhat at the first observation */",
    ]
    lines += [f"        s->qk[{k}] = x[{idx}] - TWIP_Q_XOP{idx};" for k, idx in enumerate(_DRIVE)]
    lines += [
        "        s->q_fresh = 0;",
        "    }",
        f"    for (i = 0; i < {ne}; ++i) e[i] = x[out_index[i]] - ref[out_index[i]];",
        f"    for (j = 0; j < {nk}; ++j) uc += s->qk[j] * {_rd(Ck, 'j')};",
        f"    for (j = 0; j < {ne}; ++j) uce += e[j] * {_rd(Dk, 'j')};",
        "    uc = uc + uce;",
        f"    for (i = 0; i < {nk}; ++i) {{",
        "        twip_real a = 0, c = 0;",
        f"        for (j = 0; j < {nk}; ++j) a += s->qk[j] * {_rd(Ak, f'i*{nk} + j')};",
        f"        for (j = 0; j < {ne}; ++j) c += e[j] * {_rd(Bk, f'i*{ne} + j')};",
        "        nxt[i] = a + c;",
        "    }",
        f"    for (i = 0; i < {nk}; ++i) s->qk[i] = nxt[i];",
        "    const twip_real ud = -((x[2] - ref[2]) * TWIP_Q_YAW0 + (x[3] - ref[3]) * "
        "TWIP_Q_YAW1);",
        f"    u[0] = TWIP_Q_UOP0 + (uc * {b.lit(1.0)} + ud * {b.lit(-1.0)});"
        "   /* (left, right) = (uc - ud, uc + ud) */",
        f"    u[1] = TWIP_Q_UOP1 + (uc * {b.lit(1.0)} + ud * {b.lit(1.0)});",
    ]
    return "\n".join(lines)


# ============================================================================ assembly
@dataclass(frozen=True)
class CLibrary:
    """A generated C library and its description.

    Attributes
    ----------
    header, source : str
        ``twip_controller.h`` and ``twip_controller.c``.
    manifest : dict
        JSON-ready: readings (names, units), params (name, value, bounds, unit), dt, precision,
        controller and estimator kinds, command unit.
    """

    header: str
    source: str
    manifest: dict[str, Any]

    def write(self, folder: Any) -> None:
        """Write ``twip_controller.h/.c/.json`` into ``folder`` (which must exist)."""
        import json
        from pathlib import Path

        folder = Path(folder)
        (folder / "twip_controller.h").write_text(self.header)
        (folder / "twip_controller.c").write_text(self.source)
        (folder / "twip_controller.json").write_text(json.dumps(self.manifest, indent=2)
                                                     + "\n")


_HEADER_TOP = """\
/* twip_controller.h -- generated by twipkit (`twip export firmware`); do not edit.
 *
 * {title}
 *
 * Controller: {controller}
 * Estimator:  {estimator}
 * Rate:       {rate:g} Hz (TWIP_DT = {dt:.9g} s); call twip_step once every TWIP_DT.
 * Precision:  {precision}
 *
 * Usage:
 *     twip_state s;                    all memory the laws need; no malloc
 *     twip_init(&s);                   at power-up (or to restart)
 *     twip_step(&s, readings, reference, command);   every TWIP_DT seconds
 *
 * readings[TWIP_N_READINGS], in this order and these units:
{readings}
 * reference[6]: the desired state, in the state order and units below (entries the
 *     controller does not use are ignored).
 * command[2] (out): left, right in {unit} ({unit_note}), before actuator limits.
 * State order (twip_state.xhat, reference): x (m, distance along the heading), v (m/s),
 *     psi (rad, yaw, + turning left), psi_dot (rad/s), phi (rad, tilt, + leaning forward),
 *     phi_dot (rad/s).
 * Tunable parameters s.p[TWIP_P_*] (twip_set_param refuses values outside [low, high]):
{params}
 */
#ifndef TWIP_CONTROLLER_H
#define TWIP_CONTROLLER_H

#ifdef __cplusplus
extern "C" {{
#endif

typedef {ctype} twip_real;

#define TWIP_DT ({dt_lit})            /* s, controller period */
#define TWIP_RATE_HZ ({rate:.17g})   /* Hz */
#define TWIP_N_READINGS {n_readings}
{reading_macros}
#define TWIP_N_PARAMS {n_params}
{param_macros}
#define TWIP_PARAM_NAMES "{param_names}"

typedef struct {{
    twip_real xhat[6];     /* state estimate, state order above */
    twip_real u_prev[2];   /* command of the previous tick (held over the last period) */
    twip_real p[TWIP_N_PARAMS > 0 ? TWIP_N_PARAMS : 1];   /* tunable parameters */
{state_fields}
}} twip_state;

void twip_init(twip_state *s);
void twip_update_estimate(twip_state *s, const twip_real readings[TWIP_N_READINGS]);
void twip_control(twip_state *s, const twip_real reference[6], twip_real command[2]);
void twip_step(twip_state *s, const twip_real readings[TWIP_N_READINGS],
               const twip_real reference[6], twip_real command[2]);
/* 1 if accepted, 0 if refused (unknown index, not finite, or outside its bounds) */
int twip_set_param(twip_state *s, unsigned int index, twip_real value);
twip_real twip_param_low(unsigned int index);
twip_real twip_param_high(unsigned int index);
unsigned int twip_state_size(void);

#ifdef __cplusplus
}}
#endif

#endif /* TWIP_CONTROLLER_H */
"""

_SOURCE_TOP = """\
/* twip_controller.c -- generated by twipkit (`twip export firmware`); do not edit.
 * {title}
 * Every constant below is read from the design the scenario builds; each says where it comes
 * from and its unit. C99, no dynamic memory; libm: {libm} only.
 */
#include "twip_controller.h"
#include <math.h>

#if defined(__AVR__)
#include <avr/pgmspace.h>
#define TWIP_ROM PROGMEM                       /* tables stay in flash */
#define TWIP_RD(x) ((twip_real)pgm_read_float(&(x)))
#define TWIP_RD_U8(x) (pgm_read_byte(&(x)))
#else
#define TWIP_ROM
#define TWIP_RD(x) (x)
#define TWIP_RD_U8(x) (x)
#endif
#define TWIP_ATAN2 {atan2}

"""


def generate_library(*, controller: Any, estimator: Any, precision: str, title: str,
                     input_unit: str) -> CLibrary:
    """Write the C library of ``controller`` and ``estimator`` (engine objects).

    Parameters
    ----------
    controller : Controller
        A state-feedback, scheduled, PID-family or Q-parameterised controller.
    estimator : Estimator or None
        Complementary, Kalman tilt, direct or linear Kalman observer; None for ideal sensing
        (the library then takes the six states as its readings).
    precision : {"float", "double"}
        ``twip_real``.
    title : str
        A line naming the scenario, for the file headers.
    input_unit : str
        ``"N m"`` or ``"V"``.

    Raises
    ------
    ConfigError
        A controller or estimator with no C form, a precision other than float/double.
    """
    if precision not in ("float", "double"):
        raise ConfigError(f"--precision: expected 'float' or 'double'; got {precision!r}")
    dt = float(controller.dt)
    if estimator is not None and not math.isclose(float(estimator.dt), dt, rel_tol=1e-12):
        raise ConfigError(f"the estimator runs every {estimator.dt} s and the controller every "
                          f"{dt} s; the firmware runs both at one rate")
    b = _Builder(precision)
    readings = reading_names(estimator)
    est_body = _estimator(b, estimator, readings, dt)
    ctl_body = _controller(b, controller)
    f = "f" if precision == "float" else ""
    params = b.params
    reading_units = {**MEASUREMENT_UNITS, **STATE_UNITS}
    header = _HEADER_TOP.format(
        title=title, controller=_describe(controller), estimator=_describe(estimator),
        rate=1.0 / dt, dt=dt, precision=f"{precision} (twip_real)",
        readings="\n".join(f" *     [{i}] {n} ({reading_units[n]})"
                           + (" wheel angle relative to the body" if n.startswith("wheel")
                              else "") for i, n in enumerate(readings)),
        unit=input_unit, unit_note="wheel torque" if input_unit == "N m"
        else "motor voltage request; duty = command / nominal battery voltage",
        params="\n".join(f" *     {p.name} = {p.value:.9g} [{p.unit}] in [{p.low:.6g}, "
                         f"{p.high:.6g}]: {p.source}" for p in params) or " *     (none)",
        ctype=precision, dt_lit=b.lit(dt), n_readings=len(readings),
        reading_macros="\n".join(f"#define TWIP_R_{n.upper()} {i}"
                                 for i, n in enumerate(readings)),
        n_params=len(params),
        param_macros="\n".join(f"#define TWIP_P_{p.name.upper()} {i}"
                               for i, p in enumerate(params)),
        param_names=",".join(p.name for p in params),
        state_fields="\n".join(f"    {line}" for line in b.state))
    uses_atan2 = "TWIP_ATAN2(" in est_body
    src = [_SOURCE_TOP.format(title=title, libm=f"atan2{f}" if uses_atan2 else "none",
                              atan2=f"atan2{f}")]
    src.append("\n\n".join(b.consts))
    src.append("")
    if params:
        for attr, what in (("value", "TWIP_PARAM_DEFAULT"), ("low", "TWIP_PARAM_LOW"),
                           ("high", "TWIP_PARAM_HIGH")):
            vals = ", ".join(b.lit(getattr(p, attr)) for p in params)
            src.append(f"/* tunable parameters: {attr} (order of TWIP_P_*) */\n"
                       f"static const twip_real {what}[TWIP_N_PARAMS] TWIP_ROM = {{{vals}}};")
    else:
        src.append("static const twip_real TWIP_PARAM_DEFAULT[1] TWIP_ROM = {0};")
    src.append("")
    src.extend(b.funcs)
    if params:
        param_functions = _PARAM_FUNCTIONS
    else:
        param_functions = _NO_PARAM_FUNCTIONS
    src.append(f"""
void twip_init(twip_state *s)
{{
    int i;
    for (i = 0; i < 6; ++i) s->xhat[i] = 0;
    s->u_prev[0] = 0; s->u_prev[1] = 0;
    for (i = 0; i < TWIP_N_PARAMS; ++i) s->p[i] = TWIP_RD(TWIP_PARAM_DEFAULT[i]);
{chr(10).join('    ' + line for line in b.init)}
}}

void twip_update_estimate(twip_state *s, const twip_real r[TWIP_N_READINGS])
{{
{est_body}
}}

void twip_control(twip_state *s, const twip_real ref[6], twip_real u[2])
{{
{ctl_body}
    s->u_prev[0] = u[0];
    s->u_prev[1] = u[1];
}}

void twip_step(twip_state *s, const twip_real readings[TWIP_N_READINGS],
               const twip_real reference[6], twip_real command[2])
{{
    twip_update_estimate(s, readings);
    twip_control(s, reference, command);
}}

{param_functions}
unsigned int twip_state_size(void)
{{
    return (unsigned int)sizeof(twip_state);
}}
""")
    manifest = {
        "format": "twipkit-firmware-1",
        "title": title,
        "controller": _describe(controller),
        "controller_kind": getattr(controller, "kind", "?"),
        "estimator": _describe(estimator),
        "estimator_kind": "none" if estimator is None else estimator.kind,
        "dt": dt,
        "precision": precision,
        "input_unit": input_unit,
        "readings": [{"name": n, "unit": reading_units[n]} for n in readings],
        "params": [{"name": p.name, "value": p.value, "low": p.low, "high": p.high,
                    "unit": p.unit, "source": p.source} for p in params],
        "uses_previous_command": "u_prev[j]" in est_body,
        # where the controller's own state sits in twip_state (in twip_real units), for a
        # controller whose open-loop modes amplify rounding (a Q-parameterised controller)
        "sync": None if b.sync is None else {**b.sync, "offset": 8 + max(len(params), 1)},
    }
    return CLibrary(header=header, source="\n".join(src), manifest=manifest)


_PARAM_FUNCTIONS = """\
int twip_set_param(twip_state *s, unsigned int index, twip_real value)
{
    if (index >= TWIP_N_PARAMS || value != value) return 0;
    if (value < TWIP_RD(TWIP_PARAM_LOW[index]) || value > TWIP_RD(TWIP_PARAM_HIGH[index]))
        return 0;
    s->p[index] = value;
    return 1;
}

twip_real twip_param_low(unsigned int index)
{
    return index < TWIP_N_PARAMS ? TWIP_RD(TWIP_PARAM_LOW[index]) : 0;
}

twip_real twip_param_high(unsigned int index)
{
    return index < TWIP_N_PARAMS ? TWIP_RD(TWIP_PARAM_HIGH[index]) : 0;
}
"""

_NO_PARAM_FUNCTIONS = """\
int twip_set_param(twip_state *s, unsigned int index, twip_real value)
{
    (void)s; (void)index; (void)value;
    return 0;   /* this design has no tunable parameters */
}

twip_real twip_param_low(unsigned int index)
{
    (void)index;
    return 0;
}

twip_real twip_param_high(unsigned int index)
{
    (void)index;
    return 0;
}
"""


def _describe(obj: Any) -> str:
    if obj is None:
        return "none (ideal sensing: the readings are the six states)"
    kind = getattr(obj, "kind", type(obj).__name__)
    return f"{kind} ({type(obj).__name__})"
