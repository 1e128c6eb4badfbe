"""Animations (report/animation.py) and ``twip animate`` / ``twip simulate --animate``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from twipkit.cli import app
from twipkit.config.assembly import run_scenario
from twipkit.errors import ConfigError
from twipkit.report.animation import _build, animate, animation_data_from_run
from twipkit.report.simulation import write_simulation
from twipkit.sim.scenario import load_scenario

EXAMPLE = "examples/muhammad2013_lqr.toml"
runner = CliRunner()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    spec = load_scenario(EXAMPLE).with_duration(1.0)
    out = tmp_path_factory.mktemp("run") / "run"
    write_simulation(run_scenario(spec), None, out, plots=False)
    return out


def test_gif_frames_follow_the_run(run_dir, tmp_path):
    data = animation_data_from_run(run_dir)
    assert data.wheel_radius == pytest.approx(0.106)      # muhammad2013's, from the scenario
    gif = animate(data, tmp_path / "run.gif", fps=5, dpi=40)
    with Image.open(gif) as im:
        assert im.n_frames == 6                           # 0, 0.2, ..., 1.0 s at 5 fps
        im.seek(0)
        first = np.asarray(im.convert("L"), dtype=float)
        im.seek(5)
        last = np.asarray(im.convert("L"), dtype=float)
    assert np.abs(first - last).mean() > 0.5              # the robot and the cursor moved


def test_frame_is_synchronised_with_the_run(run_dir):
    data = animation_data_from_run(run_dir)
    fig = _build(data, [0])
    side, _top, plots = fig.axes[:3]
    k = 120                                               # 0.6 s at 200 Hz
    fig._twip_update(float(data.t[k]))
    (cursor,) = [line for line in plots.lines if line.get_gid() == "cursor"]
    assert cursor.get_xdata()[0] == pytest.approx(data.t[k])            # the time cursor
    (rod,) = [line for line in side.lines if line.get_gid() == "body0"]
    (x0, x1), (z0, z1) = rod.get_xdata(), rod.get_ydata()
    phi = data.states[0, k, 4]
    assert math.atan2(x1 - x0, z1 - z0) == pytest.approx(phi, abs=1e-9)  # body tilt drawn
    assert x0 == pytest.approx(data.states[0, k, 0])                    # at the robot's x


def test_mp4(run_dir, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    mp4 = animate(animation_data_from_run(run_dir), tmp_path / "run.mp4", fps=5, dpi=40)
    assert mp4.read_bytes()[4:8] == b"ftyp"               # an MP4 container


def test_bad_input(run_dir, tmp_path):
    data = animation_data_from_run(run_dir)
    with pytest.raises(ConfigError, match=r"expected a \.gif or \.mp4"):
        animate(data, tmp_path / "run.avi")
    with pytest.raises(ConfigError,
                       match=r"robot indices from 0 to 0 or 'all' \(robot 0 in this run\); got 3"):
        animate(data, tmp_path / "run.gif", robots=3)
    with pytest.raises(ConfigError, match=r"trajectory\.csv"):
        animation_data_from_run(tmp_path / "nothing")


def test_cli(run_dir, tmp_path):
    ok = runner.invoke(app, ["animate", str(run_dir), "--out", str(tmp_path / "a.gif"),
                             "--fps", "4"])
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "a.gif").is_file()
    bad = runner.invoke(app, ["animate", str(tmp_path / "none"), "--out",
                              str(tmp_path / "b.gif")])
    assert bad.exit_code == 2 and "trajectory.csv" in bad.output
    assert not (tmp_path / "b.gif").exists()


BATCH = """
[scenario]
name = "swarm"
duration = 0.5
seed = 0
[robot]
preset = "muhammad2013"
[controller]
kind = "lqr"
rate_hz = 100.0
[controller.options]
q = { x = 1.0, v = 1.0, psi = 1.0, psi_dot = 1.0, phi = 100.0, phi_dot = 1.0 }
[initial]
phi = 0.1
[reference]
psi_dot_rate = 0.0
v = 0.5
[variation]
mass_scale = [0.8, 1.0, 1.2]
"""


def test_simulate_animate_writes_a_swarm(tmp_path):
    scenario = tmp_path / "batch.toml"
    scenario.write_text(BATCH, encoding="utf-8")
    out = tmp_path / "run"
    res = runner.invoke(app, ["simulate", str(scenario), "--out", str(out), "--no-plots",
                              "--animate"])
    assert res.exit_code == 0, res.output
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 11                          # 0 .. 0.5 s at 20 fps


# ------------------------------------------------------------------ a batch's robots
@pytest.fixture(scope="module")
def batch_dir(tmp_path_factory):
    """Six robots of different mass from one tilt: their trajectories differ."""
    folder = tmp_path_factory.mktemp("batch")
    scenario = folder / "batch.toml"
    scenario.write_text(BATCH.replace("[0.8, 1.0, 1.2]", "[0.5, 0.8, 1.0, 1.2, 1.5, 2.0]"),
                        encoding="utf-8")
    out = folder / "run"
    write_simulation(run_scenario(load_scenario(scenario)), None, out, plots=False)
    return out


def _frame(gif, index):
    with Image.open(gif) as im:
        im.seek(index)
        return np.asarray(im.convert("L"), dtype=float)


def test_batch_folder_keeps_every_robot(batch_dir):
    data = animation_data_from_run(batch_dir)
    assert data.states.shape[0] == data.n_robots == 6
    # the stored trajectories are the run's, robot by robot (float32: 1e-6 relative)
    spec = load_scenario(batch_dir.parent / "batch.toml")
    res = run_scenario(spec)
    np.testing.assert_allclose(data.states, res.states, rtol=1e-6, atol=1e-6)
    assert not np.allclose(data.states[0, :, 4], data.states[5, :, 4], atol=1e-3)


def test_frames_differ_per_robot(batch_dir, tmp_path):
    data = animation_data_from_run(batch_dir)
    a = animate(data, tmp_path / "r0.gif", robots=0, fps=4, dpi=40)
    b = animate(data, tmp_path / "r5.gif", robots=5, fps=4, dpi=40)
    again = animate(data, tmp_path / "r0b.gif", robots=0, fps=4, dpi=40)
    # the same robot draws the same frames; another robot (twice the mass) other ones
    assert np.array_equal(_frame(a, 2), _frame(again, 2))
    assert np.abs(_frame(a, 2) - _frame(b, 2)).mean() > 0.05


def test_side_by_side_and_overlaid_views(batch_dir):
    data = animation_data_from_run(batch_dir)
    fig = _build(data, [0, 2, 5])
    fig._twip_update(0.5)
    sides = [ax for ax in fig.axes if ax.get_title().startswith("robot ")]
    assert [ax.get_title() for ax in sides] == ["robot 0", "robot 2", "robot 5"]
    k = int(np.searchsorted(data.t, 0.5 + 1e-12) - 1)
    for ax, j in zip(sides, (0, 2, 5)):
        (rod,) = [line for line in ax.lines if line.get_gid() == f"body{j}"]
        (x0, x1), (z0, z1) = rod.get_xdata(), rod.get_ydata()
        # each panel draws its own robot's tilt at its own x
        assert math.atan2(x1 - x0, z1 - z0) == pytest.approx(data.states[j, k, 4], abs=1e-6)
        assert x0 == pytest.approx(data.states[j, k, 0], abs=1e-6)
    # the tilt plot labels each robot
    plots = next(ax for ax in fig.axes if ax.get_xlabel() == "t (s)")
    assert [t.get_text() for t in plots.get_legend().get_texts()] == [
        "robot 0", "robot 2", "robot 5"]
    over = _build(data, list(range(6)))
    over._twip_update(0.5)
    (side,) = [ax for ax in over.axes if "overlaid" in ax.get_title()]
    bodies = [line for line in side.lines if (line.get_gid() or "").startswith("body")]
    assert len(bodies) == 6
    # overlaid: every body on the common axle at x = 0, at its own tilt, labelled
    for j, rod in enumerate(bodies):
        (x0, x1), (z0, z1) = rod.get_xdata(), rod.get_ydata()
        assert x0 == 0.0
        assert math.atan2(x1 - x0, z1 - z0) == pytest.approx(data.states[j, k, 4], abs=1e-6)
    assert sorted(t.get_text() for t in side.texts if t.get_text().isdigit()) == list("012345")


def test_cli_robots(batch_dir, tmp_path):
    ok = runner.invoke(app, ["animate", str(batch_dir), "--out", str(tmp_path / "a.gif"),
                             "--fps", "2", "--robots", "0,5"])
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "a.gif").is_file()
    for given, match in (("9", "expected robot indices from 0 to 5 or 'all'"),
                         ("0,x", "comma-separated list of them"),
                         ("1,1", "each robot once")):
        bad = runner.invoke(app, ["animate", str(batch_dir), "--out",
                                  str(tmp_path / "b.gif"), "--robots", given])
        assert bad.exit_code == 2 and match in bad.output, bad.output
        assert len(bad.output.strip().splitlines()) == 1
        assert not (tmp_path / "b.gif").exists()
    helptext = runner.invoke(app, ["animate", "--help"]).output
    assert "--robots" in helptext and "0,5,7" in helptext
