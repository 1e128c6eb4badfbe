"""twip identify --spin-down: wheel inertia and friction from a free-wheel spin-down.

The simulated spin-downs here are the test's own oracle: the wheel's equation of motion
written by hand and integrated by scipy's solve_ivp (DOP853, stop event), independent of
the fit's exact interval solution; encoder readings with a random zero, edge jitter and
quantisation to whole counts."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests.cli_here import twip_here
from twipkit.identify.log import RobotLog, read_log, write_log_arrays
from twipkit.identify.spindown import fit_spin_down, motor_coefficients, wheel_angle
from twipkit.params import load_params

START = Path(__file__).resolve().parents[1] / "examples" / "identify" / "hobby_robot.toml"
COUNTS = 1024
RATE = 200.0            # Hz
VOLTS, DRIVE_S, COAST_S = 3.7, 0.5, 3.0
# the wheels as they really are: inertia 10 % above the file's wheel + rotor, friction
# the file does not know (viscous 1.6x, and Coulomb friction it has none of)
TRUE = {"wheel_left": (1.1 * 9.4e-4, 8e-4, 2e-3), "wheel_right": (1.05 * 9.4e-4, 6e-4, 3e-3)}


def _oracle_angle(robot, J, b, c, t):
    """Hand-written: J w' = N Kt (V - Ke N w) / R - b w - c sign(w) while driven, then
    J w' = -b w - c sign(w) with the terminals open until the wheel stops."""
    m = robot.motor
    N, Kt, Ke, R = m.gear_ratio, m.torque_constant, m.back_emf_constant, m.resistance

    def f(_t, y, driven):
        w = y[1]
        tau = N * Kt * (VOLTS - Ke * N * w) / R if driven else 0.0
        return [w, (tau - b * w - c * np.sign(w)) / J]

    def stop(_t, y, _driven):
        return y[1]

    stop.terminal = True
    s1 = solve_ivp(f, (0, DRIVE_S), [0.0, 0.0], args=(True,), method="DOP853", rtol=1e-12,
                   atol=1e-13, dense_output=True)
    s2 = solve_ivp(f, (DRIVE_S, t[-1]), s1.y[:, -1], args=(False,), method="DOP853",
                   rtol=1e-12, atol=1e-13, dense_output=True, events=stop)
    out = np.empty(t.size)
    for i, ti in enumerate(t):
        if ti <= DRIVE_S:
            out[i] = s1.sol(ti)[0]
        elif ti <= s2.t[-1]:
            out[i] = s2.sol(ti)[0]
        else:
            out[i] = s2.y[0, -1]            # stopped: Coulomb friction holds it
    return out


def _times():
    return np.arange(round((DRIVE_S + COAST_S) * RATE) + 1) / RATE


def _spin_log(robot, seed, *, jitter=0.2):
    """Both wheels' encoder readings: a random counter zero, Gaussian edge jitter of
    ``jitter`` counts, whole counts."""
    rng = np.random.default_rng(seed)
    t = _times()
    q = 2 * math.pi / COUNTS
    u = np.where(t < DRIVE_S - 1e-9, VOLTS, 0.0)      # 0: terminals open
    readings = {}
    for key, (J, b, c) in TRUE.items():
        theta = _oracle_angle(robot, J, b, c, t) + rng.uniform(0, q)
        readings[key] = np.floor((theta + jitter * q * rng.standard_normal(t.size)) / q) * q
    return RobotLog(path=Path("spin.csv"), t=t, commands=np.column_stack([u, u]),
                    command_unit="voltage", battery_voltage=None, readings=readings,
                    sensors={"encoders": {"counts_per_rev": COUNTS}}, robot="hobby (truth)")


@pytest.fixture(scope="module")
def robot():
    return load_params(START)


def test_model_is_the_equation(robot):
    """The fit's interval solution against the integrated equation: drive, coast, stop."""
    a, k = motor_coefficients(robot)
    m = robot.motor
    assert a == pytest.approx(m.gear_ratio * m.torque_constant / m.resistance, rel=1e-12)
    assert k == pytest.approx(m.gear_ratio ** 2 * m.torque_constant * m.back_emf_constant
                              / m.resistance, rel=1e-12)
    t = _times()
    u = np.where(t < DRIVE_S - 1e-9, VOLTS, 0.0)
    for J, b, c in [*TRUE.values(), (9.4e-4, 5e-4, 0.0), (9.4e-4, 0.0, 3e-3)]:
        oracle = _oracle_angle(robot, J, b, c, t)
        model = wheel_angle(t, u, J=J, b=b, c=c, theta0=0.0, omega0=0.0, a=a, k=k)
        # exact solutions both (solve_ivp at rtol 1e-12): agree to 1e-9 rad on ~30 rad
        np.testing.assert_allclose(model, oracle, atol=1e-9, rtol=0)
    J, b, c = TRUE["wheel_left"]                 # stops about 0.5 s before the end
    stopped = wheel_angle(t, u, J=J, b=b, c=c, theta0=0.0, omega0=0.0, a=a, k=k)
    assert stopped[-1] == stopped[-40] != stopped[-200]   # Coulomb friction holds it


