"""twip identify: round trip on logs from a robot whose parameters the fit does not know
(twipkit's engine as the simulator, sensor noise and quantisation, closed loop with the
planned excitation), the experiment planner's predicted accuracy, and bad input."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli_here import twip_here
from twipkit.identify.fit import fit_log
from twipkit.identify.log import read_log, write_log_arrays
from twipkit.params import load_params

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "identify"
START = EXAMPLES / "hobby_robot.toml"
IDENTIFIABLE = ("mass", "com_height", "inertia_pitch", "torque_constant", "back_emf_constant")


def _truth(start):
    # the robot as it really is: every fitted parameter 8-20 % off the builder's estimate
    motor = dataclasses.replace(start.motor, torque_constant=0.9 * start.motor.torque_constant,
                                back_emf_constant=0.92 * start.motor.back_emf_constant)
    return dataclasses.replace(start, body_mass=1.12 * start.body_mass,
                               com_height=0.92 * start.com_height,
                               inertia_pitch=1.2 * start.inertia_pitch,
                               inertia_roll=1.3 * start.inertia_roll, motor=motor)


@pytest.fixture(scope="module")
def experiment():
    from twipkit.identify.plan import plan_experiment

    start = load_params(START)
    return start, plan_experiment(start, duration=8.0,
                                  free=(*IDENTIFIABLE, "inertia_roll", "gyro_pitch_bias"))


@pytest.fixture(scope="module")
def round_trip(experiment, tmp_path_factory):
    """The planned experiment run on the TRUE robot, noisy sensors (gyro bias 0.01 rad/s,
    encoders quantised to 1024 counts), written and read back as a log, fitted."""
    from twipkit.identify.plan import simulate_experiment

    start, exp = experiment
    sensors = {k: dict(v) for k, v in exp.sensors.items()}
    sensors["gyro"]["bias"] = (0.01, 0.0)
    log, _ = simulate_experiment(_truth(start), controller=exp.controller,
                                 excitation=exp.excitation, duration=exp.duration,
                                 sensors=sensors)
    path = tmp_path_factory.mktemp("log") / "run.csv"
    write_log_arrays(log, path)
    fit = fit_log(read_log(path), start, exp.free, max_segments=12, max_nfev=40)
    return start, exp, fit


def test_identifiable_parameters_recovered_within_3_percent(round_trip):
    start, _, fit = round_trip
    truth = _truth(start)
    true = {"mass": truth.body_mass, "com_height": truth.com_height,
            "inertia_pitch": truth.inertia_pitch,
            "torque_constant": truth.motor.torque_constant,
            "back_emf_constant": truth.motor.back_emf_constant}
    for name, value in true.items():
        assert fit.values[name] == pytest.approx(value, rel=0.03), name     # the 3 %
        assert name not in fit.poorly_determined, fit.poorly_determined
        # and within 4 of the fit's own standard errors (measured: |z| <= 0.84, errors
        # 0.03-0.4 %): two-sided Gaussian false-alarm rate 6e-5 per parameter, the
        # errors' calibration checked over seeds by
        # test_standard_errors_cover_the_true_error_over_seeds
        assert abs(fit.values[name] - value) < 4 * fit.std[name], name
    # the bias: no percentage target in the issue; the same 4-sigma band (std 5.9e-4
    # rad/s, error 5.7e-4 measured; the former fixed 2e-3 was 3.4 sigma)
    assert fit.values["gyro_pitch_bias"] == pytest.approx(
        0.01, abs=4 * fit.std["gyro_pitch_bias"])


def test_unidentifiable_flagged_not_silently_wrong(round_trip):
    _, _, fit = round_trip
    # roll inertia barely enters a TWIP's motion (no roll freedom; only through the
    # tilted body's yaw inertia): the fit must say so
    assert "inertia_roll" in fit.poorly_determined
    assert "pendulum" in fit.poorly_determined["inertia_roll"]


def test_predicted_accuracy_matches_the_fit(round_trip):
    _, exp, fit = round_trip
    for name in IDENTIFIABLE:
        # the Cramer-Rao prediction on the start robot and the fit's own standard error
        # on the true one: same experiment, parameters 8-20 % apart (measured ratios
        # 0.85-1.67). The planner sizes the experiment from the prediction, and a standard
        # error scales as 1/sqrt(duration): a factor 3 in it is a factor 9 in the length
        # of experiment asked for, the most a user could act on without noticing
        ratio = fit.std[name] / exp.predicted_std[name]
        assert 1 / 3 < ratio < 3, (name, ratio)


def test_standard_errors_cover_the_true_error_over_seeds(experiment):
    """Five more logs of the round trip, each with its own sensor noise, excitation phases
    and encoder zero (a different quantisation error), fitted with 16 segments: the
    reported standard errors must cover the true error at the stated rate. Measured over 10
    seeds built the same way: rms of (error / standard error) 0.88, 97 % within 2 and 77 %
    within 1 (Gaussian: 1, 95 %, 68 %). With 30 values (6 per log, correlated within a
    log) the bands below reject standard errors 1.6x too small (rms z then about 1.4) or
    1.5x too large (about 0.6); before quantisation and the accelerometer's first samples
    were handled (white-noise errors, 12 segments), rms z was 2.0, 72 % within 2."""
    import math

    import numpy as np

    from twipkit.identify.plan import multisine, simulate_experiment

    start, exp = experiment
    truth = _truth(start)
    true = {"mass": truth.body_mass, "com_height": truth.com_height,
            "inertia_pitch": truth.inertia_pitch,
            "torque_constant": truth.motor.torque_constant,
            "back_emf_constant": truth.motor.back_emf_constant, "gyro_pitch_bias": 0.01}
    free = tuple(true)
    z = []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        sensors = {k: dict(v) for k, v in exp.sensors.items()}
        sensors["gyro"].update(bias=(0.01, 0.0), seed=100 + seed)
        sensors["accelerometer"]["seed"] = 200 + seed
        x0 = np.zeros(6)
        x0[0] = rng.uniform(0, 2 * math.pi / 1024) * start.wheel_radius   # encoder zero
        shift = rng.uniform(0, 2 * math.pi, 18)

        def excitation(t, shift=shift):
            c = multisine(t, exp.freqs["common"], exp.phases["common"] + shift[:12],
                          exp.amplitude["common"])
            d = multisine(t, exp.freqs["differential"], exp.phases["differential"]
                          + shift[12:], exp.amplitude["differential"])
            return np.stack([c - d, c + d], axis=-1)

        log, _ = simulate_experiment(truth, controller=exp.controller, excitation=excitation,
                                     duration=exp.duration, sensors=sensors, x0=x0)
        fit = fit_log(log, start, free, max_segments=16, max_nfev=40)
        z += [(fit.values[n] - v) / fit.std[n] for n, v in true.items()]
    z = np.abs(np.array(z))
    rms = float(np.sqrt(np.mean(z ** 2)))
    assert 0.6 < rms < 1.4, rms
    assert np.mean(z < 2) >= 0.8, np.mean(z < 2)


def test_held_out_prediction_better_than_start(round_trip):
    _, _, fit = round_trip
    assert fit.rms_holdout["gyro_pitch"] < fit.rms_holdout_start["gyro_pitch"]


def _twip(*args):
    return subprocess.run([sys.executable, "-m", "twipkit.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_cli_identify_and_plan_write_results(round_trip, experiment, tmp_path):
    from twipkit.identify.plan import write_plan

    _, exp = experiment
    write_plan(exp, tmp_path)
    for name in ("experiment.toml", "firmware_excitation.h", "simulated.csv", "simulated.toml",
                 "robot.toml", "plan.md"):
        assert (tmp_path / name).is_file(), name
    import shutil

    if shutil.which("gcc"):                      # the firmware header is valid C
        c = subprocess.run(["gcc", "-fsyntax-only", "-Wall", "-Werror", "-Wno-unused-variable",
                            "-x", "c", str(tmp_path / "firmware_excitation.h")],
                           capture_output=True, text=True)
        assert c.returncode == 0, c.stderr
    log = read_log(tmp_path / "simulated.csv")          # the plan's log reads as a log
    assert log.n_samples == exp.log.n_samples
    # the planned spin-down, as the start robot predicts it, fits back to the start robot's
    # friction and wheel + rotor inertia (quantisation only: within 2 %), and the plan's
    # expected accuracy is that fit's standard error
    from twipkit.identify.spindown import fit_spin_down

    start = load_params(START)
    spin = fit_spin_down(read_log(tmp_path / "spin_down_simulated.csv"), start)
    left = spin.wheels["wheel_left"]
    assert left["viscous"] == pytest.approx(start.friction_body_wheel, rel=0.02)
    assert left["inertia"] == pytest.approx(start.wheel_inertia_spin + 30 ** 2 * 1e-6,
                                               rel=0.02)   # J_s + N^2 J_r
    assert exp.spin_down["predicted"]["viscous"] == pytest.approx(left["std"]["viscous"])
    assert "--spin-down" in (tmp_path / "plan.md").read_text()
    from twipkit.sim.scenario import load_scenario

    assert load_scenario(tmp_path / "experiment.toml").controller["kind"] == "lqr"
    out = tmp_path / "fit"
    r = twip_here("identify", str(tmp_path / "simulated.csv"), "--robot", str(START),
                  "--free", "mass,com_height", "--out", str(out), "--holdout", "0.3")
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "report.json").read_text())
    # the log was simulated on the start robot itself: the fit stays there (1 %)
    assert report["parameters"]["mass"]["value"] == pytest.approx(1.5, rel=0.01)
    fitted = load_params(out / "robot.toml")          # ready for twip design
    assert fitted.body_mass == pytest.approx(report["parameters"]["mass"]["value"])
    assert (out / "fit.png").is_file() and (out / "report.md").is_file()


GOOD_CSV = "t,u_left,u_right,gyro_pitch\n0,0,0,0.1\n0.01,0,0,0.2\n0.02,0,0,0.3\n"
GOOD_TOML = ('[log]\nversion = 1\n[commands]\nunit = "voltage"\n[columns]\nt = "s"\n'
             'gyro_pitch = "rad/s"\n')


@pytest.mark.parametrize(("csv", "sidecar", "args", "match"), [
    (GOOD_CSV.replace("t,u_left", "time,u_left"), GOOD_TOML.replace('t = "s"', 'time = "s"'),
     (), "missing column 't'"),
    (GOOD_CSV.replace("0.02,", "0.005,"), GOOD_TOML, (), "strictly increasing"),
    (GOOD_CSV.replace("0.2\n", "nan\n"), GOOD_TOML, (), "expected a finite number"),
    ("t,u_left,u_right,gyro_pitch,extra\n0,0,0,0.1,1\n0.01,0,0,0.2,1\n", GOOD_TOML, (),
     "column 'extra' is not described"),
    (GOOD_CSV, GOOD_TOML, ("--free", "mass,weight"), "unknown parameter 'weight'"),
])
def test_cli_bad_input_one_line_exit_2_nothing_written(tmp_path, csv, sidecar, args, match):
    (tmp_path / "run.csv").write_text(csv)
    (tmp_path / "run.toml").write_text(sidecar)
    out = tmp_path / "out"
    free = args if args else ("--free", "mass")
    r = _twip("identify", str(tmp_path / "run.csv"), "--robot", str(START), *free, "--out",
              str(out))
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.count("\n") == 1 and match in r.stderr, r.stderr
    assert not out.exists()
