"""Conformance of the compiled engine: a generated matrix of controller x estimator x
actuator x sensor combinations (small batch, short run) against readable scalar oracles of
every law (tests/engine_oracles.py), so a law that drifts fails by its name; every example
file through the scenario runner against the same oracles; the law-code table against every
law class's parameters; and the scalar laws' oracles."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from tests import engine_oracles
from twipkit.control.factory import build_controller, build_estimator
from twipkit.control.playback import CommandPlayback
from twipkit.model import load_model
from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator
from twipkit.sim.disturbances import force_pulse, varied_params
from twipkit.sim.engine import laws, simulate
from twipkit.sim.engine import layout as L
from twipkit.sim.engine.run import why_not
from twipkit.sim.sensors import Accelerometer, Gyro, TiltSensor, WheelEncoders

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# The engine and the scalar oracles (tests/engine_oracles.py) do the same arithmetic in
# different orders (fused multiply-adds, the hoisted model constants, numpy's vs libm's
# sin/cos): 1e-15 relative per operation, which over these short stable runs stays below 1e-11
# of each signal's size (measured: up to 1e-13). 1e-9 leaves room for the loops' growth; a
# wrong law is off by orders more. Encoders quantise: a reading a rounding away from a count
# edge could differ by one count (never observed in these runs: the bound holds as it is).
ORACLE_RTOL = 1e-9


def assert_oracle(res, ref, robot, what, every=1):
    """Robot ``robot`` of the engine's run equals the oracle's run of it, signal by signal
    (engine_oracles.compare), and the run took the compiled engine."""
    assert res.kernel.startswith("compiled"), (what, res.kernel)
    engine_oracles.compare(res, ref, robot, what, ORACLE_RTOL, every)


@pytest.fixture(scope="module")
def arduino():
    return load_model("arduino_pd")


# ------------------------------------------------------------------ the generated matrix
CONTROLLERS = {
    "lqr": {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}},
    "lqr-integral": {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0,
                                          "integral_x": 0.5}, "integral": ["x"]},
    "scheduled-nearest": {"kind": "scheduled", "interpolation": "nearest"},
    "scheduled-linear": {"kind": "scheduled", "interpolation": "linear"},
    "pid": {"kind": "pid", "gains": {"kp": 60.0, "ki": 20.0, "kd": 6.0}, "units": "si",
            "speed_loop": {"kp": 0.05, "ki": 0.01, "error_limit": 1.0, "tilt_limit": 0.1},
            "yaw_loop": {"kp": 2.0, "kd": 0.5}, "derivative": "rate"},
    "playback": None,
}
ESTIMATORS = {
    "ideal": None,
    "complementary": {"kind": "complementary", "a": 0.98},
    "direct-tilt": {"kind": "direct", "tilt_source": "tilt"},
    "kalman": {"kind": "kalman", "gyro_variance": 1e-5, "bias_walk": 1e-6,
               "angle_variance": 1e-3},
    "observer": {"kind": "observer",
                 "process": {"x": 1e-8, "v": 1e-6, "psi": 1e-8, "psi_dot": 1e-6,
                             "phi": 1e-8, "phi_dot": 1e-5},
                 "measurement": {"x": 1e-8, "psi": 1e-6, "phi_dot": 1e-5, "phi": 1e-4,
                                 "psi_dot": 1e-5}},
}
def _sensors(estimator: str, rate_hz: float | None, per_robot: bool):
    seeds = (lambda s: [s, s + 10]) if per_robot else (lambda s: s)
    out = [Accelerometer(rate_hz=rate_hz, mount_height=0.15, noise_std=0.02, bias=0.01,
                         seed=seeds(1)),
           Gyro(rate_hz=rate_hz, noise_density=1e-3, bias=0.003, bias_random_walk=1e-3,
                bandwidth_hz=80.0, range=10.0, seed=seeds(2)),
           WheelEncoders(rate_hz=rate_hz, counts_per_rev=2048)]
    if estimator in ("direct-tilt", "observer"):
        out.append(TiltSensor(rate_hz=rate_hz, resolution=math.radians(0.05),
                              bandwidth_hz=125.0, range=math.radians(30.0), seed=seeds(3)))
        out = [s for s in out if s.name != "accelerometer"]
    return out


def _controller(model, name, dt):
    if name == "playback":
        rng = np.random.default_rng(7)
        return CommandPlayback(rng.uniform(-2.0, 2.0, size=(60, 2)), dt=dt)
    return build_controller(model, CONTROLLERS[name], dt)


@pytest.mark.parametrize("indexing", ["paper", "immediate"])
@pytest.mark.parametrize("anti_windup", ["conditional", "none"])
def test_pid_anti_windup_options_compile(model, anti_windup, indexing):
    """The balance and speed PIDs with and without conditional integration, both
    indexings, the derivative on the measured rate, driven into saturation by a speed
    request: engine = scalar oracles (engine_oracles.PID), and the option changes the run
    (so the kernel does not ignore it)."""
    from twipkit.control import pid

    dt = 0.005

    def ctrl(aw):
        return pid.PIDBalanceController(
            dt=dt, balance=pid.PIDGains(kp=60.0, ki=40.0, kd=6.0),
            units=pid.ControllerUnits.si(output_limit=2.0),
            speed_loop=pid.SpeedLoop(kp=0.2, ki=0.5, error_limit=1.0, tilt_limit=0.03),
            derivative="rate", indexing=indexing, anti_windup=aw)

    kw = dict(duration=0.4, x0=[0, 0, 0, 0, 0.1, 0], reference=[0, 1.0, 0, 0, 0, 0])
    res = simulate(model, ctrl(anti_windup), **kw)
    assert_oracle(res, engine_oracles.run(model, ctrl(anti_windup), **kw), 0,
                  f"pid anti_windup {anti_windup} {indexing}")
    other = simulate(model, ctrl("none" if anti_windup == "conditional" else "conditional"),
                     **kw)
    assert np.max(np.abs(other.commands - res.commands)) > 1e-6


@pytest.mark.parametrize("rate_hz", [None, 100.0])
@pytest.mark.parametrize("per_robot", [False, True])
def test_matrix_sensor_rates_and_streams(model, rate_hz, per_robot):
    """Sensors every tick or every second tick; one noise stream for the batch (each draw
    one value per robot, robot after robot) or one per robot: engine = scalar oracles,
    each robot's noise drawn as the stream contract says."""
    dt = 0.005
    x0 = np.array([[0, 0, 0, 0, 0.05, 0], [0, 0, 0, 0, -0.05, 0]])

    def parts():
        sensors = _sensors("complementary", rate_hz, per_robot)
        est = build_estimator(model, ESTIMATORS["complementary"], dt,
                              tuple(k for s in sensors for k in s.keys))
        return _controller(model, "lqr", dt), sensors, est

    ctrl, sensors, est = parts()
    res = simulate(model, ctrl, duration=0.2, x0=x0, sensors=sensors, estimator=est)
    for i in range(2):
        ctrl, sensors, est = parts()
        want = engine_oracles.run(model, ctrl, duration=0.2, x0=x0[i], sensors=sensors,
                                  estimator_obj=est, robot=i, batch=2)
        assert_oracle(res, want, i, f"rate {rate_hz} per_robot {per_robot}, robot {i}")
    # the two robots' noise differs (a stream is not read twice)
    assert np.max(np.abs(np.diff(res.measurements["gyro_pitch"], axis=0))) > 1e-6


