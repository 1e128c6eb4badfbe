"""Scenario files: validation errors that name the key, running, outputs written atomically,
every example scenario runs (twipkit.sim.scenario, twipkit.sim.output)."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from twipkit.config.assembly import build_sensors, reference_function, run_scenario
from twipkit.errors import ConfigError
from twipkit.report import simulation as output_module
from twipkit.sim.result import CSV_COLUMNS
from twipkit.sim.scenario import load_scenario, robot_noise_seeds

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the tomli backport (a dependency there)
    import tomli as tomllib

# every scenario example (sweep files, examples/sweep_*.toml, are tested in test_robustness.py)
EXAMPLES = sorted(p for p in (Path(__file__).parent.parent / "examples").glob("*.toml")
                  if not p.stem.startswith("sweep"))

BASE = """
[scenario]
name = "test"
duration = 0.3
seed = 1

[robot]
preset = "muhammad2013"

[controller]
kind = "lqr"
rate_hz = 100.0
[controller.options]
q = { x = 1.0, v = 1.0, psi = 1.0, psi_dot = 1.0, phi = 100.0, phi_dot = 1.0 }

[sensors.gyro]
noise_std = 0.01

[sensors.encoders]
counts_per_rev = 1024

[actuator]
kind = "torque"
torque_limit = 30.0
time_constant = 0.005

[initial]
phi = "5deg"

[reference]
x_rate = 0.5
v = 0.5
psi = "2deg"

[[disturbance]]
kind = "impulse"
start = 0.1
impulse = 1.0
duration = 0.02
"""


def _write(tmp_path: Path, text: str, name: str = "scenario.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_base_scenario_parses(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE))
    assert sc.name == "test"
    assert sc.dt == pytest.approx(0.01)
    assert sc.initial[4] == pytest.approx(math.radians(5))
    ref = reference_function(sc)
    np.testing.assert_allclose(ref(2.0), [1.0, 0.5, math.radians(2), 0, 0, 0])
    assert sc.controller["options"]["q"]["phi"] == 100.0


@pytest.mark.parametrize("old, new, match", [
    ("noise_std = 0.01", "nosie_std = 0.01",
     r"\[sensors\.gyro\] nosie_std: unknown key; expected one of rate_hz, readout, noise_std"),
    ("seed = 1", "sed = 1", r"\[scenario\] sed: unknown key"),
    ("duration = 0.3\n", "", r"\[scenario\] duration: required, missing"),
    ('rate_hz = 100.0', 'rate_hz = "fast"',
     r'\[controller\] rate_hz: expected a number > 0 \(Hz\); got "fast"'),
    ('phi = "5deg"', 'phi = "5 degrees"',
     r'\[initial\] phi: expected an angle \(rad, or a string like "30deg"\); got "5 degrees"'),
    ('phi = "5deg"', 'phi = "5deg/s"', r'\[initial\] phi: expected an angle'),
    ('phi = "5deg"', 'theta = 0.1', r"\[initial\] theta: unknown key; expected one of x, v"),
    ('kind = "lqr"', 'kind = "lqg"', r"\[controller\] kind: expected one of 'pole-placement'"),
    ('[actuator]', '[actuators]', r"\[actuators\]: unknown section; expected one of \[scenario\]"),
    ('kind = "torque"', 'kind = "pwm"', r"\[actuator\] torque_limit: unknown key"),
    ('torque_limit = 30.0', 'torque_limit = true',
     r"\[actuator\] torque_limit: expected a number > 0 \(N m\); got true"),
    ('torque_limit = 30.0', 'torque_limit = -30.0',
     r"\[actuator\] torque_limit: expected a number > 0 \(N m\); got -30.0"),
    ('counts_per_rev = 1024', 'counts_per_rev = 10.5',
     r"\[sensors\.encoders\] counts_per_rev: expected an integer >= 1 \(counts\); got 10.5"),
    ('impulse = 1.0', 'force = 1.0', r"\[\[disturbance\]\] 1 force: unknown key"),
    ('start = 0.1', 'start = -0.1',
     r"\[\[disturbance\]\] 1 start: expected a number >= 0 \(s\); got -0.1"),
    ('duration = 0.02', 'duration = 0.0',
     r"\[\[disturbance\]\] 1 duration: expected a number > 0 \(s\); got 0.0"),
])
def test_typos_are_config_errors_naming_file_and_key(tmp_path, old, new, match):
    assert old in BASE
    path = _write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(ConfigError, match=match) as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)      # one clear line for the CLI


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(_write(tmp_path, "[scenario\nname = 1"))
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")


def test_wrong_actuator_for_the_robot_is_refused_when_loaded(tmp_path):
    """A pwm driver on a torque robot is a load-time error (before any design work)."""
    path = _write(tmp_path, BASE.replace('kind = "torque"\ntorque_limit = 30.0\n'
                                         'time_constant = 0.005',
                                         'kind = "pwm"\nnominal_voltage = 12.0'))
    with pytest.raises(ConfigError, match=r"\[actuator\] kind: 'pwm' drives robots whose "
                                          r"input is 'V'"):
        load_scenario(path)


def test_gyro_bandwidth_and_resolution_keys(tmp_path):
    """[sensors.gyro] bandwidth_hz (Hz) and resolution (a rate: "0.1deg/s" or rad/s) reach
    the Gyro; the gyro's noise is then their quadrature sum (twipkit.sim.sensors.Gyro)."""
    text = BASE.replace("noise_std = 0.01",
                        'noise_std = 0.01\nbandwidth_hz = 7.0\nresolution = "0.1deg/s"')
    gyro = build_sensors(load_scenario(_write(tmp_path, text)))["gyro"]
    assert gyro.bandwidth_hz == 7.0
    assert gyro.resolution == pytest.approx(math.radians(0.1))
    assert gyro.describe()["bandwidth_hz"] == 7.0
    with pytest.raises(ConfigError,
                       match=r"\[sensors\.gyro\] resolution: expected an angular rate"):
        load_scenario(_write(tmp_path, BASE.replace("noise_std = 0.01",
                                                    'resolution = "fine"'), "bad.toml"))


