"""A minimal closed loop for controller tests, independent of twipkit's tick loop (so a
simulator bug cannot hide a controller bug): RK4, one step per tick, zero-order hold. The
controllers' laws are the engine's compiled ones, stepped by ControllerSteps (a controller
of one's own: its own step)."""

import numpy as np

from tests.engine_oracles import plant_derivative
from twipkit.sim.engine import ControllerSteps, codes


def _derivative(model):
    """``f(x (n, 6), u (n, 2)) -> dx/dt (n, 6)``, robot by robot on Python floats
    (:func:`tests.engine_oracles.plant_derivative`: the model's generated equations)."""
    deriv = plant_derivative(model)

    def f(x, u):
        return np.array([deriv(xi, ui, (0.0, 0.0, 0.0))
                         for xi, ui in zip(x.tolist(), u.tolist())])

    return f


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
    deriv = _derivative(model)
    for k in range(steps):
        u = np.vstack([c.step(k * dt, x[i:i + 1], ref) for i, c in enumerate(controllers)])
        if k == 0:
            # the fast evaluation is the model's own derivative (to rounding: numpy's sin
            # and cos on scalars and on arrays may differ in the last bit)
            np.testing.assert_allclose(deriv(x, u), model.state_derivative(x, u),
                                       rtol=1e-12, atol=1e-12)

        def f(s, u=u):
            return deriv(s, u)

        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        phis[:, k] = x[:, 4]
        if not np.all(np.isfinite(x)):
            break
    return phis