QPARAM = {"kind": "qparam", "outputs": ["x", "phi"], "q": "scalar", "overshoot": 10.0,
          "settling": 2.0, "observer_poles": [-30.0, -40.0, -50.0, -60.0]}


@pytest.mark.parametrize("linear", [False, True])
def test_qparam_controller_and_linear_plant_compile(linear):
    """The Q-parameterised controller (a discrete LTI filter) on the nonlinear robot and
    on its published linear model, with a push: it runs compiled, balances, and equals the
    scalar oracles (engine_oracles.LTI on the model's own state derivative)."""
    model = load_model("muhammad2013")
    plant = load_model(model.linearize()) if linear else model
    kw = dict(duration=0.5, x0=[0, 0, 0, 0, 0.05, 0],
              disturbances=[force_pulse(start=0.1, duration=0.05, force=10.0)])
    res = simulate(plant, build_controller(model, QPARAM, 0.005), **kw)
    assert res.status == ("ok",)
    assert_oracle(res, engine_oracles.run(plant, build_controller(model, QPARAM, 0.005),
                                          **kw), 0, f"qparam on {type(plant).__name__}")


def test_sensor_faster_than_the_controller_is_sampled_between_ticks(model):
    """A 1 kHz IMU under a 200 Hz loop (1 ms substeps): the held reading the controller
    gets is the latest sample (decimation), taken at the tick, and the gyro's bias walks
    once per 1 ms sample: five steps per tick. The oracle: the bias at tick k is the walk's
    scale times the sum of the first normal of samples 1 .. 5k of the gyro's stream (the
    sensors' docstring), from tests/engine_oracles.Philox (the Python Philox4x32-10); a
    200 Hz gyro with the same seed takes samples 1 .. k at its own scale."""
    dt = 0.005
    walk = 0.1
    gyro = Gyro(rate_hz=1000.0, bias_random_walk=walk, seed=5)
    res = simulate(model, _controller(model, "lqr", dt), duration=0.1,
                   x0=[0, 0, 0, 0, 0.05, 0], sensors=[gyro], substeps=5)
    assert res.kernel == "compiled"
    slow = simulate(model, _controller(model, "lqr", dt), duration=0.1,
                    x0=[0, 0, 0, 0, 0.05, 0], substeps=5,
                    sensors=[Gyro(rate_hz=200.0, bias_random_walk=walk, seed=5)])
    stream = engine_oracles.Philox(5, engine_oracles.STREAMS["Gyro"], 0)
    z0 = []
    for j in range(5 * len(res.t)):
        stream.draw(j)
        z0.append(stream.normals[0])
    for result, per_tick, period in ((res, 5, 1e-3), (slow, 1, 5e-3)):
        err = result.measurements["gyro_pitch"][0] - result.states[0, :, L.PHI_DOT]
        want = [walk * math.sqrt(period) * sum(z0[1:per_tick * k + 1])
                for k in range(len(result.t))]
        # rounding only: a sum of up to 100 steps of ~3e-3 and rates of ~1 rad/s
        np.testing.assert_allclose(err, want, rtol=0, atol=1e-12)


