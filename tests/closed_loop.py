"""A minimal closed loop for controller tests, independent of twipkit's tick loop (so a
simulator bug cannot hide a controller bug): RK4, one step per tick, zero-order hold. The
controllers' laws are the engine's compiled ones, stepped by ControllerSteps (a controller
of one's own: its own step)."""

import numpy as np

from twipkit.sim.engine import ControllerSteps, codes


def _derivative(model):
    """``f(x (n, 6), u (n, 2)) -> dx/dt (n, 6)``: the model's generated equations
    (``model.generated.accelerations``, the function ``model.state_derivative`` evaluates),
    called robot by robot on Python floats, which is several times faster than numpy on
    one-robot arrays; a model without them (a linear plant) uses ``state_derivative``."""
    gen = getattr(model, "generated", None)
    if gen is None or not hasattr(gen, "accelerations"):
        return model.state_derivative
    p = tuple(float(v) for v in model.param_vector())
    acc = gen.accelerations

    def f(x, u):
        out = np.empty_like(x)
        for i, (xi, ui) in enumerate(zip(x.tolist(), u.tolist())):
            a = acc(xi[2], xi[4], xi[1], xi[3], xi[5], ui[0], ui[1], 0.0, 0.0, 0.0, *p)
            out[i] = (xi[1], float(a[0]), xi[3], float(a[1]), xi[5], float(a[2]))
        return out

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
