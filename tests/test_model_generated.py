"""The generated equations of motion (model/generated/{torque,voltage}.py) against independent
oracles (issue 16).

Each function of the generated text is called directly (plain Python on floats, as
model/dynamics.py calls it; the per-lane ``*_at`` forms too, which in a run only the compiled
engine's plant lanes call) and checked against a property that does not come from the same
expression:

- the Jacobian against central differences of the accelerations, with every disturbance
  force on (``TwipModel.linearize`` evaluates it at zero disturbance);
- the mass matrix against the Hessian of the kinetic energy in the speeds;
- the energy: conserved along a frictionless unforced DOP853 run, and its rate equal to the
  power the wheel torques, the friction and the disturbance forces put in, written out by
  hand here;
- the voltage model against the torque model driven through the motor law written by hand;
- the sector form (Muhammad et al. 2013, eq. 10-11) against its defining property: at its
  premise point it reproduces M(phi) times the accelerations exactly, at any yaw rate;
- the slope against gravity resolved along and across the slope on level-ground equations;
- the hoisted-constant and per-lane forms against the general accelerations.

The accelerations themselves equal an independent Lagrange derivation
(test_model.py::test_kane_equals_lagrange_with_every_term), so they serve as the oracle where a
property needs the dynamics.
"""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from twipkit.model.generated import torque as T
from twipkit.model.generated import voltage as V
from twipkit.params import MotorParams, load_params

BASE = load_params("muhammad2013")
# The motor's constants are chosen so that no product of them is 1 and K_e != K_t: with
# test_model.py's motor (N_g K_t / R_a = 30 x 0.05 / 1.5 = 1) a term multiplied or divided by
# that gain reads the same, and a wrong one survives (it did: voltage.jacobian's t4 t46 t93
# -> t4 / t46 t93).
# The roll inertia differs from the yaw inertia (Muhammad et al. 2013's body has I_r = I_y =
# 0.63 kg m^2): the yaw row's coupling terms hold I_r - I_y, which vanishes there, and every
# wrong sign or operand in them survived (session 8's full run: jacobian's t64, t65, t75).
FULL = dataclasses.replace(
    BASE, name="full", friction_body_wheel=0.3, friction_wheel_ground=0.1, slope=0.05,
    inertia_roll=0.41,
    motor=MotorParams(gear_ratio=30.0, rotor_inertia=2e-5, torque_constant=0.05,
                      back_emf_constant=0.04, resistance=1.2, voltage_limit=24.0),
)
# Parameter vector indices (twipkit.params.PARAM_NAMES order).
G, M_B, D, I_P, I_Y, I_R, M_W, R, L, J_S, J_D, N_G, J_R, K_T, K_E, R_A, C_BW, C_WG, ALPHA = \
    range(19)

# The voltage robot: motors with rotor inertia, both frictions, a slope.
P_VOLT = np.array(FULL.vector())
# A torque robot with a geared rotor (the mass matrix's J_r N_g^2 terms; no robot preset with
# torque inputs has a motor, so the tests' presets leave these terms at zero).
P_TORQUE = np.array(dataclasses.replace(FULL, motor=None).vector())
P_TORQUE[N_G], P_TORQUE[J_R] = 30.0, 2e-5
CASES = [(T, P_TORQUE), (V, P_VOLT)]
IDS = ["torque-rotor", "voltage"]


def level(p):
    q = p.copy()
    q[ALPHA] = 0.0
    return q


def frictionless(p):
    q = p.copy()
    q[C_BW] = q[C_WG] = 0.0
    return q


def acc(gen, s, u, f, p):
    """(v', psi_dot', phi_dot') at s = (X, psi, phi, v, psi_dot, phi_dot)."""
    return np.array(gen.accelerations(s[1], s[2], s[3], s[4], s[5], *u, *f, *p))


def energy(gen, s, p):
    (e,) = gen.energy(*s, *p)
    return e