def test_compiled_runs_repeat_bit_for_bit_and_per_robot_streams_ignore_the_batch(model):
    dt = 0.005

    def run(x0, seeds):
        sensors = [Gyro(rate_hz=None, noise_std=0.01, bias_random_walk=0.01, seed=seeds),
                   Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05,
                                 seed=[s + 100 for s in seeds]),
                   WheelEncoders(rate_hz=None, counts_per_rev=1024)]
        est = build_estimator(model, ESTIMATORS["complementary"], dt,
                              tuple(k for s in sensors for k in s.keys))
        return simulate(model, _controller(model, "lqr", dt), duration=0.3, x0=x0,
                        sensors=sensors, estimator=est)

    x3 = np.array([[0, 0, 0, 0, a, 0] for a in (0.05, -0.02, 0.1)])
    a, b = run(x3, [1, 2, 3]), run(x3, [1, 2, 3])
    np.testing.assert_array_equal(a.states, b.states)
    alone = run(x3[2], [3])
    np.testing.assert_array_equal(alone.states[0], a.states[2])
    np.testing.assert_array_equal(alone.measurements["gyro_pitch"][0],
                                  a.measurements["gyro_pitch"][2])


def test_every_example_takes_the_compiled_engine_and_agrees():
    """Every example scenario, shortened to 0.3 s, runs compiled and equals the scalar
    oracles' run of its first and last robot under the same laws (the scenario's own
    controller, sensors with their noise streams, estimator, actuator, disturbances,
    reference and parameters, as the assembly builds them); a scenario with a ``[course]``
    too, its path follower compiled in the tick loop ("compiled", not a Python part) and
    checked against its own oracle (engine_oracles.PurePursuit)."""
    from twipkit.config.assembly import assemble
    from twipkit.sim import scenario as sc
    from twipkit.sim.course import CourseFollower

    ran = 0
    for path in sorted(EXAMPLES.glob("*.toml")):
        try:
            scenario = sc.load_scenario(path)
        except Exception:   # a sweep file, not a scenario
            continue
        short = dataclasses.replace(scenario, duration=min(scenario.duration, 0.3))
        res = assemble(short).simulate()
        if "[course]" in path.read_text(encoding="utf-8"):
            assert res.kernel == "compiled", path.name
        n = res.states.shape[0]
        for i in sorted({0, n - 1}):
            inp = assemble(short)       # fresh law objects (a path follower holds state)
            follower = None
            if isinstance(inp.reference, CourseFollower):
                follower, inp = engine_oracles.PurePursuit(inp.reference), \
                    dataclasses.replace(inp, reference=None)
            x0 = np.asarray(inp.x0, dtype=float).reshape(-1, 6)
            params = None if inp.params is None else np.asarray(inp.params).reshape(-1, 19)
            want = engine_oracles.run(
                inp.model, inp.controller, duration=inp.duration,
                x0=x0[i if x0.shape[0] > 1 else 0],
                params=None if params is None else params[i if params.shape[0] > 1 else 0],
                reference=inp.reference, substeps=inp.substeps,
                delay_ticks=inp.delay_ticks, actuator=inp.actuator,
                sensors=list(inp.sensors.values()) or None, estimator_obj=inp.estimator,
                disturbances=inp.disturbances, fall_limit=inp.fall_limit, robot=i,
                batch=n, follower=follower)
            assert_oracle(res, want, i, f"{path.name}, robot {i}", inp.record_every)
        ran += 1
    assert ran >= 8


