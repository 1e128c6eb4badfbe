"""The robot log format (twipkit.identify.log): round trip of a simulation, and every bad
input a one-line LogError naming the file and the column, key or line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.errors import LogError
from twipkit.identify.log import read_log, write_log
from twipkit.model import load_model
from twipkit.sim.engine import simulate
from twipkit.sim.sensors import Accelerometer, Gyro, TiltSensor, WheelEncoders

SIDECAR = """[log]
version = 1
robot = "bench"

[commands]
unit = "duty"
battery_voltage = 12.0

[columns]
t = "ms"
enc_left = "counts"
enc_right = "counts"
gyro_pitch = "lsb"
accel_forward = "m/s^2"
debug = "ignore"

[sensors.encoders]
counts_per_rev = 1024
[sensors.gyro]
lsb = 0.001
full_scale = 4.0
[sensors.accelerometer]
mount_height = 0.1
"""

CSV = """# firmware banner line
t,u_left,u_right,enc_left,enc_right,gyro_pitch,accel_forward,debug
0,0.1,0.1,0,0,10,0.5,nan
10,0.2,-0.2,256,-512,-20,0.25,1
20,-0.5,0.5,1024,2,0,0.0,2
"""


def _write(tmp_path, csv_text=CSV, sidecar=SIDECAR):
    (tmp_path / "run.csv").write_text(csv_text)
    (tmp_path / "run.toml").write_text(sidecar)
    return tmp_path / "run.csv"


def test_reads_units_and_scalings(tmp_path):
    log = read_log(_write(tmp_path))
    np.testing.assert_array_equal(log.t, [0.0, 0.01, 0.02])          # ms -> s
    np.testing.assert_array_equal(log.commands[:, 1], [0.1, -0.2, 0.5])
    # 256 counts of 1024 per turn = a quarter turn; -512 = half a turn back
    assert log.readings["wheel_left"][1] == pytest.approx(math.pi / 2, rel=1e-15)
    assert log.readings["wheel_right"][1] == pytest.approx(-math.pi, rel=1e-15)
    assert log.readings["gyro_pitch"][1] == pytest.approx(-0.02, rel=1e-15)   # 0.001 rad/s/LSB
    np.testing.assert_allclose(log.plant_input("V")[:, 0], [1.2, 2.4, -6.0], rtol=1e-15)
    assert log.ignored == ("debug",)          # a NaN in an ignored column is not an error
    assert log.sample_period() == pytest.approx(0.01)
    assert log.resolution("wheel_left") == pytest.approx(2 * math.pi / 1024)
    with pytest.raises(LogError, match="wheel torques"):
        log.plant_input("N m")


@pytest.mark.parametrize(("csv_text", "sidecar", "match"), [
    (CSV.replace("t,u_left", "time,u_left"), SIDECAR.replace('t = "ms"\n', 'time = "ms"\n'),
     r"missing column 't'"),
    (CSV.replace("20,-0.5", "5,-0.5"), SIDECAR, r"line 5 has t = 5.0 after 10.0"),
    (CSV.replace("256,-512,-20", "256,-512,nan"), SIDECAR,
     r"line 4, column 'gyro_pitch': expected a finite number; got nan"),
    (CSV.replace("0.25,1", "abc,1"), SIDECAR, r"column 'accel_forward': expected a number"),
    (CSV, SIDECAR.replace('debug = "ignore"\n', ""), r"column 'debug' is not described"),
    (CSV, SIDECAR.replace('gyro_pitch = "lsb"', 'gyro_pitch = "deg/s"'),
     r"unknown unit 'deg/s' for column 'gyro_pitch'; expected 'lsb' or 'rad/s'"),
    (CSV, SIDECAR.replace('unit = "duty"', 'unit = "pwm"'), r"commands.unit must be one of"),
    (CSV, SIDECAR.replace("battery_voltage = 12.0\n", ""), r"battery_voltage \(V\) is required"),
    (CSV, SIDECAR.replace("counts_per_rev = 1024", ""), r"counts_per_rev"),
    (CSV, SIDECAR.replace("lsb = 0.001", ""), r"sensors.gyro.lsb"),
    (CSV, SIDECAR.replace("mount_height = 0.1", "height = 0.1"),
     r"unknown key sensors.accelerometer.height"),
    (CSV, SIDECAR.replace("version = 1", "version = 2"), r"log.version must be 1"),
    (CSV.replace("0.2,-0.2", "1.5,-0.2"), SIDECAR, r"a duty must be in \[-1, 1\]; got 1.5"),
    (CSV, SIDECAR + '\n[extra]\nx = 1\n', r"unknown section \[extra\]"),
    (CSV, SIDECAR.replace('debug = "ignore"', 'debug = "ignore"\nghost = "rad"'),
     r"columns.ghost describes a column that run.csv does not have"),
])
def test_bad_logs_raise_a_one_line_log_error_naming_the_file(tmp_path, csv_text, sidecar,
                                                              match):
    path = _write(tmp_path, csv_text, sidecar)
    with pytest.raises(LogError, match=match) as info:
        read_log(path)
    message = str(info.value)
    assert "\n" not in message
    assert "run.csv" in message or "run.toml" in message    # names the file


def test_missing_sidecar(tmp_path):
    (tmp_path / "run.csv").write_text(CSV)
    with pytest.raises(LogError, match=r"no sidecar run\.toml"):
        read_log(tmp_path / "run.csv")


def test_simulation_round_trip(tmp_path):
    """A simulated run written and read back: every reading equal (encoders exactly, as
    counts; the rest to the 17 digits repr writes), commands equal, sensor models kept."""
    model = load_model("arduino_pd")
    from twipkit.control.factory import build_controller

    ctrl = build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}}, 0.01)
    sensors = [Accelerometer(rate_hz=None, mount_height=0.05, noise_std=0.05, seed=1),
               Gyro(rate_hz=None, noise_std=0.01, range=8.0, seed=2),
               WheelEncoders(rate_hz=50.0, counts_per_rev=1024),
               TiltSensor(rate_hz=None, resolution=0.001, seed=3)]
    res = simulate(model, ctrl, duration=0.5, x0=[0, 0, 0, 0, 0.05, 0], sensors=sensors)
    path = write_log(res, tmp_path / "sim.csv", command_unit="duty", battery_voltage=12.0)
    log = read_log(path)
    assert log.command_unit == "duty"
    np.testing.assert_allclose(log.plant_input("V"), res.commands[0], rtol=1e-14, atol=1e-14)
    for key, values in res.measurements.items():
        np.testing.assert_allclose(log.readings[key], values[0], rtol=1e-15, atol=1e-15)
    assert log.sensors["encoders"] == {"rate_hz": 50.0, "counts_per_rev": 1024}
    assert log.sensors["gyro"]["full_scale"] == 8.0
    assert log.sensors["accelerometer"]["mount_height"] == 0.05
