"""Driving a course: waypoints in the plane and a pure-pursuit path follower.

A :class:`Course` is a polyline through waypoints (closed when ``loop``), driven at a speed
per leg. :class:`CourseFollower` is a :class:`~twipkit.sim.reference.ReferenceLaw`: each tick
it turns every robot's pose into references for any controller kind:

* progress: the robot's arc length ``s`` along the course, the nearest point on the current
  leg or the next two (never backward, so a figure-eight's crossing does not jump legs);
* pure pursuit (Coulter 1992): the goal point lies ``lookahead`` metres further along the
  course; the heading reference is the direction to it, ``psi_ref = psi + wrap(atan2(goal -
  position) - psi)``, and the yaw-rate reference the pursuit arc's, ``v_ref * 2 sin(alpha) /
  lookahead`` (``alpha`` the angle between heading and goal);
* speed: the leg's speed; on an open course it falls linearly to zero over the last
  ``max(lookahead, speed * BRAKE_TIME / 2)`` metres (a ramp of :data:`BRAKE_TIME`), and the
  robot stops (speed 0, heading held) at the end;
* the reference is ``(x_ref, v_ref, psi_ref, psi_dot_ref, 0, 0)``: the distance reference is
  the robot's own ``x`` (a controller with a position loop then holds no distance error and
  follows the speed), except at an open course's end, where it is ``x`` plus the signed
  distance to the end point along the last leg, so a position loop brings the robot back to
  it after an overshoot.

The follower is a compiled law of the engine (:func:`twipkit.sim.engine.laws.pure_pursuit`,
run inside the tick loop); :class:`CourseFollower` holds its parameters. The metrics of a run
(cross-track error, time to finish, waypoints reached) are computed from the recorded path
by :mod:`twipkit.analysis.course`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.names import N_STATES
from twipkit.sim.reference import ReferenceLaw

__all__ = ["BRAKE_TIME", "Course", "CourseFollower"]

BRAKE_TIME = 4.0
"""s: an open course's end is approached on a speed ramp this long (a balancing robot must
lean back before it can slow down, so it brakes gently)."""


@dataclass(frozen=True, eq=False)
class Course:
    """Waypoints to drive through.

    Attributes
    ----------
    waypoints : numpy.ndarray (K, 2)
        Points in the plane (X, Y), m; K >= 2, consecutive points distinct.
    speed : numpy.ndarray (legs,)
        Speed along each leg (toward waypoint k + 1; the closing leg last), m/s > 0.
    loop : bool
        The course closes from the last waypoint back to the first (driven lap after lap).
    lookahead : float
        Pure-pursuit lookahead distance, m.
    reach_radius : float
        A waypoint counts as reached when the robot passes within this distance, m.

    Raises
    ------
    ConfigError
        Fewer than two waypoints, a non-finite number, repeated consecutive waypoints, a
        non-positive speed or distance; the message says what was expected.
    """

    waypoints: np.ndarray
    speed: np.ndarray
    loop: bool = False
    lookahead: float = 0.5
    reach_radius: float = 0.25
    where: str = "course"

    def __post_init__(self) -> None:
        w = self.where
        try:
            pts = np.array(self.waypoints, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{w}.waypoints must be a list of [X, Y] pairs (m); got "
                              f"{self.waypoints!r}") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ConfigError(f"{w}.waypoints must be at least two [X, Y] pairs (m); got "
                              f"shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            bad = int(np.argwhere(~np.isfinite(pts))[0, 0])
            raise ConfigError(f"{w}.waypoints[{bad}] must be finite numbers (m); got "
                              f"{pts[bad].tolist()}")
        legs = np.diff(np.vstack([pts, pts[:1]]) if self.loop else pts, axis=0)
        lengths = np.hypot(legs[:, 0], legs[:, 1])
        if np.any(lengths <= 0):
            k = int(np.argmax(lengths <= 0))
            raise ConfigError(f"{w}.waypoints[{k}] and the next one are the same point; "
                              f"expected distinct consecutive waypoints")
        speed = np.array(self.speed, dtype=float).reshape(-1)
        if speed.size == 1:
            speed = np.full(len(lengths), float(speed[0]))
        if speed.size != len(lengths) or not np.all(np.isfinite(speed)) or np.any(speed <= 0):
            raise ConfigError(f"{w}.speed must be a positive speed (m/s) or one per leg "
                              f"({len(lengths)} legs); got {np.asarray(self.speed).tolist()}")
        for name in ("lookahead", "reach_radius"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ConfigError(f"{w}.{name} must be a positive distance (m); got {value!r}")
        object.__setattr__(self, "waypoints", pts)
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "_lengths", lengths)
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum(lengths)]))

    # ----------------------------------------------------------------- geometry
    @property
    def vertices(self) -> np.ndarray:
        """The polyline's vertices, (legs + 1, 2): the waypoints, the first again if ``loop``."""
        return np.vstack([self.waypoints, self.waypoints[:1]]) if self.loop else self.waypoints

    @property
    def length(self) -> float:
        """Length of the course (one lap), m."""
        return float(self._starts[-1])  # type: ignore[attr-defined]

    @property
    def legs(self) -> int:
        """Number of legs."""
        return len(self._lengths)  # type: ignore[attr-defined]

    def point_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (N, 2) and leg indices (N,) at arc lengths ``s`` (m; wrapped on a loop,
        clamped to the ends otherwise)."""
        s = np.asarray(s, dtype=float)
        s = np.mod(s, self.length) if self.loop else np.clip(s, 0.0, self.length)
        starts = self._starts  # type: ignore[attr-defined]
        leg = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, self.legs - 1)
        v = self.vertices
        frac = (s - starts[leg]) / self._lengths[leg]  # type: ignore[attr-defined]
        return v[leg] + frac[:, None] * (v[leg + 1] - v[leg]), leg

    def distance_to_path(self, XY: np.ndarray) -> np.ndarray:
        """Distance (m) of each point (..., 2) to the nearest point of the course."""
        XY = np.asarray(XY, dtype=float)
        v = self.vertices
        a, b = v[:-1], v[1:]
        d = b - a
        rel = XY[..., None, :] - a
        u = np.clip((rel * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
        near = a + u[..., None] * d
        return np.min(np.hypot(*np.moveaxis(XY[..., None, :] - near, -1, 0)), axis=-1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"waypoints": self.waypoints.tolist(), "speed": self.speed.tolist(),
                "loop": self.loop, "lookahead": self.lookahead,
                "reach_radius": self.reach_radius, "length": self.length}


class CourseFollower(ReferenceLaw):
    """Pure pursuit of a :class:`Course` (module docstring), for N robots at once.

    The law itself is compiled (:func:`twipkit.sim.engine.laws.pure_pursuit`); this class
    holds its validated parameters, their arrays (:meth:`arrays`) and, when called outside
    the engine's tick loop (an environment's observation), the robots' progress.

    Parameters
    ----------
    course : Course
        What to drive.
    window : int
        Legs ahead of the current one searched for the nearest point (2: a crossing of the
        course never skips ahead).
    """

    def __init__(self, course: Course, *, window: int = 2) -> None:
        if not isinstance(course, Course):
            raise ConfigError(f"CourseFollower needs a Course; got {type(course).__name__}")
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or \
                window < 0:
            raise ConfigError(f"CourseFollower window must be a whole number of legs >= 0; "
                              f"got {window!r}")
        self.course = course
        self.window = int(window)
        self.reset(1)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The law's parameters: the course table (legs + 1, ``CW_WIDTH``) and the config
        row (``CP_WIDTH``,), laid out by :mod:`twipkit.sim.engine.layout`."""
        from twipkit.sim.engine import layout as L

        c = self.course
        W = np.zeros((c.legs + 1, L.CW_WIDTH))
        W[:, L.CW_X:L.CW_Y + 1] = c.vertices
        W[:, L.CW_START] = c._starts  # type: ignore[attr-defined]
        W[:-1, L.CW_LEN] = c._lengths  # type: ignore[attr-defined]
        W[:-1, L.CW_SPEED] = c.speed
        P = np.zeros(L.CP_WIDTH)
        P[L.CP_LOOP] = 1.0 if c.loop else 0.0
        P[L.CP_LOOKAHEAD] = c.lookahead
        P[L.CP_WINDOW] = self.window
        P[L.CP_LENGTH] = c.length
        P[L.CP_BRAKE_TIME] = BRAKE_TIME
        P[L.CP_DONE] = 0.05 * c.lookahead     # m to go at which an open course is done
        return W, P

    def reset(self, batch: int) -> None:
        """Every robot starts at the beginning of the course."""
        from twipkit.sim.engine import layout as L

        self.batch = int(batch)
        self.state = np.zeros((self.batch, L.CS_WIDTH))   # the law's per-robot state

    @property
    def progress(self) -> np.ndarray:
        """(N,) each robot's arc length along the course, m (laps add); a view: writing
        it moves the robots' progress."""
        from twipkit.sim.engine import layout as L

        return self.state[:, L.CS_PROGRESS]

    def __call__(self, t: float, x: np.ndarray, XY: np.ndarray) -> np.ndarray:
        """References (N, 6) for states ``x`` (N, 6) and positions ``XY`` (N, 2), the
        robots' progress advanced (the compiled law, called from Python)."""
        from twipkit.sim.engine.laws import pure_pursuit_batch

        x = np.asarray(x, dtype=float)
        XY = np.asarray(XY, dtype=float)
        if x.shape != (self.batch, N_STATES) or XY.shape != (self.batch, 2):
            raise ConfigError(f"CourseFollower: expected states ({self.batch}, 6) and "
                              f"positions ({self.batch}, 2); got {x.shape} and {XY.shape}")
        W, P = self.arrays()
        ref = np.zeros((self.batch, N_STATES))
        pure_pursuit_batch(np.concatenate([x, XY], axis=1), W, P, self.state, ref)
        return ref

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"kind": "pure-pursuit", **self.course.to_dict()}