LINEAR = BASE.replace('preset = "muhammad2013"', 'preset = "lee_kaist"').replace(
    '[actuator]\nkind = "torque"\ntorque_limit = 30.0\ntime_constant = 0.005\n', "")


def test_encoders_on_a_linear_model_need_geometry_when_loaded(tmp_path):
    """A published linear model has no wheel radius or half track: [sensors.encoders] must
    give both, and the file is rejected when loaded, not when the simulation starts."""
    assert "[actuator]" not in LINEAR
    path = _write(tmp_path, LINEAR)
    with pytest.raises(ConfigError, match=r"\[sensors\.encoders\] on robot 'lee_kaist', a "
                       r"published linear model .* needs wheel_radius and half_track \(m\); "
                       r"missing wheel_radius, half_track") as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    half = LINEAR.replace("counts_per_rev = 1024", "counts_per_rev = 1024\nwheel_radius = 0.07")
    with pytest.raises(ConfigError, match="missing half_track"):
        load_scenario(_write(tmp_path, half, "half.toml"))
    full = half.replace("wheel_radius = 0.07", "wheel_radius = 0.07\nhalf_track = 0.15")
    sc = load_scenario(_write(tmp_path, full, "full.toml"))
    enc = build_sensors(sc)["encoders"]
    assert (enc.wheel_radius, enc.half_track) == (0.07, 0.15)
    res = run_scenario(sc)
    assert res.status == ("ok",) and "wheel_left" in res.measurements
    with pytest.raises(ConfigError,
                       match=r"\[sensors\.encoders\] half_track: expected a number > 0"):
        load_scenario(_write(tmp_path, full.replace("half_track = 0.15", "half_track = 0.0"),
                             "zero.toml"))


