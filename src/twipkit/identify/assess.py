"""A robot's feasibility datasheet: how fast it falls, how fast it must be controlled, what
it can recover and survive, how fast and how steep it can go, what sensors it needs.

Every figure that depends on the nonlinear dynamics comes from the engine
(:func:`twipkit.sim.engine.simulate`) or from the generated model's state derivative, never
from a linear bound:

* **time to fall from 1 deg**: an engine run with zero command from 1 deg at rest until
  |tilt| passes the engine's fall limit (80 deg);
* **largest recoverable tilt / tilt rate**: the balancing controller with the robot's torque
  or voltage limit, one batch of engine runs over a line of initial tilts (at rest) and one
  of initial tilt rates (upright), refined on a finer line between the last run recovered
  and the first lost; plus a 2-D map over (tilt, tilt rate) for the plot. Recovered: the run
  did not fall and ends within 0.05 rad and 0.5 rad/s of upright;
* **push at the top of the body**: the largest impulse (N s, over 50 ms) at the body's top
  (``push_height``, by default twice the centre-of-mass height: a uniform body) the
  controller recovers from, one batch of runs over impulses, refined likewise;
* **top speed**: the steady state (``v' = phi'' = 0``) with the full voltage on both wheels,
  found from the model's state derivative (back-EMF and friction included; no margin is
  left for balancing at that speed);
* **steepest slope**: the steepest ground slope on which the robot can stand still with
  the full voltage (or torque) on both wheels, from the model likewise;
* **sensors**: the gyro range that covers the largest tilt rate seen in any recovered run,
  and the encoder counts per wheel revolution for a given position resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.errors import ConfigError, ParameterError
from twipkit.identify.figures import loop_rate, unstable_pole
from twipkit.names import STATE_INDEX

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

__all__ = ["Datasheet", "assess", "default_controller"]

_PHI, _PD, _V = STATE_INDEX["phi"], STATE_INDEX["phi_dot"], STATE_INDEX["v"]
RECOVERED_TILT = 0.05      # rad: a recovered run ends within this of upright ...
RECOVERED_RATE = 0.5       # rad/s: ... and this of no tilt rate
PUSH_DURATION = 0.05       # s: a push is an impulse delivered over this long
PUSH_START = 0.2           # s


@dataclass(frozen=True)
class Datasheet:
    """The figures of :func:`assess`, JSON-ready through :meth:`to_dict`.

    Attributes
    ----------
    robot : str
    input_unit : str
    figures : dict
        Figure name -> ``{"value": float or None, "unit": str, "how": str}``.
    controller : dict
        The controller assessed (its description and rate).
    maps : dict
        Arrays behind the figures, for plots: ``tilts``, ``rates`` (grid axes, rad and
        rad/s), ``recovered`` (bool grid, tilts x rates), ``fall_t``, ``fall_phi`` (the
        fall from 1 deg), ``pushes`` and ``push_recovered``.
    notes : tuple of str
        Assumptions and figures that could not be given, with why.
    """

    robot: str
    input_unit: str
    figures: dict[str, dict[str, Any]]
    controller: dict[str, Any]
    maps: dict[str, Any] = field(repr=False)
    notes: tuple[str, ...] = ()

    def value(self, name: str) -> float | None:
        """One figure's value (SI units)."""
        return self.figures[name]["value"]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (no arrays)."""
        return {"robot": self.robot, "input_unit": self.input_unit, "figures": self.figures,
                "controller": self.controller, "notes": list(self.notes)}

    def markdown(self) -> str:
        """The one-page datasheet as markdown."""
        lines = [f"# Datasheet: {self.robot}", "",
                 f"Inputs in {self.input_unit}. Controller assessed: "
                 f"{self.controller.get('kind', '?')} at {self.controller['rate_hz']:g} Hz.",
                 "", "| figure | value | unit | how |", "|---|---|---|---|"]
        for name, f in self.figures.items():
            v = f["value"]
            text = "n/a" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
            lines.append(f"| {name.replace('_', ' ')} | {text} | {f['unit']} | {f['how']} |")
        if self.notes:
            lines += ["", "Notes:", ""] + [f"- {n}" for n in self.notes]
        lines += ["", "![recoverable region and fall](datasheet.png)", ""]
        return "\n".join(lines)


def default_controller(model: Plant, rate_hz: float) -> dict[str, Any]:
    """The controller assessed when none is given: an LQR on the upright linearisation."""
    del model
    return {"kind": "lqr", "rate_hz": rate_hz,
            "options": {"q": {"x": 1.0, "v": 1.0, "psi": 1.0, "psi_dot": 1.0, "phi": 100.0,
                              "phi_dot": 1.0}, "r": 1.0}}


def _actuator(model: Plant, torque_limit: float | None) -> tuple[Any, float]:
    from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator

    if model.input_unit == "V":
        limit = model.params.motor.voltage_limit
        return PWMMotorDriver(nominal_voltage=limit), limit
    if torque_limit is None:
        raise ConfigError(f"robot {model.name!r} has torque inputs (no [motor] table): give its "
                          "torque limit per wheel (--torque-limit N m)")
    return TorqueActuator(torque_limit=torque_limit), torque_limit


def _recovered(res: Any) -> np.ndarray:
    phi = res.states[:, -1, _PHI]
    pd = res.states[:, -1, _PD]
    return res.ok & (np.abs(phi) < RECOVERED_TILT) & (np.abs(pd) < RECOVERED_RATE)


def _edge(run: Any, hi: float, n: int, *, refine: int = 2) -> tuple[float, Any]:
    """Largest value in [0, hi] that ``run(values) -> recovered`` still recovers, found on
    a line of n values refined ``refine`` times between the last recovered and the first
    lost; returns it and the last batch's (values, recovered, result)."""
    lo_v, hi_v = 0.0, hi
    last = None
    for _ in range(refine + 1):
        values = np.linspace(lo_v, hi_v, n)
        ok, res = run(values)
        last = (values, ok, res)
        if ok.all():
            return float(values[-1]), last
        first_bad = int(np.argmax(~ok))
        if first_bad == 0:
            return float(values[0]) if lo_v > 0 else 0.0, last
        lo_v, hi_v = float(values[first_bad - 1]), float(values[first_bad])
    return lo_v, last


