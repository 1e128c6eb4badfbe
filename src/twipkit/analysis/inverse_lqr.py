"""Inverse LQR: the diagonal weights whose LQR design best matches given gains or poles.

A paper that prints an LQR gain or closed-loop poles but not its weights (or prints them
inconsistently) can be checked by asking which weights reproduce what it prints:
:func:`fit_lqr_weights` searches diagonal state weights ``Q`` (``R = I``) that minimise a
residual of the design's gain and poles (least squares, Levenberg-Marquardt), and
:func:`lqr_for_weights` is the design for one set of weights.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from twipkit.control.state_feedback import lqr
from twipkit.model.linear import LinearModel
from twipkit.names import STATE_NAMES

__all__ = ["fit_lqr_weights", "lqr_for_weights"]

Residual = Callable[[np.ndarray, np.ndarray], np.ndarray]


def lqr_for_weights(model: LinearModel, q: Sequence[float] | np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The continuous LQR gain ``K`` (2, 6) and closed-loop poles for ``Q = diag(q)``, ``R = I``.

    Parameters
    ----------
    model : LinearModel
        Design model.
    q : sequence of 6 floats
        State weights in :data:`twipkit.names.STATE_NAMES` order (each >= 0).

    Examples
    --------
    >>> from twipkit import load_model
    >>> K, poles = lqr_for_weights(load_model("lee_kaist").linearize(), [1, 0, 1, 0, 100, 0])
    >>> K.shape, bool((poles.real < 0).all())
    ((2, 6), True)
    """
    design = lqr(model, q={name: float(w) for name, w in zip(STATE_NAMES, q)}, r=1.0)
    return design.K, design.closed_loop_poles


def fit_lqr_weights(model: LinearModel, residual: Residual, start: Sequence[float] | np.ndarray
                    ) -> np.ndarray:
    """Diagonal state weights (``R = I``) minimising ``residual(K, poles)`` in least squares.

    The weights are searched as squares, so they stay >= 0.

    Parameters
    ----------
    model : LinearModel
        Design model.
    residual : callable
        ``(K (2, 6), closed-loop poles (6,)) -> array`` of residuals to drive to zero.
    start : sequence of 6 floats
        Starting weights, :data:`twipkit.names.STATE_NAMES` order.

    Returns
    -------
    numpy.ndarray, shape (6,)
        The fitted weights.

    Examples
    --------
    Recover the weights behind a gain (here one designed with known weights):

    >>> import numpy as np
    >>> from twipkit import load_model
    >>> lin = load_model("lee_kaist").linearize()
    >>> target, _ = lqr_for_weights(lin, [4, 1, 2, 1, 50, 1])
    >>> q = fit_lqr_weights(lin, lambda K, _p: (K - target).ravel(), [1, 1, 1, 1, 10, 1])
    >>> np.allclose(lqr_for_weights(lin, q)[0], target, rtol=1e-6)
    True
    """
    from scipy.optimize import least_squares

    def fun(theta: np.ndarray) -> np.ndarray:
        K, poles = lqr_for_weights(model, theta ** 2)
        return residual(K, poles)

    sol = least_squares(fun, np.sqrt(np.asarray(start, dtype=float)), method="lm", xtol=1e-10,
                        ftol=1e-10, gtol=1e-10)
    return sol.x ** 2