def test_encoder_geometry_on_a_physical_robot_is_an_error_when_loaded(tmp_path):
    text = BASE.replace("counts_per_rev = 1024",
                        "counts_per_rev = 1024\nwheel_radius = 0.07\nhalf_track = 0.15")
    with pytest.raises(ConfigError, match=r"\[sensors\.encoders\] wheel_radius: robot "
                       r"'muhammad2013' has its own wheel radius and half track"):
        load_scenario(_write(tmp_path, text))


def test_sensor_seeds_are_the_scenario_seed(tmp_path):
    """Every noisy sensor is keyed by the scenario seed (the sensor kind is the stream word
    of the generator's counter, twipkit.sim.engine.rng)."""
    sc = load_scenario(_write(tmp_path, BASE))
    a, b = build_sensors(sc)["gyro"], build_sensors(sc)["gyro"]
    assert a.seed == b.seed == 1


def test_run_scenario_same_seed_same_result(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE))
    r1, r2 = run_scenario(sc), run_scenario(sc)
    assert r1.status == ("ok",)
    np.testing.assert_array_equal(r1.states, r2.states)
    np.testing.assert_array_equal(r1.measurements["gyro_pitch"], r2.measurements["gyro_pitch"])
    r3 = run_scenario(load_scenario(_write(tmp_path, BASE.replace("seed = 1", "seed = 2"),
                                           "other.toml")))
    assert not np.array_equal(r1.measurements["gyro_pitch"], r3.measurements["gyro_pitch"])
    # the reference ramp reached the controller
    np.testing.assert_allclose(r1.references[0, :, 0], 0.5 * r1.t)


def test_variation_makes_a_batch(tmp_path):
    text = BASE + "\n[variation]\nmass_scale = [1.0, 2.0]\ninertia_scale = [1.0, 2.0]\n"
    res = run_scenario(load_scenario(_write(tmp_path, text)))
    assert res.n_robots == 2
    assert res.status == ("ok", "ok")
    assert np.max(np.abs(res.states[0] - res.states[1])) > 1e-4


# a noisy accelerometer and gyro, and a tilt sensor, on the base scenario (no estimator: the
# engine's arithmetic is then the same for one robot as for a row of a batch)
NOISY = BASE.replace("[sensors.gyro]\nnoise_std = 0.01\n", """[sensors.gyro]
noise_std = 0.01
bias_random_walk = 0.001

[sensors.accelerometer]
mount_height = 0.1
noise_std = 0.05

[sensors.tilt]
resolution = "0.05deg"
""")


def _seeded(text: str, seed: int) -> str:
    return text.replace("seed = 1\n", f"seed = {seed}\n", 1)


def _assert_same_robot(batch, k, single) -> None:
    np.testing.assert_array_equal(batch.states[k], single.states[0])
    for key in ("gyro_pitch", "accel_forward", "tilt"):
        np.testing.assert_array_equal(batch.measurements[key][k], single.measurements[key][0],
                                      err_msg=key)


def test_variation_batch_row_equals_the_single_run_with_its_seed(tmp_path):
    """Robot k of a [variation] batch has its own noise seed, robot_noise_seeds(seed, 3)[k]:
    its trajectory and readings are the one-robot run of the same file with that seed and
    robot k's plant, bit for bit."""
    scales = [1.0, 2.0, 1.5]
    batch = run_scenario(load_scenario(_write(
        tmp_path, NOISY + f"\n[variation]\nmass_scale = {scales}\n", "batch.toml")))
    assert batch.n_robots == 3 and batch.status == ("ok",) * 3
    seeds = robot_noise_seeds(1, 3)
    assert seeds[0] == int(np.random.SeedSequence(1).spawn(3)[0].generate_state(
        1, np.uint64)[0] >> np.uint64(1))
    for k in range(3):
        single = run_scenario(load_scenario(_write(
            tmp_path, _seeded(NOISY, seeds[k]) + f"\n[variation]\nmass_scale = {scales[k]}\n",
            f"single{k}.toml")))
        _assert_same_robot(batch, k, single)
    # robots = N makes a batch too: robot 0 of three identical robots is its seed's run
    same = run_scenario(load_scenario(_write(tmp_path, NOISY + "\n[variation]\nrobots = 3\n",
                                             "same.toml")))
    single = run_scenario(load_scenario(_write(tmp_path, _seeded(NOISY, seeds[0]), "s.toml")))
    _assert_same_robot(same, 0, single)
    assert not np.array_equal(same.measurements["gyro_pitch"][0],
                              same.measurements["gyro_pitch"][1])


