"""The exported C firmware: software in the loop against the engine's laws, bad input.

Every example scenario's controller and estimator is exported, compiled by the host gcc with
``-std=c99 -Wall -Wextra -Werror -pedantic`` and run *as* the controller and estimator of the
engine's closed loop (:func:`twipkit.export.sil.run_with_firmware`: the simulated sensors feed
the C code, its commands drive the simulated actuators). The scenario's own laws run on the
engine beside it ("shadow": a Stepper of the same scenario driven by the C commands), on the
same readings -- checked bit for bit -- and the same held command, so the commands are
compared tick by tick over whole runs.

Error measure: ``max_k |u_C(k) - u_py(k)| / max_k |u_py(k)|`` (both wheels), the largest
difference as a fraction of the run's largest command -- a relative measure that does not
blow up at the zero crossings every balancing command has.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.cli_here import twip_here
from twipkit.export.toolchain import missing_tools

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
NEEDS_GCC = pytest.mark.skipif(bool(missing_tools(["gcc"])),
                               reason="software-in-the-loop tests need the host gcc "
                                      "(apt-get install gcc)")

# Every example scenario that has a controller (the sweeps are not scenarios).
SCENARIOS = ["arduino_lqr", "arduino_pd", "lee_kaist_lqr", "muhammad2013_conventional",
             "muhammad2013_lqr", "muhammad2013_pid", "muhammad2013_pole_placement",
             "muhammad2013_qparam", "muhammad2013_scheduled"]
# Test runs are shortened to keep the suite fast; benchmarks/firmware.py runs them whole.
DURATION = 1.5

DOUBLE_TOL = 1e-12
# float32 has a 6e-8 relative step; the estimators' states (odometry x in metres, tilt in
# rad) and the gains (up to 1e2 N m per unit) turn it into commands that differ from the
# double engine by at most ~1e-5 of the largest command in these runs (measured: 2e-7 to
# 6e-5 over whole runs, README table). The bound leaves a factor of a few.
FLOAT_TOL = 2e-4
# The Q-parameterised controller's realisation has gains of 5e3 N m per m on its internal
# state that cancel to commands of a few N m: float32 keeps ~5e3 * 6e-8 ~ 3e-4 of the
# command, measured 5.6e-3 at worst; bound 2e-2.
FLOAT_TOL_QPARAM = 2e-2


def _export(name: str, folder: Path, precision: str, target: str = "c") -> Path:
    from twipkit.export.firmware import export_firmware

    out = folder / f"{name}-{precision}"
    export_firmware(EXAMPLES / f"{name}.toml", out, precision=precision, target=target)
    return out


def _run(name: str, folder: Path, precision: str, *, duration: float = DURATION,
         edit=None):
    from twipkit.export.sil import load_exported, run_with_firmware
    from twipkit.sim.scenario import load_scenario

    spec = load_scenario(EXAMPLES / f"{name}.toml").with_duration(duration)
    if edit is not None:
        spec = edit(spec)
    lib = load_exported(_export(name, folder, precision), folder / f"build-{precision}")
    # the Q-parameterised controller is open-loop unstable (a pole at z = 1.098): rounding
    # differences grow by 1.098 per tick, so its shadow continues from the C state each tick
    result, record = run_with_firmware(spec, lib, shadow=True, sync=name.endswith("qparam"))
    return spec, result, record.arrays()


def _normalised(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


@NEEDS_GCC
@pytest.mark.parametrize("name", SCENARIOS)
def test_double_build_matches_the_engine_laws_tick_by_tick(name, tmp_path):
    _, result, rec = _run(name, tmp_path, "double")
    ticks = len(rec["c_command"])
    assert ticks == round(DURATION / result.dt) + 1      # the whole run, every tick
    assert np.all(np.isfinite(rec["c_command"]))
    # the shadow's plant follows the C run's: the engine's laws saw exactly what the C saw
    np.testing.assert_array_equal(rec["py_readings"], rec["readings"])
    assert _normalised(rec["c_command"], rec["py_command"]) <= DOUBLE_TOL
    if "py_estimate" in rec:
        assert _normalised(rec["c_estimate"], rec["py_estimate"]) <= DOUBLE_TOL


@NEEDS_GCC
@pytest.mark.parametrize("name", SCENARIOS)
def test_float_build_within_its_stated_bound(name, tmp_path):
    _, _, rec = _run(name, tmp_path, "float")
    np.testing.assert_array_equal(rec["py_readings"], rec["readings"])
    tol = FLOAT_TOL_QPARAM if name.endswith("qparam") else FLOAT_TOL
    err = _normalised(rec["c_command"], rec["py_command"])
    assert err <= tol
    assert err > 0.0     # it is a float32 build: the difference exists


@NEEDS_GCC
@pytest.mark.parametrize("precision", ["double", "float"])
def test_falls_and_saturation_keep_agreement(precision, tmp_path):
    """Released from 40 deg the Arduino robot saturates its PWM and falls; the C code agrees
    with the engine's laws through saturation and after the fall."""
    from twipkit.names import STATE_INDEX

    def tilted(spec):
        x0 = spec.initial.copy()
        x0[STATE_INDEX["phi"]] = math.radians(40.0)
        return dataclasses.replace(spec, initial=x0)

    _, result, rec = _run("arduino_pd", tmp_path, precision, duration=1.0, edit=tilted)
    assert result.status == ("fallen",)
    volts_limit = 12.0
    assert np.max(np.abs(rec["py_command"])) == pytest.approx(volts_limit, rel=1e-12)
    tol = DOUBLE_TOL if precision == "double" else FLOAT_TOL
    assert _normalised(rec["c_command"], rec["py_command"]) <= tol


