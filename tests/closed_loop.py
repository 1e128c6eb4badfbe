"""A minimal closed loop for controller tests, independent of twipkit's tick loop (so a
simulator bug cannot hide a controller bug): RK4, one step per tick, zero-order hold. The
controllers' laws are the engine's compiled ones, stepped by ControllerSteps (a controller
of one's own: its own step)."""

import numpy as np

from twipkit.sim.engine import ControllerSteps, codes


def balance(model, controllers, *, t_end, dt=1e-3, phi0=0.2):
    """Run each controller from a ``phi0`` tilt; returns phi histories (n_ctrl, n_steps)."""
    n = len(controllers)
    x = np.zeros((n, 6))
    x[:, 4] = phi0
    for c in controllers:
        c.reset(1)
    controllers = [ControllerSteps(c) if codes.controller_code(c)[0] is not None else c
                   for c in controllers]
    steps = round(t_end / dt)
    phis = np.full((n, steps), np.nan)
    ref = np.zeros((1, 6))
    for k in range(steps):
        u = np.vstack([c.step(k * dt, x[i:i + 1], ref) for i, c in enumerate(controllers)])

        def f(s, u=u):
            return model.state_derivative(s, u)

        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        phis[:, k] = x[:, 4]
        if not np.all(np.isfinite(x)):
            break
    return phis