def test_why_not_names_the_law(model):
    from twipkit.control.base import Controller

    class Mine(Controller):
        def step(self, t, observation, reference):
            return np.zeros((self.batch, 2))

    assert "Mine" in why_not(model, Mine(dt=0.01))
    res = simulate(model, Mine(dt=0.01), duration=0.02, x0=np.zeros(6))
    assert res.kernel == "compiled+python controller"
    assert why_not(model, _controller(model, "lqr", 0.01),
                   sensors=[Gyro(rate_hz=None)]) is None


# ------------------------------------------------------------------ scalar oracles
def test_accelerometer_law_oracle():
    """At rest tilted forward by phi the specific force is (-g sin phi, g cos phi)
    (docs/internal-contracts.md), plus the bias; with phi'' the sensor point accelerates
    tangentially, along the body's own forward axis, by h phi''."""
    c = np.zeros(L.SC_WIDTH)
    c[L.ACC_HEIGHT], c[L.ACC_BIAS_F], c[L.ACC_BIAS_U], c[L.ACC_RANGE] = 0.2, 0.1, -0.1, 1e9
    phi, g = 0.3, 9.81
    x = np.array([0, 0, 0, 0, phi, 0.0])
    f, u = laws.accelerometer(x, np.zeros(8), c, g, 0.0, 0.0, 0.0, 0.0)
    assert f == pytest.approx(-g * math.sin(phi) + 0.1, abs=1e-12)
    assert u == pytest.approx(g * math.cos(phi) - 0.1, abs=1e-12)
    xdot = np.zeros(8)
    xdot[L.PHI_DOT] = 2.0
    f2, _ = laws.accelerometer(x, xdot, c, g, 0.0, 0.0, 0.0, 0.0)
    # a point h above the pivot turning at phi'' accelerates h phi'' perpendicular to the
    # body's long axis, i.e. along its forward axis
    assert f2 - f == pytest.approx(0.2 * 2.0, abs=1e-12)


