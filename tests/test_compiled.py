"""The compiled engine (the one tick kernel, twipkit.sim.engine.kernel, with the controller,
actuator and plant laws of twipkit.sim.engine.compiled) against the scalar oracles of
tests/engine_oracles.py: the same SimResult to rounding; dispatch; a robot's numbers
independent of its place in the batch; and the plain path as the same laws with numba's
JIT disabled."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from tests import engine_oracles
from twipkit.control.base import Controller
from twipkit.control.factory import build_controller
from twipkit.control.pid import PIDBalanceController
from twipkit.model import load_model
from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator
from twipkit.sim.disturbances import force_pulse, force_step, varied_params
from twipkit.sim.engine import codes, compiled, simulate
from twipkit.sim.sensors import Gyro

# Agreement bound between two runs of the same laws whose arithmetic is laid out
# differently: a reference evaluated in the kernel (RampReference) against the same one
# tabulated from Python, and the compiled laws (fastmath: fused multiply-adds, reciprocal
# division) against the same laws with numba's JIT disabled. Each operation rounds
# differently at 1e-16 relative; through a stable closed loop these stay below 1e-12
# relative to the signal's size (Muhammad et al. (2013)'s 20 s tracking run measured
# 3e-14 m on x = 100 m).
RTOL = 1e-11
# Agreement bound with the scalar oracles: the same arithmetic again in another order
# (numpy's sin/cos, the model's own state_derivative), over runs of 1-3 s of up to 3000
# ticks: measured up to 1e-12 of each signal's size; 1e-9 leaves room for the loops' growth
# (a wrong law is off by orders more).
ORACLE_RTOL = 1e-9


def assert_same(a, b, rtol=RTOL):
    """Every recorded field of two SimResults equal to rtol of that field's magnitude."""
    assert a.status == b.status
    np.testing.assert_array_equal(a.end_index, b.end_index)
    np.testing.assert_allclose(a.end_time, b.end_time, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.t, b.t)
    for name in ("states", "X", "Y", "commands", "requested", "references"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        scale = max(1.0, float(np.max(np.abs(y))))
        assert np.max(np.abs(x - y)) <= rtol * scale, (name, np.max(np.abs(x - y)))
    assert a.description == b.description
    assert (a.input_unit, a.dt, a.record_every, a.substeps, a.fall_limit) == \
        (b.input_unit, b.dt, b.record_every, b.substeps, b.fall_limit)


def assert_oracles(res, model, make_controller, robots, **kw):
    """Robots ``robots`` of ``res`` equal the scalar oracles' run of each (its own row of
    x0, params and per-robot forces), recorded every ``record_every``-th tick."""
    x0 = np.asarray(kw.pop("x0"), dtype=float).reshape(-1, 6)
    params = kw.pop("params", None)
    every = kw.pop("record_every", 1)
    make_actuator = kw.pop("make_actuator", lambda: None)
    for i in robots:
        want = engine_oracles.run(model, make_controller(), x0=x0[i if len(x0) > 1 else 0],
                                  params=None if params is None else params[i],
                                  actuator=make_actuator(), robot=i, **kw)
        engine_oracles.compare(res, want, i, f"robot {i}", ORACLE_RTOL, every)


@pytest.fixture(scope="module")
def muhammad():
    return load_model("muhammad2013")


@pytest.fixture(scope="module")
def arduino():
    return load_model("arduino_pd")


TRACK = compiled.RampReference([0.0, 5.0, math.pi / 18, 0.0, 0.0, 0.0],
                               [5.0, 0.0, 0.0, 0.0, 0.0, 0.0])
X0 = [0.0, 0.0, 0.0, 0.0, math.pi / 6, 0.0]


def test_muhammad2013_tracking_run_agrees(muhammad):
    """Muhammad et al. (2013)'s tracking run (conventional gains, 1 kHz, 30 deg start, a
    ramp in x and a heading step) on the tick kernel: the scalar oracles over its first
    second; a plain callable reference (tabulated per tick) gives the same run over 3 s as
    the RampReference evaluated in the kernel."""
    ctrl = build_controller(muhammad, {"kind": "conventional"}, 1e-3)
    a = simulate(muhammad, ctrl, duration=3.0, x0=X0, reference=TRACK)
    assert a.kernel == "compiled"
    c = simulate(muhammad, ctrl, duration=3.0, x0=X0, reference=lambda t: TRACK(t))
    assert_same(c, a)
    first = simulate(muhammad, ctrl, duration=1.0, x0=X0, reference=TRACK)
    assert_oracles(first, muhammad, lambda: ctrl, [0], duration=1.0, x0=X0, reference=TRACK)


@pytest.mark.parametrize("interpolation", ["nearest", "linear"])
def test_scheduled_controller_agrees(muhammad, interpolation):
    """The gain-scheduled controller (nearest design or bilinear between designs) on two
    robots, one far from upright and turning back fast, recorded every 7th tick: engine =
    scalar oracles (engine_oracles.Scheduled)."""
    def make():
        return build_controller(muhammad, {"kind": "scheduled",
                                           "interpolation": interpolation}, 1e-3)

    x0 = np.array([X0, [0.0, 0.0, 0.0, 0.0, 0.4, -1.0]])
    kw = dict(duration=1.0, x0=x0, reference=TRACK, record_every=7)
    res = simulate(muhammad, make(), **kw)
    assert_oracles(res, muhammad, make, [0, 1], **kw)


def test_batch_params_disturbances_delay_torque_lag_and_falls(muhammad):
    """Six robots of different mass on different slopes, a per-robot push and a step on
    the left wheel, a lagged torque limit, three ticks of delay, three substeps, one robot
    starting beyond the fall limit and one falling: engine = scalar oracles for the robots
    that balance, fall and start fallen."""
    def make():
        return build_controller(muhammad, {"kind": "conventional"}, 2e-3)

    n = 6
    params = varied_params(muhammad.param_vector(), mass_scale=np.linspace(1, 2, n),
                           slope=np.linspace(0.0, 0.05, n))
    x0 = np.zeros((n, 6))
    x0[:, 4] = np.linspace(-0.3, 0.3, n)
    x0[-1, 4] = 1.5          # starts beyond the fall limit
    x0[-2, 4] = 1.2          # falls during the run
    dist = [force_pulse(start=0.5, duration=0.1, force=np.linspace(-20, 20, n)),
            force_step(start=1.0, force=3.0, on="left")]

    def act():
        return TorqueActuator(torque_limit=4.0, time_constant=0.01)

    kw = dict(duration=1.2, x0=x0, params=params, disturbances=dist, delay_ticks=3,
              substeps=3, fall_limit=math.radians(75))
    res = simulate(muhammad, make(), actuator=act(), **kw)
    assert "fallen" in res.status and res.status[-1] == "fallen"
    assert res.status[0] == "ok" and res.status[-2] == "fallen"
    assert_oracles(res, muhammad, make, [0, 3, 4, 5], make_actuator=act, **kw)


@pytest.mark.parametrize("gains", ["PD_4_40", "adaptive_tuned", "PID"])
def test_pid_family_with_pwm_driver_agrees(arduino, gains):
    """The Arduino adaptive-PD robot's PID family through an unquantised PWM driver on a
    sagging 11.5 V battery with a 0.3 V dead zone (wide enough that the balancing commands
    fall in it at times: a dead zone of half that width fails here), two robots, a speed
    and heading reference: engine = scalar oracles."""
    def make():
        return build_controller(arduino, {"kind": "pid", "gains": gains}, 1e-2)

    def act():
        return PWMMotorDriver(nominal_voltage=12.0, battery_voltage=11.5,
                              internal_resistance=0.3, pwm_bits=None, deadzone=0.3)

    x0 = np.array([[0.0, 0.0, 0.0, 0.0, 0.05, 0.0], [0.0, 0.2, 0.1, 0.0, -0.08, 0.3]])
    ref = np.array([0.0, 0.3, 0.2, 0.0, 0.0, 0.0])
    kw = dict(duration=1.0, x0=x0, reference=ref)
    res = simulate(arduino, make(), actuator=act(), **kw)
    assert_oracles(res, arduino, make, [0, 1], make_actuator=act, **kw)


def test_pid_si_immediate_rate_and_loops_agree(muhammad):
    """SI PID with rate derivative, immediate indexing, speed and yaw loops: engine =
    scalar oracles. The compiled engine keeps the law's state in its own arrays: the
    controller object is only reset (no private attributes are written back), so a second
    run starts from the same state."""
    cfg = {"kind": "pid", "gains": {"kp": 60.0, "ki": 5.0, "kd": 4.0}, "units": "si",
           "output_limit": 8.0, "speed_loop": {"kp": 0.2, "ki": 0.05, "error_limit": 0.5,
                                               "tilt_limit": 0.2},
           "yaw_loop": {"kp": 2.0, "kd": 0.5}, "derivative": "rate", "indexing": "immediate"}
    ctrl = build_controller(muhammad, cfg, 1e-3)
    assert isinstance(ctrl, PIDBalanceController)
    ref = np.array([0.0, 0.5, 0.3, 0.0, 0.0, 0.0])
    kw = dict(duration=1.5, x0=[0, 0, 0, 0, 0.1, 0], reference=ref)
    a = simulate(muhammad, ctrl, **kw)
    assert a.kernel == "compiled"
    assert_oracles(a, muhammad, lambda: build_controller(muhammad, cfg, 1e-3), [0], **kw)
    again = simulate(muhammad, ctrl, **kw)
    np.testing.assert_array_equal(again.states, a.states)


# ------------------------------------------------------------------ dispatch and fallback
class UserController(Controller):
    kind = "user"

    def step(self, t, observation, reference):
        return np.zeros((self.batch, 2))


def test_dispatch_picks_compiled_when_possible_plain_otherwise(muhammad):
    """The result records which kernel ran: the tick kernel for every built-in law (ideal
    sensing or sensors), the tick kernel with the controller called in Python for a
    controller without a compiled law."""
    ctrl = build_controller(muhammad, {"kind": "conventional"}, 1e-3)
    assert codes.why_not(muhammad, ctrl) is None
    assert "UserController" in codes.why_not(muhammad, UserController(dt=1e-3))
    assert codes.why_not(muhammad, ctrl, sensors=[Gyro(rate_hz=None)]) is None
    assert simulate(muhammad, UserController(dt=1e-3), duration=0.01,
                    x0=X0).kernel == "compiled+python controller"
    assert simulate(muhammad, ctrl, duration=0.01, x0=X0).kernel == "compiled"
    assert simulate(muhammad, ctrl, duration=0.01, x0=X0,
                    sensors=[Gyro(rate_hz=None)]).kernel == "compiled"
    assert simulate(muhammad, ctrl, duration=0.01, x0=X0, delay_ticks=1).kernel == "compiled"


def test_plain_path_is_the_same_laws_with_the_jit_disabled():
    """NUMBA_DISABLE_JIT=1 runs the same kernel functions as plain Python (for debugging):
    same result as the compiled run to the compiled bound (fastmath only changes
    rounding)."""
    code = """
import math, numpy as np
from twipkit.model import load_model
from twipkit.control.factory import build_controller
from twipkit.sim.engine import simulate
from twipkit.sim.sensors import Gyro, WheelEncoders, Accelerometer
from twipkit.estimation.complementary import ComplementaryEstimator
m = load_model("muhammad2013")
c = build_controller(m, {"kind": "conventional"}, 5e-3)
sensors = [Gyro(rate_hz=None, noise_std=0.01, seed=1),
           Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.02, seed=2),
           WheelEncoders(rate_hz=None, counts_per_rev=1024)]
est = ComplementaryEstimator.from_params(m.params, dt=5e-3, a=0.98)
r = simulate(m, c, duration=0.05, x0=[0, 0, 0, 0, 0.1, 0], sensors=sensors, estimator=est)
print(r.kernel, repr(float(r.states[0, -1, 4])))
"""
    import os

    # the two interpreters side by side (each takes seconds to start)
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ, NUMBA_DISABLE_JIT=jit))
             for jit in ("0", "1")]
    outs = []
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr
        outs.append(stdout.split())
    assert outs[0][0] == outs[1][0] == "compiled"
    assert abs(float(outs[0][1]) - float(outs[1][1])) <= RTOL * 1.0