def rel_rates(s, p):
    """Wheel rates relative to the body (left, right), rad/s: the rolling constraint."""
    _, _, _, v, w, pd = s
    return (v - p[L] * w) / p[R] - pd, (v + p[L] * w) / p[R] - pd


def motor_torque(gen, s, u, p):
    """The wheel torques, N m, written by hand: the inputs for torque inputs; for voltages the
    DC motor law, tau = N_g K_t i with i = (V - K_e N_g omega_rel) / R_a (armature inductance
    neglected, as the model states), omega_rel the wheel's rate relative to the body."""
    if gen is T:
        return np.asarray(u, float)
    wl, wr = rel_rates(s, p)
    i = (np.asarray(u, float) - p[K_E] * p[N_G] * np.array([wl, wr])) / p[R_A]
    return p[N_G] * p[K_T] * i


def mass(gen, phi, p):
    return np.array(gen.mass_matrix(phi, *p), float).reshape(3, 3)


def random_states(rng, n):
    """n random states (X, psi, phi, v, psi_dot, phi_dot): tilts up to 1.2 rad, speeds of a
    few m/s and rad/s."""
    out = rng.uniform(-1.0, 1.0, (n, 6)) * np.array([2.0, 3.0, 1.2, 2.0, 3.0, 3.0])
    return out


# --------------------------------------------------------------------------- Jacobian
@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_jacobian_with_every_force_on_matches_central_differences(gen, p):
    """All 30 entries (3x5 state, 3x2 input, 3x3 disturbance) against central differences of
    the accelerations at random states with random inputs and all three disturbance forces
    non-zero (the body force enters the tilt row through f_b d sin(phi), which vanishes at the
    zero disturbance TwipModel.linearize uses)."""
    rng = np.random.default_rng(11)
    h = 1e-6
    for s in random_states(rng, 6):
        u, f = rng.normal(size=2) * 2.0, rng.normal(size=3) * 20.0
        z = np.array([s[1], s[2], s[3], s[4], s[5], *u, *f])   # the Jacobian's arguments
        jac = np.array(gen.jacobian(*z, *p), float)
        fd = np.empty((3, 10))
        for j in range(10):
            e = np.zeros(10)
            e[j] = h
            a = np.array(gen.accelerations(*(z + e), *p))
            b = np.array(gen.accelerations(*(z - e), *p))
            fd[:, j] = (a - b) / (2 * h)
        mine = np.concatenate([jac[:15].reshape(3, 5), jac[15:21].reshape(3, 2),
                               jac[21:30].reshape(3, 3)], axis=1)
        # central differences: truncation h^2 |f'''| / 6 ~ 1e-11, round-off eps |f| / h with
        # |f| up to ~120 here: ~3e-8 at worst (measured at most 1.4e-8 (1 + |entry|)); 1e-7
        # (1 + |entry|) is seven times that. A wrong term (f_b d sin phi with f_b ~ 20 N)
        # moves an entry by 1 or more.
        np.testing.assert_allclose(mine, fd, rtol=1e-7, atol=1e-7)


