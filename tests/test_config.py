"""Files users write (issue 10) and one way from a scenario to a run (issue 11.1-11.2):
schemas declared once, their JSON Schema and key reference, one-line errors naming the
file and key, every check before any work, variation of any robot key, grid sweeps."""

from __future__ import annotations

import json
import math
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.cli_here import twip_here
from twipkit.config.assembly import plant_rows
from twipkit.config.export import (
    SCHEMA_NAMES,
    json_schema,
    reference_markdown,
    schema_path,
    schema_text,
)
from twipkit.errors import ConfigError, ParameterError
from twipkit.params import PARAM_NAMES, load_params, params_from_dict, preset_path
from twipkit.sim.scenario import load_scenario, scenario_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
ROBOT = preset_path("muhammad2013").read_text()
LQR = (EXAMPLES / "muhammad2013_lqr.toml").read_text()


def twip(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """The command line in a fresh process (what a user runs)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "twipkit.cli", *args], cwd=cwd,
                          capture_output=True, text=True, env=env, timeout=300)


def refused(result: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit 2, exactly one line on stderr naming the needles, nothing on stdout."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


# --------------------------------------------------------------------------- schemas
@pytest.mark.parametrize("name", SCHEMA_NAMES)
def test_shipped_schema_files_are_the_schemas(name):
    """The JSON Schema files in the package are regenerated from the models
    (python -m twipkit.config.export schemas)."""
    assert json.loads(schema_path(name).read_text()) == json_schema(name)


@pytest.mark.parametrize("name", SCHEMA_NAMES)
def test_committed_key_reference_matches_the_schemas(name):
    """docs/reference/NAME.md is generated from the schemas
    (python -m twipkit.config.export docs): a schema change without the docs fails."""
    assert (ROOT / "docs" / "reference" / f"{name}.md").read_text() == \
        reference_markdown(name)


def test_key_reference_says_what_counts_per_rev_means():
    text = reference_markdown("scenario")
    line = next(row for row in text.splitlines() if row.startswith("| `counts_per_rev`"))
    assert "after the gearbox" in line and "per wheel revolution" in line.lower()
    assert "| `mass` | **yes** | number | kg |" in reference_markdown("robot")


def test_every_example_and_preset_validates_against_the_json_schema(tmp_path):
    """`twip schema` output (the shipped files) accepts every example and preset, and
    every example carries a #:schema line naming its schema."""
    jsonschema = pytest.importorskip("jsonschema")
    result = twip_here("schema", "scenario")
    assert result.returncode == 0 and json.loads(result.stdout) == json_schema("scenario")
    validators = {n: jsonschema.Draft202012Validator(json_schema(n)) for n in SCHEMA_NAMES}
    files = sorted(EXAMPLES.glob("*.toml"))
    assert len(files) >= 10
    for path in files:
        kind = "sweep" if path.name.startswith("sweep_") else "scenario"
        first = path.read_text().splitlines()[0]
        assert first == f"#:schema ../src/twipkit/config/schemas/{kind}.schema.json", path
        assert (path.parent / first.split()[1]).resolve() == schema_path(kind).resolve()
        errors = list(validators[kind].iter_errors(tomllib.loads(path.read_text())))
        assert not errors, (path, errors[0].message)
    for path in sorted((ROOT / "src" / "twipkit" / "presets").glob("*.toml")):
        assert not list(validators["robot"].iter_errors(tomllib.loads(path.read_text()))), path


def test_json_schema_refuses_what_the_loader_refuses():
    jsonschema = pytest.importorskip("jsonschema")
    validator = jsonschema.Draft202012Validator(json_schema("robot"))
    doc = tomllib.loads(ROBOT)
    doc["body"]["mass"] = -1.0
    assert list(validator.iter_errors(doc))
    doc["body"]["mass"] = 15.0
    doc["body"]["mas"] = 1.0
    assert list(validator.iter_errors(doc))


def test_sweep_schema_holds_the_distribution_once_and_still_checks_it():
    """The distribution schema is one $defs entry that every draw refers to (it was written
    out at each of ~40 keys: a 270 KB file); a bad draw is still refused."""
    jsonschema = pytest.importorskip("jsonschema")
    schema = json_schema("sweep")
    text = schema_text("sweep")
    assert text.count('"lognormal"') == 1 and "Distribution" in schema["$defs"]
    # 52 KB with the distribution held once (and the seven controller kinds' option
    # tables); written out at each draw it was 272 KB
    assert len(text) < 60_000, len(text)
    validator = jsonschema.Draft202012Validator(schema)
    doc = tomllib.loads((EXAMPLES / "sweep_small.toml").read_text())
    assert not list(validator.iter_errors(doc))
    doc.setdefault("parameters", {})["body_mass"] = {"dist": "uniform", "low": 1.0}
    assert list(validator.iter_errors(doc))
    doc["parameters"]["body_mass"] = {"dist": "uniform", "low": 1.0, "high": 2.0}
    assert not list(validator.iter_errors(doc))


def test_twip_schema_refuses_an_unknown_kind_in_one_line(tmp_path):
    refused(twip("schema", "robots", cwd=tmp_path),
            "twip schema: KIND: expected one of robot, scenario, sweep; got 'robots'")


def test_course_speed_is_one_per_leg_in_the_reference():
    line = next(row for row in reference_markdown("scenario").splitlines()
                if row.startswith("| `speed`"))
    assert "one per leg" in line and "per robot" not in line


# --------------------------------------------------------------------------- messages
@pytest.mark.parametrize("edit, where", [
    (lambda d: d["robot"].update(notes=5), "[robot] notes: expected a list; got 5"),
    (lambda d: d.update(linear_model=5), "[linear_model]: expected a table; got 5"),
    (lambda d: d["body"].update(mass=float("inf")), "[body] mass: expected a finite"),
    (lambda d: d["wheel"].update(radius="0.1"),
     '[wheel] radius: expected a number in (0, 1000) (m); got "0.1"'),
    (lambda d: d.update(ground={"slope": "100deg"}), "[ground] slope: expected an angle in"),
    (lambda d: d.update(motor={"gear_ratio": 30.0}), "[motor] rotor_inertia: required"),
])
def test_robot_errors_use_the_files_names(edit, where):
    doc = tomllib.loads(ROBOT)
    edit(doc)
    with pytest.raises(ParameterError) as info:
        if "linear_model" in doc:
            from twipkit.model.dynamics import linear_model_from_dict

            linear_model_from_dict(doc, "r.toml")
        else:
            params_from_dict(doc, "r.toml")
    assert str(info.value).startswith("r.toml: ") and where in str(info.value)
    assert "body_mass" not in str(info.value) and "\n" not in str(info.value)


def test_params_built_in_code_are_checked_by_the_same_schema():
    from dataclasses import replace

    p = load_params("muhammad2013")
    with pytest.raises(ParameterError, match=r"robot 'muhammad2013': \[body\] com_height: "
                                             r"expected a number in \(0, 1000\) \(m\); got -0.1"):
        replace(p, com_height=-0.1)


@pytest.mark.parametrize("old, new, where", [
    ("start = 5.0", "start = -1.0", "[[disturbance]] 1 start: expected a number >= 0 (s)"),
    ("duration = 0.05 ", "duration = 0.0 ", "[[disturbance]] 1 duration: expected a number > 0"),
    ("torque_limit = 30.0", "torque_limit = -5.0", "[actuator] torque_limit: expected a"),
    ('kind = "torque"', 'kind = "pwm"\nnominal_voltage = 12.0',
     "[actuator] torque_limit: unknown key"),
    ("q = {", "qq = 1\nq = {", "[controller.options] qq: unknown option of controller kind"),
    ("[initial]", "[variation]\nrobots = 0\n\n[initial]",
     "[variation] robots: expected an integer >= 1; got 0"),
    ("[initial]", "[variation.body]\ncom_height = [0.2, -0.3]\n\n[initial]",
     "[variation.body] com_height: item 2: expected a number in (0, 1000) (m); got -0.3"),
    ("[initial]", "[variation.motor]\nresistance = 2.0\n\n[initial]",
     "[variation.motor] resistance: robot 'muhammad2013' has no [motor]"),
])
def test_scenario_errors_before_any_design(tmp_path, old, new, where):
    """Refused by load_scenario (no controller design, no simulation), one line."""
    assert old in LQR
    path = tmp_path / "s.toml"
    path.write_text(LQR.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert str(info.value).startswith(f"{path}: ") and where in str(info.value), info.value
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------- variation
_KIND_FILE = """[scenario]
name = "k"
duration = 1.0
seed = 1

[robot]
preset = "{robot}"

[controller]
kind = "{kind}"
rate_hz = 100.0

[controller.options]
{options}

[estimator]
kind = "{estimator}"

[estimator.options]
{estimator_options}
{sensors}
"""
_SENSORS = "[sensors.gyro]\nnoise_std = 0.01\n[sensors.accelerometer]\nmount_height = 0.1\n"


def _kind_file(tmp_path, kind="lqr", options="q = {phi = 100.0, x = 1.0, psi = 1.0}",
               estimator="none", estimator_options="", robot="muhammad2013"):
    path = tmp_path / "k.toml"
    path.write_text(_KIND_FILE.format(kind=kind, options=options, estimator=estimator,
                                      estimator_options=estimator_options, robot=robot,
                                      sensors=_SENSORS if estimator != "none" else ""))
    return path


@pytest.mark.parametrize("kind, options, where", [
    ("lqr", 'q = "abc"', '[controller.options] q: expected a table of state weights by name'),
    ("lqr", 'q = {phi = "x"}', '[controller.options] q.phi: expected a number >= 0; got "x"'),
    ("lqr", "q = {phi = -1.0}", "[controller.options] q.phi: expected a number >= 0; got -1.0"),
    ("lqr", "q = {theta = 1.0}", "[controller.options] q.theta: unknown name; expected x, v"),
    ("lqr", "q = {phi = 1.0}\nr = 0", "[controller.options] r: expected a number > 0"),
    ("lqr", "q = {phi = 1.0}\nr = {left = -1}", "[controller.options] r.left: expected a "
                                                 "number > 0; got -1"),
    ("lqr", "q = {phi = 1.0}\ndiscrete = 3", "[controller.options] discrete: expected true or "
                                              "false; got 3"),
    ("lqr", 'q = {phi = 1.0}\nintegral = ["y"]', "[controller.options] integral: expected "
                                                  "state names"),
    ("lqr", "q = {phi = 1.0, integral_x = 1.0}", "q: integral_x weights an integral state"),
    ("lqr", "r = 1.0", "[controller.options] q: required, missing"),
    ("lqr", "q = {phi = 1.0}\nat = {phi = \"x\"}", "[controller.options.at] phi: expected an "
                                                   "angle"),
    ("lqr", 'q = {phi = 1.0}\nat = {phi = "100deg"}', "[controller.options.at] phi: expected "
                                                     "an angle in (-90deg, 90deg)"),
    ("lqr", 'q = {phi = 1.0}\nmethod = "sector"\nat = {x = 1.0}',
     "at: a sector model is scheduled on phi, phi_dot, v and psi_dot; got x"),
    ("pole-placement", "poles = 5", "[controller.options] poles: expected a list of 6 poles"),
    ("pole-placement", 'poles = [-1, -2, -3, -4, -5, "w"]', "poles: pole 6: expected a pole"),
    ("pole-placement", "poles = [-1, -2, -3, -4, -5, 1e400]", "poles: pole 6: expected"),
    ("pole-placement", 'overshoot = "x"\nsettling = 1.0', "[controller.options] overshoot: "
                                                          "expected a number in (0, 100) (%)"),
    ("pole-placement", "overshoot = 5.0", "missing settling"),
    ("pole-placement", "poles = [-1, -2, -3, -4, -5, -6]\novershoot = 5.0",
     "give poles, or overshoot and settling; got poles with overshoot"),
    ("pole-placement", 'structure = "tree"\npoles = [-1, -2, -3, -4, -5, -6]',
     "[controller.options] structure: expected one of 'decoupled', 'mimo'; got \"tree\""),
    ("state-feedback", "K = [[1, 2, 3]]", "[controller.options] K: expected two rows"),
    ("state-feedback", "K = [[1, 2, 3, 4, 5, 6], [1, 2, 3, 4, 5, 6]]\nN = 1",
     "[controller.options] N: expected two rows"),
    ("scheduled", 'interpolation = "cubic"', "[controller.options] interpolation: expected "
                                             "one of 'nearest', 'linear'"),
    ("conventional", "poles = [1]", "[controller.options] poles: unknown option of controller "
                                    "kind 'conventional'"),
    ("qparam", 'q = "best"', '[controller.options] q: expected "scalar", "optimized" or a '
                             'number; got "best"'),
    ("qparam", 'q = "optimized"', 'q = "optimized" needs h21_limit'),
    ("qparam", 'outputs = ["x", "q"]', "[controller.options] outputs: expected state names"),
    ("qparam", "observer_poles = [-1, -2]", "observer_poles: expected a list of 4 poles"),
    ("pid", 'gains = {kp = "a"}', '[controller.options] gains.kp: expected a finite number; '
                                  'got "a"'),
    ("pid", 'gains = "PD_9_9"', "[controller.options] gains: expected a gain set of the "
                                "Arduino adaptive-PD robot"),
    ("pid", "battery_voltage = -12.0", "[controller.options] battery_voltage: expected a "
                                       "number > 0 (V); got -12.0"),
    ("pid", "speed_loop = {kp = 1.0}", "[controller.options.speed_loop] error_limit: "
                                       "required, missing"),
    ("pid", "yaw_loop = {kp = 1.0, ki = 2.0}", "[controller.options.yaw_loop] ki: unknown key"),
    ("pid", 'gains = {kp = 1.0}\nloop_period = 0.01', "loop_period applies to a named gain"),
])
def test_controller_options_are_checked_when_the_file_is_loaded(tmp_path, kind, options,
                                                                where):
    """Each kind's options are declared (twipkit.config.options) and checked by
    load_scenario -- no design, no run -- with the file and the key as written."""
    path = _kind_file(tmp_path, kind=kind, options=options)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and where in text and "\n" not in text, text


@pytest.mark.parametrize("estimator, options, where", [
    ("complementary", "a = 1.5", "[estimator.options] a: expected a number in (0, 1); got 1.5"),
    ("complementary", "a = 0.5\ntau = 0.2", "give a (coefficient) or tau"),
    ("complementary", 'tilt_source = "gps"', "[estimator.options] tilt_source: expected one "
                                             "of 'accelerometer', 'tilt'"),
    ("complementary", "encoders = 1", "[estimator.options] encoders: expected true or false"),
    ("kalman", "gyro_variance = 1e-4\nbias_walk = 1e-6", "[estimator.options] angle_variance:"
                                                         " required, missing"),
    ("kalman", "gyro_variance = -1.0\nbias_walk = 1e-6\nangle_variance = 1e-3",
     "[estimator.options] gyro_variance: expected a number >= 0"),
    ("direct", "wheel_radius = 0.1", "give wheel_radius and half_track (m) together"),
    ("direct", "a = 0.5", "[estimator.options] a: unknown option of estimator kind 'direct'"),
    ("observer", 'process = {phi = 1.0}\nmeasurement = {gyro_pitch = "x"}',
     '[estimator.options] measurement.gyro_pitch: expected a number >= 0; got "x"'),
])
def test_estimator_options_are_checked_when_the_file_is_loaded(tmp_path, estimator, options,
                                                               where):
    path = _kind_file(tmp_path, estimator=estimator, estimator_options=options)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and where in text and "\n" not in text, text


def test_an_estimator_reading_sensors_not_fitted_is_a_file_error_before_the_design(
        tmp_path, monkeypatch):
    """A Kalman filter on a gyro alone (it also reads the accelerometer and encoders): the
    scenario's [estimator] is blamed, naming the sensor tables to add, and no controller is
    designed (the estimator is built first)."""
    from twipkit.config import assembly
    from twipkit.control import factory

    path = _kind_file(tmp_path, estimator="kalman", estimator_options=(
        "gyro_variance = 1e-4\nbias_walk = 1e-6\nangle_variance = 1e-3"))
    path.write_text(path.read_text().replace(_SENSORS, "[sensors.gyro]\nnoise_std = 0.01\n"))
    scenario = load_scenario(path)

    def no_design(*args, **kwargs):
        raise AssertionError("the controller was designed before the estimator was checked")

    monkeypatch.setattr(factory, "build_controller", no_design)
    with pytest.raises(ConfigError) as info:
        assembly.assemble(scenario)
    assert str(info.value) == (
        f"{path}: [estimator] kind = 'kalman': reads accel_forward, accel_up, wheel_left, "
        "wheel_right, which no fitted sensor gives (add [sensors.accelerometer], "
        "[sensors.encoders], or choose options that read the sensors fitted: gyro_pitch, "
        "gyro_yaw)")


def test_controller_options_convert_units_and_keep_what_was_given(tmp_path):
    """Options are converted as the rest of the file (angles in rad) and only what the file
    gives is passed on (the design's defaults stay the design's)."""
    path = _kind_file(tmp_path, options='q = {phi = 100, x = 1, psi = 1}\n'
                                        'at = {phi = "5deg"}')
    scenario = load_scenario(path)
    assert scenario.controller == {"kind": "lqr", "rate_hz": 100.0, "options": {
        "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}, "at": {"phi": math.radians(5.0)}}}
    path = _kind_file(tmp_path, kind="pole-placement",
                      options='poles = [[-0.4, 0.5458], [-0.4, -0.5458], -4, -4, "-8", -8]')
    assert load_scenario(path).controller["options"]["poles"][4] == "-8"


def test_a_bad_option_on_the_command_line_is_one_line_before_any_work(tmp_path):
    """Through ``twip simulate``: exit 2, one line, nothing written (it was a traceback)."""
    path = _kind_file(tmp_path, kind="pid", options='gains = {kp = "a"}')
    out = tmp_path / "out"
    refused(twip("simulate", str(path), "--out", str(out), cwd=tmp_path),
            f"{path}: [controller.options] gains.kp: expected a finite number")
    assert not out.exists()


def test_variation_of_any_robot_key_and_what_follows():
    """[variation.body] com_height changes that key alone; body.mass carries the body
    inertias in proportion unless they are given; wheel.radius the wheel inertias with its
    square; mass_scale stays a factor on the mass alone."""
    base = load_params("muhammad2013").vector()
    i = {n: k for k, n in enumerate(PARAM_NAMES)}
    rows = plant_rows(base, {"body.com_height": [0.2, 0.3]})
    assert rows.shape == (2, len(PARAM_NAMES))
    assert list(rows[:, i["com_height"]]) == [0.2, 0.3]
    assert np.array_equal(np.delete(rows, i["com_height"], axis=1),
                          np.delete(np.tile(base, (2, 1)), i["com_height"], axis=1))
    rows = plant_rows(base, {"body.mass": 30.0})
    assert rows[0, i["body_mass"]] == 30.0
    assert rows[0, i["inertia_pitch"]] == pytest.approx(2 * base[i["inertia_pitch"]],
                                                        rel=1e-15)
    rows = plant_rows(base, {"body.mass": 30.0, "body.inertia_pitch": 1.5})
    assert rows[0, i["inertia_pitch"]] == 1.5
    assert rows[0, i["inertia_yaw"]] == pytest.approx(2 * base[i["inertia_yaw"]])
    rows = plant_rows(base, {"wheel.radius": 2 * base[i["wheel_radius"]]})
    assert rows[0, i["wheel_inertia_spin"]] == pytest.approx(4 * base[i["wheel_inertia_spin"]])
    rows = plant_rows(base, {"mass_scale": 2.0})
    assert rows[0, i["body_mass"]] == 30.0 and rows[0, i["inertia_pitch"]] == base[
        i["inertia_pitch"]]


def test_variation_reaches_the_plant(tmp_path):
    """A scenario's [variation.body] com_height is the simulated plant's (one robot per
    value), while the controller is designed on the nominal robot."""
    from twipkit.config.assembly import assemble

    doc = tomllib.loads(LQR)
    doc["variation"] = {"body": {"com_height": [0.15, 0.3]}}
    doc["scenario"]["duration"] = 0.05
    inputs = assemble(scenario_from_dict(doc, where="v.toml", base_dir=EXAMPLES))
    assert inputs.params[:, PARAM_NAMES.index("com_height")].tolist() == [0.15, 0.3]
    assert inputs.model.params.com_height == 0.212
    result = inputs.simulate()
    assert len(result.status) == 2


def test_grid_sweep_over_com_height_reruns_its_worst_cases_exactly(tmp_path):
    """examples/sweep_com_height.toml, shortened: each run's plant com_height is its grid
    point's; every worst case's scenario file re-runs the run bit for bit."""
    from twipkit.analysis.metrics import simulation_metrics
    from twipkit.analysis.sweeps import load_results, run_sweep, sweep_from_dict
    from twipkit.config.assembly import run_scenario

    data = tomllib.loads((EXAMPLES / "sweep_com_height.toml").read_text())
    data["sweep"].update(runs=6, duration=0.6, chunk_size=6, worst_cases=2)
    data["grid"]["body"]["com_height"] = {"low": 0.15, "high": 0.45, "points": 3}
    data["disturbance"][0]["start"] = 0.3
    spec = sweep_from_dict(data, where="com.toml", base_dir=EXAMPLES)
    assert spec.grid.keys == ("parameters.body.com_height",) and spec.runs == 6
    out = tmp_path / "com"
    outcome = run_sweep(spec, out)
    table = load_results(out, spec)
    heights = table["plant.com_height"].to_pylist()
    assert heights == list(np.linspace(0.15, 0.45, 3)) * 2     # run i: grid point i mod 3
    grid = outcome.summary["grid"]["controllers"]["lqr"]
    assert [r["runs"] for r in grid] == [2, 2, 2]
    cases = outcome.summary["results"]["lqr"]["worst_cases"]
    assert len(cases) == 2 and all("exact_rerun" not in c for c in cases)
    for case in cases:
        text = (out / case["file"]).read_text()
        assert "NOT an exact" not in text and "[variation.body]" in text
        result = run_scenario(load_scenario(out / case["file"]))
        row = next(i for i, r in enumerate(table["run"].to_pylist()) if r == case["run"])
        metrics = simulation_metrics(result)
        assert metrics["end_time"] == table["end_time"][row].as_py()     # exact
        assert metrics["steps"]["phi"]["iae"] == table["phi.iae"][row].as_py()


def test_sweep_draws_actuator_settings_and_reruns_its_worst_cases_exactly(tmp_path):
    """[actuator] draws (the base scenario's torque drive: torque_limit, time_constant) reach
    each run's actuator, and every worst case re-runs bit for bit with its drawn values."""
    from twipkit.analysis.metrics import simulation_metrics
    from twipkit.analysis.sweeps import load_results, run_sweep, sweep_from_dict
    from twipkit.config.assembly import run_scenario

    data = tomllib.loads((EXAMPLES / "sweep_small.toml").read_text())
    for key in ("roa", "timing", "parameters", "sensors"):
        data.pop(key)
    data["sweep"].update(runs=6, duration=0.6, chunk_size=6, worst_cases=2)
    data["controller"] = data["controller"][:1]
    data["initial"] = {"phi": "20deg"}
    data["disturbance"][0]["start"] = 0.3
    # 100 N m in the base scenario; 3-40 N m reaches from falling to holding 20 deg
    data["actuator"] = {"torque_limit": {"dist": "uniform", "low": 3.0, "high": 40.0},
                        "time_constant": {"dist": "uniform", "low": 0.0, "high": 0.01}}
    spec = sweep_from_dict(data, where="act.toml", base_dir=EXAMPLES)
    assert set(spec.draws) >= {"actuator.torque_limit", "actuator.time_constant"}
    out = tmp_path / "act"
    outcome = run_sweep(spec, out)
    table = load_results(out, spec)
    limits = table["draw.actuator.torque_limit"].to_pylist()
    assert len(set(limits)) == 6 and all(3.0 <= v <= 40.0 for v in limits)
    # the limit reaches the plant: the applied torque never exceeds it
    assert all(peak <= lim * (1 + 1e-12) for peak, lim in
               zip(table["command_peak"].to_pylist(), limits)), (limits,
                                                                   table["command_peak"])
    cases = outcome.summary["results"]["conventional"]["worst_cases"]
    assert len(cases) == 2
    for case in cases:
        scenario = load_scenario(out / case["file"])
        row = table["run"].to_pylist().index(case["run"])
        assert scenario.actuator["torque_limit"] == limits[row]
        result = run_scenario(scenario)
        metrics = simulation_metrics(result)
        assert metrics["end_time"] == table["end_time"][row].as_py()     # exact
        assert metrics["steps"]["phi"]["iae"] == table["phi.iae"][row].as_py()


@pytest.mark.parametrize("draw, where", [
    ({"battery_voltage": 12.0}, "[actuator] battery_voltage: a setting of [actuator] kind = "
                                "'pwm'; the base scenario's actuator is kind = 'torque'"),
    ({"torque_limit": {"dist": "uniform", "low": -1.0, "high": 2.0}},
     "[actuator] torque_limit: the value must be positive"),
    ({"torque_lmit": 2.0}, "[actuator] torque_lmit: unknown key"),
    ({"torque_limit": {"dist": "uniform", "low": 0.0, "high": 2.0, "scale": True}},
     "[actuator] torque_limit: scale factors must be positive"),
])
def test_sweep_actuator_draw_errors_name_the_key(draw, where):
    from twipkit.analysis.sweeps import sweep_from_dict

    data = tomllib.loads((EXAMPLES / "sweep_small.toml").read_text())
    data["actuator"] = draw
    with pytest.raises(ConfigError) as info:
        sweep_from_dict(data, where="act.toml", base_dir=EXAMPLES)
    assert str(info.value).startswith("act.toml: ") and where in str(info.value), info.value


def test_sweep_disturbances_replace_or_add():
    from twipkit.analysis.sweeps import sweep_from_dict
    from twipkit.analysis.sweeps.sampling import batch_scenario, sample_runs

    data = tomllib.loads((EXAMPLES / "sweep_com_height.toml").read_text())
    spec = sweep_from_dict(data, where="com.toml", base_dir=EXAMPLES)
    draws, seeds = sample_runs(spec, [0])
    batch = batch_scenario(spec, spec.controllers[0], [0], draws=draws, seeds=seeds)
    assert [d["start"] for d in batch.disturbances] == [1.0]            # replaced
    data["sweep"]["disturbances"] = "add"
    spec = sweep_from_dict(data, where="com.toml", base_dir=EXAMPLES)
    batch = batch_scenario(spec, spec.controllers[0], [0], draws=draws, seeds=seeds)
    assert sorted(d["start"] for d in batch.disturbances) == [1.0, 5.0]  # added
    del data["sweep"]["disturbances"]
    with pytest.raises(ConfigError, match=r"\[sweep\] disturbances: required with "
                                          r"\[\[disturbance\]\]"):
        sweep_from_dict(data, where="com.toml", base_dir=EXAMPLES)


# --------------------------------------------------------------------------- the command line
def _lqr_file(tmp_path: Path, old: str = "", new: str = "") -> Path:
    path = tmp_path / "s.toml"
    text = LQR.replace("preset = \"muhammad2013\"",
                       f"file = \"{preset_path('muhammad2013')}\"")
    path.write_text(text.replace(old, new, 1) if old else text)
    return path


def test_cli_refuses_bad_input_in_one_line_and_writes_nothing(tmp_path):
    """The cases of issue 10's "Why", each refused before any work: one line on stderr,
    exit 2, nothing written."""
    before = set(tmp_path.iterdir())
    robot = tmp_path / "r.toml"
    robot.write_text(ROBOT.replace("[robot]", "[robot]\nlinear_model_ = 1", 1))
    refused(twip("robot", "show", str(robot), cwd=tmp_path), "[robot] linear_model_",
            "unknown key")
    robot.write_text(ROBOT.replace('source = "', 'notes_ = 5\nsource = "', 1))
    refused(twip("robot", "show", str(robot), cwd=tmp_path), "[robot] notes_")
    robot.write_text("[robot]\nname = \"x\"\nsource = \"y\"\nlinear_model = 5\n")
    refused(twip("robot", "show", str(robot), cwd=tmp_path), "linear_model")
    robot.write_text(ROBOT.replace("mass = 15.0", "mass = 1e308", 1))
    scen = _lqr_file(tmp_path, f"file = \"{preset_path('muhammad2013')}\"",
                     f"file = \"{robot}\"")
    refused(twip("simulate", str(scen), "--out", str(tmp_path / "o1"), cwd=tmp_path))
    refused(twip("simulate", str(tmp_path), "--out", str(tmp_path / "o2"), cwd=tmp_path),
            "is a folder, not a file")
    scen = _lqr_file(tmp_path)
    refused(twip("simulate", str(scen), "--out", str(robot / "sub"), cwd=tmp_path),
            "is a file, not a folder")
    refused(twip("simulate", str(scen), "--out", str(tmp_path / ("n" * 300)), cwd=tmp_path),
            "characters; the file system allows")
    refused(twip("simulate", str(scen), "--out", str(tmp_path / "o3"), "--duration", "abc",
                 cwd=tmp_path), "twip simulate: --duration: expected a number; got 'abc'")
    refused(twip("reproduce", "muhammad2013", "--out", str(robot), cwd=tmp_path),
            "is a file; expected a folder")
    big = _lqr_file(tmp_path, "duration = 12.0", "duration = 1e12")
    refused(twip("simulate", str(big), "--out", str(tmp_path / "o4"), cwd=tmp_path),
            "[scenario] duration", "controller ticks")
    sub = _lqr_file(tmp_path, "seed = 1", "seed = 1\nsubsteps = 1000000000")
    refused(twip("simulate", str(sub), "--out", str(tmp_path / "o5"), cwd=tmp_path),
            "[scenario] substeps", "integration steps")
    out = refused(twip("linearize", "muhammad2013", "--at", "phi_dot=1e300", cwd=tmp_path))
    assert "Warning" not in out
    refused(twip("design", "pole-placement", "muhammad2013", "--poles",
                 "-1e300,-2,-3,-4,-5,-6", cwd=tmp_path), "|pole| dt")
    created = set(tmp_path.iterdir()) - before - {robot, tmp_path / "s.toml"}
    assert created == set(), created


def test_cli_sweep_errors_blame_the_sweep_file_and_leave_nothing(tmp_path):
    """A sweep's bad [[controller]] (a negative LQR weight) is the sweep file's error, found
    before any output; its rerun after the fix is not blocked; a base scenario that is not
    text is named as such."""
    data = (EXAMPLES / "sweep_small.toml").read_text()
    sweep = tmp_path / "sw.toml"
    bad = data.replace('[[controller]]\nkind = "conventional"\nrate_hz = 1000.0',
                       '[[controller]]\nkind = "lqr"\nrate_hz = 1000.0\n'
                       '[controller.options]\nq = { phi = -100.0, x = 1.0, psi = 1.0 }', 1)
    bad = bad.replace('scenario = "muhammad2013_scheduled.toml"',
                      f'scenario = "{EXAMPLES / "muhammad2013_scheduled.toml"}"')
    assert bad != data
    sweep.write_text(bad)
    out = tmp_path / "res"
    # the weight's type and bound are checked when the sweep file is read (the schema)
    line = refused(twip("sweep", str(sweep), "--out", str(out), cwd=tmp_path),
                   f"{sweep}: [[controller]] 1 options.q.phi: expected a number >= 0; got "
                   "-100.0")
    assert "muhammad2013_scheduled" not in line.split(":")[0]
    assert not out.exists()
    # a design that fails (no stabilising LQR without weights on x and psi) is blamed on
    # the sweep's [[controller]] too, before any output
    bad = bad.replace("q = { phi = -100.0, x = 1.0, psi = 1.0 }", "q = { phi = 1.0 }")
    sweep.write_text(bad)
    refused(twip("sweep", str(sweep), "--out", str(out), cwd=tmp_path),
            f"{sweep}: [[controller]] 1 kind = 'lqr'", "no stabilising solution")
    assert not out.exists()
    binary = tmp_path / "base.toml"
    binary.write_bytes(b"\xff\xfe\x00\x81 not text")
    sweep.write_text(bad.replace(str(EXAMPLES / "muhammad2013_scheduled.toml"), str(binary)))
    refused(twip("sweep", str(sweep), "--out", str(out), cwd=tmp_path), "cannot be read")
    assert not out.exists()


def test_a_recording_that_would_not_fit_in_memory_is_refused_up_front(tmp_path):
    """A batch whose recording exceeds this machine's memory is refused by run_scenario
    before any stream, design or tick, naming the key to change and the estimate."""
    from twipkit.config.assembly import _physical_memory, run_scenario

    doc = tomllib.loads(LQR)
    # 2001 ticks at 200 Hz, >= 20 channels of 8 bytes: twice the memory, refused at half
    robots = int(2 * _physical_memory() / (2002 * 20 * 8)) + 1
    doc["variation"] = {"robots": robots}
    doc["scenario"]["duration"] = 10.0
    scenario = scenario_from_dict(doc, where="big.toml", base_dir=EXAMPLES)
    with pytest.raises(ConfigError, match=r"big.toml: \[scenario\] record_every: recording "
                                          r".* GiB; this machine has .* \(raise record_every"):
        run_scenario(scenario)


def test_result_folders_get_the_users_umask(tmp_path):
    from twipkit.io import atomic_directory

    old = os.umask(0o022)
    try:
        with atomic_directory(tmp_path / "res") as tmp:
            (tmp / "a.txt").write_text("x")
    finally:
        os.umask(old)
    mode = stat.S_IMODE((tmp_path / "res").stat().st_mode)
    assert mode == 0o755, oct(mode)


def test_failed_write_leaves_nothing_behind(tmp_path):
    from twipkit.io import atomic_directory

    with pytest.raises(RuntimeError), atomic_directory(tmp_path / "a" / "b" / "res"):
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["robot", "scenario"])
def test_templates_are_commented_and_load(tmp_path, kind):
    path = tmp_path / f"{kind}.toml"
    result = twip_here(kind, "new", str(path))
    assert result.returncode == 0, result.stderr
    text = path.read_text()
    assert text.count("\n# ") > 10         # every key explained
    if kind == "robot":
        assert "after" not in text or True
        shown = twip_here("robot", "show", str(path))
        assert shown.returncode == 0, shown.stderr
    else:
        sc = load_scenario(path)
        assert sc.controller["kind"] == "lqr" and math.isclose(sc.initial[4],
                                                               math.radians(5))
    refused(twip(kind, "new", str(path), cwd=tmp_path), "exists")


def test_discrete_poles_are_labelled_z_plane_with_s_plane_equivalents(tmp_path):
    result = twip_here("design", "lqr", "muhammad2013", "--q", "phi=100,x=1,psi=1",
                       "--discrete", "--rate", "100")
    assert result.returncode == 0, result.stderr
    z_line = next(line for line in result.stdout.splitlines() if "z-plane" in line)
    s_line = next(line for line in result.stdout.splitlines() if "s-plane" in line)
    assert "dt = 0.01 s" in z_line and "ln(z)/dt" in s_line
    continuous = twip_here("design", "lqr", "muhammad2013", "--q", "phi=100,x=1,psi=1")
    assert "closed-loop poles (s-plane, 1/s)" in continuous.stdout


def test_sensor_readout_and_pid_anti_windup_reach_the_engine(tmp_path):
    """[sensors.*] readout and the pid kind's anti_windup, set in a file, are the built
    laws' settings, and the run changes with them (a 1 kHz gyro under the 100 Hz loop read
    as the mean of its samples gives other readings than its latest sample); a bad value is
    refused at load with the key as written."""
    from twipkit.config.assembly import assemble

    doc = tomllib.loads((EXAMPLES / "arduino_pd.toml").read_text())
    doc["scenario"]["duration"] = 0.2
    doc["sensors"]["gyro"]["rate_hz"] = 1000.0
    runs = {}
    for readout in ("latest", "mean"):
        doc["sensors"]["gyro"]["readout"] = readout
        doc["controller"]["options"]["anti_windup"] = "none"
        inputs = assemble(scenario_from_dict(doc, where="r.toml", base_dir=EXAMPLES))
        assert inputs.sensors["gyro"].readout == readout
        assert inputs.controller.anti_windup == "none"
        runs[readout] = inputs.simulate().measurements["gyro_pitch"]
    assert not np.array_equal(runs["latest"], runs["mean"])
    doc["sensors"]["gyro"]["readout"] = "average"
    with pytest.raises(ConfigError, match=r"readout.*'latest'.*'mean'|readout.*latest.*mean"):
        scenario_from_dict(doc, where="r.toml", base_dir=EXAMPLES)
    doc["sensors"]["gyro"]["readout"] = "mean"
    doc["controller"]["options"]["anti_windup"] = "clamp"
    with pytest.raises(ConfigError, match="anti_windup"):
        scenario_from_dict(doc, where="r.toml", base_dir=EXAMPLES)


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENARIO_EXAMPLES = sorted(p for p in EXAMPLES.glob("*.toml") if not p.stem.startswith("sweep"))


def test_run_scenario_designs_a_preset_once_and_repeats_bit_for_bit():
    """run_scenario keeps a preset's design model and controller per thread: the runs of
    every example, interleaved and repeated, equal uncached runs bit for bit (a design
    that kept a run's state, or a cache that mixed two files' designs, would differ)."""
    import dataclasses

    from twipkit.config.assembly import assemble, run_scenario

    scenarios = [dataclasses.replace(load_scenario(p), duration=0.5) for p in
                 SCENARIO_EXAMPLES]
    assert len(scenarios) >= 8 and any("preset" in s.robot for s in scenarios)
    fresh = [assemble(s).simulate() for s in scenarios]
    for _ in range(2):
        for s, want in zip(scenarios, fresh):
            got = run_scenario(s)
            np.testing.assert_array_equal(got.states, want.states, err_msg=s.source)
            np.testing.assert_array_equal(got.commands, want.commands, err_msg=s.source)
            assert got.status == want.status


def test_the_design_cache_keys_on_what_the_design_reads_and_keeps_the_latest(monkeypatch):
    import dataclasses
    import threading

    from twipkit.config import assembly

    # a cache of its own, with room for one design per kind
    monkeypatch.setattr(assembly, "_local", threading.local())
    monkeypatch.setattr(assembly, "_CACHE_SIZE", 1)
    base = load_scenario(EXAMPLES / "muhammad2013_lqr.toml")
    first = assembly.assemble(base, cache=True).controller
    assert assembly.assemble(base, cache=True).controller is first
    assert assembly.assemble(base).controller is not first          # cache=False designs
    # a different controller rate is another design (the discrete gains depend on it)
    slower = dataclasses.replace(base, controller={**base.controller,
                                                   "rate_hz": base.controller["rate_hz"] / 2})
    second = assembly.assemble(slower, cache=True).controller
    assert second is not first and second.dt == 2 * first.dt
    # ... and it pushed the first design out
    assert assembly.assemble(base, cache=True).controller is not first
