"""Gain scheduling across multiple operating points (Muhammad et al. 2013, "proposed controller").

Muhammad et al. 2013 designs one state feedback ``u = -K_i x + N_i r`` per sector model i, and
"selects one set of the gains (K_i, N_i) at a time based on the operating point at which the plant
operates" (section IV.1). The premise variables are the tilt ``phi`` and tilt rate ``phi_dot``; the
paper's 14 points are ``phi in {0, pi/18, ..., pi/3}`` x ``phi_dot in {0, 6}`` (odd models at 0
rad/s, even ones at 6 rad/s).

Selection
---------
``"nearest"`` (the paper): the premise point nearest to the measured ``(phi, phi_dot)`` in the
distance ``((phi - phi_i) / s_phi)^2 + ((phi_dot - phi_dot_i) / s_rate)^2``. On a rectangular grid
this is the per-variable nearest point whatever the scales; the scales (default: the grid spacings)
matter only for scattered points. ``"linear"`` (an option the paper lacks): bilinear interpolation
of K and N between the four surrounding grid points (the points must form a rectangular grid), held
constant beyond the grid's edge. Interpolated gains are not guaranteed to stabilise the frozen model
between points; for Muhammad et al. (2013)'s schedule they do (the tests check the closed-loop poles
at the midpoints).

Negative tilts and rates (mirroring)
------------------------------------
The paper's points cover only ``phi >= 0`` and ``phi_dot >= 0``. The sector model is
point-symmetric: ``sin(-phi)/(-phi) = sin(phi)/phi``, ``cos`` is even and
``sin(-phi_i) (-phi_dot_i) = sin(phi_i) phi_dot_i``, so the model at ``(-phi, -phi_dot)``
equals the model at ``(phi, phi_dot)`` (the front-back mirror of the robot). The model at
``(phi, -phi_dot)`` is a different one: the ``phi_dot`` column of the ``phi_dot^2`` terms
changes sign. :func:`muhammad2013_schedule` therefore offers

* ``mirror="none"``: the paper's 14 points only (a negative tilt selects a ``phi = 0`` model);
* ``mirror="point"``: plus ``(-phi_i, -phi_dot_i)`` (27 points; each mirror designed on its own
  sector model, which reproduces the original gains);
* ``mirror="full"`` (default): every sign combination, ``phi in {-pi/3, ..., pi/3}`` x
  ``phi_dot in {-6, 0, 6}`` (39 points, a rectangular grid, needed for ``"linear"``); the
  ``(phi, -phi_dot)`` designs are new ones on their own sector models.

Every design here is made on a sector model, so the controllers use the absolute form
``u = -K x + N r`` (Muhammad et al. 2013, eq. 13).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from twipkit.control.base import BuiltinController
from twipkit.control.state_feedback import (
    MUHAMMAD2013_DRIVE_POLES,
    MUHAMMAD2013_YAW_POLES,
    StateFeedbackController,
    StateFeedbackDesign,
    pole_placement_decoupled,
)
from twipkit.errors import ConfigError, DesignError
from twipkit.model.linear import LinearModel
from twipkit.names import STATE_INDEX

__all__ = [
    "MUHAMMAD2013_PREMISE_POINTS",
    "GainSchedule",
    "ScheduledController",
    "SectorModelSource",
    "conventional_controller",
    "design_schedule",
    "muhammad2013_schedule",
    "muhammad2013_scheduled_controller",
]

MUHAMMAD2013_PREMISE_POINTS: tuple[tuple[float, float], ...] = tuple(
    (i * np.pi / 18.0, rate) for i in range(7) for rate in (0.0, 6.0))
"""Muhammad et al. 2013, eq. 10-11: model 2i+1 at (i pi/18, 0), model 2i+2 at (i pi/18, 6 rad/s)."""

_PHI = STATE_INDEX["phi"]
_PHI_DOT = STATE_INDEX["phi_dot"]


class SectorModelSource(Protocol):
    """Anything with Muhammad et al. (2013)'s sector models (a :class:`twipkit.model.TwipModel`)."""

    def sector_model(self, phi: float, phi_dot: float = 0.0) -> LinearModel:
        """The sector model at premise (phi, phi_dot)."""