@NEEDS_GCC
@pytest.mark.parametrize("name", ["arduino_pd", "muhammad2013_lqr", "muhammad2013_pid"])
def test_closed_loop_metrics_agree(name, tmp_path):
    """The C library driving the plant gives the metrics the Python laws give."""
    from twipkit.analysis.metrics import simulation_metrics
    from twipkit.config.assembly import run_scenario
    from twipkit.export.sil import load_exported, run_with_firmware
    from twipkit.sim.scenario import load_scenario

    spec = load_scenario(EXAMPLES / f"{name}.toml").with_duration(3.0)
    lib = load_exported(_export(name, tmp_path, "double"), tmp_path / "build")
    c_result, _ = run_with_firmware(spec, lib)
    py_result = run_scenario(spec)
    c_m, py_m = simulation_metrics(c_result), simulation_metrics(py_result)
    assert c_m["status"] == py_m["status"] == "ok"
    # rounding-level command differences (1e-15) through a stable closed loop: the
    # trajectories agree to ~1e-12; 1e-9 relative on every metric leaves margin
    np.testing.assert_allclose(c_result.states, py_result.states, rtol=0, atol=1e-9)
    for key in ("command_peak", "command_rms", "end_time"):
        assert c_m[key] == pytest.approx(py_m[key], rel=1e-9)


@NEEDS_GCC
def test_step_is_the_two_halves_on_replayed_readings(tmp_path):
    """Replay: readings recorded in the loop, fed to twip_step on a fresh state, give the
    commands the loop computed (twip_step = twip_update_estimate + twip_control)."""
    from twipkit.export.sil import load_exported

    _, _, rec = _run("muhammad2013_lqr", tmp_path, "double", duration=0.5)
    lib = load_exported(tmp_path / "muhammad2013_lqr-double", tmp_path / "replay")
    lib.reset(1)
    refs = np.zeros(6)
    replayed = np.array([lib.step(r, refs[None, :])[0] for r in rec["readings"]])
    np.testing.assert_array_equal(replayed, rec["c_command"][:, 0])


@NEEDS_GCC
def test_tunable_gains_refused_outside_the_design_bounds(tmp_path):
    from twipkit.export.sil import load_exported

    out = _export("arduino_pd", tmp_path, "double")
    manifest = json.loads((out / "twip_controller.json").read_text())
    names = [p["name"] for p in manifest["params"]]
    lib = load_exported(out, tmp_path / "b")
    kp = names.index("bal_kp")
    assert manifest["params"][kp]["value"] == 7.0       # the Arduino robot's P set
    assert lib.set_param(kp, 10.0)
    assert not lib.set_param(kp, 14.5)                  # above twice the design value
    assert not lib.set_param(kp, -1.0)                  # sign change
    assert not lib.set_param(kp, float("nan"))
    assert not lib.set_param(len(names), 1.0)           # no such parameter
    a = names.index("comp_a")
    assert not lib.set_param(a, 1.0)                    # a must stay below 1


