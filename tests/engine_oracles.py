"""Readable scalar reference implementations of every per-tick law, for the tests only.

One robot, plain Python floats and lists, written from the laws' docstrings (twipkit.sim.engine
docstrings, the classes in control/, estimation/, sim/), independent of the engine's arrays
and kernels. :func:`run` strings them into the tick loop of twipkit.sim.engine.loop's
docstring; the plant is the model's own generated equations (the function
``state_derivative`` evaluates, on floats: :func:`plant_derivative`; not a law) under
classical RK4. tests/test_engine_conformance.py compares the engine against it.

The law objects are read only for their validated parameters (public attributes, and the
few private ones the engine's own array builders read: operating points, index lists).
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, field

import numpy as np

X, V, PSI, W, PHI, PD = range(6)
FALL_LIMIT = math.radians(80.0)      # the engine's default
KEYS = ("accel_forward", "accel_up", "gyro_pitch", "gyro_yaw", "tilt", "wheel_left",
        "wheel_right")


def clip(x, lo, hi):
    return min(max(x, lo), hi)


def sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


# ---------------------------------------------------------------------------- controllers
class StateFeedback:
    """u = u_op - K (x - x_op) + N (r - x_op) - K_i z, then z += dt (x - r)[integral]."""

    def __init__(self, c):
        d = c.design
        self.K, self.N, self.Ki = d.K, d.N, np.asarray(d.K_integral).reshape(2, -1)
        self.x_op, self.u_op = list(c._x_op), list(c._u_op)
        self.idx = list(np.asarray(c._int_index).reshape(-1))
        self.z = [0.0] * len(self.idx)
        self.dt = c.dt

    def step(self, x, r):
        u = []
        for c in range(2):
            uc = self.u_op[c]
            for j in range(6):
                uc -= self.K[c][j] * (x[j] - self.x_op[j])
                uc += self.N[c][j] * (r[j] - self.x_op[j])
            for m in range(len(self.idx)):
                uc -= self.Ki[c][m] * self.z[m]
            u.append(uc)
        for m, j in enumerate(self.idx):
            self.z[m] += self.dt * (x[j] - r[j])
        return u


class Scheduled:
    """Nearest: the design whose premise (phi, phi_dot) is nearest in scaled distance;
    linear: bilinear in (phi, phi_dot) over the premise grid, clamped at its edges."""

    def __init__(self, c):
        s = c.schedule
        self.K, self.N, self.prem, self.scales = s.K, s.N, s.premises, s.scales
        self.linear = c.interpolation == "linear"
        if self.linear:
            self.phis, self.rates, self.index = s.grid()

    @staticmethod
    def _bracket(grid, value):
        n = len(grid)
        if n == 1:
            return 0, 0.0
        i = 0
        while i < n - 2 and value >= grid[i + 1]:
            i += 1
        return i, clip((value - grid[i]) / (grid[i + 1] - grid[i]), 0.0, 1.0)

    def step(self, x, r):
        if not self.linear:
            d2 = [((x[PHI] - p[0]) / self.scales[0]) ** 2 + ((x[PD] - p[1]) / self.scales[1])
                  ** 2 for p in self.prem]
            m = int(np.argmin(d2))
            K, N = self.K[m], self.N[m]
        else:
            i, a = self._bracket(self.phis, x[PHI])
            j, b = self._bracket(self.rates, x[PD])
            i1, j1 = min(i + 1, len(self.phis) - 1), min(j + 1, len(self.rates) - 1)
            corners = [(self.index[i][j], (1 - a) * (1 - b)), (self.index[i][j1], (1 - a) * b),
                       (self.index[i1][j], a * (1 - b)), (self.index[i1][j1], a * b)]
            K = sum(w * self.K[m] for m, w in corners)
            N = sum(w * self.N[m] for m, w in corners)
        return [sum(-K[c][j] * x[j] + N[c][j] * r[j] for j in range(6)) for c in range(2)]


class PID:
    """One discrete PID, the Arduino adaptive-PD paper eq. 3-6 (DiscretePID's docstring)."""

    def __init__(self, dt, limit, indexing, anti_windup):
        self.dt, self.limit = dt, limit
        self.immediate, self.conditional = indexing == "immediate", anti_windup == \
            "conditional"
        self.integral = self.derivative = self.previous = 0.0
        self.primed = False

    def step(self, e, kp, ki, kd, rate=None):
        dt = self.dt
        previous = self.previous if self.primed else e
        newest = (e - previous) / dt                      # eq. 5: e_d(k+1)
        if self.immediate:
            integral, derivative = self.integral + dt * e, newest
        else:
            integral, derivative = self.integral, self.derivative
        if rate is not None:
            derivative = rate
        u = kp * e + ki * integral + kd * derivative      # eq. 6
        candidate = self.integral + dt * e                # eq. 4
        if self.limit is not None:
            if self.conditional and abs(u) > self.limit and ki * e * u > 0:
                candidate = self.integral                 # hold: conditional integration
                if self.immediate:
                    u = kp * e + ki * candidate + kd * derivative
            u = clip(u, -self.limit, self.limit)
        self.integral, self.derivative, self.previous, self.primed = candidate, newest, e, True
        return u


class PIDBalance:
    """PIDBalanceController's block diagram (control/pid.py docstring)."""

    def __init__(self, c):
        from twipkit.control.pid import TwoLevelSchedule

        self.c = c
        u = c.units
        self.two = isinstance(c.balance, TwoLevelSchedule)
        self.bal = PID(c.dt, u.output_limit, c.indexing, c.anti_windup)
        self.spd = None if c.speed_loop is None else PID(c.dt, c.speed_loop.tilt_limit,
                                                         c.indexing, c.anti_windup)
        self.far = False

    def step(self, x, r):
        c, units = self.c, self.c.units
        phi_r = r[PHI]
        if self.spd is not None:
            lim = c.speed_loop.error_limit
            phi_r += self.spd.step(clip(r[V] - x[V], -lim, lim), c.speed_loop.kp,
                                   c.speed_loop.ki, 0.0)
        e = (phi_r - x[PHI]) * units.angle_per_rad
        rate = (r[PD] - x[PD]) * units.angle_per_rad if c.derivative == "rate" else None
        if self.two:
            s = c.balance
            sig = abs(phi_r if s.signal == "reference" else phi_r - x[PHI])
            self.far = sig > s.exit_far if self.far else sig > s.enter_far
            g = s.far if self.far else s.near
        else:
            g = c.balance
        drive = -self.bal.step(e, g.kp, g.ki, g.kd, rate)
        yaw = 0.0
        if c.yaw_loop is not None:
            yaw = (c.yaw_loop.kp * (r[PSI] - x[PSI]) + c.yaw_loop.kd * (r[W] - x[W])) * \
                units.angle_per_rad
        out = []
        for value in (drive - yaw, drive + yaw):
            if units.output_limit is not None:
                value = clip(value, -units.output_limit, units.output_limit)
            out.append(value * units.command_per_output)
        return out


class LTI:
    """A discrete state-space controller (laws.lti_controller's docstring): the
    Q-parameterised controller of the Q-parameterisation paper (2016)."""

    def __init__(self, c):
        from twipkit.control.youla import DRIVE_INDEX, WHEEL_TRANSFORM, YAW_INDEX

        d = c.design
        self.A, self.B, self.C, self.D = d.Ak, d.Bk, d.Ck, d.Dk
        self.e_idx = list(c._out)
        self.init = list(DRIVE_INDEX) if c.initial_estimate == "observation" else []
        self.yaw_gain = np.atleast_2d(d.yaw_gain)
        self.yaw_idx, self.W = list(YAW_INDEX), WHEEL_TRANSFORM
        self.x_op, self.u_op = list(c._x_op), list(c._u_op)
        self.xk = [0.0] * self.A.shape[0]
        self.first = True

    def step(self, x, r):
        if self.first:
            for j, i in enumerate(self.init):
                self.xk[j] = x[i] - self.x_op[i]
            self.first = False
        e = [x[i] - r[i] for i in self.e_idx]
        nk = len(self.xk)
        w = [sum(self.C[i][j] * self.xk[j] for j in range(nk)) +
             sum(self.D[i][j] * e[j] for j in range(len(e))) for i in range(self.C.shape[0])]
        self.xk = [sum(self.A[i][j] * self.xk[j] for j in range(nk)) +
                   sum(self.B[i][j] * e[j] for j in range(len(e))) for i in range(nk)]
        w += [-sum(self.yaw_gain[i][j] * (x[k] - r[k]) for j, k in enumerate(self.yaw_idx))
              for i in range(self.yaw_gain.shape[0])]
        return [self.u_op[c] + sum(self.W[c][j] * w[j] for j in range(len(w)))
                for c in range(2)]


class Playback:
    """Row round(t / dt) of the command table, the last row held."""

    def __init__(self, c):
        self.table = np.asarray(c.table)[0]
        self.k = 0

    def step(self, x, r):
        row = self.table[min(self.k, len(self.table) - 1)]
        self.k += 1
        return [float(row[0]), float(row[1])]


def controller(c):
    from twipkit.control.pid import PIDBalanceController
    from twipkit.control.playback import CommandPlayback
    from twipkit.control.scheduled import ScheduledController
    from twipkit.control.state_feedback import StateFeedbackController
    from twipkit.control.youla import QParamController

    return {StateFeedbackController: StateFeedback, ScheduledController: Scheduled,
            PIDBalanceController: PIDBalance, QParamController: LTI,
            CommandPlayback: Playback}[type(c)](c)


# ---------------------------------------------------------------------------- sensors
class LowPass:
    """tau y' = u - y, exact for u linear between samples, settled on the first sample."""

    def __init__(self, bandwidth_hz):
        self.tau = 0.0 if bandwidth_hz is None else 1.0 / (2 * math.pi * bandwidth_hz)
        self.state = None

    def __call__(self, t, u):
        if self.tau == 0.0 or self.state is None:
            y = u
        else:
            y0, u0, t0 = self.state
            a = math.exp(-(t - t0) / self.tau)
            y = a * y0 + (1 - a) * u0 + (u - u0) * (1 - self.tau * (1 - a) / (t - t0))
        self.state = (y, u, t)
        return y


@dataclass
class Sensor:
    """Sampling at the first offered point at or after each due time; held between."""

    obj: object
    period: float
    fast: bool
    next_due: float = -math.inf
    sums: list = field(default_factory=list)

    def due(self, t):
        eps = 1e-9 * self.period
        if t < self.next_due - eps:
            return False
        nd = t if self.next_due == -math.inf else self.next_due
        nd += self.period
        while nd <= t + eps:
            nd += self.period
        self.next_due = nd
        return True


STREAMS = {"Accelerometer": 0, "Gyro": 1, "TiltSensor": 2}
"""The stream word of each sensor kind's counter (twipkit.sim.sensors, "Random streams")."""


def philox4x32_10(counter, key):
    """Philox4x32-10 (Salmon et al. 2011; Random123's philox4x32_R(10, ...)) in Python
    ints: ten rounds of ``(c0, c1, c2, c3) -> (hi(M1 c2) ^ c1 ^ k0, lo(M1 c2), hi(M0 c0) ^
    c3 ^ k1, lo(M0 c0))``, the key bumped by the Weyl increments between rounds; 32-bit
    words."""
    m = 0xFFFFFFFF
    c = [int(v) & m for v in counter]
    k0, k1 = (int(v) & m for v in key)
    for r in range(10):
        if r:
            k0, k1 = (k0 + 0x9E3779B9) & m, (k1 + 0xBB67AE85) & m
        p0, p1 = 0xD2511F53 * c[0], 0xCD9E8D57 * c[2]
        c = [(p1 >> 32) ^ c[1] ^ k0, p1 & m, (p0 >> 32) ^ c[3] ^ k1, p0 & m]
    return c


class Philox:
    """One robot's noise stream for one sensor, from the sensors' docstring: the k-th
    sample's four normals are two Box-Muller pairs, pair j from the four 32-bit words of
    Philox4x32-10 at counter (k mod 2^32, (k >> 32) 8 + stream 2 + j, robot word, the key's
    high 32 bits) under the key's low 64 bits (:func:`philox4x32_10`, a transcription of
    the published round function checked against Random123's vectors in test_rng)."""

    def __init__(self, seed, stream, word):
        if isinstance(seed, np.random.SeedSequence):
            k = [int(v) for v in seed.generate_state(3, np.uint32)]
            self.key = k[0] + (k[1] << 32) + (k[2] << 64)
        else:
            self.key = int(seed)
        self.stream, self.word = stream, word
        self.normals = [0.0] * 4

    def draw(self, k):
        m = 0xFFFFFFFF
        key = (self.key & m, (self.key >> 32) & m)
        out = []
        for pair in (0, 1):
            counter = (k & m, ((k >> 32) << 3) | (self.stream << 1) | pair, self.word,
                       self.key >> 64)
            w = philox4x32_10(counter, key)
            a, b = w[0] | (w[1] << 32), w[2] | (w[3] << 32)
            u1 = ((a >> 11) + 1) * 2.0 ** -53
            u2 = (b >> 11) * 2.0 ** -53
            r = math.sqrt(-2.0 * math.log(u1))
            out += [r * math.cos(2.0 * math.pi * u2), r * math.sin(2.0 * math.pi * u2)]
        self.normals = out


class Sensors:
    """Accelerometer, gyro, tilt sensor and encoders (twipkit.sim.sensors docstrings); the
    noise: each sample's normals from the robot's stream (:class:`Philox`), used in the order
    the sensors' docstring fixes."""

    def __init__(self, sensors, model, p, dt, robot, batch=1):
        import copy

        from twipkit.sim.sensors import geometry_from_params

        geometry = geometry_from_params(model, None if p is None else p[None], 1)
        self.g = float(np.ravel(geometry.get("gravity", [0.0]))[0])
        self.alpha = float(np.ravel(geometry.get("slope", [0.0]))[0])
        self.items = []
        for s in sensors:
            s = copy.copy(s)
            if isinstance(s.seed, tuple):       # one stream per robot: this robot's
                s.seed = (s.seed[robot],)
            s.reset(1, dt=dt, geometry=geometry)
            item = Sensor(s, s.period, s.period < dt * (1 - 1e-9))
            # per-robot seeds: this robot's (s.seed was cut to it above), word 0; one seed
            # for the batch: the robot's index is its word
            item.rng = None if s.seed is None else Philox(
                s.seed[0] if isinstance(s.seed, tuple) else s.seed,
                STREAMS[type(s).__name__], 0 if isinstance(s.seed, tuple) else robot)
            item.lp = [LowPass(getattr(s, "bandwidth_hz", None)) for _ in range(2)]
            item.bias = [float(b) for b in np.ravel(getattr(s, "bias0", [0.0, 0.0]))]
            item.samples = 0
            item.sums = []
            self.items.append(item)
        self.readings = {}

    @staticmethod
    def _std(value):
        return float(np.ravel(value)[0]) if value is not None else 0.0

    def _normal(self, item, j, std):
        return std * item.rng.normals[j] if std != 0.0 else 0.0

    def _sample(self, item, t, x, xdot):
        from twipkit.sim.sensors import Accelerometer, Gyro, TiltSensor

        s = item.obj
        if isinstance(s, Accelerometer):
            h, std = s.mount_height, self._std(s.noise_std)
            a_f = xdot[V] + h * (xdot[PD] * math.cos(x[PHI]) -
                                 (x[PD] ** 2 + x[W] ** 2) * math.sin(x[PHI]))
            a_u = -h * (xdot[PD] * math.sin(x[PHI]) + x[PD] ** 2 * math.cos(x[PHI]))
            # specific force: acceleration minus gravity, heading frame, then body axes
            f_f = a_f + self.g * math.sin(self.alpha) * math.cos(x[PSI])
            f_u = a_u + self.g * math.cos(self.alpha)
            n_f, n_u = self._normal(item, 0, std), self._normal(item, 1, std)
            fwd = f_f * math.cos(x[PHI]) - f_u * math.sin(x[PHI]) + s.bias[0] + n_f
            up = f_f * math.sin(x[PHI]) + f_u * math.cos(x[PHI]) + s.bias[1] + n_u
            rng = math.inf if s.range is None else s.range
            return {"accel_forward": clip(fwd, -rng, rng), "accel_up": clip(up, -rng, rng)}
        if isinstance(s, Gyro):
            walk = s.bias_random_walk * math.sqrt(s.period)
            if item.samples and walk > 0:      # the walk steps from the second sample on
                item.bias[0] += walk * item.rng.normals[0]
                item.bias[1] += walk * item.rng.normals[1]
            std = self._std(s.noise_std)
            p = item.lp[0](t, x[PD]) + item.bias[0] + self._normal(item, 2, std)
            w = item.lp[1](t, x[W] * math.cos(x[PHI])) + item.bias[1] + \
                self._normal(item, 3, std)
            rng = math.inf if s.range is None else s.range
            return {"gyro_pitch": clip(p, -rng, rng), "gyro_yaw": clip(w, -rng, rng)}
        if isinstance(s, TiltSensor):
            ca, sa = math.cos(self.alpha), math.sin(self.alpha)
            up_f = -ca * math.sin(x[PHI]) + sa * math.cos(x[PSI]) * math.cos(x[PHI])
            up_u = ca * math.cos(x[PHI]) + sa * math.cos(x[PSI]) * math.sin(x[PHI])
            y = item.lp[0](t, math.atan2(-up_f, up_u))
            y += self._normal(item, 0, self._std(s.resolution))
            rng = math.inf if s.range is None else s.range
            return {"tilt": clip(y, -rng, rng)}
        # encoders: wheel angle relative to the body, down to whole counts
        R, L, q = float(np.ravel(s._R)[0]), float(np.ravel(s._L)[0]), s.step
        left = (x[X] - L * x[PSI]) / R - x[PHI]
        right = (x[X] + L * x[PSI]) / R - x[PHI]
        return {"wheel_left": math.floor(left / q) * q, "wheel_right": math.floor(right / q) * q}

    def sense(self, t, x, xdot, fast_only):
        for item in self.items:
            if (fast_only and not item.fast) or not item.due(t):
                continue
            if item.rng is not None:
                item.rng.draw(item.samples)
            value = self._sample(item, t, x, xdot)
            item.samples += 1
            if item.fast and item.obj.readout == "mean":
                item.sums.append(value)
            else:
                self.readings.update(value)

    def tick(self):
        """A tick's readout: the mean of the samples since the last one (readout mean)."""
        for item in self.items:
            if item.sums:
                self.readings.update({k: sum(v[k] for v in item.sums) / len(item.sums)
                                      for k in item.sums[0]})
                item.sums = []


# ---------------------------------------------------------------------------- estimators
class TiltOdometry:
    """Complementary, direct or Kalman tilt (with gyro bias), then wheel odometry."""

    def __init__(self, e):
        from twipkit.estimation.complementary import ComplementaryEstimator
        from twipkit.estimation.kalman import KalmanTiltEstimator

        self.e, self.dt = e, e.dt
        self.kind = ("complementary" if isinstance(e, ComplementaryEstimator) else
                     "kalman" if isinstance(e, KalmanTiltEstimator) else "direct")
        self.phi = self.bias = None
        self.P = None
        self.odo = None if e.odometry is None else {"primed": False}

    def update(self, m, u_prev):
        e, dt = self.e, self.dt
        if e.tilt_source == "accelerometer":
            angle = math.atan2(-m["accel_forward"], m["accel_up"])
        else:
            angle = m["tilt"]
        rate = m["gyro_pitch"]
        if self.kind == "complementary":
            a = e.filter.a
            phi = angle if self.phi is None else a * (self.phi + rate * dt) + (1 - a) * angle
            phi_dot = rate
        elif self.kind == "kalman":
            kf = e.filter
            if self.phi is None:
                phi, self.bias = angle, 0.0
                self.P = [[kf.P0[0][0], 0.0], [0.0, kf.P0[1][1]]]
            else:
                F = np.array([[1.0, -dt], [0.0, 1.0]])
                pred = self.phi + dt * (rate - self.bias)
                P = F @ np.array(self.P) @ F.T + np.diag([kf.Q[0][0], kf.Q[1][1]])
                gain = P[:, 0] / (P[0, 0] + kf.angle_variance)
                innovation = angle - pred
                phi = pred + gain[0] * innovation
                self.bias += gain[1] * innovation
                self.P = (P - np.outer(gain, P[0])).tolist()
            phi_dot = rate - self.bias
        else:
            phi, phi_dot = angle, rate
        self.phi = phi
        out = [0.0] * 6
        out[PHI], out[PD] = phi, phi_dot
        gyro_yaw = e.yaw_rate == "gyro"
        if self.odo is not None:
            o, R, L, beta = self.odo, e.odometry.radius, e.odometry.half_track, \
                e.odometry.beta
            mean = 0.5 * R * (m["wheel_left"] + m["wheel_right"])
            psi = R / (2 * L) * (m["wheel_right"] - m["wheel_left"])
            if o["primed"]:
                raw_v = (mean - o["mean"]) / dt + R * phi_dot
                raw_w = (psi - o["psi"]) / dt
                o["v"] += beta * (raw_v - o["v"])
                o["w"] += beta * (raw_w - o["w"])
            else:
                o["v"], o["w"] = R * phi_dot, 0.0
            o.update(mean=mean, psi=psi, primed=True)
            out[X], out[V], out[PSI] = mean + R * phi, o["v"], psi
            out[W] = m["gyro_yaw"] if gyro_yaw else o["w"]
        elif gyro_yaw:
            out[W] = m["gyro_yaw"]
        return out


class Observer:
    """Steady-state Kalman filter (LQG): predict with the held u, correct with the
    outputs made from the readings."""

    def __init__(self, e):
        self.e = e
        self.dx = np.array(e._initial, dtype=float)
        self.first = True

    def update(self, m, u_prev):
        e = self.e
        R, L = e.wheel_radius or 0.0, e.half_track or 0.0
        y = []
        for name in e.outputs:
            if name == "x":
                y.append(0.5 * R * (m["wheel_left"] + m["wheel_right"]))
            elif name == "psi":
                y.append(R / (2 * L) * (m["wheel_right"] - m["wheel_left"]))
            elif name == "phi_dot":
                y.append(m["gyro_pitch"])
            elif name == "psi_dot":
                y.append(m["gyro_yaw"])
            elif e._source.get("phi") == "accelerometer":
                y.append(math.atan2(-m["accel_forward"], m["accel_up"]))
            else:
                y.append(m["tilt"])
        if self.first:
            prior = self.dx
            self.first = False
        else:
            prior = e.Ad @ self.dx + e.Bd @ (np.asarray(u_prev) - e._u_op)
        innovation = np.array(y) - e.C @ e._x_op - e.C @ prior
        self.dx = prior + e.gain @ innovation
        return list(self.dx + e._x_op)


def estimator(e):
    from twipkit.estimation.kalman import LinearKalmanObserver

    return Observer(e) if isinstance(e, LinearKalmanObserver) else TiltOdometry(e)


# ---------------------------------------------------------------------------- actuators
class Actuator:
    """Ideal; torque limit and first-order lag (the substep's mean torque); PWM driver:
    duty quantisation, battery sag from the previous substep's current, dead zone, brake or
    coast decay (twipkit.sim.actuators docstrings)."""

    def __init__(self, act, model, p):
        from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator

        self.act, self.model = act, model
        self.p = np.asarray(model.param_vector() if p is None else p, dtype=float)
        self.kind = ("pwm" if isinstance(act, PWMMotorDriver) else
                     "torque" if isinstance(act, TorqueActuator) else "ideal")
        self.req = [0.0, 0.0]
        self.tau = [0.0, 0.0]
        self.applied = [0.0, 0.0]
        self.supply = getattr(act, "battery_voltage", 0.0)

    def set_request(self, u):
        if self.kind != "pwm":
            self.req = list(u)
            return
        a = self.act
        duty = [clip(v / a.nominal_voltage, -1.0, 1.0) for v in u]
        if a.levels is not None:
            duty = [sign(d) * math.floor(abs(d) * a.levels + 0.5) / a.levels for d in duty]
        self.req = duty

    def _current(self, x, u):
        return [float(v) for v in self.model.motor_current(np.asarray(x)[None],
                                                          np.asarray(u)[None], self.p)[0]]

    def apply(self, x, h):
        a = self.act
        if self.kind == "ideal":
            return list(self.req)
        if self.kind == "torque":
            lim = math.inf if a.torque_limit is None else a.torque_limit
            out = []
            for c in range(2):
                target = clip(self.req[c], -lim, lim)
                T = a.time_constant
                if T == 0.0:
                    out.append(target)
                    continue
                decay = math.exp(-h / T)
                out.append(target + (self.tau[c] - target) * (T / h) * (1 - decay))
                self.tau[c] = target + (self.tau[c] - target) * decay
            return out
        Ra = float(self.p[15])
        emf = [-Ra * i for i in self._current(x, [0.0, 0.0])]     # i(u = 0) = -e / R_a
        if a.internal_resistance > 0.0:
            if a.decay == "brake":
                current = self._current(x, self.applied)
            else:
                current = [(sign(d) * self.supply - e) / Ra for d, e in zip(self.req, emf)]
            i_batt = sum(d * i for d, i in zip(self.req, current))
            self.supply = max(a.battery_voltage - a.internal_resistance * i_batt, 0.0)
        out = []
        for c in range(2):
            d = self.req[c]
            if a.deadzone > 0.0 and abs(d * self.supply) < a.deadzone:
                d = 0.0
            if a.decay == "brake":
                out.append(d * self.supply)
            else:
                i_on = (sign(d) * self.supply - emf[c]) / Ra
                i_off = sign(emf[c]) * max(abs(emf[c]) - self.supply, 0.0) / Ra
                out.append(emf[c] + Ra * (abs(d) * i_on + (1 - abs(d)) * i_off))
        self.applied = out
        return out


# ---------------------------------------------------------------------------- disturbances
def force(disturbances, t, robot=0):
    """(f_body, f_left, f_right) at t: each active force's magnitude (this robot's, when
    each robot has its own) times its vector."""
    f = [0.0, 0.0, 0.0]
    for d in disturbances:
        if d.start <= t < d.start + d.duration:
            mags = np.ravel(d.magnitude)
            mag = float(mags[robot] if mags.size > 1 else mags[0])
            for j in range(3):
                f[j] += mag * float(d.vector[j])
    return f


# ---------------------------------------------------------------------------- references
class PurePursuit:
    """The course follower (twipkit.sim.course's docstring) for one robot: progress along
    the course from the nearest point on the current leg or the next ``window`` (never
    backward); the goal ``lookahead`` further on; heading toward it, the pursuit arc's yaw
    rate; the leg's speed, braking on an open course's last metres and stopping at its
    end with a distance reference at the end point."""

    def __init__(self, follower):
        from twipkit.sim.course import BRAKE_TIME

        c = follower.course
        self.points = [list(map(float, v)) for v in c.vertices]     # legs + 1 vertices
        self.legs = len(self.points) - 1
        self.lengths = [math.dist(self.points[j], self.points[j + 1])
                        for j in range(self.legs)]
        self.starts = [sum(self.lengths[:j]) for j in range(self.legs + 1)]
        self.total = self.starts[-1]
        self.speeds = [float(v) for v in c.speed]
        self.loop, self.ahead, self.window = c.loop, c.lookahead, follower.window
        self.brake_time = BRAKE_TIME
        self.progress = 0.0

    # the ReferenceLaw interface (a batch of one), for a loop that calls reference laws
    def reset(self, batch):
        assert batch == 1
        self.progress = 0.0

    def __call__(self, t, x, XY):
        return np.array([self.reference([*map(float, x[0]), *map(float, XY[0])])])

    def _wrap(self, s):
        return s % self.total if self.loop else clip(s, 0.0, self.total)

    def _leg(self, s):
        """The leg holding arc length s (already wrapped or clamped)."""
        leg = 0
        while leg + 1 < self.legs and self.starts[leg + 1] <= s:
            leg += 1
        return leg

    def _point(self, s):
        s = self._wrap(s)
        leg = self._leg(s)
        (ax, ay), (bx, by) = self.points[leg], self.points[leg + 1]
        f = (s - self.starts[leg]) / self.lengths[leg]
        return ax + f * (bx - ax), ay + f * (by - ay)

    def reference(self, y):
        px, py = y[6], y[7]
        lap = self.progress // self.total if self.loop else 0.0
        leg0 = self._leg(self._wrap(self.progress))
        best_s, best_d = self.progress, math.inf
        for k in range(self.window + 1):
            leg, wrap = leg0 + k, 0
            if self.loop:
                wrap, leg = divmod(leg, self.legs)
            elif leg >= self.legs:
                break
            (ax, ay), (bx, by) = self.points[leg], self.points[leg + 1]
            dx, dy = bx - ax, by - ay
            u = clip(((px - ax) * dx + (py - ay) * dy) / self.lengths[leg] ** 2, 0.0, 1.0)
            d = math.hypot(px - ax - u * dx, py - ay - u * dy)
            if d < best_d - 1e-12:
                best_d = d
                best_s = (lap + wrap) * self.total + self.starts[leg] + u * self.lengths[leg]
        self.progress = max(self.progress, best_s)
        gx, gy = self._point(self.progress + self.ahead)
        speed = self.speeds[self._leg(self._wrap(self.progress))]
        alpha = (math.atan2(gy - py, gx - px) - y[PSI] + math.pi) % (2 * math.pi) - math.pi
        x_ref = y[X]
        if not self.loop:
            remaining = self.total - self.progress
            speed *= clip(remaining / max(self.ahead, 0.5 * speed * self.brake_time), 0, 1)
            if remaining < 0.05 * self.ahead:
                (ax, ay), (bx, by) = self.points[-2], self.points[-1]
                n = self.lengths[-1]
                x_ref += (bx - px) * (bx - ax) / n + (by - py) * (by - ay) / n
                alpha, speed = 0.0, 0.0
        return [x_ref, speed, y[PSI] + alpha, speed * 2 * math.sin(alpha) / self.ahead,
                0.0, 0.0]


# ---------------------------------------------------------------------------- the loop
@dataclass
class Result:
    states: np.ndarray
    XY: np.ndarray
    commands: np.ndarray
    requested: np.ndarray
    measurements: dict
    estimates: np.ndarray | None
    status: str
    references: np.ndarray | None = None
    end_time: float = math.inf


def _reference(reference, robot):
    """``(t, y) -> r`` (6 floats) for one robot: zero (None); a constant (6,) or one row per
    robot (N, 6); a callable ``t -> (6,) or (N, 6)``; a ReferenceLaw (a path follower)
    called with this robot's true state and position, its batch of one."""
    from twipkit.sim.reference import ReferenceLaw

    def row(value):
        a = np.asarray(value, dtype=float)
        return [float(v) for v in (a[robot] if a.ndim == 2 and a.shape[0] > 1 else
                                   a.reshape(-1, 6)[0])]

    if reference is None:
        return lambda t, y: [0.0] * 6
    if isinstance(reference, ReferenceLaw):
        reference.reset(1)
        return lambda t, y: row(reference(t, np.asarray(y[:6])[None], np.asarray(y[6:])[None]))
    if callable(reference):
        return lambda t, y: row(reference(t))
    fixed = row(reference)
    return lambda t, y: list(fixed)


def plant_derivative(model, params=None):
    """``f(x, u, f) -> dx/dt``, six floats from the state (its first 6 entries), input (2)
    and forces (3):
    the model's generated equations (``model.generated.accelerations``, the function
    ``model.state_derivative`` evaluates, with ``params`` (19,) or the model's own), called
    on Python floats, several times faster than ``state_derivative`` on one-robot arrays; a
    model without them (a published linear plant) uses ``state_derivative``."""
    gen = getattr(model, "generated", None)
    if gen is None or not hasattr(gen, "accelerations"):
        p = None if params is None else np.asarray(params, dtype=float)[None]

        def slow(x, u, f):
            return [float(v) for v in model.state_derivative(
                np.asarray(x[:6], dtype=float)[None], np.asarray(u, dtype=float)[None],
                np.asarray(f, dtype=float)[None], p)[0]]

        return slow
    p = tuple(float(v) for v in (model.param_vector() if params is None else params))
    # the generated function's own code, with math's sin and cos for numpy's (the module's
    # only imports): the same expressions on floats, without numpy scalars
    plain = gen.accelerations
    acc = plain if plain.__code__.co_freevars else types.FunctionType(
        plain.__code__, {**plain.__globals__, "cos": math.cos, "sin": math.sin},
        plain.__name__)

    def fast(x, u, f):
        a = acc(x[PSI], x[PHI], x[V], x[W], x[PD], u[0], u[1], f[0], f[1], f[2], *p)
        return [x[V], float(a[0]), x[W], float(a[1]), x[PD], float(a[2])]

    return fast


def run(model, ctrl, *, duration, x0, reference=None, substeps=None, delay_ticks=0,
        actuator=None, sensors=None, estimator_obj=None, disturbances=(), params=None,
        fall_limit=FALL_LIMIT, robot=0, batch=1, follower=None):
    """One robot (``robot``: its row of per-robot seeds, references and forces, and its
    counter word under a single seed for the batch; ``batch``: unused, the batch size, on
    which no robot's noise depends) through the tick loop of
    twipkit.sim.engine.loop's docstring, with the scalar laws above; the recorded signals at
    every tick. ``x0`` (6,), ``params`` (19,) or None; ``follower``: a reference law's
    oracle (:class:`PurePursuit`), evaluated each tick from the true state and position."""
    from twipkit.sim.engine.plant import default_substeps

    dt = ctrl.dt
    n_ticks = max(1, math.ceil(duration / dt - 1e-9))
    substeps = substeps or default_substeps(dt)
    h = dt / substeps
    p = None if params is None else np.asarray(params, dtype=float)
    c = controller(ctrl)
    act = Actuator(actuator, model, p)
    sens = None if not sensors else Sensors(sensors, model, p, dt, robot, batch)
    est = None if estimator_obj is None else estimator(estimator_obj)
    ref_at = _reference(reference, robot)
    y = [float(v) for v in x0] + [0.0, 0.0]
    # a robot starting beyond the fall limit is fallen at t = 0 (frozen from the start)
    alive = abs(y[PHI]) <= fall_limit
    status, end_time = ("ok", math.inf) if alive else ("fallen", 0.0)
    pending = [[0.0, 0.0] for _ in range(delay_ticks)]
    u_prev_cmd, u_prev_app = [0.0, 0.0], [0.0, 0.0]

    derivative = plant_derivative(model, p)
    # the float evaluation is the model's own derivative (to rounding: numpy's sin and cos
    # on scalars and on arrays may differ in the last bit)
    y_test, u_test, f_test = [0.1, 0.2, 0.3, 0.4, 0.3, -0.5], [0.1, -0.2], [1.0, 0.5, -0.5]
    np.testing.assert_allclose(derivative(y_test, u_test, f_test), model.state_derivative(
        np.array([y_test]), np.array([u_test]), np.array([f_test]),
        p if p is None else p[None])[0], rtol=1e-12, atol=1e-12)

    def rhs(yy, u, f):
        return [*derivative(yy, u, f), yy[V] * math.cos(yy[PSI]), yy[V] * math.sin(yy[PSI])]

    def push(t):
        return force(disturbances, t, robot)

    rec = {k: [] for k in ("states", "XY", "commands", "requested", "est", "ref")}
    meas = {}
    for k in range(n_ticks + 1):
        t = k * dt
        if sens is not None:
            xdot = rhs(y, u_prev_app, push(max(t - 0.5 * h, 0.0)))
            sens.sense(t, y, xdot, False)
            sens.tick()
        xhat = y[:6] if est is None else est.update(sens.readings, u_prev_cmd)
        ref = ref_at(t, y)
        if follower is not None:
            ref = follower.reference(y)
        u_req = c.step(list(xhat), ref)
        if delay_ticks:
            pending.append(u_req)
            u_cmd = pending.pop(0)
        else:
            u_cmd = u_req
        act.set_request(u_cmd)
        rec["states"].append(y[:6])
        rec["XY"].append(y[6:])
        rec["requested"].append(u_req)
        rec["est"].append(list(xhat))
        rec["ref"].append(list(ref))
        if sens is not None:
            for key, value in sens.readings.items():
                meas.setdefault(key, []).append(value)
        if k == n_ticks:
            rec["commands"].append(act.apply(y[:6], h))
            break
        for j in range(substeps):
            u = act.apply(y[:6], h)
            if j == 0:
                rec["commands"].append(u)
            u_prev_app = u
            if alive:
                f = push(t + j * h + 0.5 * h)
                k1 = rhs(y, u, f)
                k2 = rhs([a + 0.5 * h * b for a, b in zip(y, k1)], u, f)
                k3 = rhs([a + 0.5 * h * b for a, b in zip(y, k2)], u, f)
                k4 = rhs([a + h * b for a, b in zip(y, k3)], u, f)
                new = [a + h / 6 * (b1 + 2 * (b2 + b3) + b4)
                       for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]
                if not all(map(math.isfinite, new)):
                    alive, status, end_time = False, "diverged", t + (j + 1) * h
                else:
                    if abs(new[PHI]) > fall_limit:
                        alive, status, end_time = False, "fallen", t + (j + 1) * h
                    y = new
            if sens is not None and any(i.fast for i in sens.items) and j + 1 < substeps:
                xdot = rhs(y, u, push(t + j * h + 0.5 * h))
                sens.sense(t + (j + 1) * h, y, xdot, True)
        u_prev_cmd = u_cmd
    return Result(np.array(rec["states"]), np.array(rec["XY"]), np.array(rec["commands"]),
                  np.array(rec["requested"]), {k: np.array(v) for k, v in meas.items()},
                  None if est is None else np.array(rec["est"]), status,
                  np.array(rec["ref"]), end_time)


# ---------------------------------------------------------------------------- comparison
STATE_NAMES = ("x", "v", "psi", "psi_dot", "phi", "phi_dot")


def compare(res, ref, robot, what, rtol, every=1):
    """Every recorded signal of robot ``robot`` of the engine's SimResult ``res`` (recorded
    every ``every``-th tick and the last) equal to the oracle's run ``ref`` to ``rtol`` of
    that signal's size (at least 1): states, position, applied and requested commands, the
    references, each reading, the estimates; the status and the end time."""
    n = ref.states.shape[0] - 1
    ticks = list(range(0, n + 1, every))
    if ticks[-1] != n:
        ticks.append(n)
    assert res.status[robot] == ref.status, (what, res.status[robot], ref.status)
    if ref.status != "ok":
        assert abs(res.end_time[robot] - ref.end_time) <= 1e-12, (what, res.end_time[robot],
                                                                  ref.end_time)
    got = {"states": res.states[robot], "XY": np.stack([res.X[robot], res.Y[robot]], -1),
           "commands": res.commands[robot], "requested": res.requested[robot],
           "references": res.references[robot]}
    want = {"states": ref.states, "XY": ref.XY, "commands": ref.commands,
            "requested": ref.requested, "references": ref.references}
    assert set(res.measurements) == set(ref.measurements), what
    for key, value in ref.measurements.items():
        got[key], want[key] = res.measurements[key][robot], value
    assert bool(res.estimates) == (ref.estimates is not None), what
    if ref.estimates is not None:
        got["estimates"] = np.stack([res.estimates[s][robot] for s in STATE_NAMES], -1)
        want["estimates"] = ref.estimates
    for name, w in want.items():
        w, g = w[ticks], got[name]
        assert g.shape == w.shape, (what, name, g.shape, w.shape)
        scale = max(1.0, float(np.max(np.abs(w))))
        err = float(np.max(np.abs(g - w)))
        assert err <= rtol * scale, (what, name, err)
