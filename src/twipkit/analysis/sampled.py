"""Sampled linear loops, exactly: responses under a zero-order hold and closed-loop poles.

A controller running at a period ``dt`` on a linear(ised) plant is, between ticks, a linear
system driven by held inputs; its discrete-time matrices follow from one zero-order-hold
discretisation (:func:`twipkit.model.linear.discretize_zoh`). These functions build that
discrete loop for the sensing and controller structures twipkit simulates, so a study (or
a user) can read stability margins and responses without running the nonlinear engine:

* :func:`lti_response` -- the exact sampled response of ``z' = M z + G d``, ``d`` held;
* :func:`direct_sensing_loop_poles` -- state feedback on the readings as read (filtered
  tilt sensor and gyro, encoder odometry; :class:`twipkit.estimation.direct.DirectEstimator`);
* :func:`pid_loop_radius` -- the tilt PID plus P speed loop
  (:class:`twipkit.control.pid.PIDBalanceController`, immediate indexing) on the upright plant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from twipkit.control.pid import ControllerUnits, PIDGains
from twipkit.model.linear import LinearModel, discretize_zoh
from twipkit.names import STATE_INDEX

__all__ = ["direct_sensing_loop_poles", "lti_response", "pid_loop_radius"]

_X, _V, _PSI = STATE_INDEX["x"], STATE_INDEX["v"], STATE_INDEX["psi"]
_PHI, _PD = STATE_INDEX["phi"], STATE_INDEX["phi_dot"]


def lti_response(M: np.ndarray, G: np.ndarray, z0: np.ndarray, *, dt: float, steps: int,
                 input_of_step: Callable[[int], np.ndarray],
                 jumps: Mapping[int, np.ndarray] | None = None) -> np.ndarray:
    """Exact sampled response of ``z' = M z + G d`` with ``d`` held over each step.

    Parameters
    ----------
    M : array, shape (nz, nz)
        State matrix, 1/s.
    G : array, shape (nz, nd)
        Input matrix.
    z0 : array, shape (nz,)
        Initial state.
    dt : float
        Step, s.
    steps : int
        Number of steps; the response has ``steps + 1`` samples (``t = 0, dt, ...``).
    input_of_step : callable
        ``k -> d`` (shape (nd,)), the input held over ``[k dt, (k + 1) dt)``.
    jumps : dict of int -> array, optional
        Impulses: ``jumps[k]`` is added to the state at sample ``k`` (after the step into it).

    Returns
    -------
    numpy.ndarray, shape (steps + 1, nz)

    Examples
    --------
    A first-order lag ``z' = -z + d`` under a unit step: ``1 - e^-t`` at every sample.

    >>> import numpy as np
    >>> z = lti_response(np.array([[-1.0]]), np.array([[1.0]]), np.zeros(1), dt=0.5, steps=2,
    ...                  input_of_step=lambda k: np.ones(1))
    >>> np.allclose(z[:, 0], 1 - np.exp(-np.array([0.0, 0.5, 1.0])))
    True
    """
    jumps = jumps or {}
    Phi, Gam = discretize_zoh(M, G, dt)
    nz = Phi.shape[0]
    z = np.empty((steps + 1, nz))
    z[0] = z0 + jumps.get(0, 0.0)
    for k in range(steps):
        z[k + 1] = Phi @ z[k] + Gam @ input_of_step(k)
        if k + 1 in jumps:
            z[k + 1] = z[k + 1] + jumps[k + 1]
    return z


def direct_sensing_loop_poles(model: LinearModel, K: np.ndarray, dt: float, *,
                              gyro_hz: float | None, tilt_hz: float | None,
                              wheel_radius: float, ideal: bool = False) -> np.ndarray:
    """Closed-loop poles (z-plane) of state feedback on the sensors' readings as read.

    Exact for the linear loop the engine runs without noise, quantisation and range: the
    plant and first-order sensor filters under a zero-order hold at ``dt``; the controller
    ``u = -K y`` on :class:`~twipkit.estimation.direct.DirectEstimator`'s estimate ``y``:
    ``phi`` = filtered tilt, ``phi_dot`` = filtered gyro, ``x = x - R phi + R tilt``, ``v``
    = backward difference of the wheels' ``x - R phi`` plus ``R gyro``, ``psi`` exact,
    ``psi_dot`` its backward difference.

    Parameters
    ----------
    model : LinearModel
        The plant, ``dx/dt = A x + B u`` (6 states, 2 inputs).
    K : numpy.ndarray (2, 6)
        Gain.
    dt : float
        Controller period, s.
    gyro_hz, tilt_hz : float or None
        First-order bandwidths, Hz (None: no filter).
    wheel_radius : float
        R, m (enters through the odometry's ``R phi`` terms).
    ideal : bool
        The controller sees the sampled true state instead (no sensors).

    Returns
    -------
    numpy.ndarray
        Eigenvalues of the discrete closed loop (6 with ``ideal``, else 10).

    Examples
    --------
    >>> import numpy as np
    >>> from twipkit import load_model, lqr
    >>> lin = load_model("lee_kaist").linearize()
    >>> K = lqr(lin, q={"x": 1, "psi": 1, "phi": 100}).K
    >>> z = direct_sensing_loop_poles(lin, K, 5e-3, gyro_hz=None, tilt_hz=None,
    ...                               wheel_radius=0.1, ideal=True)
    >>> bool(np.abs(z).max() < 1)        # the sampled loop is stable
    True
    """
    A, B = np.asarray(model.A, dtype=float), np.asarray(model.B, dtype=float)
    Ac = np.zeros((8, 8))
    Ac[:6, :6] = A
    Bc = np.zeros((8, 2))
    Bc[:6] = B
    tilt_i, gyro_i = 4, 5                      # un-filtered: read phi / phi_dot directly
    if tilt_hz is not None:
        w = 2 * math.pi * tilt_hz
        Ac[6, _PHI], Ac[6, 6], tilt_i = w, -w, 6
    else:
        Ac[6, 6] = -1.0                        # unused filter state: keep it stable
    if gyro_hz is not None:
        w = 2 * math.pi * gyro_hz
        Ac[7, _PD], Ac[7, 7], gyro_i = w, -w, 7
    else:
        Ac[7, 7] = -1.0
    Phi, Gam = discretize_zoh(Ac, Bc, dt)
    if ideal:
        return np.linalg.eigvals(Phi[:6, :6] - Gam[:6] @ K)
    n = 10                                     # z = (x 6, tilt_f, gyro_f, w_prev, psi_prev)
    e = np.eye(n)
    R = wheel_radius
    wheel = e[_X] - R * e[_PHI]               # the encoders' x - R phi
    C = np.vstack([wheel + R * e[tilt_i], (wheel - e[8]) / dt + R * e[gyro_i], e[_PSI],
                   (e[_PSI] - e[9]) / dt, e[tilt_i], e[gyro_i]])
    F = np.zeros((n, n))
    G = np.zeros((n, 2))
    F[:8, :8], G[:8] = Phi, Gam
    F[8], F[9] = wheel, e[_PSI]
    return np.linalg.eigvals(F - G @ K @ C)


def pid_loop_radius(Ad: np.ndarray, Bd: np.ndarray, gains: PIDGains, *, speed_gain: float,
                    dt: float, units: ControllerUnits, derivative: str = "difference") -> float:
    """Spectral radius of the sampled tilt PID + P speed loop on a linear plant.

    The controller is eq. 3-6 of the Arduino adaptive-PD paper in ``units`` with the
    immediate indexing (``u(k)`` from ``e(k) - e(k-1)``), both wheels the same command, and a
    P speed loop at zero reference: the tilt error is ``e = -(speed_gain v + phi)`` (in the
    controller's angle unit). The decoupled yaw states and the pure position integrator
    (eigenvalue 1) are left out. Below 1: the loop is stable for small motions.

    Parameters
    ----------
    Ad, Bd : numpy.ndarray, shapes (6, 6), (6, 2)
        The plant discretised with a zero-order hold at ``dt``
        (:func:`twipkit.model.linear.discretize_zoh` of the upright linearisation).
    gains : PIDGains
        The tilt PID, in ``units``.
    speed_gain : float
        Tilt reference per speed error, rad per m/s.
    dt : float
        Controller period, s.
    units : ControllerUnits
        What the gains are written in (angle unit per rad, command per output unit).
    derivative : {"difference", "rate"}
        The D term's input, as :class:`~twipkit.control.pid.PIDBalanceController`'s:
        ``"difference"`` of the tilt error (eq. 5, which also differentiates the speed loop's
        tilt reference) or ``"rate"``, the measured tilt rate ``-phi_dot``.

    Returns
    -------
    float

    Examples
    --------
    A tilt PD on the Muhammad et al. 2013 robot at 100 Hz (SI gains: N m per rad, N m s per
    rad), without the speed loop:

    >>> from twipkit import ControllerUnits, PIDGains, load_model
    >>> from twipkit.model.linear import discretize_zoh
    >>> lin = load_model("muhammad2013").linearize()
    >>> Ad, Bd = discretize_zoh(lin.A, lin.B, 0.01)
    >>> radius = pid_loop_radius(Ad, Bd, PIDGains(kp=80.0, kd=10.0), speed_gain=0.0, dt=0.01,
    ...                          units=ControllerUnits.si())
    >>> round(radius, 3)
    0.918
    """
    b = np.asarray(Bd, dtype=float).sum(axis=1)
    c = units.command_per_output
    a = units.angle_per_rad
    n = 9                                   # x(6), e(k-1), unused, e_i
    e = np.zeros(n)
    e[_V], e[_PHI] = -speed_gain * a, -a                # e = -k_s v - phi, in angle units
    previous, integral = np.zeros(n), np.zeros(n)
    previous[6], integral[8] = 1.0, 1.0
    if derivative == "rate":                # e_d = phi_dot_ref - phi_dot, angle units / s
        e_d = np.zeros(n)
        e_d[_PD] = -a
    else:
        e_d = (e - previous) / dt
    u = gains.kp * e + gains.kd * e_d + gains.ki * (integral + dt * e)
    M = np.zeros((n, n))
    M[:6, :6] = Ad
    M[:6] += np.outer(b, -c * u)
    M[6], M[8] = e, integral + dt * e
    ev = np.linalg.eigvals(M)
    ev = ev[np.abs(ev - 1.0) > 1e-9]
    return float(np.max(np.abs(ev)))
