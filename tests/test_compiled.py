"""The compiled fast path (twipkit.sim.compiled) against the plain numpy loop of
twipkit.sim.engine: same SimResult to rounding, fallback without numba, dispatch."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from twipkit.control.base import Controller
from twipkit.control.factory import build_controller
from twipkit.control.pid import PIDBalanceController
from twipkit.model import load_model
from twipkit.sim import compiled
from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator
from twipkit.sim.disturbances import force_pulse, force_step, varied_params
from twipkit.sim.engine import simulate
from twipkit.sim.sensors import Gyro

needs_numba = pytest.mark.skipif(not compiled.NUMBA_AVAILABLE, reason="numba not installed")

# Agreement bound. The compiled kernel uses fused multiply-adds and reciprocal division
# (fastmath without reassociation or nnan/ninf) and libm's sin/cos where numpy uses its own
# SIMD ones: each operation rounds differently at 1e-16 relative. Through a stable closed
# loop these stay below 1e-12 relative to the signal's size (seed 000's 20 s tracking run
# measured 3e-14 m on x = 100 m).
RTOL = 1e-11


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


def both(model, controller, **kw):
    return (simulate(model, controller, backend="auto", **kw),
            simulate(model, controller, backend="python", **kw))


@pytest.fixture(scope="module")
def seed000():
    return load_model("muhammad2013")


@pytest.fixture(scope="module")
def arduino():
    return load_model("arduino_pd")


TRACK = compiled.RampReference([0.0, 5.0, math.pi / 18, 0.0, 0.0, 0.0],
                               [5.0, 0.0, 0.0, 0.0, 0.0, 0.0])
X0 = [0.0, 0.0, 0.0, 0.0, math.pi / 6, 0.0]


@needs_numba
def test_seed000_tracking_run_agrees(seed000):
    ctrl = build_controller(seed000, {"kind": "conventional"}, 1e-3)
    a, b = both(seed000, ctrl, duration=3.0, x0=X0, reference=TRACK)
    assert_same(a, b)
    # a plain callable reference (tabulated per tick) gives the same run
    c = simulate(seed000, ctrl, duration=3.0, x0=X0, reference=lambda t: TRACK(t))
    assert_same(c, b)


@needs_numba
@pytest.mark.parametrize("interpolation", ["nearest", "linear"])
def test_scheduled_controller_agrees(seed000, interpolation):
    ctrl = build_controller(seed000, {"kind": "scheduled", "interpolation": interpolation},
                            1e-3)
    x0 = np.array([X0, [0.0, 0.0, 0.0, 0.0, 0.4, -1.0]])
    a, b = both(seed000, ctrl, duration=2.0, x0=x0, reference=TRACK, record_every=7)
    assert_same(a, b)


@needs_numba
def test_batch_params_disturbances_delay_torque_lag_and_falls(seed000):
    ctrl = build_controller(seed000, {"kind": "conventional"}, 2e-3)
    n = 6
    params = varied_params(seed000.param_vector(), mass_scale=np.linspace(1, 2, n),
                           slope=np.linspace(0.0, 0.05, n))
    x0 = np.zeros((n, 6))
    x0[:, 4] = np.linspace(-0.3, 0.3, n)
    x0[-1, 4] = 1.5          # starts beyond the fall limit
    x0[-2, 4] = 1.2          # falls during the run
    dist = [force_pulse(start=0.5, duration=0.1, force=np.linspace(-20, 20, n)),
            force_step(start=1.0, force=3.0, on="left")]
    act = TorqueActuator(torque_limit=4.0, time_constant=0.01)
    a, b = both(seed000, ctrl, duration=2.0, x0=x0, params=params, disturbances=dist,
                actuator=act, delay_ticks=3, substeps=3, fall_limit=math.radians(75))
    assert_same(a, b)
    assert "fallen" in a.status and a.status[-1] == "fallen"


@needs_numba
@pytest.mark.parametrize("gains", ["PD_4_40", "adaptive_tuned", "PID"])
def test_pid_family_with_pwm_driver_agrees(arduino, gains):
    ctrl = build_controller(arduino, {"kind": "pid", "gains": gains}, 1e-2)
    act = PWMMotorDriver(nominal_voltage=12.0, battery_voltage=11.5,
                         internal_resistance=0.3, pwm_bits=None, deadzone=0.05)
    x0 = np.array([[0.0, 0.0, 0.0, 0.0, 0.05, 0.0], [0.0, 0.2, 0.1, 0.0, -0.08, 0.3]])
    ref = np.array([0.0, 0.3, 0.2, 0.0, 0.0, 0.0])
    a, b = both(arduino, ctrl, duration=3.0, x0=x0, reference=ref, actuator=act)
    assert_same(a, b)


@needs_numba
def test_pid_si_immediate_rate_and_state_written_back(seed000):
    cfg = {"kind": "pid", "gains": {"kp": 60.0, "ki": 5.0, "kd": 4.0}, "units": "si",
           "output_limit": 8.0, "speed_loop": {"kp": 0.2, "ki": 0.05, "error_limit": 0.5,
                                               "tilt_limit": 0.2},
           "yaw_loop": {"kp": 2.0, "kd": 0.5}, "derivative": "rate", "indexing": "immediate"}
    ctrl = build_controller(seed000, cfg, 1e-3)
    assert isinstance(ctrl, PIDBalanceController)
    ref = np.array([0.0, 0.5, 0.3, 0.0, 0.0, 0.0])
    a = simulate(seed000, ctrl, duration=1.5, x0=[0, 0, 0, 0, 0.1, 0], reference=ref)
    integral = ctrl._balance_pid.integral.copy()
    b = simulate(seed000, ctrl, duration=1.5, x0=[0, 0, 0, 0, 0.1, 0], reference=ref,
                 backend="python")
    assert_same(a, b)
    np.testing.assert_allclose(integral, ctrl._balance_pid.integral, rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ dispatch and fallback
class UserController(Controller):
    kind = "user"

    def step(self, t, observation, reference):
        return np.zeros((self.batch, 2))


def test_dispatch_picks_compiled_when_possible_plain_otherwise(seed000, monkeypatch):
    ctrl = build_controller(seed000, {"kind": "conventional"}, 1e-3)
    expected = None if compiled.NUMBA_AVAILABLE else "numba"
    reason = compiled.why_not(seed000, ctrl)
    assert reason is None if expected is None else "numba" in reason
    assert "UserController" in compiled.why_not(seed000, UserController(dt=1e-3)) or \
        not compiled.NUMBA_AVAILABLE
    assert compiled.why_not(seed000, ctrl, sensors=[Gyro(rate_hz=None)]) is not None

    calls = []
    real = compiled.run
    monkeypatch.setattr(compiled, "run", lambda *a, **k: calls.append(1) or real(*a, **k))
    simulate(seed000, UserController(dt=1e-3), duration=0.01, x0=X0)
    assert calls == []
    simulate(seed000, ctrl, duration=0.01, x0=X0, backend="python")
    assert calls == []
    simulate(seed000, ctrl, duration=0.01, x0=X0)
    assert calls == ([1] if compiled.NUMBA_AVAILABLE else [])


def test_forced_plain_path_when_numba_is_missing(seed000, monkeypatch):
    monkeypatch.setattr(compiled, "NUMBA_AVAILABLE", False)
    ctrl = build_controller(seed000, {"kind": "conventional"}, 1e-3)
    assert "numba" in compiled.why_not(seed000, ctrl)
    res = simulate(seed000, ctrl, duration=0.05, x0=X0, reference=TRACK)
    assert res.status == ("ok",) and res.states.shape == (1, 51, 6)


def test_everything_works_without_numba_installed():
    code = """
import sys
sys.modules["numba"] = None          # import numba -> ImportError
import math
from twipkit.model import load_model
from twipkit.control.factory import build_controller
from twipkit.sim import compiled
from twipkit.sim.engine import simulate
assert not compiled.NUMBA_AVAILABLE
m = load_model("muhammad2013")
c = build_controller(m, {"kind": "conventional"}, 1e-3)
r = simulate(m, c, duration=0.05, x0=[0, 0, 0, 0, math.pi / 6, 0])
print(r.status[0], r.states.shape)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ["ok", "(1,", "51,", "6)"]


def test_bad_backend_is_an_error(seed000):
    from twipkit.errors import SimulationError

    ctrl = build_controller(seed000, {"kind": "conventional"}, 1e-3)
    with pytest.raises(SimulationError, match="backend must be"):
        simulate(seed000, ctrl, duration=0.01, x0=X0, backend="gpu")