def test_round_trip_recovers_inertia_and_friction(robot):
    fit = fit_spin_down(_spin_log(robot, seed=0), robot)
    for key, (J, b, c) in TRUE.items():
        w = fit.wheels[key]
        for name, true in (("inertia", J), ("viscous", b), ("coulomb", c)):
            # within 2 % (the fit's standard errors are 0.1-0.3 %) and 4 standard errors
            assert w[name] == pytest.approx(true, rel=0.02), (key, name)
            assert abs(w[name] - true) < 4 * w["std"][name], (key, name)
        N = robot.motor.gear_ratio
        assert w["rotor_inertia"] == pytest.approx((J - robot.wheel_inertia_spin) / N ** 2,
                                                   rel=0.03)
    assert not fit.poorly_determined
    # the robot file gets the mean viscous friction and rotor inertia
    b_mean = 0.5 * (TRUE["wheel_left"][1] + TRUE["wheel_right"][1])
    assert fit.robot.friction_body_wheel == pytest.approx(b_mean, rel=0.02)


def test_standard_errors_cover_the_true_error(robot):
    """Over 20 seeds (random counter zero and jitter), the reported standard errors must
    cover the true error at the stated rate: 95 % within 2 standard errors, 68 % within 1.
    With 120 nearly independent cases (60 per wheel, J b c correlated within a fit) the
    binomial spread of the 2-sigma rate is about 2-3 %; the bands allow about 3 of those
    spreads, and reject standard errors too small by a factor 1.5 (then only 81 % of these
    fall within 2) or too large by 1.5 (then 83 % fall within 1; here 91 % and 73 % are
    within 2 and 1)."""
    z = []
    for seed in range(20):
        fit = fit_spin_down(_spin_log(robot, seed=100 + seed), robot)
        for key, (J, b, c) in TRUE.items():
            w = fit.wheels[key]
            z += [(w[n] - v) / w["std"][n] for n, v in
                  (("inertia", J), ("viscous", b), ("coulomb", c))]
    z = np.abs(np.array(z))
    assert 0.88 <= np.mean(z < 2) <= 1.0, np.mean(z < 2)
    assert 0.6 <= np.mean(z < 1) <= 0.8, np.mean(z < 1)


def test_coast_alone_leaves_the_inertia_undetermined(robot):
    """Without a driven part the torque's scale is unknown: refused with what is missing."""
    from twipkit.errors import ConfigError

    log = _spin_log(robot, seed=1)
    log = dataclasses.replace(log, commands=np.zeros_like(log.commands))
    with pytest.raises(ConfigError, match=r"needs a driven part .* and a coast"):
        fit_spin_down(log, robot)


def test_cli_spin_down(robot, tmp_path):
    path = tmp_path / "spin.csv"
    write_log_arrays(_spin_log(robot, seed=2), path)
    assert read_log(path).n_samples == _times().size
    out = tmp_path / "friction"
    r = twip_here("identify", str(path), "--robot", str(START), "--spin-down", "--out",
                  str(out))
    assert r.returncode == 0, r.stderr
    assert "wheel_left: J = " in r.stdout
    report = json.loads((out / "spin_down.json").read_text())
    assert report["wheels"]["wheel_right"]["viscous"] == pytest.approx(6e-4, rel=0.02)
    fitted = load_params(out / "robot.toml")
    assert fitted.friction_body_wheel == pytest.approx(7e-4, rel=0.02)
    assert "J w' = tau - b w - c sign(w)" in (out / "spin_down.md").read_text()
    bad = subprocess.run([sys.executable, "-m", "twipkit.cli", "identify", str(path),
                          "--robot", str(START), "--spin-down", "--free", "mass", "--out",
                          str(tmp_path / "no")], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    assert not (tmp_path / "no").exists()
