"""Names and order of the state, input and disturbance vectors (DESIGN.md conventions)."""

from __future__ import annotations

STATE_NAMES: tuple[str, ...] = ("x", "v", "psi", "psi_dot", "phi", "phi_dot")
"""State order: Muhammad et al. (2013)'s (x, x', psi, psi', phi, phi')."""

STATE_UNITS: dict[str, str] = {
    "x": "m",
    "v": "m/s",
    "psi": "rad",
    "psi_dot": "rad/s",
    "phi": "rad",
    "phi_dot": "rad/s",
}

INPUT_NAMES: tuple[str, ...] = ("left", "right")
"""Input order: left wheel, right wheel."""

DISTURBANCE_NAMES: tuple[str, ...] = ("f_body", "f_left", "f_right")
"""Disturbance order: force on the body's centre of mass, at the left and right wheel centres."""

N_STATES = len(STATE_NAMES)
N_INPUTS = len(INPUT_NAMES)
N_DISTURBANCES = len(DISTURBANCE_NAMES)

STATE_INDEX: dict[str, int] = {name: i for i, name in enumerate(STATE_NAMES)}

ADAPTIVE_PD_SETS: tuple[str, ...] = ("P", "PD_7_20", "PD_4_40", "PI", "PID", "adaptive_untuned",
                                     "adaptive_tuned")
"""Names of the Arduino adaptive-PD robot's balance gain sets
(:func:`twipkit.control.pid.adaptive_pd_gains`; the schema of ``[controller.options] gains``
checks a file's against them)."""