def test_lowpass_law_oracle():
    """A first-order low-pass fed a ramp u = t settles to the lag t - tau exactly (the
    discretisation is exact for inputs linear between samples)."""
    st = np.zeros((4, 1))      # (the state one row per field, layout.SS_*)
    tau, y = 0.02, 0.0
    for k in range(400):
        t = k * 0.001
        y = laws.lowpass(t, t, st, 0, 0, tau)
    assert y == pytest.approx(0.399 - tau * (1 - math.exp(-0.399 / tau)), abs=1e-12)


def test_lowpass_without_a_time_constant_is_its_input_and_keeps_no_state():
    """tau = 0: no low-pass, the input as it is; the state is neither read (a primed state
    with another value would change y) nor written (laws.lowpass's docstring)."""
    st = np.full((4, 2), 7.0)       # primed (row 3 nonzero), y = u = t = 7
    assert laws.lowpass(0.5, 1.25, st, 1, 0, 0.0) == 1.25
    assert np.all(st == 7.0)


def test_encoder_law_oracle():
    q = 2 * math.pi / 1024
    left, right = laws.encoders(np.array([0.05, 0, 0.01, 0, 0.02, 0]), q, 0.1, 0.2)
    true_left = (0.05 - 0.2 * 0.01) / 0.1 - 0.02
    true_right = (0.05 + 0.2 * 0.01) / 0.1 - 0.02
    assert left == math.floor(true_left / q) * q
    assert right == math.floor(true_right / q) * q


def test_due_law_oracle():
    """A 100 Hz sensor offered 1 kHz points samples at every tenth, starting at the first."""
    nd = -math.inf
    taken = []
    for k in range(35):
        now, nd = laws.due(k * 0.001, nd, 0.01)
        if now:
            taken.append(k)
    assert taken == [0, 10, 20, 30]


# ------------------------------------------------------------------ the law-code table
def _fields(cls):
    """A law class's options: its constructor's parameters (a dataclass: its fields)."""
    import inspect

    if dataclasses.is_dataclass(cls):
        return {f.name for f in dataclasses.fields(cls) if f.init}
    sig = inspect.signature(cls.__init__)
    return {name for name, p in sig.parameters.items() if name != "self"}


def test_every_law_option_is_mapped_into_the_kernel_or_declared_inert():
    """Every parameter of every law class (and of the option types they take: gains,
    loops, designs) is either mapped into the kernel's arrays or listed, with its reason,
    as not affecting the tick law; a new option fails here until the engine runs it."""
    from twipkit.sim.engine.codes import LAWS

    for law in LAWS:
        cls = law.resolve()
        fields = _fields(cls)
        declared = set(law.mapped) | set(law.inert)
        assert fields - declared == set(), (law.cls, "not mapped nor inert",
                                            sorted(fields - declared))
        assert declared - fields == set(), (law.cls, "declared but not a parameter",
                                            sorted(declared - fields))


def test_every_law_class_is_in_the_table():
    """Every concrete controller, estimator, sensor and actuator class twipkit defines is
    in the law-code table (so why_not accepts it) or is a base class."""
    import importlib
    import inspect

    from twipkit.control.base import Controller
    from twipkit.estimation.base import Estimator
    from twipkit.sim.actuators import Actuator
    from twipkit.sim.engine.codes import LAWS
    from twipkit.sim.sensors import Sensor

    known = {law.resolve() for law in LAWS}
    bases = {Controller, Estimator, Sensor}
    for module in ("twipkit.control.state_feedback", "twipkit.control.scheduled",
                   "twipkit.control.pid", "twipkit.control.youla", "twipkit.control.playback",
                   "twipkit.estimation.complementary", "twipkit.estimation.kalman",
                   "twipkit.estimation.direct", "twipkit.sim.sensors",
                   "twipkit.sim.actuators"):
        for _, cls in inspect.getmembers(importlib.import_module(module), inspect.isclass):
            if cls.__module__ != module or cls in bases:
                continue
            if issubclass(cls, (Controller, Estimator, Sensor, Actuator)):
                # TiltOdometryEstimator is the shared base of the tilt-filter estimators
                assert cls in known, f"{module}.{cls.__name__} is not in the law table"


