"""twip motor: data sheet -> [motor] table, and the unit checks that catch a wrong side of
the gearbox or a wrong unit; twip robot show's derived figures."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from tests.cli_here import twip_here
from twipkit.errors import ParameterError
from twipkit.identify.motor import MotorDatasheet, motor_from_datasheet
from twipkit.params import load_params

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the tomli backport (a dependency there)
    import tomli as tomllib

# An ideal DC motor (oracle): k_t = k_e = k, stall current V/R, stall torque k V/R,
# no-load speed V/k; through a gearbox G the torque is x G and the speed / G (lossless).
K, R, V, G = 0.0375, 2.5, 24.0, 46.0


def _sheet(side="motor", **kw):
    torque, speed = K * V / R, V / K
    if side == "gearbox":
        torque, speed = torque * G, speed / G
    base = dict(rated_voltage=V, no_load_speed=speed, stall_torque=torque,
                stall_current=V / R, gear_ratio=G, side=side, rotor_inertia=5e-6)
    base.update(kw)
    return MotorDatasheet(**base)


@pytest.mark.parametrize("side", ["motor", "gearbox"])
def test_ideal_motor_recovered(side):
    fit = motor_from_datasheet(_sheet(side))
    # exact arithmetic up to rounding: 1e-12
    assert fit.motor.torque_constant == pytest.approx(K, rel=1e-12)
    assert fit.motor.back_emf_constant == pytest.approx(K, rel=1e-12)
    assert fit.motor.resistance == pytest.approx(R, rel=1e-12)
    assert fit.ratio == pytest.approx(1.0, rel=1e-12)
    assert fit.wheel_stall_torque == pytest.approx(G * K * V / R, rel=1e-12)
    assert fit.warnings == ()


def test_no_load_current_and_measured_resistance():
    # with I0 the no-load speed is (V - I0 R) / k
    I0 = 0.3
    fit = motor_from_datasheet(_sheet(no_load_speed=(V - I0 * R) / K, no_load_current=I0,
                                      resistance=R, stall_current=None))
    assert fit.motor.back_emf_constant == pytest.approx(K, rel=1e-12)
    assert fit.motor.torque_constant == pytest.approx(K, rel=1e-12)


@pytest.mark.parametrize(("change", "match"), [
    (dict(side="motor", stall_torque=K * V / R * G), "torque is quoted at the gearbox"),
    (dict(side="motor", no_load_speed=V / K / G), "speed is quoted at the gearbox"),
    (dict(no_load_speed=V / K * 60 / (2 * math.pi)), "rpm given as rad/s"),
    (dict(stall_torque=K * V / R / 7.0615518e-3), "oz in given as N m"),
    (dict(stall_torque=K * V / R * 1e3), "mN m given as N m"),
])
def test_unit_mistakes_caught(change, match):
    with pytest.raises(ParameterError, match=match):
        motor_from_datasheet(_sheet(**change))


def test_losses_warn_but_pass():
    fit = motor_from_datasheet(_sheet(stall_torque=0.75 * K * V / R))   # 25 % friction loss
    assert fit.ratio == pytest.approx(0.75)
    assert any("15 %" in w for w in fit.warnings)


def _twip(*args):
    return subprocess.run([sys.executable, "-m", "twipkit.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_cli_motor_writes_a_loadable_table(tmp_path):
    out = tmp_path / "motor.toml"
    r = twip_here("motor", "--voltage", "24", "--no-load-speed",
                  f"{V / K * 60 / (2 * math.pi)}rpm", "--stall-torque", f"{K * V / R * 1e3}mNm",
                  "--stall-current", f"{V / R}", "--gear-ratio", "46", "--side", "motor",
                  "--rotor-inertia", "50gcm2", "--voltage-limit", "12", "--out", str(out))
    assert r.returncode == 0, r.stderr

    motor = tomllib.loads(out.read_text())["motor"]
    assert motor["torque_constant"] == pytest.approx(K, rel=1e-5)     # 6 digits printed
    assert motor["rotor_inertia"] == pytest.approx(5e-6, rel=1e-12)
    assert motor["voltage_limit"] == 12.0


def test_cli_motor_bad_unit_one_line_nothing_written(tmp_path):
    out = tmp_path / "motor.toml"
    r = _twip("motor", "--voltage", "24", "--no-load-speed", f"{V / K * 60 / (2 * math.pi)}",
              "--stall-torque", f"{K * V / R}", "--stall-current", f"{V / R}",
              "--gear-ratio", "46", "--side", "motor", "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "rpm given as rad/s" in r.stderr
    assert not out.exists()


def test_robot_show_derived_figures():
    r = twip_here("robot", "show", "arduino_pd", "--format", "json")
    assert r.returncode == 0, r.stderr
    import json

    d = json.loads(r.stdout)["derived"]
    m = load_params("arduino_pd").motor
    assert d["wheel_stall_torque"] == pytest.approx(m.gear_ratio * m.torque_constant
                                                    * m.voltage_limit / m.resistance)
    assert d["fall_time_constant"] == pytest.approx(1 / d["unstable_pole"])
    assert d["loop_rate"]["minimum_hz"] == pytest.approx(4 * d["unstable_pole"])
    r = _twip("robot", "show", "muhammad2013")
    assert "fall time constant" in r.stdout and "Astrom" in r.stdout