def test_bad_backend_is_an_error(muhammad):
    """The compiled engine is the only one: the numpy loop's name is refused, with the way
    to run the engine as plain Python instead."""
    from twipkit.errors import SimulationError

    ctrl = build_controller(muhammad, {"kind": "conventional"}, 1e-3)
    with pytest.raises(SimulationError, match="backend must be 'auto'"):
        simulate(muhammad, ctrl, duration=0.01, x0=X0, backend="gpu")
    with pytest.raises(SimulationError, match="NUMBA_DISABLE_JIT=1"):
        simulate(muhammad, ctrl, duration=0.01, x0=X0, backend="python")
    assert simulate(muhammad, ctrl, duration=0.01, x0=X0, backend="auto").kernel == \
        "compiled"


# ------------------------------------------------------------------ the plant's SIMD lanes
def test_polynomial_sincos_matches_libm():
    """The kernels' branch-free sin/cos (fdlibm polynomials, Cody-Waite reduction): within
    1.2e-16 of libm for |x| <= 20 rad (fall limits, headings), 1e-15 up to 1e5 rad; not
    finite for non-finite input, so a diverging robot is still caught."""
    from numba import njit

    f = njit(lambda x: compiled._sincos(x))
    for xs, bound in ((np.linspace(-20.0, 20.0, 20001), 1.2e-16),
                      (np.linspace(-1e5, 1e5, 2001), 1e-15)):
        got = np.array([f(x) for x in xs])
        assert np.max(np.abs(got[:, 0] - np.sin(xs))) <= bound
        assert np.max(np.abs(got[:, 1] - np.cos(xs))) <= bound
    for bad in (math.nan, math.inf, -math.inf):
        assert not any(math.isfinite(v) for v in f(bad))