def test_fast_sensor_readout_latest_and_mean_oracle(model):
    """A 1 kHz gyro and encoders under a 200 Hz tick, open loop (the readings do not act
    on the plant): the oracle is the same run at a 1 kHz tick with the same 1 ms
    substeps, whose readings are every sample. ``latest`` reads the sample at the tick;
    ``mean`` the mean of the five samples in (t_{k-1}, t_k] (the first tick: the sample
    at 0)."""
    rng = np.random.default_rng(3)
    table = np.repeat(rng.uniform(-0.5, 0.5, size=(1, 12, 2)), 5, axis=1)

    def run(dt, readout, table):
        sensors = [Gyro(rate_hz=1000.0, bandwidth_hz=100.0, readout=readout),
                   WheelEncoders(rate_hz=1000.0, counts_per_rev=4096, readout=readout)]
        return simulate(model, CommandPlayback(table, dt=dt), duration=0.05,
                        x0=[0, 0, 0, 0, 0.02, 0], sensors=sensors,
                        substeps=round(dt / 1e-3))

    fine = run(0.001, "latest", table)
    coarse = table[:, ::5]
    latest, mean = run(0.005, "latest", coarse), run(0.005, "mean", coarse)
    assert latest.kernel == mean.kernel == "compiled"
    # the same RK4 substeps under the same held commands: the states agree to rounding
    # (t = k dt is computed from different dt, so a substep time may differ by an ulp;
    # nothing else does); 1e-13 on states of size 0.1 leaves that rounding room
    np.testing.assert_allclose(latest.states[0], fine.states[0, ::5], atol=1e-13)
    for key in ("gyro_pitch", "gyro_yaw", "wheel_left", "wheel_right"):
        samples = fine.measurements[key][0]
        np.testing.assert_allclose(latest.measurements[key][0], samples[::5], atol=1e-12,
                                   err_msg=key)
        want = [samples[0]] + [samples[5 * k - 4:5 * k + 1].mean() for k in
                               range(1, len(latest.t))]
        np.testing.assert_allclose(mean.measurements[key][0], want, atol=1e-12,
                                   err_msg=key)
    assert np.max(np.abs(mean.measurements["gyro_pitch"] -
                         latest.measurements["gyro_pitch"])) > 1e-4


# ------------------------------------------------------------------ against the scalar oracles
# tests/engine_oracles.py: every law written again, readable and scalar, for these tests only
# (ORACLE_RTOL and assert_oracle at the top of this file).


def _oracle_sensors(estimator, rate_hz, readout="latest"):
    """Noisy sensors with one stream per robot (so each robot's oracle draws its own)."""
    out = [Accelerometer(rate_hz=rate_hz, mount_height=0.15, noise_std=0.02, bias=0.01,
                         seed=[1, 11], readout=readout),
           Gyro(rate_hz=rate_hz, noise_density=1e-3, bias=0.003, bias_random_walk=1e-3,
                bandwidth_hz=80.0, range=10.0, seed=[2, 12], readout=readout),
           WheelEncoders(rate_hz=rate_hz, counts_per_rev=2048, readout=readout)]
    if estimator in ("direct-tilt", "observer"):
        out.append(TiltSensor(rate_hz=rate_hz, resolution=math.radians(0.05),
                              bandwidth_hz=125.0, range=math.radians(30.0), seed=[3, 13],
                              readout=readout))
        out = [s for s in out if s.name != "accelerometer"]
    return out


ORACLE_ACTUATORS = {
    "ideal": lambda: None,
    "torque-limit": lambda: TorqueActuator(torque_limit=3.0),
    "torque-lag": lambda: TorqueActuator(torque_limit=15.0, time_constant=0.005),
}