@dataclass(frozen=True)
class GainSchedule:
    """Gains designed at premise points ``(phi_i, phi_dot_i)``.

    Attributes
    ----------
    premises : numpy.ndarray, shape (n, 2)
        Premise points (phi in rad, phi_dot in rad/s).
    designs : tuple of StateFeedbackDesign
        One design per point (no integral action).
    labels : tuple of str
        A name per point (e.g. ``"model 4"``, ``"model 4 mirrored (-phi, -phi_dot)"``).
    scales : numpy.ndarray, shape (2,)
        Distance scales (rad, rad/s) for nearest-point selection.
    """

    premises: np.ndarray
    designs: tuple[StateFeedbackDesign, ...]
    labels: tuple[str, ...]
    scales: np.ndarray
    K: np.ndarray = field(init=False, repr=False)
    N: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        premises = np.asarray(self.premises, dtype=float)
        if premises.ndim != 2 or premises.shape[1] != 2 or premises.shape[0] == 0:
            raise DesignError(f"premise points must be a non-empty list of (phi, phi_dot) "
                              f"pairs; got shape {premises.shape}")
        if len(self.designs) != premises.shape[0] or len(self.labels) != premises.shape[0]:
            raise DesignError(f"a schedule needs one design and one label per premise point; "
                              f"got {premises.shape[0]} points, {len(self.designs)} designs, "
                              f"{len(self.labels)} labels")
        for i, d in enumerate(self.designs):
            if not isinstance(d, StateFeedbackDesign):
                raise DesignError(f"schedule entry {i} must be a StateFeedbackDesign; got "
                                  f"{type(d).__name__}")
            if d.integral_states or d.dt is not None:
                raise DesignError(f"schedule entry {i} ({self.labels[i]}): scheduled gains "
                                  f"must be continuous static designs without integral action")
        unique = np.unique(np.round(premises, 12), axis=0)
        if unique.shape[0] != premises.shape[0]:
            raise DesignError("premise points must be distinct; got duplicates in "
                              f"{premises.tolist()}")
        scales = np.asarray(self.scales, dtype=float)
        if scales.shape != (2,) or not np.all(scales > 0):
            raise DesignError(f"distance scales must be two positive numbers (rad, rad/s); got "
                              f"{self.scales!r}")
        object.__setattr__(self, "premises", premises)
        object.__setattr__(self, "scales", scales)
        object.__setattr__(self, "K", np.stack([d.K for d in self.designs]))
        object.__setattr__(self, "N", np.stack([d.N for d in self.designs]))

    # ------------------------------------------------------------------ selection
    def nearest(self, phi: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
        """Index of the nearest premise point for each (phi, phi_dot), shape like phi."""
        phi = np.asarray(phi, dtype=float)
        rate = np.asarray(phi_dot, dtype=float)
        d2 = (((phi[..., None] - self.premises[:, 0]) / self.scales[0]) ** 2
              + ((rate[..., None] - self.premises[:, 1]) / self.scales[1]) ** 2)
        return np.argmin(d2, axis=-1)

    def grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rectangular grid ``(phis, rates, index)`` with ``index[i, j]`` the point at
        ``(phis[i], rates[j])``; DesignError if the points do not form one."""
        phis = np.unique(self.premises[:, 0])
        rates = np.unique(self.premises[:, 1])
        index = -np.ones((phis.size, rates.size), dtype=int)
        for k, (p, r) in enumerate(self.premises):
            index[np.searchsorted(phis, p), np.searchsorted(rates, r)] = k
        if np.any(index < 0):
            raise DesignError(f"linear interpolation needs the premise points to form a "
                              f"rectangular grid; {phis.size} tilts x {rates.size} rates need "
                              f"{phis.size * rates.size} points, got {self.premises.shape[0]} "
                              f"(use mirror='full' for Muhammad et al. (2013)'s schedule)")
        return phis, rates, index

    def gains(self, phi: np.ndarray, phi_dot: np.ndarray, *,
              interpolation: str = "nearest") -> tuple[np.ndarray, np.ndarray]:
        """Scheduled (K, N) for each robot, each of shape (len(phi), 2, 6)."""
        phi = np.atleast_1d(np.asarray(phi, dtype=float))
        rate = np.atleast_1d(np.asarray(phi_dot, dtype=float))
        if interpolation == "nearest":
            idx = self.nearest(phi, rate)
            return self.K[idx], self.N[idx]
        if interpolation == "linear":
            phis, rates, index = self.grid()
            i0, wp = _bracket(phis, phi)
            j0, wr = _bracket(rates, rate)
            i1 = np.minimum(i0 + 1, phis.size - 1)
            j1 = np.minimum(j0 + 1, rates.size - 1)
            out = []
            for stack in (self.K, self.N):
                val = (((1 - wp) * (1 - wr))[:, None, None] * stack[index[i0, j0]]
                       + ((1 - wp) * wr)[:, None, None] * stack[index[i0, j1]]
                       + (wp * (1 - wr))[:, None, None] * stack[index[i1, j0]]
                       + (wp * wr)[:, None, None] * stack[index[i1, j1]])
                out.append(val)
            return out[0], out[1]
        raise ConfigError(f"gain-schedule interpolation must be 'nearest' or 'linear'; got "
                          f"{interpolation!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: one entry per premise point."""
        return {"points": [{"label": lab, "phi": float(p[0]), "phi_dot": float(p[1]),
                            **{k: v for k, v in d.to_dict().items()
                               if k in ("K", "N", "closed_loop_poles")}}
                           for lab, p, d in zip(self.labels, self.premises, self.designs)],
                "scales": self.scales.tolist()}


def _bracket(grid: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower grid index and weight in [0, 1] for each value (held at the edges)."""
    if grid.size == 1:
        return np.zeros(values.shape, dtype=int), np.zeros(values.shape)
    i0 = np.clip(np.searchsorted(grid, values, side="right") - 1, 0, grid.size - 2)
    w = (values - grid[i0]) / (grid[i0 + 1] - grid[i0])
    return i0, np.clip(w, 0.0, 1.0)


def _default_scales(premises: np.ndarray) -> np.ndarray:
    scales = []
    for col in range(2):
        values = np.unique(premises[:, col])
        steps = np.diff(values)
        scales.append(float(np.min(steps)) if steps.size else 1.0)
    return np.array(scales)


def design_schedule(model: SectorModelSource, *, points: Sequence[tuple[float, float]],
                    labels: Sequence[str] | None = None,
                    drive_poles: Sequence[complex] = tuple(MUHAMMAD2013_DRIVE_POLES),
                    yaw_poles: Sequence[complex] = tuple(MUHAMMAD2013_YAW_POLES),
                    reference_scaling: str = "eq21",
                    scales: Sequence[float] | None = None) -> GainSchedule:
    """Decoupled pole placement on the sector model at each premise point.

    Parameters
    ----------
    model : object with ``sector_model(phi, phi_dot) -> LinearModel``
        The robot model (:func:`twipkit.model.load_model`).
    points : sequence of (phi, phi_dot)
        Premise points, rad and rad/s.
    labels : sequence of str, optional
        Names of the points (default ``"phi=..., phi_dot=..."``).
    drive_poles, yaw_poles : sequence of complex
        Poles for every point (Muhammad et al. 2013 uses the same poles everywhere).
    reference_scaling : {"eq21", "steady-state"}
        How each N_i is chosen.
    scales : (float, float), optional
        Nearest-point distance scales; default the smallest grid spacings.
    """
    if not hasattr(model, "sector_model"):
        raise DesignError(f"gain scheduling needs a model with sector_model(phi, phi_dot); got "
                          f"{type(model).__name__}")
    premises = np.asarray(points, dtype=float)
    if premises.ndim != 2 or premises.shape[1] != 2:
        raise DesignError(f"premise points must be (phi, phi_dot) pairs; got {points!r}")
    labels = tuple(labels) if labels is not None else tuple(
        f"phi={p:.4g}, phi_dot={r:.4g}" for p, r in premises)
    designs = []
    for (phi, rate), label in zip(premises, labels):
        try:
            designs.append(pole_placement_decoupled(
                model.sector_model(float(phi), float(rate)), drive_poles=drive_poles,
                yaw_poles=yaw_poles, reference_scaling=reference_scaling))
        except DesignError as exc:
            raise DesignError(f"operating point {label}: {exc}") from exc
    return GainSchedule(premises=premises, designs=tuple(designs), labels=labels,
                        scales=_default_scales(premises) if scales is None else
                        np.asarray(scales, dtype=float))


def muhammad2013_schedule(model: SectorModelSource, *, mirror: str = "full",
                          drive_poles: Sequence[complex] = tuple(MUHAMMAD2013_DRIVE_POLES),
                          yaw_poles: Sequence[complex] = tuple(MUHAMMAD2013_YAW_POLES),
                          reference_scaling: str = "eq21") -> GainSchedule:
    """Muhammad et al. (2013)'s 14-point schedule (K_1..K_14, N_1..N_14), with optional mirrored
    points.

    Parameters
    ----------
    model : object with ``sector_model``
        The robot (Muhammad et al. (2013)'s is ``load_model("muhammad2013")``).
    mirror : {"none", "point", "full"}
        Points for negative tilts and rates (module docstring). The paper's points keep
        the labels ``"model 1"`` .. ``"model 14"`` and come first, in the paper's order.
    drive_poles, yaw_poles, reference_scaling
        As :func:`design_schedule`; the defaults are Muhammad et al. (2013)'s.

    Examples
    --------
    >>> from twipkit import load_model, muhammad2013_schedule
    >>> schedule = muhammad2013_schedule(load_model("muhammad2013"), mirror="none")
    >>> schedule.premises.shape          # (phi, phi_dot) of the 14 published models
    (14, 2)
    """
    base = list(MUHAMMAD2013_PREMISE_POINTS)
    labels = [f"model {i + 1}" for i in range(len(base))]
    points = list(base)
    if mirror not in ("none", "point", "full"):
        raise ConfigError(f"mirror must be 'none', 'point' or 'full'; got {mirror!r}")
    signs = {"none": [], "point": [(-1, -1)], "full": [(-1, -1), (1, -1), (-1, 1)]}[mirror]
    for sp, sr in signs:
        for (phi, rate), lab in zip(base, labels[: len(base)]):
            new = (sp * phi + 0.0, sr * rate + 0.0)
            if any(np.isclose(new[0], p) and np.isclose(new[1], r) for p, r in points):
                continue
            points.append(new)
            labels.append(f"{lab} mirrored ({'-' if sp < 0 else '+'}phi, "
                          f"{'-' if sr < 0 else '+'}phi_dot)")
    return design_schedule(model, points=points, labels=labels, drive_poles=drive_poles,
                           yaw_poles=yaw_poles, reference_scaling=reference_scaling,
                           scales=(np.pi / 18.0, 6.0))


class ScheduledController(BuiltinController):
    """State feedback whose gains follow the measured tilt and tilt rate (Muhammad et al. 2013);
    the law runs compiled in the engine (:class:`~twipkit.control.base.BuiltinController`).

    Each tick, for each robot: ``(K, N) = schedule.gains(phi, phi_dot)`` from the observation, then
    ``u = -K x + N r`` (Muhammad et al. 2013, eq. 13, absolute form, the designs being on sector
    models). The gains switch without memory or hysteresis, as in the paper; a static gain needs no
    discretisation (sample-rate remarks as :class:`StateFeedbackController`).

    Parameters
    ----------
    schedule : GainSchedule
        The designs.
    dt : float
        Sample period, s.
    interpolation : {"nearest", "linear"}
        Nearest premise point (the paper) or bilinear interpolation on a grid.
    """

    kind = "scheduled"

    def __init__(self, schedule: GainSchedule, *, dt: float,
                 interpolation: str = "nearest") -> None:
        super().__init__(dt=dt)
        if not isinstance(schedule, GainSchedule):
            raise ConfigError(f"ScheduledController needs a GainSchedule; got "
                              f"{type(schedule).__name__}")
        if interpolation not in ("nearest", "linear"):
            raise ConfigError(f"interpolation must be 'nearest' or 'linear'; got "
                              f"{interpolation!r}")
        if interpolation == "linear":
            schedule.grid()  # raises DesignError if the points are not a grid
        self.schedule = schedule
        self.interpolation = interpolation
        self.reset(1)

    def active_labels(self, observation: np.ndarray) -> list[str]:
        """Labels of the nearest premise points for an (N, 6) observation."""
        x = np.atleast_2d(np.asarray(observation, dtype=float))
        return [self.schedule.labels[i]
                for i in self.schedule.nearest(x[:, _PHI], x[:, _PHI_DOT])]

    def describe(self) -> dict[str, Any]:
        """Kind, rate, interpolation and the schedule."""
        return {"kind": self.kind, "dt": self.dt, "interpolation": self.interpolation,
                **self.schedule.to_dict()}


def muhammad2013_scheduled_controller(model: SectorModelSource, *, dt: float,
                                      interpolation: str = "nearest",
                                      mirror: str = "full") -> ScheduledController:
    """Muhammad et al. (2013)'s proposed controller: the 14-point schedule (+ mirrors) at 1/dt."""
    return ScheduledController(muhammad2013_schedule(model, mirror=mirror), dt=dt,
                               interpolation=interpolation)


def conventional_controller(model: SectorModelSource, *, dt: float,
                            drive_poles: Sequence[complex] = tuple(MUHAMMAD2013_DRIVE_POLES),
                            yaw_poles: Sequence[complex] = tuple(MUHAMMAD2013_YAW_POLES),
                            reference_scaling: str = "eq21") -> StateFeedbackController:
    """Muhammad et al. (2013)'s conventional controller: one design on model 1 (upright, at rest).

    Muhammad et al. 2013, section IV.2, eq. 27-29: the same poles on the single model linearised
    about ``phi = 0, phi_dot = 0`` (the sector model there equals the Jacobian).
    """
    if not hasattr(model, "sector_model"):
        raise DesignError(f"the conventional controller needs a model with sector_model; got "
                          f"{type(model).__name__}")
    design = pole_placement_decoupled(model.sector_model(0.0, 0.0), drive_poles=drive_poles,
                                      yaw_poles=yaw_poles, reference_scaling=reference_scaling)
    ctrl = StateFeedbackController(design, dt=dt)
    ctrl.kind = "conventional"
    return ctrl