def test_blocks_of_lanes_agree_batch_params_slope_limit_falls(muhammad):
    """70 robots: two full blocks of 32 lanes (the SIMD loop) and a block of 6 (its scalar
    remainder), per-robot mass and slope, a torque limit, one robot starting beyond the fall
    limit and some falling, a shared callable reference (tabulated): the scalar oracles'
    result for a robot of each block, one starting fallen and one that falls."""
    ctrl = build_controller(muhammad, {"kind": "conventional"}, 1e-3)
    n = 70
    rng = np.random.default_rng(5)
    params = varied_params(muhammad.param_vector(), mass_scale=rng.uniform(0.7, 1.5, n),
                           slope=np.where(np.arange(n) % 3 == 0, 0.0, rng.uniform(-0.05, 0.05, n)))
    x0 = np.zeros((n, 6))
    x0[:, 4] = rng.uniform(-0.5, 0.5, n)
    x0[:, 5] = rng.uniform(-1.0, 1.0, n)
    x0[3, 4] = 1.5                # starts beyond the fall limit
    x0[40:44, 4] = 1.1            # fall during the run
    act = TorqueActuator(torque_limit=6.0)
    kw = dict(duration=1.5, x0=x0, params=params, record_every=7,
              reference=lambda t: np.array([0.5 * t, 0.5, 0.1 * t, 0.1, 0.0, 0.0]),
              fall_limit=math.radians(75))
    a = simulate(muhammad, ctrl, actuator=act, **kw)
    assert a.kernel == "compiled"
    assert a.status[3] == "fallen" and a.end_time[3] == 0.0
    assert "fallen" in a.status[40:44] and "ok" in a.status
    fell = 40 + [a.status[i] for i in range(40, 44)].index("fallen")
    assert_oracles(a, muhammad, lambda: ctrl, [3, fell, 45, 69],
                   make_actuator=lambda: TorqueActuator(torque_limit=6.0), **kw)