@pytest.mark.parametrize("actuator", list(ORACLE_ACTUATORS))
@pytest.mark.parametrize("estimator", list(ESTIMATORS))
@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_oracle_matrix(model, controller, estimator, actuator):
    """Two robots (different tilt and mass), 0.1 s at 200 Hz with a push and a reference:
    every recorded signal of the engine equals the scalar oracles' run of each robot."""
    dt = 0.005
    what = f"{controller} x {estimator} x {actuator}"
    x0 = np.array([[0, 0, 0, 0, 0.08, 0], [0.01, 0.1, 0.02, 0, -0.05, 0.1]])
    params = varied_params(model.param_vector(), mass_scale=np.array([1.0, 1.2]))
    ref = [0.05, 0.1, 0.02, 0.0, 0.0, 0.0]
    push = [force_pulse(start=0.02, duration=0.03, force=15.0)]

    def parts():
        sensors = None if estimator == "ideal" else _oracle_sensors(estimator, None)
        keys = () if sensors is None else tuple(k for s in sensors for k in s.keys)
        est = None if estimator == "ideal" else build_estimator(model, ESTIMATORS[estimator],
                                                                dt, keys)
        return (_controller(model, controller, dt), sensors, est,
                ORACLE_ACTUATORS[actuator]())

    ctrl, sensors, est, act = parts()
    res = simulate(model, ctrl, duration=0.1, x0=x0, params=params, sensors=sensors,
                   estimator=est, actuator=act, disturbances=push, reference=ref)
    for i in range(2):
        ctrl, sensors, est, act = parts()
        want = engine_oracles.run(model, ctrl, duration=0.1, x0=x0[i], params=params[i],
                                  sensors=sensors, estimator_obj=est, actuator=act,
                                  disturbances=push, reference=ref, robot=i)
        assert_oracle(res, want, i, f"{what}, robot {i}")


@pytest.mark.parametrize("decay", ["brake", "coast"])
@pytest.mark.parametrize("gains", ["P", "PD_7_20", "PID", "adaptive_tuned"])
@pytest.mark.parametrize("estimator", ["ideal", "complementary"])
def test_oracle_pwm_driver(arduino, gains, decay, estimator):
    """The PWM driver (8-bit duty, a 7.0 V battery for a 7.4 V nominal one, sag through
    0.3 ohm, 0.2 V dead zone, brake or coast decay) on the Arduino adaptive-PD robot under
    the PID family (the paper's gain sets, the two-level switch of adaptive_tuned), with
    ideal sensing or a complementary filter: engine = scalar oracles."""
    dt = 0.01

    def parts():
        sensors = est = None
        if estimator != "ideal":
            sensors = _oracle_sensors("complementary", None)
            est = build_estimator(arduino, ESTIMATORS["complementary"], dt,
                                  tuple(k for s in sensors for k in s.keys))
        act = PWMMotorDriver(nominal_voltage=7.4, battery_voltage=7.0,
                             internal_resistance=0.3, pwm_bits=8, deadzone=0.2, decay=decay)
        ctrl = build_controller(arduino, {"kind": "pid", "gains": gains,
                                          "battery_voltage": 7.4}, dt)
        return ctrl, sensors, est, act

    x0 = np.array([[0, 0, 0, 0, 0.05, 0], [0, 0.2, 0, 0.1, -0.03, 0]])
    ctrl, sensors, est, act = parts()
    res = simulate(arduino, ctrl, duration=0.3, x0=x0, actuator=act, sensors=sensors,
                   estimator=est)
    for i in range(2):
        ctrl, sensors, est, act = parts()
        want = engine_oracles.run(arduino, ctrl, duration=0.3, x0=x0[i], actuator=act,
                                  sensors=sensors, estimator_obj=est, robot=i)
        assert_oracle(res, want, i, f"pid {gains} x {estimator} x pwm {decay}, robot {i}")


@pytest.mark.parametrize("case", ["delay", "fast-latest", "fast-mean", "slow-sensors",
                                  "linear-plant", "anti-windup-none",
                                  "anti-windup-conditional"])
