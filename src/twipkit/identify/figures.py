"""The figures a builder checks first: what the motors give at the wheel, how fast the robot
falls, and the control rate that needs.

Loop-rate rule
--------------
An unstable pole ``p`` (1/s) needs a loop whose gain crossover is above it: Astrom (2000,
"Limitations on control system performance", European Journal of Control 6) gives
``w_c >= 2 p`` as the least for a reasonably robust loop. A sampled controller with period
``h`` keeps its phase loss acceptable when ``w_c h`` is about 0.15 to 0.5 (Astrom and
Wittenmark, Computer-Controlled Systems, 3rd ed. 1997, their rule of thumb for choosing
the sampling interval). Together::

    minimum rate      1 / h = w_c / 0.5  = 4 p      samples per second
    recommended rate  1 / h = w_c / 0.15 = 13.3 p

Both are rules of thumb; ``twip assess`` checks a real controller at a real rate with the
engine.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

__all__ = ["LOOP_RATE_RULE", "derived_figures", "loop_rate", "unstable_pole"]

LOOP_RATE_RULE = ("crossover w_c >= 2 p (Astrom 2000, Limitations on control system "
                  "performance); sample period with w_c h = 0.5 (minimum) to 0.15 "
                  "(recommended) (Astrom and Wittenmark 1997, Computer-Controlled Systems): "
                  "rate >= 4 p, recommended 13.3 p")
"""The rule behind :func:`loop_rate`, with its sources, as printed."""


def unstable_pole(model: Plant) -> float:
    """The open-loop pole with the largest real part at upright rest, 1/s.

    For a robot with motors the open loop is the motor terminals at 0 V (shorted: back-EMF
    braking acts), as the model's zero input means.
    """
    A = model.linearize().A if hasattr(model, "linearize") else model.linear.A
    return float(np.max(np.linalg.eigvals(A).real))


def loop_rate(pole: float) -> dict[str, float | str]:
    """Minimum and recommended control rate for an unstable pole (module docstring).

    Parameters
    ----------
    pole : float
        The unstable pole p, 1/s (> 0).

    Returns
    -------
    dict
        ``minimum_hz``, ``recommended_hz`` (samples per second) and ``rule`` (text).
    """
    return {"minimum_hz": 4.0 * pole, "recommended_hz": 2.0 * pole / 0.15,
            "rule": LOOP_RATE_RULE}


def derived_figures(robot: Any) -> dict[str, Any]:
    """The derived figures of ``twip robot show``: JSON-ready, SI units.

    Parameters
    ----------
    robot : RobotParams
        A physical robot.

    Returns
    -------
    dict
        ``unstable_pole`` (1/s), ``fall_time_constant`` (s, 1/p), ``loop_rate`` (as
        :func:`loop_rate`); with a motor model also ``wheel_stall_torque`` (N m per wheel at
        the voltage limit, ``G k_t V / R``), ``wheel_no_load_speed`` (rad/s relative to the
        body, ``V / (G k_e)``), ``top_ground_speed`` (m/s, that times the wheel radius:
        no load, no friction; ``twip assess`` finds the real one with friction and tilt).
    """
    from twipkit.model import load_model

    model = load_model(robot)
    p = unstable_pole(model)
    out: dict[str, Any] = {"unstable_pole": p, "fall_time_constant": 1.0 / p if p > 0 else
                           math.inf, "loop_rate": loop_rate(p)}
    m = robot.motor
    if m is not None:
        out["wheel_stall_torque"] = m.gear_ratio * m.torque_constant * m.voltage_limit / \
            m.resistance
        if m.back_emf_constant > 0:
            w = m.voltage_limit / (m.gear_ratio * m.back_emf_constant)
            out["wheel_no_load_speed"] = w
            out["top_ground_speed"] = w * robot.wheel_radius
    return out
