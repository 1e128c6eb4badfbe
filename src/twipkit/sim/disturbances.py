"""Disturbances: force steps, pulses and impulses on the body or the wheels; parameter
variation (body mass and inertia scaling, ground slope) as per-robot parameter rows.

A force disturbance adds, while it acts (``start <= t < start + duration``), its magnitude
times its application vector to the model's disturbance input ``d`` (N, 3): f_body, f_left,
f_right, N. The classes here describe the forces; the law that sums them at a time is
compiled once (:func:`twipkit.sim.engine.laws.force`) and runs in the tick loop and in
:func:`~twipkit.sim.engine.simulate_reference`;
:func:`twipkit.sim.engine.offline.disturbance_forces` evaluates it at a time of one's own.

``f_body`` acts at the body's centre of mass G, ``f_left``/``f_right`` at the wheel centres,
all horizontal along the heading (DESIGN.md conventions). A push at another height ``h`` on
the body (above the axle) is applied *exactly*, through the same inputs: a horizontal force
``F`` at body point P contributes the generalised forces ``F`` to the v-equation and
``F h cos(phi)`` to the phi-equation (and nothing to yaw, on the centre line). The force
``(h/d) F`` at G (height d) plus ``(1 - h/d) F / 2`` at each wheel centre (height 0, no phi
term) contributes ``F`` and ``(h/d) F d cos(phi) = F h cos(phi)``: the same generalised
forces at every tilt, so the same motion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from twipkit.errors import ConfigError
from twipkit.params import PARAM_NAMES
from twipkit.validation import check_number

__all__ = ["ForceDisturbance", "application_vector", "force_impulse", "force_pulse",
           "force_step", "varied_params"]

_TARGETS = ("body", "left", "right", "wheels")


def application_vector(on: str, *, height: float | None = None,
                       com_height: float | None = None) -> np.ndarray:
    """How a unit force on ``on`` maps to (f_body, f_left, f_right), shape (3,).

    Parameters
    ----------
    on : {"body", "left", "right", "wheels"}
        Where it acts: the body (at G, or at ``height``), one wheel centre, or both wheel
        centres (split equally: no yaw moment).
    height : float, optional
        For ``on="body"``: height of the point of application above the axle, m; None for G.
    com_height : float, optional
        The robot's axle-to-G distance d, m (needed with ``height``).
    """
    if on not in _TARGETS:
        raise ConfigError(f"a force acts on one of {list(_TARGETS)}; got {on!r}")
    if on == "left":
        return np.array([0.0, 1.0, 0.0])
    if on == "right":
        return np.array([0.0, 0.0, 1.0])
    if on == "wheels":
        return np.array([0.0, 0.5, 0.5])
    if height is None:
        return np.array([1.0, 0.0, 0.0])
    h = check_number(height, "force height (m above the axle)")
    if com_height is None:
        raise ConfigError("a force at a height needs the robot's com_height (a physical "
                          "robot); got none")
    d = check_number(com_height, "com_height (m)", positive=True)
    share = h / d    # module docstring: same generalised forces as the force at P
    return np.array([share, 0.5 * (1.0 - share), 0.5 * (1.0 - share)])


@dataclass(frozen=True)
class ForceDisturbance:
    """A force ``magnitude`` (N) on ``on`` over ``start <= t < start + duration``.

    Use :func:`force_step`, :func:`force_pulse` or :func:`force_impulse` to build one.

    Attributes
    ----------
    kind : str
        ``"step"``, ``"pulse"`` or ``"impulse"`` (description only).
    start : float
        Onset time, s.
    duration : float
        Length, s; ``inf`` for a step.
    magnitude : float or numpy.ndarray (N,)
        Force, N, positive along the heading; an array gives each robot its own.
    vector : numpy.ndarray (3,)
        Share of the force on (f_body, f_left, f_right) (:func:`application_vector`).
    on : str
        Where it acts (description).
    height : float or None
        Height of application on the body, m above the axle (description).
    """

    kind: str
    start: float
    duration: float
    magnitude: float | np.ndarray
    vector: np.ndarray
    on: str = "body"
    height: float | None = None
    _mag: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_mag", np.atleast_1d(np.asarray(self.magnitude,
                                                                  dtype=float)))

    def breakpoints(self) -> tuple[float, ...]:
        """Times where the force jumps, s (an adaptive solver must stop there)."""
        end = self.start + self.duration
        return (self.start,) if math.isinf(end) else (self.start, end)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        mag = self._mag.tolist() if self._mag.size > 1 else float(self._mag[0])
        return {"kind": self.kind, "on": self.on, "height": self.height, "start": self.start,
                "duration": None if math.isinf(self.duration) else self.duration,
                "force": mag}


def _build(kind: str, *, start: float, duration: float, force: Any, on: str,
           height: float | None, com_height: float | None) -> ForceDisturbance:
    start = check_number(start, f"{kind} start (s)", non_negative=True)
    magnitude = np.asarray(force, dtype=float)
    if not np.all(np.isfinite(magnitude)) or magnitude.ndim > 1:
        raise ConfigError(f"{kind} force must be a finite number (N) or one per robot; got "
                          f"{force!r}")
    if height is not None and on != "body":
        raise ConfigError(f"a force height applies to on='body' only; got on={on!r} with "
                          f"height={height!r}")
    vector = application_vector(on, height=height, com_height=com_height)
    mag = float(magnitude) if magnitude.ndim == 0 else magnitude
    return ForceDisturbance(kind=kind, start=start, duration=duration, magnitude=mag,
                            vector=vector, on=on, height=height)


def force_step(*, start: float, force: float | Sequence[float], on: str = "body",
               height: float | None = None, com_height: float | None = None
               ) -> ForceDisturbance:
    """A force switched on at ``start`` (s) and held: ``force`` N on ``on``.

    ``height`` (m above the axle, body only) and ``com_height`` (m): see
    :func:`application_vector`.
    """
    return _build("step", start=start, duration=math.inf, force=force, on=on, height=height,
                  com_height=com_height)


def force_pulse(*, start: float, duration: float, force: float | Sequence[float],
                on: str = "body", height: float | None = None,
                com_height: float | None = None) -> ForceDisturbance:
    """A rectangular force pulse: ``force`` N for ``duration`` s from ``start`` s."""
    duration = check_number(duration, "pulse duration (s)", positive=True)
    return _build("pulse", start=start, duration=duration, force=force, on=on, height=height,
                  com_height=com_height)


def force_impulse(*, start: float, impulse: float | Sequence[float], duration: float,
                  on: str = "body", height: float | None = None,
                  com_height: float | None = None) -> ForceDisturbance:
    """An impulse of ``impulse`` N s delivered as a rectangular pulse of ``duration`` s.

    The pulse's force is ``impulse / duration``; a real push is never instantaneous, and a
    duration of a few ms (shorter than the controller's reaction) is a fair kick.
    """
    duration = check_number(duration, "impulse duration (s)", positive=True)
    imp = np.asarray(impulse, dtype=float)
    out = _build("impulse", start=start, duration=duration, force=imp / duration, on=on,
                 height=height, com_height=com_height)
    return out


def varied_params(base: np.ndarray, *, mass_scale: ArrayLike = 1.0,
                  inertia_scale: ArrayLike = 1.0, slope: ArrayLike | None = None,
                  batch: int | None = None) -> np.ndarray:
    """Per-robot parameter rows with the body's mass / inertias scaled and the slope set.

    Muhammad et al. (2013)'s robustness test doubles the body's mass and inertia (``mass_scale=2,
    inertia_scale=2``), the same as :meth:`RobotParams.scaled`.

    Parameters
    ----------
    base : numpy.ndarray (19,)
        The nominal parameter vector (:data:`twipkit.params.PARAM_NAMES` order).
    mass_scale, inertia_scale : float or sequence of float
        Factor on body mass, and on the three body inertias; one per robot or shared.
    slope : float or sequence of float, optional
        Ground slope, rad (uphill along world +X); None keeps the base value.
    batch : int, optional
        Number of robots; by default the length of the longest sequence given (1 if none).

    Returns
    -------
    numpy.ndarray (batch, 19)
    """
    base = np.asarray(base, dtype=float)
    if base.shape != (len(PARAM_NAMES),):
        raise ConfigError(f"base parameters must be a ({len(PARAM_NAMES)},) vector; got "
                          f"{base.shape}")
    values = {"mass_scale": mass_scale, "inertia_scale": inertia_scale, "slope": slope}
    arrays = {k: None if v is None else np.atleast_1d(np.asarray(v, dtype=float))
              for k, v in values.items()}
    lengths = {len(a) for a in arrays.values() if a is not None and len(a) > 1}
    if len(lengths) > 1 or (batch is not None and lengths and lengths != {batch}):
        raise ConfigError(f"per-robot variations must all have the same length (the number "
                          f"of robots{'' if batch is None else f', {batch}'}); got lengths "
                          f"{ {k: len(a) for k, a in arrays.items() if a is not None} }")
    n = batch if batch is not None else (lengths.pop() if lengths else 1)
    rows = np.tile(base, (n, 1))
    index = {name: i for i, name in enumerate(PARAM_NAMES)}
    for key in ("mass_scale", "inertia_scale"):
        a = arrays[key]
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ConfigError(f"{key} must be positive factors; got {values[key]!r}")
    rows[:, index["body_mass"]] *= arrays["mass_scale"]
    for name in ("inertia_pitch", "inertia_yaw", "inertia_roll"):
        rows[:, index[name]] *= arrays["inertia_scale"]
    if arrays["slope"] is not None:
        s = arrays["slope"]
        if not np.all(np.isfinite(s)) or np.any(np.abs(s) >= math.pi / 2):
            raise ConfigError(f"slope must be in (-pi/2, pi/2) rad; got {slope!r}")
        rows[:, index["slope"]] = s
    return rows
