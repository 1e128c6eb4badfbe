"""Metrics of driving a course: cross-track error, waypoints reached, time to finish."""

from __future__ import annotations

from typing import Any

import numpy as np

from twipkit.sim.course import Course

__all__ = ["course_metrics"]


def course_metrics(course: Course, t: np.ndarray, X: np.ndarray, Y: np.ndarray) -> dict[str, Any]:
    """How well one robot drove ``course``.

    Parameters
    ----------
    course : Course
    t : array (T,)
        Sample times, s.
    X, Y : array (T,)
        The robot's path, m (its own trajectory: up to its end).

    Returns
    -------
    dict
        ``cross_track_rms``, ``cross_track_max`` (m: distance to the nearest point of the
        course, rms over time and largest), ``waypoints_reached`` (how many waypoints were
        passed within ``reach_radius``, in order; on a loop the return to the first counts
        as the last), ``waypoints_total``, ``finished`` (bool) and ``time_to_finish`` (s,
        when the last one was reached, or None).
    """
    t = np.asarray(t, dtype=float)
    XY = np.column_stack([np.asarray(X, dtype=float), np.asarray(Y, dtype=float)])
    e = course.distance_to_path(XY)
    targets = course.vertices if course.loop else course.waypoints
    reached, when = 0, None
    k = 0
    for j, target in enumerate(targets):
        d = np.hypot(*(XY[k:] - target).T)
        # a loop's first waypoint is the start: reached at once; its return counts at the end
        hit = np.flatnonzero(d <= course.reach_radius)
        if hit.size == 0:
            break
        if course.loop and j == len(targets) - 1:
            # the return: after leaving the start's neighbourhood
            away = np.flatnonzero(d > course.reach_radius)
            hit = hit[hit > away[0]] if away.size else hit[:0]
            if hit.size == 0:
                break
        k += int(hit[0])
        reached += 1
        when = float(t[k])
    finished = reached == len(targets)
    return {
        "cross_track_rms": float(np.sqrt(np.mean(e ** 2))) if e.size else None,
        "cross_track_max": float(np.max(e)) if e.size else None,
        "waypoints_reached": reached, "waypoints_total": len(targets),
        "finished": finished, "time_to_finish": when if finished else None,
    }
