"""twip assess on the three presets: each engine-derived figure checked against individual
engine runs of one robot (just inside recovers, just outside does not), the fall against the
linear oracle phi = phi0 cosh(p t), the steady states against the model."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from twipkit.control.factory import build_controller
from twipkit.identify.assess import (
    PUSH_DURATION,
    PUSH_START,
    RECOVERED_RATE,
    RECOVERED_TILT,
    assess,
)
from twipkit.model import load_model
from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator
from twipkit.sim.disturbances import force_impulse
from twipkit.sim.engine import simulate

PRESETS = {"arduino_pd": None, "muhammad2013": 10.0, "lee_kaist": 5.0}
HORIZON = 3.0


@pytest.fixture(scope="module", params=list(PRESETS))
def sheet(request):
    name = request.param
    return name, assess(name, torque_limit=PRESETS[name], points=9, map_points=3,
                        horizon=HORIZON)


def _one_run(name, sheet, *, phi=0.0, phi_dot=0.0, impulse=None):
    """One robot alone, the datasheet's controller and limit: recovered?"""
    model = load_model(name)
    rate = sheet.controller["rate_hz"]
    ctrl = build_controller(model, {"kind": "lqr", "q": {"x": 1.0, "v": 1.0, "psi": 1.0,
                                                         "psi_dot": 1.0, "phi": 100.0,
                                                         "phi_dot": 1.0}, "r": 1.0},
                            1.0 / rate)
    act = (PWMMotorDriver(nominal_voltage=sheet.value("input_limit"))
           if model.input_unit == "V" else TorqueActuator(torque_limit=sheet.value(
               "input_limit")))
    dist = ()
    if impulse is not None:
        rp = model.params
        dist = (force_impulse(start=PUSH_START, impulse=impulse, duration=PUSH_DURATION,
                              on="body", height=sheet.value("push_height"),
                              com_height=rp.com_height),)
    res = simulate(model, ctrl, duration=HORIZON, x0=[0, 0, 0, 0, phi, phi_dot],
                   actuator=act, disturbances=dist)
    end = res.states[0, -1]
    return bool(res.ok[0] and abs(end[4]) < RECOVERED_TILT and abs(end[5]) < RECOVERED_RATE)


def test_recoverable_tilt_and_rate_against_single_runs(sheet):
    name, s = sheet
    tilt = s.value("largest_recoverable_tilt")
    rate = s.value("largest_recoverable_tilt_rate")
    assert tilt > 0 and rate > 0
    # the search's last refinement step is (range / 8^3); one step past the edge is lost
    assert _one_run(name, s, phi=tilt)
    if tilt < math.radians(79):          # else the whole range recovered (a lower bound)
        assert not _one_run(name, s, phi=tilt + math.radians(80) / 8 ** 3)
    assert _one_run(name, s, phi_dot=rate)
    p = s.value("unstable_pole")
    assert not _one_run(name, s, phi_dot=rate + 4 * p * math.radians(80) / 8 ** 3)


def test_push_against_single_runs(sheet):
    name, s = sheet
    push = s.value("largest_push_at_top")
    if name == "lee_kaist":
        assert push is None          # a published linear model has no body to push
        return
    assert push > 0
    mass = load_model(name).params.body_mass + 2 * load_model(name).params.wheel_mass
    assert _one_run(name, s, impulse=push)
    assert not _one_run(name, s, impulse=push + 4 * mass / 8 ** 3)


def test_fall_time(sheet):
    name, s = sheet
    p = s.value("unstable_pole")
    model = load_model(name)
    zero = build_controller(model, {"kind": "state-feedback", "K": [[0.0] * 6] * 2}, 1e-3)
    one = simulate(model, zero, duration=10.0, x0=[0, 0, 0, 0, math.radians(1), 0])
    assert s.value("time_to_fall_from_1deg") == pytest.approx(one.end_time[0], abs=1e-12)
    if name != "arduino_pd":
        # torque robots without friction: the tilt row of A holds phi only, so from rest
        # phi = phi0 cosh(p t); 1 -> 2 deg takes acosh(2) / p. sin(2 deg) differs from
        # 2 deg by 0.02 %, and the 1 ms fall check adds at most 1 ms: 1 %
        two = simulate(model, zero, duration=10.0, x0=[0, 0, 0, 0, math.radians(1), 0],
                       fall_limit=math.radians(2))
        assert two.end_time[0] == pytest.approx(math.acosh(2) / p, rel=1e-2)


def test_steady_states_against_the_model(sheet):
    name, s = sheet
    if name != "arduino_pd":
        assert s.value("top_speed") is None
        return
    model = load_model(name)
    m = model.params.motor
    v = s.value("top_speed")
    # below the no-load bound V / (G k_e) R (friction and the lean take some), above 90 % of it
    bound = m.voltage_limit / (m.gear_ratio * m.back_emf_constant) * model.params.wheel_radius
    assert 0.9 * bound < v < bound
    # at that speed and full voltage the model accelerates neither way only at the top speed
    from scipy.optimize import brentq

    def pitch_free_accel(speed):
        phi = brentq(lambda ph: model.state_derivative(
            np.array([0, speed, 0, 0, ph, 0]), np.array([12.0, 12.0]))[5], -1.0, 1.0)
        return model.state_derivative(np.array([0, speed, 0, 0, phi, 0]),
                                      np.array([12.0, 12.0]))[1]

    assert pitch_free_accel(0.95 * v) > 0 > pitch_free_accel(1.05 * v)


def test_cli_missing_torque_limit_one_line_nothing_written(tmp_path):
    out = tmp_path / "ds"
    r = subprocess.run([sys.executable, "-m", "twipkit.cli", "assess", "muhammad2013", "--out",
                        str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "--torque-limit" in r.stderr
    assert not out.exists()