def test_noise_seed_names_each_robots_seed(tmp_path):
    """[scenario] noise_seed = [a, b]: robot i's noise is the one-robot run with seed = its
    entry; on one robot, noise_seed = S is seed = S for the noise."""
    text = NOISY.replace("seed = 1\n", "seed = 1\nnoise_seed = [77, 5]\n", 1)
    pair = run_scenario(load_scenario(_write(tmp_path, text + "\n[variation]\nrobots = 2\n")))
    for k, seed in enumerate((77, 5)):
        single = run_scenario(load_scenario(_write(tmp_path, _seeded(NOISY, seed), "s.toml")))
        _assert_same_robot(pair, k, single)
    one = run_scenario(load_scenario(_write(
        tmp_path, NOISY.replace("seed = 1\n", "seed = 1\nnoise_seed = 77\n", 1), "o.toml")))
    _assert_same_robot(one, 0, run_scenario(load_scenario(_write(
        tmp_path, _seeded(NOISY, 77), "s77.toml"))))


def test_batch_sensor_streams_spawned_per_robot(tmp_path):
    """In a batch, robot i's sensors are keyed by robot seed i, as a one-robot run's by its
    seed; a sensor's own int seed stays one key for the batch and a list of seeds gives
    each robot's key of that sensor."""
    text = NOISY + "\n[variation]\nrobots = 2\n"
    gyro = build_sensors(load_scenario(_write(tmp_path, text)))["gyro"]
    seeds = robot_noise_seeds(1, 2)
    assert list(gyro.seed) == seeds
    own = text.replace("bias_random_walk = 0.001", "bias_random_walk = 0.001\nseed = 9")
    assert build_sensors(load_scenario(_write(tmp_path, own, "own.toml")))["gyro"].seed == 9
    listed = text.replace("bias_random_walk = 0.001", "bias_random_walk = 0.001\nseed = [9, 4]")
    assert build_sensors(load_scenario(_write(tmp_path, listed, "l.toml")))["gyro"].seed == (9, 4)


@pytest.mark.parametrize(("change", "match"), [
    (lambda t: t.replace("seed = 1\n", "seed = 1\nnoise_seed = [1, 2, 3]\n", 1)
     + "\n[variation]\nrobots = 2\n",
     r"\[scenario\] noise_seed: expected one value per robot \(2, the \[variation\] batch\); "
     r"got 3"),
    (lambda t: t.replace("seed = 1\n", "seed = 1\nnoise_seed = [1, 2]\n", 1),
     r"\[scenario\] noise_seed: expected one value per robot \(1, .*got 2"),
    (lambda t: t.replace("seed = 1\n", "seed = 1\nnoise_seed = [1, -2]\n", 1),
     r"\[scenario\] noise_seed: item 2: expected an integer >= 0; got -2"),
    (lambda t: t.replace("seed = 1\n", "seed = 1\nnoise_seed = []\n", 1),
     r"\[scenario\] noise_seed: expected an integer >= 0, or a list of them"),
    (lambda t: t.replace("bias_random_walk = 0.001", "bias_random_walk = 0.001\nseed = [3]")
     + "\n[variation]\nmass_scale = [1.0, 2.0]\n",
     r"\[sensors\.gyro\] seed: expected one value per robot \(2, .*got 1"),
])
def test_noise_seed_errors_name_the_key(tmp_path, change, match):
    with pytest.raises(ConfigError, match=match):
        load_scenario(_write(tmp_path, change(NOISY)))


