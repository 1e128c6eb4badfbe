"""The compiled laws' behaviour where a deliberate bug once went unnoticed (issue 16).

mutmut cannot mutate the engine's numba functions, so tests/mutation/hand_mutants.py puts
bugs into them by hand (docs/mutation.md lists each with the test that catches it). The
tests here were written for the hand mutants no other test caught; each checks what a user
relies on, through the public engine (``simulate``, ``Stepper``) or a law's documented
equation, against a value computed here.
"""

from __future__ import annotations

import numpy as np
import pytest

from twipkit.sim.engine import Stepper

X0 = np.array([0.0, 0.0, 0.0, 0.0, 0.1, 0.0])


@pytest.fixture(scope="module")
def lqr(model):
    from twipkit.control.factory import build_controller

    return build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}},
                            0.005)


def test_a_caller_integrated_robot_past_the_limit_either_side_is_fallen(model, lqr):
    """hold()/accept() (a caller integrating the plant, as simulate_reference and MuJoCo
    do): a robot the caller's step leaves beyond the fall limit is fallen whichever way it
    leans, and frozen there; one inside the limit runs on."""
    s = Stepper(model, lqr, x0=np.tile(X0, (3, 1)))
    s.hold()
    state = np.tile(X0, (3, 1))
    state[0, 4] = 1.5           # 86 deg forwards: past the default 80 deg
    state[1, 4] = -1.5          # and backwards
    state[2, 4] = -1.3          # 74 deg backwards: inside
    s.accept(state, np.zeros((3, 2)))
    assert list(s.status) == ["fallen", "fallen", "ok"]
    assert list(s.active) == [False, False, True]


def test_integral_action_brings_the_robot_to_its_position_reference_under_a_push(model):
    """Integral action on x integrates the tracking error x - r: under a constant 5 N push
    the robot ends at the reference x = 0.5 m, not at an offset (a sign error in the error,
    x + r, would hold it at -0.5 m). Set-up and decay argument as
    tests/test_oracles.py::test_integral_action_rejects_a_constant_push (its slowest
    closed-loop pole decays as exp(-0.72 t): after 14.5 s below 1e-4 of the 0.5 m step)."""
    from twipkit.control.state_feedback import StateFeedbackController, lqr
    from twipkit.sim.disturbances import force_step
    from twipkit.sim.engine import simulate

    dt = 0.02
    design = lqr(model.linearize(), q={"x": 1, "psi": 1, "phi": 100, "integral_x": 20.0},
                 dt=dt, integral=["x"])
    ctrl = StateFeedbackController(design, dt=dt)
    ref = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    res = simulate(model, ctrl, x0=np.zeros(6), duration=15.0, reference=ref, substeps=1,
                   record_every=5, disturbances=[force_step(start=0.5, force=5.0, on="body")])
    assert res.status == ("ok",)
    # 1e-3 of the step: the decay bound (1e-4) with room for the transient's phase
    assert res.states[0, -1, 0] == pytest.approx(0.5, abs=5e-4)


def test_a_published_linear_plant_falls_forwards_and_backwards():
    """Lee, Kim and Kwak (KAIST)'s linear model has its own RK4 path in the tick loop. Its
    tilt row holds the tilt alone (A[phi_dot, phi] = 25.77 1/s^2), so with no feedback
    phi = phi0 cosh(sqrt(25.77) t) exactly: from +-0.3 rad past the 0.6 rad limit at
    acosh(2) / sqrt(25.77) = 0.2594 s, whichever way the robot leans."""
    import math

    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim.engine import simulate

    plant = load_model("lee_kaist")
    zero = build_controller(plant, {"kind": "state-feedback", "K": [[0.0] * 6] * 2}, 0.005)
    x0 = np.zeros((2, 6))
    x0[0, 4], x0[1, 4] = 0.3, -0.3
    res = simulate(plant, zero, duration=1.0, x0=x0, fall_limit=0.6)
    assert res.status == ("fallen", "fallen")
    # the fall is recorded at the end of the RK4 substep that crosses the limit: at most
    # one 5 ms tick after the crossing (RK4's error over 0.26 s is far below that)
    cross = math.acosh(2.0) / math.sqrt(25.77)
    for t_end in res.end_time:
        assert cross <= t_end <= cross + 0.005 + 1e-9