@NEEDS_GCC
def test_library_uses_no_heap_and_only_atan2_from_libm(tmp_path):
    out = _export("arduino_pd", tmp_path, "float")
    source = (out / "twip_controller.c").read_text()
    assert "malloc" not in source and "free(" not in source
    obj = tmp_path / "lib.o"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c",
                    str(out / "twip_controller.c"), "-o", str(obj)], check=True)
    nm = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True,
                        check=True).stdout.split()
    undefined = {s for s in nm if s not in ("U",)}
    assert undefined <= {"atan2f"}


# ----------------------------------------------------------------------------- CLI
def _twip(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "twipkit.cli", *args], capture_output=True,
                          text=True, cwd=cwd)


def test_cli_unknown_target_is_one_line_exit_2_nothing_written(tmp_path):
    out = tmp_path / "fw"
    proc = _twip("export", "firmware", str(EXAMPLES / "arduino_pd.toml"), "--out", str(out),
                 "--target", "esp32", "--no-measure", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "--target" in proc.stderr and "esp32" in proc.stderr and "arduino" in proc.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_cli_out_is_a_file_is_one_line_exit_2_file_untouched(tmp_path):
    out = tmp_path / "fw"
    out.write_text("not a folder")
    proc = _twip("export", "firmware", str(EXAMPLES / "arduino_pd.toml"), "--out", str(out),
                 "--no-measure", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "--out" in proc.stderr and "file" in proc.stderr
    assert out.read_text() == "not a folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fw"]


def test_cli_bad_precision_is_one_line_exit_2_nothing_written(tmp_path):
    out = tmp_path / "fw"
    proc = _twip("export", "firmware", str(EXAMPLES / "arduino_pd.toml"), "--out", str(out),
                 "--precision", "half", "--no-measure", cwd=tmp_path)
    assert proc.returncode == 2 and "--precision" in proc.stderr and "half" in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert list(tmp_path.iterdir()) == []


@NEEDS_GCC
def test_cli_exports_the_library(tmp_path):
    out = tmp_path / "fw"
    proc = twip_here("export", "firmware", str(EXAMPLES / "muhammad2013_lqr.toml"), "--out",
                      str(out), "--no-measure")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["twip_controller.c", "twip_controller.h",
                                                    "twip_controller.json"]
    header = (out / "twip_controller.h").read_text()
    assert "#define TWIP_DT (0.005f)" in header         # 200 Hz, float
    assert "[0] accel_forward (m/s^2)" in header


# ----------------------------------------------------------------------------- Arduino
NEEDS_AVR = pytest.mark.skipif(
    bool(missing_tools(["avr-gcc", "avr-g++", "avr-size"]))
    or not Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino").is_dir(),
    reason="the sketch build needs gcc-avr, avr-libc and the Arduino AVR core "
           "(apt-get install gcc-avr avr-libc arduino-core-avr)")
NEEDS_SIMAVR = pytest.mark.skipif(
    bool(missing_tools(["avr-gcc", "avr-size", "simavr"])),
    reason="processor-in-the-loop runs need gcc-avr, avr-libc and simavr "
           "(apt-get install gcc-avr avr-libc simavr)")


def test_arduino_export_writes_sketch_readme_and_a_sidecar_the_log_reader_accepts(tmp_path):
    from twipkit.identify.log import read_log

    out = _export("arduino_pd", tmp_path, "float", target="arduino")
    sketch = (out / "twip_firmware" / "twip_firmware.ino").read_text()
    readme = (out / "README.md").read_text()
    assert "static const float RAD_PER_COUNT = 0.006135923151542565f;" in sketch  # 2pi/1024
    assert "TILT_CUTOFF" in sketch and "EEPROM.put" in sketch and "excite" in sketch
    assert "D2 (INT0)" in readme and "Calibration" in readme
    # the sketch's telemetry lines, as its loop prints them, read back as a robot log
    header = ("t,u_left,u_right,enc_left,enc_right,gyro_pitch,gyro_yaw,accel_forward,"
              "accel_up,battery,mode")
    assert header in sketch
    log = tmp_path / "run.csv"
    log.write_text("# twip_firmware: arduino_pd at 100 Hz; send 'log on'\n" + header + "\n"
                   "0.0,0.125,0.125,0,0,-12,3,410,8190,12.05,1\n"
                   "10.0,-0.250,-0.250,2,-1,40,0,-105,8188,12.04,1\n")
    (tmp_path / "run.toml").write_text((out / "telemetry.toml").read_text())
    data = read_log(log)
    assert data.command_unit == "voltage"
    np.testing.assert_allclose(data.t, [0.0, 0.01])
    # +/-2 g (the scenario's 19.62 m/s^2 range) over 16 bits; 1024 counts per revolution
    assert data.readings["accel_up"][0] == pytest.approx(8190 * 2 * 9.80665 / 32768)
    assert data.readings["wheel_left"][1] == pytest.approx(2 * 2 * math.pi / 1024)


def test_cli_unexportable_to_the_arduino_is_one_line_exit_2(tmp_path):
    """Ideal sensing (no estimator) needs the true state, which no sketch hardware gives."""
    out = tmp_path / "fw"
    proc = _twip("export", "firmware", str(EXAMPLES / "muhammad2013_conventional.toml"),
                 "--out", str(out), "--target", "arduino", "--no-measure", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "muhammad2013_conventional.toml" in proc.stderr and "torque" in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_unexportable_controller_names_what_has_a_c_form():
    from twipkit.control.base import Controller
    from twipkit.errors import ConfigError
    from twipkit.export.c_library import generate_library

    class Mine(Controller):
        kind = "mine"

        def step(self, t, observation, reference):
            return np.zeros((1, 2))

    with pytest.raises(ConfigError, match=r"Mine \(kind 'mine'\) has no C form; exportable: "):
        generate_library(controller=Mine(dt=0.01), estimator=None, precision="float",
                         title="t", input_unit="N m")


@NEEDS_AVR
def test_sketch_compiles_against_the_arduino_core_and_fits(tmp_path):
    from twipkit.export.arduino import build_sketch

    out = _export("arduino_pd", tmp_path, "float", target="arduino")
    size = build_sketch(out, tmp_path / "build")
    assert 0 < size["flash"] <= 32 * 1024
    assert 0 < size["ram"] <= 2 * 1024


@NEEDS_SIMAVR
def test_pil_matches_host_float32_and_measures_cycles(tmp_path):
    """The ATmega328P build in simavr, on recorded readings: commands within 1e-5 of the
    host float32 build (same IEEE single arithmetic; avr-libc's atan2f differs from glibc's
    in the last bits), cycles measured per tick."""
    from twipkit.export.firmware import build_laws
    from twipkit.export.pil import recorded_sequence, run_pil
    from twipkit.export.sil import load_exported

    laws = build_laws(EXAMPLES / "arduino_pd.toml")
    src = _export("arduino_pd", tmp_path, "float")
    readings, refs = recorded_sequence(laws, 40)
    pil = run_pil(src, readings, refs, tmp_path)
    host = load_exported(src, tmp_path / "host")
    host_u = np.array([host.step(readings[k:k + 1], refs[k:k + 1])[0] for k in range(40)])
    assert _normalised(pil["commands"], host_u) <= 1e-5
    assert np.all(pil["cycles"] > 1000)                 # a float PID + filter: thousands
    assert np.max(pil["cycles"]) < 0.25 * 0.01 * 16e6    # within the 25 % budget at 100 Hz
    assert pil["state_bytes"] > 0


@NEEDS_GCC
def test_simulate_controller_from_runs_the_exported_library(tmp_path):
    fw, run_c, run_py = tmp_path / "fw", tmp_path / "c", tmp_path / "py"
    scenario = str(EXAMPLES / "muhammad2013_lqr.toml")
    assert twip_here("export", "firmware", scenario, "--out", str(fw), "--precision",
                      "double", "--no-measure").returncode == 0
    for out, extra in ((run_c, ["--controller-from", str(fw)]), (run_py, [])):
        proc = twip_here("simulate", scenario, "--out", str(out), "--duration", "1.0",
                          "--no-plots", *extra)
        assert proc.returncode == 0, proc.stderr
    c = json.loads((run_c / "metrics.json").read_text())["metrics"]
    py = json.loads((run_py / "metrics.json").read_text())["metrics"]
    assert c["status"] == py["status"] == "ok"
    assert c["command_rms"] == pytest.approx(py["command_rms"], rel=1e-9)
    # bad input: a folder that is no export
    proc = _twip("simulate", scenario, "--out", str(tmp_path / "x"), "--controller-from",
                 str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 2 and "--controller-from" in proc.stderr
    assert not (tmp_path / "x").exists()
