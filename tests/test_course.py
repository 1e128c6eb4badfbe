"""Driving a course: the [course] table, the pure-pursuit follower, the course metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.analysis.course import course_metrics
from twipkit.config.assembly import run_scenario
from twipkit.control.state_feedback import StateFeedbackController, lqr
from twipkit.errors import ConfigError
from twipkit.model import load_model
from twipkit.sim.course import Course, CourseFollower
from twipkit.sim.engine import simulate
from twipkit.sim.scenario import scenario_from_dict

Q = {"x": 1.0, "v": 1.0, "psi": 1.0, "psi_dot": 1.0, "phi": 100.0, "phi_dot": 1.0}


def _scenario(course, **extra):
    return {"scenario": {"name": "c", "duration": 12.0, "seed": 0, "substeps": 4},
            "robot": {"preset": "muhammad2013"},
            "controller": {"kind": "lqr", "rate_hz": 50.0, "options": {"q": Q}},
            "course": course, **extra}


def test_geometry_oracle():
    c = Course([[0, 0], [2, 0], [2, 1]], speed=[0.5, 0.25])
    assert c.length == pytest.approx(3.0)
    # hand-computed distances to the polyline
    assert c.distance_to_path([[1.0, 0.3], [3.0, 0.5], [-1.0, 0.0]]).tolist() == \
        pytest.approx([0.3, 1.0, 1.0])
    point, leg = c.point_at(np.array([2.5, 10.0]))
    np.testing.assert_allclose(point, [[2.0, 0.5], [2.0, 1.0]])
    assert leg.tolist() == [1, 1]
    ring = Course([[0, 0], [1, 0], [1, 1], [0, 1]], speed=1.0, loop=True)
    assert ring.length == pytest.approx(4.0) and ring.legs == 4
    np.testing.assert_allclose(ring.point_at(np.array([4.5]))[0], [[0.5, 0.0]])


def test_follower_drives_an_l_shaped_course_and_stops():
    c = Course([[0, 0], [2, 0], [2, 2]], speed=0.5, lookahead=0.4, reach_radius=0.15)
    model = load_model("muhammad2013")
    ctrl = StateFeedbackController(lqr(model.linearize(), q=Q, r=1.0), dt=0.02)
    res = simulate(model, ctrl, duration=14.0, x0=np.zeros(6), reference=CourseFollower(c),
                   substeps=4)
    m = course_metrics(c, res.t, res.X[0], res.Y[0])
    assert res.status == ("ok",)
    assert m["finished"] and m["waypoints_reached"] == 3
    # 4 m at 0.5 m/s is 8 s; the slow-down over the last lookahead and the corner add a few
    assert 8.0 < m["time_to_finish"] < 12.0
    # the corner: this LQR turns with a ~1 s yaw time constant, so at 0.5 m/s it swings wide
    # by about 0.3 m at the 90-degree corner and is back on the line within a metre
    assert m["cross_track_max"] < 0.4 and m["cross_track_rms"] < 0.1
    on_second_leg = (res.Y[0] > 1.2) & (res.Y[0] < 1.8)
    assert np.max(np.abs(res.X[0, on_second_leg] - 2.0)) < 0.05
    assert np.hypot(res.X[0, -1] - 2, res.Y[0, -1] - 2) < 0.1      # stopped at the end
    assert abs(res.states[0, -1, 1]) < 0.02
    # the references: speed along the legs, heading toward +Y at the end
    assert res.references[0, 50, 1] == pytest.approx(0.5)
    assert res.states[0, -1, 2] == pytest.approx(math.pi / 2, abs=0.1)


def test_metrics_count_waypoints_in_order():
    c = Course([[0, 0], [1, 0], [2, 0]], speed=1.0, reach_radius=0.1)
    t = np.linspace(0, 1, 11)
    half = course_metrics(c, t, np.linspace(0, 1.5, 11), np.zeros(11))
    assert half["waypoints_reached"] == 2 and not half["finished"]
    assert half["time_to_finish"] is None
    full = course_metrics(c, t, np.linspace(0, 2, 11), np.full(11, 0.05))
    assert full["finished"] and full["time_to_finish"] == pytest.approx(1.0)
    assert full["cross_track_max"] == pytest.approx(0.05)


def test_scenario_course_runs_and_reports_metrics():
    from twipkit.analysis.metrics import simulation_metrics

    spec = scenario_from_dict(_scenario({"waypoints": [[0, 0], [3, 0]], "speed": 0.5}))
    res = run_scenario(spec)
    metrics = simulation_metrics(res)["course"]
    assert metrics["finished"] and metrics["waypoints_reached"] == 2
    assert spec.to_dict()["course"]["length"] == pytest.approx(3.0)
    # the run's metrics are course_metrics of the scenario's own course on the recorded
    # track (the same numbers, key by key)
    n = res.trajectory_length(0)
    mine = course_metrics(Course([[0, 0], [3, 0]], speed=0.5), res.t[:n], res.X[0, :n],
                          res.Y[0, :n])
    assert metrics == mine


def test_scenario_course_metrics_use_the_files_reach_radius():
    """An L-shaped course with a 0.6 m reach radius in the file: the run's course metrics
    are course_metrics with that radius (the end counts as reached 0.6 m early: finished
    at 7.38 s, against 8.26 s with the default 0.1 m), so a metric that dropped the file's
    radius, or read another track, fails."""
    from twipkit.analysis.metrics import simulation_metrics

    course = {"waypoints": [[0, 0], [2, 0], [2, 2]], "speed": 0.5, "reach_radius": 0.6,
              "lookahead": 0.8}
    res = run_scenario(scenario_from_dict(_scenario(course)))
    n = res.trajectory_length(0)
    metrics = simulation_metrics(res)["course"]
    wide = course_metrics(Course(course["waypoints"], speed=0.5, reach_radius=0.6),
                          res.t[:n], res.X[0, :n], res.Y[0, :n])
    narrow = course_metrics(Course(course["waypoints"], speed=0.5), res.t[:n],
                            res.X[0, :n], res.Y[0, :n])
    assert metrics == wide and metrics["finished"]
    # the radius matters on this run (finished earlier with the wider one)
    assert metrics["time_to_finish"] < narrow["time_to_finish"] - 0.5


@pytest.mark.parametrize(("course", "message"), [
    ({"waypoints": [[0, 0]], "speed": 1.0}, r"at least two \[X, Y\] pairs"),
    ({"waypoints": [[0, 0], [1, float("nan")]], "speed": 1.0},
     r"\[course\] waypoints: point 2: expected finite numbers"),
    ({"waypoints": [[0, 0], [0, 0], [1, 1]], "speed": 1.0}, "same point"),
    ({"waypoints": [[0, 0], [1, 1]], "speed": -1.0},
     r"\[course\] speed: expected a number > 0 \(m/s\)"),
    ({"waypoints": [[0, 0], [1, 1]], "speed": [1.0, 2.0]}, r"one per leg \(1 legs\)"),
    ({"waypoints": [[0, 0], [1, 1]]}, r"\[course\] speed: required, missing"),
    ({"waypoints": [[0, 0], [1, 1]], "speed": 1.0, "laps": 2}, r"\[course\] laps: unknown key"),
    ({"waypoints": [[0, 0], [1, 1]], "speed": 1.0, "loop": "yes"}, "true or false"),
    ({"waypoints": [[0, 0], [1, 1]], "speed": 1.0, "lookahead": 0},
     r"\[course\] lookahead: expected a number > 0 \(m\)"),
])
def test_bad_courses_name_the_key(course, message):
    with pytest.raises(ConfigError, match=message) as info:
        scenario_from_dict(_scenario(course), where="drive.toml")
    assert str(info.value).startswith("drive.toml: ")


def test_course_and_reference_are_exclusive():
    with pytest.raises(ConfigError, match=r"remove \[reference\] or \[course\]"):
        scenario_from_dict(_scenario({"waypoints": [[0, 0], [1, 0]], "speed": 1.0},
                                     reference={"v": 1.0}))


# ------------------------------------------------------------------ the compiled law
L_COURSE = dict(waypoints=[[0, 0], [2, 0], [2, 2]], speed=[0.5, 0.4], lookahead=0.4,
                reach_radius=0.15)


def _figure_eight():
    from twipkit.sim.scenario import load_scenario

    return load_scenario(EXAMPLES / "muhammad2013_figure_eight.toml")


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("which", ["open", "loop"])
def test_compiled_follower_matches_the_oracle_call_by_call(which):
    """The compiled law (called from Python, for a batch) against the scalar oracle of
    tests/engine_oracles.py, robot by robot, on paths that wander around the course (off
    it, backward, across a figure-eight's crossing, past an open course's end). Bound
    1e-12: the two compute the same operations in the same order, except that the
    compiled law may fuse a multiply-add (fastmath "contract"), a rounding of 1e-16
    relative on values of at most ~10 (m, rad, m/s)."""
    from tests.engine_oracles import PurePursuit

    course = Course(**L_COURSE) if which == "open" else _figure_eight().course
    follower = CourseFollower(course)
    n, steps = 16, 400
    follower.reset(n)
    oracles = [PurePursuit(follower) for _ in range(n)]
    rng = np.random.default_rng(11)
    # each robot walks along the course (at 1.5 its length over the run) with lateral
    # wander and occasional backward steps
    s = np.cumsum(rng.uniform(-0.01, 0.03, size=(steps, n)) * course.length / 8, axis=0)
    for k in range(steps):
        point, _ = course.point_at(np.clip(s[k], 0, None))
        XY = point + rng.normal(0.0, 0.1, size=(n, 2))
        x = rng.normal(0.0, 0.5, size=(n, 6))
        ref = follower(k * 0.02, x, XY)
        for i in range(n):
            y = [*x[i], *XY[i]]
            want = oracles[i].reference(y)
            assert np.max(np.abs(ref[i] - want)) <= 1e-12, (k, i, ref[i], want)
            assert abs(follower.progress[i] - oracles[i].progress) <= 1e-12


@pytest.mark.parametrize("which", ["open", "loop"])
def test_engine_runs_the_follower_compiled_and_matches_the_oracle_loop(which):
    """A whole closed-loop run: the engine, with the follower compiled inside the tick
    loop (SimResult.kernel "compiled"), against tests/engine_oracles.run with the
    follower's oracle evaluated each tick (the L-shaped open course to its stop; the
    figure-eight example's lap, across its crossing). Bound 1e-9 on every recorded
    signal: the per-tick laws agree to ~1e-15 and the LQR loop is stable, so rounding
    differences do not grow (measured: ~1e-14); a law that drifts (another leg, another
    speed) moves the path by millimetres."""
    from tests import engine_oracles
    from tests.engine_oracles import PurePursuit

    model = load_model("muhammad2013")
    if which == "open":
        course, duration, x0 = Course(**L_COURSE), 14.0, np.zeros(6)
        ctrl = StateFeedbackController(lqr(model.linearize(), q=Q, r=1.0), dt=0.02)
    else:
        from twipkit.config.assembly import assemble

        spec = _figure_eight()
        course, duration = spec.course, spec.duration
        ctrl = assemble(spec).controller
        x0 = np.zeros(6)
        x0[2] = math.pi / 4
    follower = CourseFollower(course)
    res = simulate(model, ctrl, duration=duration, x0=x0, reference=follower, substeps=4)
    assert res.kernel == "compiled"
    ctrl.reset(1)
    want = engine_oracles.run(model, ctrl, duration=duration, x0=x0, substeps=4,
                              follower=PurePursuit(follower))
    assert res.status == (want.status,)
    for got, ref in ((res.states[0], want.states), (res.references[0], want.references),
                     (np.stack([res.X[0], res.Y[0]], axis=1), want.XY),
                     (res.commands[0], want.commands)):
        assert np.max(np.abs(got - ref)) <= 1e-9
    # the run drives the course: every waypoint reached
    assert course_metrics(course, res.t, res.X[0], res.Y[0])["finished"]


def test_a_restarted_robot_follows_the_course_as_a_fresh_one():
    """reset_robots clears the follower's progress with every other law state: robot 0,
    restarted after 3 s of driving, then runs as a fresh robot would."""
    from twipkit.sim.engine import Stepper

    model = load_model("muhammad2013")
    ctrl = StateFeedbackController(lqr(model.linearize(), q=Q, r=1.0), dt=0.02)
    course = Course(**L_COURSE)
    s = Stepper(model, ctrl, batch=2, x0=np.zeros(6), reference=CourseFollower(course),
                substeps=4)
    s.advance(ticks=150)
    assert s.XY[0, 0] > 0.8         # driven along the first leg (~1 m in 3 s)
    s.reset_robots(np.array([True, False]), np.zeros((1, 6)))
    s.advance(ticks=200)
    fresh = Stepper(model, ctrl, x0=np.zeros(6), reference=CourseFollower(course),
                    substeps=4)
    fresh.advance(ticks=200)
    np.testing.assert_allclose(s.state[0], fresh.state[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.XY[0], fresh.XY[0], rtol=0, atol=1e-12)