def _solve2(eqs: Any, guess: tuple[float, float]) -> tuple[float, float] | None:
    from scipy.optimize import fsolve

    z, _, ier, _ = fsolve(eqs, np.array(guess, dtype=float), full_output=True, xtol=1e-12)
    if ier != 1 or np.max(np.abs(eqs(z))) > 1e-8:
        return None
    return float(z[0]), float(z[1])


def _top_speed(model: Plant, u: float, p: np.ndarray, guess: float) -> tuple[float, float] | None:
    """(v, phi) with v' = phi'' = 0 at the input u on both wheels (level ground)."""
    def eqs(z: np.ndarray) -> np.ndarray:
        x = np.zeros(6)
        x[_V], x[_PHI] = z
        d = model.state_derivative(x, np.array([u, u]), None, p)
        return np.array([d[_V], d[_PD]])

    return _solve2(eqs, (guess, 0.0))


def _holding_input(model: Plant, slope: float, p: np.ndarray) -> float | None:
    """|u| on both wheels that holds the robot still on ``slope`` (rad), from the model."""
    pp = p.copy()
    pp[model_slope_index()] = slope

    def eqs(z: np.ndarray) -> np.ndarray:
        x = np.zeros(6)
        x[_PHI] = z[1]
        d = model.state_derivative(x, np.array([z[0], z[0]]), None, pp)
        return np.array([d[_V], d[_PD]])

    sol = _solve2(eqs, (0.0, 0.0))
    return None if sol is None else abs(sol[0])