# --------------------------------------------------------------------------- mass matrix
@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_mass_matrix_is_the_hessian_of_the_kinetic_energy(gen, p):
    """M(phi) = d^2 T / d(speeds)^2 for the speeds (v, psi_dot, phi_dot): the kinetic energy is
    a quadratic form in them (the velocities of every body, the rotors included, are linear in
    the speeds), so the second central difference with step 1 is exact up to rounding."""
    rng = np.random.default_rng(12)
    for s in random_states(rng, 5):
        M = mass(gen, s[2], p)
        hess = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                def e_at(a, b, i=i, j=j, s=s):
                    q = s.copy()
                    q[3 + i] += a
                    q[3 + j] += b
                    return energy(gen, q, p)
                hess[i, j] = (e_at(1, 1) - e_at(1, -1) - e_at(-1, 1) + e_at(-1, -1)) / 4.0
        # rounding of energies of ~100 J: ~1e-14 (measured 8.3e-15 (1 + |M|)); 1e-12 (1 + |M|)
        # is a hundred times that and far below the rotor's 2 J_r N_g^2 / R^2 = 3.2 kg in the
        # torque robot's M[0, 0]
        np.testing.assert_allclose(M, hess, rtol=1e-12, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_rotor_inertia_adds_its_reflected_mass_to_a_torque_robot():
    """The geared rotor's inertia reflected to the wheel axle, J_r N_g^2 per wheel, adds
    2 J_r N_g^2 / R^2 to the forward mass and 2 J_r N_g^2 L^2 / R^2 to the yaw inertia (the two
    wheels spin opposite ways in a turn); the tilt row and column change through the rotor's
    rate relative to the body, (N_g - 1) omega_wheel - ... (checked by the Hessian above)."""
    without = P_TORQUE.copy()
    without[J_R] = 0.0
    delta = mass(T, 0.4, P_TORQUE) - mass(T, 0.4, without)
    k = 2 * P_TORQUE[J_R] * P_TORQUE[N_G] ** 2 / P_TORQUE[R] ** 2
    assert delta[0, 0] == pytest.approx(k, rel=1e-12)          # rounding only
    assert delta[1, 1] == pytest.approx(k * P_TORQUE[L] ** 2, rel=1e-12)


# --------------------------------------------------------------------------- energy
@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_energy_rate_equals_the_power_put_in(gen, p):
    """dE/dt along the motion (the chain rule: grad E, by central differences, dotted with
    (X', psi', phi', v', psi_dot'', phi_dot'')), on the slope, equals the power in, written by
    hand: the motor torques on the wheels times the wheels' rates relative to the body, minus
    the body-wheel friction c_bw omega_rel^2 and the wheel-ground friction c_wg omega^2 of each
    wheel, plus the disturbance forces times the velocities of their points (f_b horizontal at
    the body's centre of mass, f_l and f_r at the wheel centres). X' = v cos(psi): n1 is the
    slope's fall line."""
    rng = np.random.default_rng(13)
    h = 1e-5
    for s in random_states(rng, 8):
        u, f = rng.normal(size=2) * 3.0, rng.normal(size=3) * 10.0
        _, psi, phi, v, w, pd = s
        sdot = np.array([v * np.cos(psi), w, pd, *acc(gen, s, u, f, p)])
        grad = np.empty(6)
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            grad[j] = (energy(gen, s + e, p) - energy(gen, s - e, p)) / (2 * h)
        wl, wr = rel_rates(s, p)
        al, ar = (v - p[L] * w) / p[R], (v + p[L] * w) / p[R]       # wheel spin rates
        tl, tr = motor_torque(gen, s, u, p)
        terms = np.array([tl * wl, tr * wr, -p[C_BW] * wl**2, -p[C_BW] * wr**2,
                          -p[C_WG] * al**2, -p[C_WG] * ar**2,
                          f[0] * (v + p[D] * np.cos(phi) * pd),
                          f[1] * (v - p[L] * w), f[2] * (v + p[L] * w)])
        # round-off of the gradient: eps |E| / h with |E| <= ~70 J, times |sdot| <= ~75:
        # ~1e-7 W; truncation h^2 |E'''| ~ 1e-9 (measured at most 7e-8 W, at a scale of
        # 3000 W); 1e-9 of the terms' and rate's scale plus 1e-6 W is over ten times that.
        # A wrong term errs by the order of the term (watts).
        scale = np.sum(np.abs(terms)) + np.sum(np.abs(grad * sdot))
        assert grad @ sdot == pytest.approx(terms.sum(), abs=1e-9 * scale + 1e-6)


@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_energy_is_conserved_on_a_frictionless_unforced_run(gen, p):
    """0.4 s from a 0.6 rad tilt with spin and speed on the slope, no friction and no torque
    (the voltage robot with shorted motors would brake through its windings: 0 V and no
    back-EMF constant, so no current): DOP853 at rtol 1e-11 keeps the energy to ~1e-11 of its
    scale m_B g d ~ 31 J (measured 1.0e-11); the bound 1e-9 is 100 times that and far below
    the energy a wrong potential or kinetic term moves (the motion swings through 0.5 rad of
    tilt and 0.27 m along the slope)."""
    q = frictionless(p)
    q[K_E] = 0.0
    u, f = np.zeros(2), np.zeros(3)

    def rhs(_, s):
        return [s[3] * np.cos(s[1]), s[4], s[5], *acc(gen, s, u, f, q)]

    s0 = np.array([0.0, 0.7, 0.6, 1.5, 2.0, -1.0])
    sol = solve_ivp(rhs, (0.0, 0.4), s0, method="DOP853", rtol=1e-11, atol=1e-12,
                    dense_output=False, t_eval=np.linspace(0.0, 0.4, 21))
    assert sol.success
    e = np.array([energy(gen, s, q) for s in sol.y.T])
    scale = q[M_B] * q[G] * q[D]
    assert np.max(np.abs(e - e[0])) / scale < 1e-9
    assert np.ptp(sol.y[2]) > 0.3 and np.ptp(sol.y[0]) > 0.2     # it really moved


@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_energy_on_the_slope_is_gravity_along_the_fall_line(gen, p):
    """The potential part, written by hand from the geometry, as the energy at zero speeds:
    n1 rises up the slope at the angle alpha, so the axle at X along n1 is X sin(alpha) high;
    the body's centre of mass is d along the body axis, tilted phi from the slope's normal
    towards the heading, and the heading (psi from n1 in the slope's plane) climbs
    cos(psi) sin(alpha) per metre: the centre of mass is d (cos(phi) cos(alpha) + sin(phi)
    cos(psi) sin(alpha)) above the axle. The wheels' centres are on the axle."""
    rng = np.random.default_rng(14)
    a = p[ALPHA]
    for X, psi, phi in rng.uniform(-1.5, 1.5, (6, 3)):
        s = np.array([X, psi, phi, 0.0, 0.0, 0.0])
        # height of the body's centre of mass and of the wheel centres relative to the axle
        # at X = 0 (the slope rises along n1 at angle alpha: the constant offsets drop out)
        z_body = X * np.sin(a) + p[D] * (np.cos(phi) * np.cos(a)
                                         + np.sin(phi) * np.cos(psi) * np.sin(a))
        z_wheel = X * np.sin(a)
        hand = p[G] * (p[M_B] * z_body + 2 * p[M_W] * z_wheel)
        assert energy(gen, s, p) == pytest.approx(hand, rel=1e-13, abs=1e-13)


@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_slope_is_gravity_resolved_along_and_across_it(gen, p):
    """On a slope alpha the robot moves as on level ground under the normal component
    g cos(alpha), plus the in-plane component g sin(alpha) down the fall line: along the
    heading it pulls each mass m with -m g sin(alpha) cos(psi) (the body's at its centre of
    mass, the wheels' at their centres: exactly where f_b, f_l and f_r act), and across it,
    -m_B g sin(alpha) sin(psi) on the body's centre of mass d sin(phi) ahead of the axle, a yaw
    moment m_B g d sin(alpha) sin(phi) sin(psi) about the slope's normal (the wheels' sideways
    pull acts along the axle: no moment; the ground takes the sideways force). The yaw row is
    decoupled in M (M[0, 1] = M[1, 2] = 0), so the moment adds moment / M[1, 1] to psi_dot'."""
    rng = np.random.default_rng(15)
    a = p[ALPHA]
    flat = level(p)
    flat[G] = p[G] * np.cos(a)
    for s in random_states(rng, 6):
        u, f = rng.normal(size=2) * 2.0, rng.normal(size=3) * 5.0
        _, psi, phi = s[:3]
        pull = p[G] * np.sin(a) * np.cos(psi)
        f_flat = f - np.array([p[M_B], p[M_W], p[M_W]]) * pull
        expected = acc(gen, s, u, f_flat, flat)
        moment = p[M_B] * p[G] * p[D] * np.sin(a) * np.sin(phi) * np.sin(psi)
        expected[1] += moment / mass(gen, phi, p)[1, 1]
        # the same equations in another arrangement: rounding, ~1e-15 of accelerations ~ 10
        np.testing.assert_allclose(acc(gen, s, u, f, p), expected, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- voltage model
def test_voltage_model_is_the_torque_model_driven_through_the_motor_law():
    """Every function of voltage.py that has a torque.py counterpart, with the same parameters
    (the mechanics are the same, rotor inertia included): the accelerations, the Jacobian's
    state columns through the chain rule, the mass matrix, the energy and the sector form at
    the premise point equal the torque model's with the wheel torques of the motor law written
    by hand (motor_torque above); the currents and wheel torques equal the law itself; the
    per-lane form wheel_torque_at reads torque_constants from a block and gives the same."""
    rng = np.random.default_rng(16)
    p = P_VOLT
    for s in random_states(rng, 6):
        u, f = rng.normal(size=2) * 6.0, rng.normal(size=3) * 5.0
        _, psi, phi, v, w, pd = s
        tau = motor_torque(V, s, u, p)
        # rounding only: 1e-12 of values up to ~100
        np.testing.assert_allclose(acc(V, s, u, f, p), acc(T, s, tau, f, p),
                                   rtol=1e-12, atol=1e-12)
        wl, wr = rel_rates(s, p)
        current = (u - p[K_E] * p[N_G] * np.array([wl, wr])) / p[R_A]
        np.testing.assert_allclose(V.motor_current(v, w, pd, *u, *p), current,
                                   rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(V.wheel_torque(v, w, pd, *u, *p), tau,
                                   rtol=1e-13, atol=1e-13)
        assert T.wheel_torque(v, w, pd, *u, *p) == tuple(u)
        assert T.motor_current(v, w, pd, *u, *p) == (0.0, 0.0)
        consts = V.torque_constants(*p)
        assert len(consts) == len(V.TORQUE_CONSTANTS)
        C = np.zeros((3, 2 + 5 * len(consts)))
        C[2, 2::5] = consts
        np.testing.assert_allclose(V.wheel_torque_at(v, w, pd, *u, C, 2, 2, 5), tau,
                                   rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(mass(V, phi, p), mass(T, phi, p), rtol=1e-14, atol=1e-14)
        assert energy(V, s, p) == pytest.approx(energy(T, s, p), rel=1e-14, abs=1e-14)
        # the Jacobian in the inputs: d acc / dV = d acc / d tau * N_g K_t / R_a
        jv = np.array(V.jacobian(psi, phi, v, w, pd, *u, *f, *p), float)
        jt = np.array(T.jacobian(psi, phi, v, w, pd, *tau, *f, *p), float)
        gain = p[N_G] * p[K_T] / p[R_A]
        np.testing.assert_allclose(jv[15:21], jt[15:21] * gain, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(jv[21:30], jt[21:30], rtol=1e-12, atol=1e-12)
        # and in the speeds: the torque model's speed columns plus its input columns times the
        # motor law's d tau / d speed (-N_g^2 K_t K_e / R_a d omega_rel / d speed), by hand
        dw = np.array([[1 / p[R], -p[L] / p[R], -1.0], [1 / p[R], p[L] / p[R], -1.0]])
        dtau = -gain * p[K_E] * p[N_G] * dw                     # (2 wheels, v psi_dot phi_dot)
        jt_state, jt_in = jt[:15].reshape(3, 5), jt[15:21].reshape(3, 2)
        expected = jt_state.copy()
        expected[:, 2:] += jt_in @ dtau
        np.testing.assert_allclose(jv[:15].reshape(3, 5), expected, rtol=1e-11, atol=1e-11)


# --------------------------------------------------------------------------- sector form
def sector_residual(gen, p, s, u, zero):
    """M(phi) (v', psi_dot'', phi_dot'') minus the sector form's forcing columns times the
    full state plus its input columns times u, on level ground without disturbances, with the
    premise speeds equal to the state's: s = (X, psi, phi, v, psi_dot, phi_dot)."""
    X, psi, phi, v, w, pd = s
    fn = gen.sector_at_zero if zero else gen.sector
    vals = np.array(fn(0.0 if zero else phi, v, w, pd, *p), float)
    forcing, inputs = vals[:18].reshape(3, 6), vals[18:24].reshape(3, 2)
    x = np.array([X, v, psi, w, phi, pd])
    lhs = mass(gen, phi, p) @ acc(gen, s, u, np.zeros(3), p)
    return lhs - (forcing @ x + inputs @ u), forcing


@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_sector_form_is_exact_at_its_premise_point_at_any_yaw_rate(gen, p):
    """Muhammad et al. 2013, eq. 10-11: each nonlinear term is a coefficient frozen at the
    premise point times one state, so at the premise point itself (the state's tilt and speeds,
    the yaw rate included) the sector form reproduces the equations of motion exactly, M(phi)
    x'' = forcing(phi, speeds) x + inputs(phi) u, whatever the position and heading (their
    columns are zero on level ground)."""
    q = level(p)
    rng = np.random.default_rng(17)
    for s in random_states(rng, 8):
        if abs(s[2]) < 0.05:
            s[2] = 0.3
        u = rng.normal(size=2) * 3.0
        res, forcing = sector_residual(gen, q, s, u, zero=False)
        # rounding of terms up to ~100 (the speed products): 1e-11
        np.testing.assert_allclose(res, 0.0, atol=1e-11 * (1 + np.abs(forcing).sum()))
        assert np.all(forcing[:, [0, 2]] == 0.0)


@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_sector_form_at_zero_tilt_is_exact_to_first_order_in_the_tilt(gen, p):
    """At phi = 0 the gravity and speed-product terms go to the phi column as their first
    derivative at 0 (Muhammad et al. 2013's model 2; codegen.sector_columns): with the premise
    speeds equal to the state's, the form equals the equations of motion at phi = 0 exactly,
    and its error grows as phi^2 (the value and the first derivative in phi agree). Checked
    by central differences: the residual's slope at 0, over a 1e-4 rad step, is O(h^2) ~ 1e-8
    of the terms; a wrong coefficient leaves a slope of its own size."""
    q = level(p)
    rng = np.random.default_rng(18)
    h = 1e-4
    for s in random_states(rng, 8):
        u = rng.normal(size=2) * 3.0
        s[2] = 0.0
        res0, forcing = sector_residual(gen, q, s, u, zero=True)
        scale = 1 + np.abs(forcing).sum()
        np.testing.assert_allclose(res0, 0.0, atol=1e-12 * scale)   # rounding
        up, down = s.copy(), s.copy()
        up[2], down[2] = h, -h
        slope = (sector_residual(gen, q, up, u, True)[0]
                 - sector_residual(gen, q, down, u, True)[0]) / (2 * h)
        # truncation h^2 |r'''| / 6 ~ 1e-8 |terms|, round-off 1e-15 |terms| / h ~ 1e-11
        np.testing.assert_allclose(slope, 0.0, atol=1e-6 * scale)
        assert np.all(forcing[:, [0, 2]] == 0.0)


@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_jacobian_at_the_upright_matches_central_differences(gen, p):
    """At phi = 0 exactly, where TwipModel.linearize evaluates it for an upright operating point
    (the random states above never hit it): every entry finite and equal to central differences
    (tolerance as above)."""
    rng = np.random.default_rng(5)
    h = 1e-6
    for v, w, pd in rng.uniform(-2.0, 2.0, (4, 3)):
        u, f = rng.normal(size=2) * 2.0, rng.normal(size=3) * 20.0
        z = np.array([0.3, 0.0, v, w, pd, *u, *f])
        jac = np.array(gen.jacobian(*z, *p), float)
        fd = np.empty((3, 10))
        for j in range(10):
            e = np.zeros(10)
            e[j] = h
            fd[:, j] = (np.array(gen.accelerations(*(z + e), *p))
                        - np.array(gen.accelerations(*(z - e), *p))) / (2 * h)
        mine = np.concatenate([jac[:15].reshape(3, 5), jac[15:21].reshape(3, 2),
                               jac[21:30].reshape(3, 3)], axis=1)
        assert np.all(np.isfinite(mine))
        assert np.all(np.abs(mine - fd) <= 1e-7 * (1.0 + np.abs(mine)))


# --------------------------------------------------------------------------- hoisted forms
@pytest.mark.parametrize(("gen", "p"), CASES, ids=IDS)
def test_hoisted_and_per_lane_forms_equal_the_general_accelerations(gen, p):
    """constants_sloped/accelerations_sloped and constants_level/accelerations_level (for the
    torque robot with a geared rotor too, whose rotor terms no preset exercises), and the
    per-lane accelerations_level_at (no kernel calls it in a run; the engine takes the sloped one),
    reading its constants from a block C[b, i + j w], against the general accelerations. Same
    equations, other arrangement: 1e-13 of 1 + |a| (test_model.py measured up to 2.3e-14)."""
    rng = np.random.default_rng(19)
    n = 400
    psi, phi, v, w, pd = rng.uniform(-3.0, 3.0, (5, n))
    u, f = rng.normal(size=(2, n)), rng.normal(size=(3, n))
    for q in (p, level(p)):
        a = np.array(gen.accelerations(psi, phi, v, w, pd, *u, *f, *q))
        tol = 1e-13 * (1.0 + np.abs(a))
        c = gen.constants_sloped(*q)
        b = np.array(gen.accelerations_sloped(np.sin(psi), np.cos(psi), np.sin(phi),
                                              np.cos(phi), v, w, pd, *u, *f, *c))
        assert np.all(np.abs(a - b) <= tol)
        # the per-lane sloped form reads the same constants from a block C[b, i + j w] (i = 2,
        # w = 3: every other slot holds another number, so a wrong index reads a wrong value)
        C = rng.uniform(-5.0, 5.0, (2, 2 + 3 * len(c)))
        C[1, 2::3] = c
        at = np.array([gen.accelerations_sloped_at(np.sin(psi[k]), np.cos(psi[k]),
                                                   np.sin(phi[k]), np.cos(phi[k]), v[k], w[k],
                                                   pd[k], u[0, k], u[1, k], f[0, k], f[1, k],
                                                   f[2, k], C, 1, 2, 3) for k in range(n)]).T
        np.testing.assert_array_equal(at, b)
    cl = gen.constants_level(*level(p))
    assert len(cl) == len(gen.CONSTANTS_LEVEL)
    level_form = np.array(gen.accelerations_level(np.sin(phi), np.cos(phi), v, w, pd, *u, *f,
                                                  *cl))
    assert np.all(np.abs(a - level_form) <= tol)           # a, tol: the level robot's
    C = np.zeros((2, 1 + 3 * len(cl)))
    C[1, 1::3] = cl
    at = np.array([gen.accelerations_level_at(np.sin(phi[k]), np.cos(phi[k]), v[k], w[k],
                                              pd[k], u[0, k], u[1, k], f[0, k], f[1, k],
                                              f[2, k], C, 1, 1, 3) for k in range(n)]).T
    assert np.all(np.abs(a - at) <= 1e-13 * (1.0 + np.abs(a)))