def test_oracle_timing_and_plants(model, case):
    """Computation delay; sensors at 1 kHz under a 200 Hz loop (latest or mean readout)
    and at 100 Hz (held); the Q-parameterised controller on the published linear plant;
    the PID saturating, with and without conditional integration: engine = scalar
    oracles."""
    from twipkit.control import pid

    dt, delay, plant, rate, readout, est_name = 0.005, 0, model, None, "latest", None
    if case == "delay":
        delay = 2
    elif case.startswith("fast"):
        rate, readout, est_name = 1000.0, case.split("-")[1], "complementary"
    elif case == "slow-sensors":
        rate, est_name = 100.0, "kalman"
    elif case == "linear-plant":
        plant = load_model(model.linearize())

    def ctrl_fn():
        if case == "linear-plant":
            return build_controller(model, QPARAM, dt)
        if case.startswith("anti-windup"):
            return pid.PIDBalanceController(
                dt=dt, balance=pid.PIDGains(kp=60.0, ki=40.0, kd=6.0),
                units=pid.ControllerUnits.si(output_limit=2.0),
                speed_loop=pid.SpeedLoop(kp=0.2, ki=0.5, error_limit=1.0, tilt_limit=0.03),
                indexing="immediate", anti_windup=case.split("-")[-1])
        return _controller(model, "lqr-integral", dt)

    def parts():
        sensors = est = None
        if est_name is not None:
            sensors = _oracle_sensors(est_name, rate, readout)
            est = build_estimator(model, ESTIMATORS[est_name], dt,
                                  tuple(k for s in sensors for k in s.keys))
        return ctrl_fn(), sensors, est

    x0 = np.array([[0, 0, 0, 0, 0.06, 0], [0, 0.1, 0, 0, -0.04, 0.2]])
    ref = [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]
    ctrl, sensors, est = parts()
    res = simulate(plant, ctrl, duration=0.2, x0=x0, sensors=sensors, estimator=est,
                   delay_ticks=delay, reference=ref, substeps=5)
    for i in range(2):
        ctrl, sensors, est = parts()
        want = engine_oracles.run(plant, ctrl, duration=0.2, x0=x0[i], sensors=sensors,
                                  estimator_obj=est, delay_ticks=delay, reference=ref,
                                  substeps=5, robot=i)
        assert_oracle(res, want, i, f"{case}, robot {i}")


def test_robots_shared_among_threads_give_the_same_run_bit_for_bit(model, monkeypatch):
    """The tick kernel shares a batch's robots among numba.get_num_threads() threads; each
    robot's run is independent, so one thread or several give identical numbers."""
    from twipkit.sim.engine import kernel

    n = 4 * kernel._MIN_ROBOTS_PER_THREAD + 3
    x0 = np.zeros((n, 6))
    x0[:, 4] = np.linspace(-0.1, 0.1, n)
    dt = 0.005

    def run():
        sensors = _oracle_sensors("complementary", None)
        for s in sensors:
            if isinstance(s.seed, list | tuple):
                s.seed = tuple(range(s.seed[0], s.seed[0] + n))
        est = build_estimator(model, ESTIMATORS["complementary"], dt,
                              tuple(k for s in sensors for k in s.keys))
        return simulate(model, _controller(model, "lqr", dt), duration=0.5, x0=x0,
                        sensors=sensors, estimator=est)

    real, shares = kernel.tick_range, []

    def counting(lo, hi, *args):
        shares.append((lo, hi))
        real(lo, hi, *args)

    monkeypatch.setattr(kernel, "_threads", lambda: 1)
    one = run()
    # three threads whatever the machine (Python threads: numba's count does not limit them)
    monkeypatch.setattr(kernel, "_threads", lambda: 3)
    monkeypatch.setattr(kernel, "tick_range", counting)
    counting.signatures = real.signatures
    many = run()
    # the batch was split, in whole blocks of the tick loop's lanes
    assert {lo for lo, _ in shares} == set(kernel._bounds(n, 3)[:-1])
    assert len({lo for lo, _ in shares}) == 3
    np.testing.assert_array_equal(one.states, many.states)
    np.testing.assert_array_equal(one.measurements["gyro_pitch"],
                                  many.measurements["gyro_pitch"])
