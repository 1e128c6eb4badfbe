"""Robot parameter loading and validation (issue 2, item 2)."""

import math
from pathlib import Path

import pytest

from twipkit.errors import ParameterError
from twipkit.model import load_robot
from twipkit.model.linear import LinearModel
from twipkit.params import RobotParams, list_presets, load_params, preset_path

GOOD = preset_path("muhammad2013").read_text()


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


def test_presets_listed_and_cite_sources():
    assert {"muhammad2013", "lee_kaist", "arduino_pd"} <= set(list_presets())
    for name in list_presets():
        robot = load_robot(name)
        source = robot.source
        # a paper is named by its authors (and year), never by an internal label ("seed N")
        assert source.strip() and "seed" not in source.lower(), f"{name} must cite its paper"


def test_muhammad2013_matches_table_i():
    # Muhammad et al. 2013, Table I; wheels as uniform discs (m r^2/2, m r^2/4), roll
    # inertia = yaw inertia.
    p = load_params("muhammad2013")
    assert (p.body_mass, p.wheel_mass, p.half_track, p.wheel_radius) == (15.0, 0.42, 0.20, 0.106)
    assert (p.inertia_yaw, p.inertia_pitch, p.com_height, p.gravity) == (0.63, 1.12, 0.212, 9.81)
    assert p.inertia_roll == p.inertia_yaw
    assert math.isclose(p.wheel_inertia_spin, 0.42 * 0.106**2 / 2, rel_tol=1e-6)
    assert math.isclose(p.wheel_inertia_diameter, 0.42 * 0.106**2 / 4, rel_tol=1e-6)
    assert p.motor is None and p.input_unit == "N m"


def test_arduino_preset_has_motor_from_the_paper_and_states_assumptions():
    p = load_params("arduino_pd")
    assert p.motor is not None and p.motor.gear_ratio == 46.0 and p.motor.voltage_limit == 12.0
    # back-EMF constant from the rated 6118 rpm at 24 V (the Arduino adaptive-PD paper)
    assert math.isclose(p.motor.back_emf_constant, 24 / (6118 * 2 * math.pi / 60), rel_tol=2e-3)
    assert any("ASSUMED" in note for note in p.notes)


def test_lee_kaist_is_a_published_linear_model():
    lin = load_robot("lee_kaist")
    assert isinstance(lin, LinearModel) and lin.method == "published"
    assert lin.A[5, 4] == pytest.approx(25.77) and lin.B[3, 1] == pytest.approx(31.22)
    with pytest.raises(ParameterError, match="published linear model"):
        load_params("lee_kaist")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("mass = 15.0", "mas = 15.0"),
         r"\[body\] mas: unknown key; expected one of mass, com_height"),
        (("mass = 15.0", "# removed"), r"\[body\] mass: required, missing"),
        (("mass = 15.0", "mass = -15.0"),
         r"\[body\] mass: expected a number in \(0, 100000\) \(kg\); got -15\.0"),
        (("radius = 0.106", "radius = 0.0"), r"\[wheel\] radius: expected a number in \(0, 1000\)"),
        (("half_track = 0.20", "half_track = nan"), r"\[wheel\] half_track: expected a finite"),
        (("inertia_pitch = 1.12", 'inertia_pitch = "big"'),
         r'\[body\] inertia_pitch: expected a number in \(0, 1e\+06\) \(kg m\^2\); got "big"'),
        (("[wheel]", "[wheels]"), r"\[wheels\]: unknown section; expected one of \[robot\]"),
        (('name = "muhammad2013"', "name = 5"),
         r"\[robot\] name: expected a non-empty string; got 5"),
        (('gravity = 9.81', 'gravity = "9.81"'),
         r'\[robot\] gravity: expected a number in \(0, 1000\) \(m/s\^2\); got "9.81"'),
    ],
)
def test_bad_robot_files_name_the_file_and_key(tmp_path, edit, message):
    path = write(tmp_path, GOOD.replace(*edit, 1))
    with pytest.raises(ParameterError, match=message) as info:
        load_params(path)
    assert str(path) in str(info.value)


def test_negative_friction_and_incomplete_motor_rejected(tmp_path):
    path = write(tmp_path, GOOD + "\n[friction]\nbody_wheel = -0.1\n")
    with pytest.raises(ParameterError,
                       match=r"\[friction\] body_wheel: expected a number in \[0, "):
        load_params(path)
    path = write(tmp_path, GOOD + "\n[motor]\ngear_ratio = 30.0\n")
    with pytest.raises(ParameterError, match=r"\[motor\] rotor_inertia: required, missing"):
        load_params(path)


def test_unknown_preset_and_missing_file():
    with pytest.raises(ParameterError, match=r"unknown robot 'nope'.*muhammad2013"):
        load_robot("nope")
    with pytest.raises(ParameterError, match="does not exist"):
        load_robot("missing/robot.toml")


def test_invalid_toml(tmp_path):
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_params(write(tmp_path, "[robot\nname="))


def test_params_are_frozen_and_scalable():
    p = load_params("muhammad2013")
    with pytest.raises(AttributeError):
        p.body_mass = 1.0  # type: ignore[misc]
    doubled = p.scaled(body_mass=2.0, body_inertia=2.0)
    assert doubled.body_mass == 30.0 and doubled.inertia_pitch == 2.24
    assert isinstance(doubled, RobotParams) and p.body_mass == 15.0


def test_a_robot_file_is_read_again_only_when_it_changes(tmp_path):
    """load_params keeps what it read: the same unchanged file gives the same (frozen)
    parameters; an edited file is read again, and a file gone is an error again."""
    import os

    robot = tmp_path / "robot.toml"
    text = preset_path("muhammad2013").read_text()
    robot.write_text(text)
    first = load_params(robot)
    assert load_params(robot) is first and load_params(str(robot)) == first
    assert load_params("muhammad2013") is load_params("muhammad2013")
    # the same size and modification time, another value: read again (the contents count)
    stat = robot.stat()
    robot.write_text(text.replace("mass = 15.0", "mass = 16.0", 1))
    os.utime(robot, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    edited = load_params(robot)
    assert edited.body_mass == 16.0 and first.body_mass == 15.0
    robot.unlink()
    with pytest.raises(ParameterError, match="does not exist"):
        load_params(robot)


def test_the_robot_file_cache_holds_at_most_64_files(tmp_path):
    """load_params keeps at most 64 parsed files (then starts afresh), so a sweep over many
    generated robot files does not grow the process without bound: 65 distinct files, and
    the cache never holds more than 64; the files read after a clear are kept again."""
    from twipkit import params as params_module

    text = preset_path("muhammad2013").read_text()
    assert "mass = 15.0" in text
    params_module._LOADED.clear()
    sizes = []
    for k in range(65):
        robot = tmp_path / f"robot{k}.toml"
        robot.write_text(text.replace("mass = 15.0", f"mass = {15.0 + k}", 1))
        assert load_params(robot).body_mass == 15.0 + k
        sizes.append(len(params_module._LOADED))
    assert sizes[:64] == list(range(1, 65))       # one entry per distinct file, up to 64
    assert sizes[64] == 1                         # the 65th starts a fresh cache
    assert load_params(tmp_path / "robot64.toml") is load_params(tmp_path / "robot64.toml")