def test_voltage_inputs_and_a_ramp_per_robot_agree(arduino):
    """A motor-voltage robot under state feedback (voltages turned into wheel torques in the
    plant's lanes), a per-robot RampReference, one block (run without a thread launch): the
    scalar oracles' result for the first and last robot."""
    ctrl = build_controller(arduino, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}},
                            1e-2)
    n = 5
    start = np.zeros((n, 6))
    rate = np.zeros((n, 6))
    rate[:, 0] = np.linspace(0.0, 0.4, n)
    start[:, 1] = rate[:, 0]
    x0 = np.zeros((n, 6))
    x0[:, 4] = np.linspace(-0.1, 0.1, n)
    ramp = compiled.RampReference(start, rate)
    a = simulate(arduino, ctrl, duration=2.0, x0=x0, reference=ramp)
    assert a.kernel == "compiled"
    assert_oracles(a, arduino, lambda: ctrl, [0, n - 1], duration=2.0, x0=x0,
                   reference=ramp)


def test_a_robots_numbers_do_not_depend_on_its_place_in_the_batch(muhammad):
    """A batch of 40 (a full block of 32 lanes and a partial one), some robots falling,
    under a torque limit: robots in the first, last and partial blocks' lanes run alone
    give the same numbers, bit for bit (each lane's arithmetic is its own; SIMD or the
    scalar remainder loop, in one thread or another)."""
    ctrl = build_controller(muhammad, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0,
                                                      "psi": 1.0}}, 1e-3)
    x0 = np.zeros((40, 6))
    x0[:, 4] = np.linspace(-1.3, 1.3, 40)
    x0[:, 1] = np.linspace(-0.5, 0.5, 40)

    def run(x):
        return simulate(muhammad, ctrl, duration=0.2, x0=x, reference=[0, 0.2, 0, 0, 0, 0],
                        actuator=TorqueActuator(torque_limit=5.0))

    batch = run(x0)
    assert "fallen" in batch.status and "ok" in batch.status
    for i in (0, 1, 20, 31, 32, 39):
        alone = run(x0[i])
        np.testing.assert_array_equal(alone.states[0], batch.states[i])
        np.testing.assert_array_equal(alone.commands[0], batch.commands[i])
        assert alone.end_time[0] == batch.end_time[i]
        assert alone.status[0] == batch.status[i]