SLOPE_SEARCH = math.radians(45.0)
"""Steepest slope searched: beyond it traction (not modelled) decides, not the motors."""


def _steepest_slope(model: Plant, limit: float, p: np.ndarray, n: int = 46) -> float | None:
    slopes = np.linspace(0.0, SLOPE_SEARCH, n)
    need = [_holding_input(model, float(a), p) for a in slopes]
    best = None
    for a, u in zip(slopes, need):
        if u is None or u > limit:
            break
        best = float(a)
    if best is not None and best < SLOPE_SEARCH:
        # refine between the last slope held and the first not, by bisection on the input
        lo, hi = best, best + (slopes[1] - slopes[0])
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            u = _holding_input(model, mid, p)
            lo, hi = (mid, hi) if u is not None and u <= limit else (lo, mid)
        best = lo
    return best


def model_slope_index() -> int:
    """Index of the ground slope in the parameter vector."""
    from twipkit.params import PARAM_NAMES

    return PARAM_NAMES.index("slope")


def assess(robot: Any, *, controller: dict[str, Any] | None = None,
           torque_limit: float | None = None, push_height: float | None = None,
           position_resolution: float = 1e-3, horizon: float = 3.0, points: int = 41,
           map_points: int = 21) -> Datasheet:
    """Assess a robot (module docstring for every figure and how it is found).

    Parameters
    ----------
    robot : str, Path, RobotParams or LinearModel
        A preset name, robot TOML path or parameters.
    controller : dict, optional
        ``{"kind", "rate_hz", "options"}`` as a scenario's ``[controller]`` table; default
        :func:`default_controller` at the recommended loop rate (rounded up to 50 Hz).
    torque_limit : float, optional
        N m per wheel; required for a robot with torque inputs (no ``[motor]``).
    push_height : float, optional
        m above the axle where the push acts; default twice the centre-of-mass height.
    position_resolution : float
        m: the position resolution the encoders must give (default 1 mm).
    horizon : float
        s each recovery run lasts.
    points, map_points : int
        Values per line search, and per axis of the 2-D map.

    Raises
    ------
    ConfigError, ParameterError
        Missing torque limit, bad controller table or robot.
    """
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim.disturbances import force_impulse
    from twipkit.sim.engine import simulate

    model = load_model(robot)
    physical = getattr(model, "params", None) is not None
    p = unstable_pole(model)
    if p <= 0:
        raise ParameterError(f"robot {model.name!r} has no unstable open-loop pole "
                             f"(largest real part {p:g} 1/s): it is not an inverted pendulum")
    rate = loop_rate(p)
    notes: list[str] = []
    figures: dict[str, dict[str, Any]] = {}

    def fig(name: str, value: Any, unit: str, how: str) -> None:
        figures[name] = {"value": None if value is None else (
            float(value) if not isinstance(value, (int, np.integer)) else int(value)),
            "unit": unit, "how": how}

    fig("unstable_pole", p, "1/s", "largest real eigenvalue of the upright linearisation "
        "(motor terminals at 0 V for a motor robot)")
    fig("fall_time_constant", 1.0 / p, "s", "1 / unstable pole")

    # --- time to fall from 1 deg, zero command (an engine run)
    dt_fall = 1e-3
    zero = build_controller(model, {"kind": "state-feedback", "K": [[0.0] * 6] * 2}, dt_fall)
    fall = simulate(model, zero, duration=10.0, x0=[0, 0, 0, 0, math.radians(1.0), 0])
    fall_time = float(fall.end_time[0]) if fall.fallen[0] else None
    fig("time_to_fall_from_1deg", fall_time, "s", "engine run, zero command, until abs(tilt) > "
        f"{math.degrees(fall.fall_limit):.0f} deg")
    fig("loop_rate_minimum", rate["minimum_hz"], "Hz", "4 p: " + str(rate["rule"]))
    fig("loop_rate_recommended", rate["recommended_hz"], "Hz", "13.3 p (same rule)")

    # --- the controller and the actuator limit
    if controller is None:
        rate_hz = 50.0 * math.ceil(float(rate["recommended_hz"]) / 50.0)
        controller = default_controller(model, rate_hz)
        notes.append(f"controller: twipkit's default LQR (q: phi 100, others 1; r 1) at "
                     f"{rate_hz:g} Hz; give --controller SCENARIO.toml to assess yours")
    if not isinstance(controller, dict) or "rate_hz" not in controller:
        raise ConfigError("controller must be a table with kind, rate_hz and options")
    rate_hz = float(controller["rate_hz"])
    dt = 1.0 / rate_hz
    config = {"kind": controller.get("kind"), **dict(controller.get("options", {}))}
    actuator, limit = _actuator(model, torque_limit)
    limit_unit = model.input_unit
    fig("input_limit", limit, limit_unit, "voltage limit of [motor]" if limit_unit == "V"
        else "--torque-limit")

    def closed_loop(x0: np.ndarray, disturbances: tuple = ()) -> Any:
        ctrl = build_controller(model, config, dt)
        return simulate(model, ctrl, duration=horizon, x0=x0, actuator=actuator,
                        disturbances=disturbances)

    def tilt_run(values: np.ndarray) -> tuple[np.ndarray, Any]:
        x0 = np.zeros((len(values), 6))
        x0[:, _PHI] = values
        res = closed_loop(x0)
        return _recovered(res), res

    def rate_run(values: np.ndarray) -> tuple[np.ndarray, Any]:
        x0 = np.zeros((len(values), 6))
        x0[:, _PD] = values
        res = closed_loop(x0)
        return _recovered(res), res

    tilt_hi = math.radians(80.0) * 0.999
    tilt_max, _ = _edge(tilt_run, tilt_hi, points)
    if tilt_max >= tilt_hi:
        notes.append(f"largest recoverable tilt: every tilt up to {math.degrees(tilt_hi):.0f} "
                     "deg (the fall limit) recovered; the figure is a lower bound")
    if not physical:
        notes.append("published linear model: the recovery figures come from the linear "
                     "plant, valid only for small tilts")
    fig("largest_recoverable_tilt", tilt_max, "rad", f"engine runs from rest, line search "
        f"over {points} tilts refined twice; recovered = within {RECOVERED_TILT} rad and "
        f"{RECOVERED_RATE} rad/s of upright after {horizon:g} s")
    rate_hi = 4.0 * p * math.radians(80.0)       # well past any recoverable rate
    rate_max, _ = _edge(rate_run, rate_hi, points)
    if rate_max >= rate_hi:
        notes.append(f"largest recoverable tilt rate: every rate searched (to {rate_hi:.3g} "
                     "rad/s) recovered; the figure is a lower bound")
    fig("largest_recoverable_tilt_rate", rate_max, "rad/s", "engine runs from upright, same "
        "search")

    # --- the 2-D map (tilt x tilt rate, both signs of rate)
    tilts = np.linspace(0.0, min(1.5 * tilt_max, math.radians(80)) if tilt_max > 0 else 0.2,
                        map_points)
    rates = np.linspace(-1.5 * max(rate_max, 0.1), 1.5 * max(rate_max, 0.1), map_points)
    T, Rg = np.meshgrid(tilts, rates, indexing="ij")
    x0 = np.zeros((T.size, 6))
    x0[:, _PHI], x0[:, _PD] = T.ravel(), Rg.ravel()
    grid_res = closed_loop(x0)
    recovered = _recovered(grid_res).reshape(T.shape)
    ok_rows = _recovered(grid_res)
    peak_rate = float(np.max(np.abs(grid_res.states[ok_rows][:, :, _PD]))) if ok_rows.any() \
        else None
    fig("gyro_range_needed", peak_rate, "rad/s", "largest abs(tilt rate) in any recovered run of "
        "the 2-D map (choose a gyro full scale above it)")

    # --- push at the top of the body
    maps: dict[str, Any] = {"tilts": tilts, "rates": rates, "recovered": recovered,
                            "fall_t": fall.t[: fall.trajectory_length()],
                            "fall_phi": fall.states[0, : fall.trajectory_length(), _PHI]}
    if physical and model.params is not None:
        rp = model.params
        height = 2.0 * rp.com_height if push_height is None else float(push_height)
        if push_height is None:
            notes.append(f"push at {height:g} m above the axle: twice the centre-of-mass "
                         "height (the top of a uniform body); give --push-height for yours")
        total_mass = rp.body_mass + 2 * rp.wheel_mass

        def push_run(values: np.ndarray) -> tuple[np.ndarray, Any]:
            dist = (force_impulse(start=PUSH_START, impulse=values, duration=PUSH_DURATION,
                                  on="body", height=height, com_height=rp.com_height),)
            res = closed_loop(np.zeros((len(values), 6)), dist)
            return _recovered(res), res

        # an impulse giving the whole robot 4 m/s is far past any recoverable push
        push_max, (pv, pok, _) = _edge(push_run, 4.0 * total_mass, points)
        if push_max >= 4.0 * total_mass:
            notes.append("largest push: every push searched recovered; a lower bound")
        maps["pushes"], maps["push_recovered"] = pv, pok
        fig("largest_push_at_top", push_max, "N s", f"impulse over {PUSH_DURATION * 1e3:.0f} "
            f"ms at {height:g} m above the axle, engine runs, same search")
        fig("push_height", height, "m", "where the push acts")

        # --- top speed and steepest slope from the model's steady states
        pv0 = model.param_vector()
        if model.input_unit == "V":
            m = rp.motor
            guess_v = limit / (m.gear_ratio * m.back_emf_constant) * rp.wheel_radius \
                if m.back_emf_constant > 0 else 1.0
            top = _top_speed(model, limit, pv0, guess_v)
            fig("top_speed", None if top is None else abs(top[0]), "m/s", "steady state at "
                "full voltage on both wheels (model, back-EMF and friction included; no "
                "margin left for balancing)")
        elif rp.friction_wheel_ground > 0 or rp.friction_body_wheel > 0:
            top = _top_speed(model, limit, pv0, 1.0)
            fig("top_speed", None if top is None else abs(top[0]), "m/s", "steady state at "
                "the torque limit against friction (model)")
        else:
            fig("top_speed", None, "m/s", "unbounded in the model")
            notes.append("top speed: a torque-input robot without friction has no top speed "
                         "in the model; it is set by your motors (add a [motor] table)")
        slope = _steepest_slope(model, limit, pv0)
        fig("steepest_slope", slope, "rad", "steepest ground on which the robot stands still "
            f"at full input (model; searched to {math.degrees(SLOPE_SEARCH):.0f} deg)")
        if slope is not None and slope >= SLOPE_SEARCH:
            notes.append(f"steepest slope: the motors hold the robot on "
                         f"{math.degrees(SLOPE_SEARCH):.0f} deg and more; wheel traction (not "
                         "modelled) sets the real limit")
        R = rp.wheel_radius
    else:
        notes.append("published linear model: no physical parameters, so no push height, "
                     "top speed, slope or encoder geometry; those figures are n/a")
        for name, unit in (("largest_push_at_top", "N s"), ("top_speed", "m/s"),
                           ("steepest_slope", "rad")):
            fig(name, None, unit, "needs a physical robot")
        R = None
    if R is not None:
        fig("encoder_counts_per_rev_needed", math.ceil(2 * math.pi * R / position_resolution),
            "counts/rev", f"2 pi R / {position_resolution:g} m position resolution")
    else:
        fig("encoder_counts_per_rev_needed", None, "counts/rev", "needs the wheel radius")
    desc = {"kind": config["kind"], "rate_hz": rate_hz}
    return Datasheet(robot=model.name, input_unit=model.input_unit, figures=figures,
                     controller=desc, maps=maps, notes=tuple(notes))