# ------------------------------------------------------------------ outputs
def test_write_simulation_files_and_columns(tmp_path):
    res = run_scenario(load_scenario(_write(tmp_path, BASE)))
    out = output_module.write_simulation(res, None, tmp_path / "run")
    assert sorted(p.name for p in out.iterdir()) == [
        "commands.png", "metrics.json", "path.png", "tilt.png", "trajectory.csv",
        "velocity.png", "yaw.png"]
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0][:11]) == CSV_COLUMNS == (
        "t", "x", "v", "psi", "psi_dot", "phi", "phi_dot", "X", "Y", "u_left", "u_right")
    assert {"gyro_pitch", "wheel_left"} <= set(rows[0][11:])
    assert len(rows) == 1 + len(res.t)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["metrics"]["status"] == "ok"
    assert metrics["metrics"]["fall_time"] is None
    assert set(metrics["metrics"]["steps"]) == {"phi", "v", "psi"}
    assert "overshoot" in metrics["metrics"]["steps"]["phi"]
    assert metrics["metrics"]["command_peak"] > 0


def test_write_simulation_is_atomic(tmp_path, monkeypatch):
    """An error while writing (here: in the plots) leaves no output folder and no temporary
    folder; a previous result stays as it was."""
    res = run_scenario(load_scenario(_write(tmp_path, BASE)))

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    import twipkit.report.plots as plots

    monkeypatch.setattr(plots, "save_simulation_plots", boom)
    with pytest.raises(KeyboardInterrupt):
        output_module.write_simulation(res, None, tmp_path / "run")
    assert not (tmp_path / "run").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["scenario.toml"]

    previous = tmp_path / "old"
    previous.mkdir()
    (previous / "keep.txt").write_text("x")
    with pytest.raises(KeyboardInterrupt):
        output_module.write_simulation(res, None, previous)
    assert [p.name for p in previous.iterdir()] == ["keep.txt"]


def test_fallen_run_outputs(tmp_path):
    text = BASE.replace('phi = "5deg"', 'phi = "60deg"').replace("torque_limit = 30.0",
                                                                 "torque_limit = 2.0")
    res = run_scenario(load_scenario(_write(tmp_path, text)))
    assert res.status == ("fallen",)
    out = output_module.write_simulation(res, None, tmp_path / "fell", plots=False)
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    assert metrics["status"] == "fallen"
    assert metrics["fall_time"] == pytest.approx(res.end_time[0])
    assert "skipped" in metrics["steps"]["phi"]
    with (out / "trajectory.csv").open() as fh:
        assert len(list(csv.reader(fh))) == 1 + res.trajectory_length(0)


# ------------------------------------------------------------------ the examples
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_runs_and_balances(path):
    """Each example over its full duration: it loads, builds, runs and every robot stays up."""
    sc = load_scenario(path)
    res = run_scenario(sc)
    assert res.t[-1] == pytest.approx(sc.duration, abs=sc_tick(sc))
    assert res.status == ("ok",) * res.n_robots, (path.name, res.status, res.end_time)


def sc_tick(sc):
    return 1.0 / sc.to_dict()["controller"]["rate_hz"]


def test_there_is_an_example_per_controller_kind():
    from twipkit.control.factory import CONTROLLER_KINDS

    kinds = {load_scenario(p).controller["kind"] for p in EXAMPLES}
    assert kinds == set(CONTROLLER_KINDS)
    robots = {load_scenario(p).robot.get("preset") for p in EXAMPLES}
    assert {"muhammad2013", "arduino_pd"} <= robots


def test_pwm_decay_key(tmp_path):
    """[actuator] decay selects the bridge's off-time behaviour; a bad value names the key."""
    from twipkit.config.assembly import build_actuator, build_model
    from twipkit.sim.scenario import scenario_from_dict

    base = tomllib.loads((Path(__file__).parent.parent / "examples" / "arduino_pd.toml"
                          ).read_text())
    base["actuator"]["decay"] = "coast"
    sc = scenario_from_dict(base, where="coast.toml")
    assert build_actuator(sc, build_model(sc)).decay == "coast"
    base["actuator"]["decay"] = "regen"
    with pytest.raises(ConfigError, match=r"bad\.toml: \[actuator\] decay: expected one of "
                                          r"'brake', 'coast'; got \"regen\""):
        scenario_from_dict(base, where="bad.toml")
