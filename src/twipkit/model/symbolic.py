"""Symbolic equations of motion of a TWIP robot, derived once with Kane's method.

::

                 b3 (body long axis)
                  \\   phi: tilt, positive forward (toward a1)
                   G   body centre of mass, com_height above the axle
                    \\
        WL ========= O ========= WR     axle along a2 (pointing to the left wheel WL)
        (  )       a1 ->       (  )     a1: heading, psi about the vertical a3

Frames: ``N`` the ground (n3 up), ``A`` the heading frame (psi about n3), ``B`` the body (phi
about a2). Generalised speeds are the independent ones of the rolling robot, ``v = x'``,
``psi_dot``, ``phi_dot``: rolling without slip is built into the velocities (the wheel centres
move at ``v -/+ L psi_dot`` along a1, each wheel spins at that rate over R) -- the non-holonomic
constraints are embedded, as Kane's method allows. :func:`derive_lagrange` derives the same
system independently with Lagrange's equations and explicit constraint multipliers; the tests
compare the two.

Loads: wheel torques (motor on wheel, reaction on the body), viscous friction between body and
wheel (on the wheel's rate relative to the body) and between wheel and ground (on its absolute
rate), gravity (optionally tilted by a ground slope: +X uphill), and the disturbance forces
``f_body`` at G and ``f_left``/``f_right`` at the wheel centres, horizontal along a1.

Optional DC motors: each rotor is a rigid body spinning ``gear_ratio`` times the wheel's rate
relative to the body, on top of the body's own rotation (its exact absolute angular velocity is
used, so its inertia also couples with pitch). With voltage inputs the wheel torque is
``tau = N Kt (V - Ke N w_rel) / Ra`` (armature inductance neglected).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sm
import sympy.physics.mechanics as me

__all__ = ["SymbolicModel", "derive", "derive_lagrange", "param_symbols"]

_PARAM_SYMBOLS = (
    "g m_B d I_p I_y I_r m_W R L J_s J_d N_g J_r K_t K_e R_a c_bw c_wg alpha"
)


def param_symbols() -> tuple[sm.Symbol, ...]:
    """Parameter symbols in :data:`twipkit.params.PARAM_NAMES` order."""
    return sm.symbols(_PARAM_SYMBOLS, real=True)


@dataclass(frozen=True)
class SymbolicModel:
    """Equations ``M(q) u' = F(q, u, inputs, disturbances)`` and the energy.

    Attributes
    ----------
    q : tuple of sympy.Symbol
        Coordinates (x, psi, phi) as plain symbols.
    u : tuple of sympy.Symbol
        Speeds (v, psi_dot, phi_dot).
    inputs, disturbances, params : tuple of sympy.Symbol
        Wheel torques (tau_l, tau_r), forces (f_b, f_l, f_r), and parameters.
    mass_matrix : sympy.Matrix, 3x3
    forcing : sympy.Matrix, 3x1
    energy : sympy.Expr
        Kinetic plus gravitational potential energy, J (position X along the slope in ``X``).
    X : sympy.Symbol
        World position along n1, needed only for the potential on a slope.
    """

    q: tuple
    u: tuple
    inputs: tuple
    disturbances: tuple
    params: tuple
    mass_matrix: sm.Matrix
    forcing: sm.Matrix
    energy: sm.Expr
    X: sm.Symbol


def derive() -> SymbolicModel:
    """Derive the equations of motion with :class:`sympy.physics.mechanics.KanesMethod`."""
    p = param_symbols()
    g, m_B, d, I_p, I_y, I_r, m_W, R, L, J_s, J_d, N_g, J_r = p[:13]
    c_bw, c_wg, alpha = p[16:]  # K_t, K_e, R_a enter only with voltage inputs (codegen.py)
    xq, psiq, phiq = me.dynamicsymbols("x psi phi")
    v, w, pd = me.dynamicsymbols("v psi_dot phi_dot")
    tau_l, tau_r, f_b, f_l, f_r = sm.symbols("tau_l tau_r f_b f_l f_r", real=True)

    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", (psiq, N.z))
    B = A.orientnew("B", "Axis", (phiq, A.y))
    A.set_ang_vel(N, w * A.z)
    B.set_ang_vel(N, w * A.z + pd * A.y)

    O = me.Point("O")
    O.set_vel(N, v * A.x)
    G = O.locatenew("G", d * B.z)
    G.v2pt_theory(O, N, B)
    WL = O.locatenew("WL", L * A.y)
    WR = O.locatenew("WR", -L * A.y)
    WL.v2pt_theory(O, N, A)
    WR.v2pt_theory(O, N, A)

    # Rolling without slip: each wheel spins at its centre's speed over R.
    spin_l = (v - L * w) / R
    spin_r = (v + L * w) / R
    rel_l = spin_l - pd   # wheel rate relative to the body, about a2
    rel_r = spin_r - pd
    FL = A.orientnew("FL", "Axis", (sm.Symbol("theta_l"), A.y))  # orientation irrelevant:
    FR = A.orientnew("FR", "Axis", (sm.Symbol("theta_r"), A.y))  # wheels are axisymmetric
    FL.set_ang_vel(N, w * A.z + spin_l * A.y)
    FR.set_ang_vel(N, w * A.z + spin_r * A.y)
    RL = B.orientnew("RL", "Axis", (sm.Symbol("rho_l"), B.y))
    RR = B.orientnew("RR", "Axis", (sm.Symbol("rho_r"), B.y))
    RL.set_ang_vel(N, w * A.z + (pd + N_g * rel_l) * A.y)
    RR.set_ang_vel(N, w * A.z + (pd + N_g * rel_r) * A.y)

    body = me.RigidBody("body", G, B, m_B, (me.inertia(B, I_r, I_p, I_y), G))
    wheel_l = me.RigidBody("wheel_l", WL, FL, m_W, (me.inertia(A, J_d, J_s, J_d), WL))
    wheel_r = me.RigidBody("wheel_r", WR, FR, m_W, (me.inertia(A, J_d, J_s, J_d), WR))
    # Rotors: mass lumped into the body; inertia J_r about their spin axis only.
    rotor_l = me.RigidBody("rotor_l", O, RL, 0, (me.inertia(B, 0, J_r, 0), O))
    rotor_r = me.RigidBody("rotor_r", O, RR, 0, (me.inertia(B, 0, J_r, 0), O))
    bodies = [body, wheel_l, wheel_r, rotor_l, rotor_r]

    gravity = -g * (sm.cos(alpha) * N.z + sm.sin(alpha) * N.x)
    # Wheel torque: motor on the wheel, reaction on the body; friction likewise.
    t_l = tau_l - c_bw * rel_l
    t_r = tau_r - c_bw * rel_r
    loads = [
        (G, m_B * gravity + f_b * A.x),
        (WL, m_W * gravity + f_l * A.x),
        (WR, m_W * gravity + f_r * A.x),
        (FL, (t_l - c_wg * spin_l) * A.y),
        (FR, (t_r - c_wg * spin_r) * A.y),
        (B, -(t_l + t_r) * A.y),
    ]
    kane = me.KanesMethod(N, q_ind=[xq, psiq, phiq], u_ind=[v, w, pd],
                          kd_eqs=[xq.diff() - v, psiq.diff() - w, phiq.diff() - pd])
    kane.kanes_equations(bodies, loads)

    X = sm.Symbol("X", real=True)
    kinetic = sum(b.kinetic_energy(N) for b in bodies)
    # Potential of the (possibly tilted) gravity field: -m g_vec . r, with O at (X, Y, R).
    r_o = X * N.x  # Y does not enter: gravity has no n2 component
    potential = -(m_B * gravity.dot(r_o + d * B.z) + 2 * m_W * gravity.dot(r_o))
    return _plain(SymbolicModel(
        q=(xq, psiq, phiq), u=(v, w, pd), inputs=(tau_l, tau_r), disturbances=(f_b, f_l, f_r),
        params=p, mass_matrix=kane.mass_matrix, forcing=kane.forcing,
        energy=kinetic + potential, X=X,
    ))


def _plain(model: SymbolicModel) -> SymbolicModel:
    """Replace dynamic symbols by plain ones so the expressions can be printed as code."""
    names = ("x", "psi", "phi", "v", "psi_dot", "phi_dot")
    plain = sm.symbols(" ".join(names), real=True)
    dyn = (*model.q, *model.u)
    subs = dict(zip(dyn, plain))
    M = sm.Matrix(model.mass_matrix).xreplace(subs)
    F = sm.Matrix(model.forcing).xreplace(subs)
    E = sm.sympify(model.energy).xreplace(subs)
    leftover = (M.free_symbols | F.free_symbols | E.free_symbols) - set(plain) - set(
        model.params) - set(model.inputs) - set(model.disturbances) - {model.X}
    if leftover or me.find_dynamicsymbols(F) or me.find_dynamicsymbols(M):
        raise RuntimeError(f"free symbols left in the equations of motion: {leftover}")
    return SymbolicModel(q=plain[:3], u=plain[3:], inputs=model.inputs,
                         disturbances=model.disturbances, params=model.params,
                         mass_matrix=M, forcing=F, energy=E, X=model.X)


def derive_lagrange():
    """Independent derivation: Lagrange's equations with non-holonomic constraint multipliers.

    Coordinates (X, Y, psi, phi, theta_l, theta_r) -- world position, yaw, tilt and the wheels'
    absolute spin angles -- with the three rolling constraints (no slip forward at each wheel, no
    sideways slip) adjoined by multipliers. Used only by the tests, as an oracle for
    :func:`derive`.

    Returns
    -------
    lm : sympy.physics.mechanics.LagrangesMethod
        With equations formed (``lm.mass_matrix_full`` / ``lm.forcing_full`` include the
        multipliers).
    symbols : dict
        ``q`` (6 dynamic symbols), ``params``, ``inputs``, ``disturbances``.
    """
    p = param_symbols()
    g, m_B, d, I_p, I_y, I_r, m_W, R, L, J_s, J_d, N_g, J_r = p[:13]
    c_bw, c_wg, alpha = p[16:]  # K_t, K_e, R_a enter only with voltage inputs (codegen.py)
    X, Y, psi, phi, th_l, th_r = me.dynamicsymbols("X Y psi phi theta_l theta_r")
    Xd, Yd, psid, phid, thld, thrd = (s.diff() for s in (X, Y, psi, phi, th_l, th_r))
    tau_l, tau_r, f_b, f_l, f_r = sm.symbols("tau_l tau_r f_b f_l f_r", real=True)

    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", (psi, N.z))
    B = A.orientnew("B", "Axis", (phi, A.y))
    FL = A.orientnew("FL", "Axis", (th_l, A.y))
    FR = A.orientnew("FR", "Axis", (th_r, A.y))
    RL = B.orientnew("RL", "Axis", (N_g * (th_l - phi), B.y))
    RR = B.orientnew("RR", "Axis", (N_g * (th_r - phi), B.y))

    origin = me.Point("origin")
    origin.set_vel(N, 0)
    O = origin.locatenew("O", X * N.x + Y * N.y)
    O.set_vel(N, Xd * N.x + Yd * N.y)
    G = O.locatenew("G", d * B.z)
    WL = O.locatenew("WL", L * A.y)
    WR = O.locatenew("WR", -L * A.y)
    for pt in (G, WL, WR):
        pt.v2pt_theory(O, N, B if pt is G else A)

    body = me.RigidBody("body", G, B, m_B, (me.inertia(B, I_r, I_p, I_y), G))
    wheel_l = me.RigidBody("wheel_l", WL, FL, m_W, (me.inertia(A, J_d, J_s, J_d), WL))
    wheel_r = me.RigidBody("wheel_r", WR, FR, m_W, (me.inertia(A, J_d, J_s, J_d), WR))
    rotor_l = me.RigidBody("rotor_l", O, RL, 0, (me.inertia(B, 0, J_r, 0), O))
    rotor_r = me.RigidBody("rotor_r", O, RR, 0, (me.inertia(B, 0, J_r, 0), O))
    bodies = [body, wheel_l, wheel_r, rotor_l, rotor_r]
    gravity = g * (sm.cos(alpha) * N.z + sm.sin(alpha) * N.x)  # minus the field, for -V
    for b in bodies:
        b.potential_energy = b.mass * gravity.dot(b.masscenter.pos_from(origin))
    lag = me.Lagrangian(N, *bodies)

    rel_l = thld - phid
    rel_r = thrd - phid
    t_l = tau_l - c_bw * rel_l
    t_r = tau_r - c_bw * rel_r
    loads = [
        (G, f_b * A.x),
        (WL, f_l * A.x),
        (WR, f_r * A.x),
        (FL, (t_l - c_wg * thld) * A.y),
        (FR, (t_r - c_wg * thrd) * A.y),
        (B, -(t_l + t_r) * A.y),
    ]
    forward = Xd * sm.cos(psi) + Yd * sm.sin(psi)
    constraints = [
        forward - L * psid - R * thld,
        forward + L * psid - R * thrd,
        -Xd * sm.sin(psi) + Yd * sm.cos(psi),
    ]
    lm = me.LagrangesMethod(lag, [X, Y, psi, phi, th_l, th_r], forcelist=loads, frame=N,
                            nonhol_coneqs=constraints)
    lm.form_lagranges_equations()
    return lm, {"q": (X, Y, psi, phi, th_l, th_r), "params": p, "inputs": (tau_l, tau_r),
                "disturbances": (f_b, f_l, f_r)}
