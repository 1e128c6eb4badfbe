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
