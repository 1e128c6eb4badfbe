"""Equations of motion: Kane vs Lagrange, generated code, Jacobians, energy, symmetry
(issue 2, items 3-5 and 7)."""

import dataclasses

import numpy as np
import pytest
import sympy as sm
import sympy.physics.mechanics as me

from twipkit.errors import ParameterError
from twipkit.model import codegen, load_model
from twipkit.model.symbolic import derive_lagrange
from twipkit.params import MotorParams, load_params

BASE = load_params("muhammad2013")
# A robot that exercises every term: motors with rotor inertia, friction, a slope.
FULL = dataclasses.replace(
    BASE, name="full", friction_body_wheel=0.3, friction_wheel_ground=0.1, slope=0.05,
    motor=MotorParams(gear_ratio=30.0, rotor_inertia=2e-5, torque_constant=0.05,
                      back_emf_constant=0.05, resistance=1.5, voltage_limit=24.0),
)
TORQUE_FULL = dataclasses.replace(FULL, motor=None)


def rk4(f, x, dt, steps):
    out = [x]
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.array(out)


@pytest.fixture(scope="module")
def lagrange():
    """Lagrange's equations with constraint multipliers, lambdified once."""
    lm, s = derive_lagrange()
    q = s["q"]
    qd = [c.diff() for c in q]
    qs, qds = sm.symbols("q0:6"), sm.symbols("qd0:6")
    subs = {**dict(zip(qd, qds)), **dict(zip(q, qs))}
    args = [*qs, *qds, *s["params"], *s["inputs"], *s["disturbances"]]
    mass = sm.lambdify(args, me.msubs(lm.mass_matrix_full, subs))
    forcing = sm.lambdify(args, me.msubs(lm.forcing_full, subs))
    return mass, forcing


def test_kane_equals_lagrange_with_every_term(lagrange):
    """Lee, Kim and Kwak (KAIST) checked Kane against Lagrange; so do we, with motors, friction and
    a slope.

    The Lagrange derivation uses six coordinates and three constraint multipliers, Kane's
    the three independent speeds; agreement to 1e-9 (relative) is round-off level.
    """
    model = load_model(TORQUE_FULL)
    mass, forcing = lagrange
    rng = np.random.default_rng(1)
    pv = np.array(TORQUE_FULL.vector())
    pv[11], pv[12] = 30.0, 2e-5  # a geared rotor with inertia, still torque inputs
    R, L = TORQUE_FULL.wheel_radius, TORQUE_FULL.half_track
    for _ in range(5):
        x = np.concatenate([[0.0], rng.normal(size=5)])
        tau, d = rng.normal(size=2) * 3, rng.normal(size=3) * 10
        kane = model.state_derivative(x, tau, d, p=pv)[[1, 3, 5]]
        _, v, psi, w, phi, pd = x
        q = [0.3, -0.2, psi, phi, 0.1, 0.2]
        qd = [v * np.cos(psi), v * np.sin(psi), w, pd, (v - L * w) / R, (v + L * w) / R]
        args = [*q, *qd, *pv, *tau, *d]
        sol = np.linalg.solve(np.array(mass(*args), float),
                              np.array(forcing(*args), float).ravel())
        # unknowns: q' (6), q'' (6), multipliers (3); v' = X'' cos psi + Y'' sin psi because
        # the sideways speed is zero
        lag = np.array([sol[6] * np.cos(psi) + sol[7] * np.sin(psi), sol[8], sol[9]])
        np.testing.assert_allclose(kane, lag, rtol=1e-9, atol=1e-9)


def test_generated_code_is_what_the_generator_writes():
    """The committed numeric code must be regenerated, never edited by hand."""
    for kind in codegen.KINDS:
        committed = (codegen.GENERATED_DIR / f"{kind}.py").read_text()
        assert committed == codegen.generate(kind), (
            f"generated/{kind}.py is stale: run python -m twipkit.model.codegen")


@pytest.mark.parametrize("params", [BASE, TORQUE_FULL, FULL],
                         ids=["muhammad2013", "torque", "motor"])
def test_jacobian_matches_central_differences(params):
    model = load_model(params)
    rng = np.random.default_rng(2)
    x0 = np.array([0.0, 0.7, 0.3, -0.4, 0.25, 1.5])
    u0 = rng.normal(size=2)
    lin = model.linearize(x0, u0)
    h = 1e-6
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        col = (model.state_derivative(x0 + e, u0) - model.state_derivative(x0 - e, u0)) / (2 * h)
        # central differences: truncation O(h^2 f''') ~ 1e-12, round-off ~ eps |f| / h with
        # |f| up to ~50 here: 1e-8 at worst (measured at most 6.3e-9 (1 + |entry|) over the
        # three robots); 2e-8 + 2e-8 |entry| is three times that
        np.testing.assert_allclose(lin.A[:, j], col, rtol=2e-8, atol=2e-8)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        col = (model.state_derivative(x0, u0 + e) - model.state_derivative(x0, u0 - e)) / (2 * h)
        np.testing.assert_allclose(lin.B[:, j], col, rtol=2e-8, atol=2e-8)     # as for A
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        col = (model.state_derivative(x0, u0, e) - model.state_derivative(x0, u0, -e)) / (2 * h)
        np.testing.assert_allclose(lin.E[:, j], col, rtol=2e-8, atol=2e-8)     # as for A


def test_energy_conserved_without_input_or_friction():
    """10 s from a 1 rad tilt with spin: the robot swings through the ground-level range.

    RK4 at 1 ms has a local error O(dt^5); the bound 1e-6 relative to the energy scale
    (m g d ~ 31 J) is about 100 times what we measure and far below any modelling error.
    """
    model = load_model(BASE)
    x = np.array([0.0, 0.3, 0.0, 0.8, 1.0, 0.0])
    traj = rk4(lambda s: model.state_derivative(s, np.zeros(2)), x, 1e-3, 10_000)
    energy = model.energy(traj)
    scale = BASE.body_mass * BASE.gravity * BASE.com_height
    assert np.max(np.abs(energy - energy[0])) / scale < 1e-6
    assert np.ptp(traj[:, 4]) > 1.0  # it really moved


def test_energy_decreases_with_friction():
    model = load_model(dataclasses.replace(BASE, friction_body_wheel=0.05,
                                           friction_wheel_ground=0.02))
    traj = rk4(lambda s: model.state_derivative(s, np.zeros(2)),
               np.array([0.0, 0.3, 0.0, 0.8, 1.0, 0.0]), 1e-3, 3000)
    energy = model.energy(traj)
    assert np.all(np.diff(energy) <= 1e-9)


def test_left_right_mirror_symmetry():
    """Swapping the wheels and reversing the yaw mirrors the motion."""
    model = load_model(dataclasses.replace(FULL, slope=0.0))
    rng = np.random.default_rng(3)
    mirror = np.array([1, 1, -1, -1, 1, 1.0])
    for _ in range(5):
        x = rng.normal(size=6)
        u = rng.normal(size=2)
        d = rng.normal(size=3)
        a = model.state_derivative(x, u, d)
        b = model.state_derivative(x * mirror, u[::-1], d[[0, 2, 1]])
        np.testing.assert_allclose(b, a * mirror, rtol=1e-12, atol=1e-12)


def test_linear_and_nonlinear_responses_agree_for_small_perturbations():
    """A 1 mrad tilt for 0.5 s: the nonlinear-minus-linear gap is second order (< 1 %)."""
    model = load_model(BASE)
    lin = model.linearize()
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 1e-3, 0.0])
    steps, dt = 500, 1e-3
    u = np.array([0.05, -0.02])
    nonlin = rk4(lambda s: model.state_derivative(s, u), x0, dt, steps)
    linear = rk4(lambda s: lin.A @ s + lin.B @ u, x0, dt, steps)
    scale = np.max(np.abs(linear), axis=0) + 1e-12
    assert np.max(np.abs(nonlin - linear) / scale) < 1e-2
    assert np.max(np.abs(linear[:, 4])) > 5e-3  # the tilt grew: the test is not trivial


def test_motor_model_reduces_to_torque_model():
    """No back-EMF, no rotor inertia and N Kt / Ra = 1: volts become newton-metres."""
    motor = MotorParams(gear_ratio=10.0, rotor_inertia=0.0, torque_constant=0.2,
                        back_emf_constant=0.0, resistance=2.0, voltage_limit=12.0)
    with_motor = load_model(dataclasses.replace(BASE, motor=motor))
    torque = load_model(BASE)
    rng = np.random.default_rng(4)
    x = rng.normal(size=(8, 6))
    u = rng.normal(size=(8, 2))
    np.testing.assert_allclose(with_motor.state_derivative(x, u), torque.state_derivative(x, u),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(with_motor.motor_current(x, u), u / 2.0)


def test_back_emf_brakes_a_rolling_robot():
    model = load_model(dataclasses.replace(FULL, slope=0.0))
    x = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])  # rolling forward, upright, no voltage
    current = model.motor_current(x, np.zeros(2))
    assert np.all(current < 0)  # generator current opposes the motion


def test_batch_first_shapes_and_per_robot_parameters():
    model = load_model(BASE)
    x = np.zeros((4, 3, 6))
    x[..., 4] = 0.1
    out = model.state_derivative(x, np.zeros(2))
    assert out.shape == (4, 3, 6)
    p = np.tile(model.param_vector(), (4, 3, 1))
    p[1, :, 1] *= 2.0  # heavier body for the second row of robots
    out_p = model.state_derivative(x, np.zeros(2), p=p)
    np.testing.assert_allclose(out_p[0], out[0])
    assert not np.allclose(out_p[1], out[1])
    single = model.state_derivative(x[0, 0], np.zeros(2))
    np.testing.assert_allclose(single, out[0, 0])


def test_linearize_rejects_bad_points():
    model = load_model(BASE)
    with pytest.raises(ParameterError, match="unknown state 'theta'"):
        model.linearize({"theta": 0.1})
    with pytest.raises(ParameterError, match="finite"):
        model.linearize({"phi": float("nan")})
    sloped = load_model(dataclasses.replace(BASE, slope=0.1))
    with pytest.raises(ParameterError, match="level ground"):
        sloped.sector_model(0.1, 0.0)


def test_upright_model_is_controllable_and_converts_to_python_control():
    lin = load_model(BASE).linearize()
    report = lin.controllability()
    assert report.full and np.isfinite(report.condition)
    sys = lin.to_control()
    assert sys.state_labels == ["x", "v", "psi", "psi_dot", "phi", "phi_dot"]
    assert sys.input_labels == ["left", "right"]
    assert lin.observability(["x", "psi", "phi"]).full
    assert not lin.observability(["phi", "phi_dot"]).full  # position is invisible from tilt


@pytest.mark.parametrize("params", [BASE, TORQUE_FULL, FULL, dataclasses.replace(FULL, slope=0.0)],
                         ids=["muhammad2013", "torque", "motor", "motor-level"])
def test_hoisted_and_level_ground_accelerations_equal_the_general_ones(params):
    """accelerations_sloped (parameter-only subexpressions hoisted into constants_sloped) and, at
    slope 0, accelerations_level (alpha = 0 substituted symbolically) are the same function as
    accelerations; only the rounding differs. Measured: 1.3e-15 relative to 1 + |a| for Muhammad et
    al. 2013, 2.3e-14 with motors (back-EMF terms ~ K_e N_g^2 / R that cancel)."""
    model = load_model(params)
    gen, p = model.generated, model.param_vector()
    rng = np.random.default_rng(3)
    n = 2000
    psi, phi, v, w, pd = rng.uniform(-3.0, 3.0, (5, n))
    u, f = rng.normal(size=(2, n)), rng.normal(size=(3, n))
    a = np.array(gen.accelerations(psi, phi, v, w, pd, *u, *f, *p))
    tol = (3e-15 if params is BASE else 1e-13) * (1.0 + np.abs(a))
    c = gen.constants_sloped(*p)
    assert len(c) == len(gen.CONSTANTS_SLOPED)
    b = np.array(gen.accelerations_sloped(np.sin(psi), np.cos(psi), np.sin(phi), np.cos(phi),
                                          v, w, pd, *u, *f, *c))
    assert np.all(np.abs(a - b) <= tol)
    # the structure-of-arrays form reads the same constants from a block
    C = np.zeros((2, 3 + 4 * len(c)))
    C[1, 3::4] = c
    at = np.array(gen.accelerations_sloped_at(np.sin(psi), np.cos(psi), np.sin(phi),
                                              np.cos(phi), v, w, pd, *u, *f, C, 1, 3, 4))
    np.testing.assert_array_equal(at, b)
    if params.slope == 0.0:
        cl = gen.constants_level(*p)
        level = np.array(gen.accelerations_level(np.sin(phi), np.cos(phi), v, w, pd, *u, *f,
                                                 *cl))
        assert np.all(np.abs(a - level) <= tol)
    # no sin/cos in the per-step functions (the caller gives them), none of the slope at 0
    import inspect
    for name in ("accelerations_sloped", "accelerations_level", "constants_level"):
        src = inspect.getsource(getattr(gen, name))
        assert "sin(" not in src and "cos(" not in src, name


def test_voltage_model_energy_decreases_with_the_motors_shorted():
    """The Arduino adaptive-PD robot (voltage inputs) released at 0.3 rad with 0 V on both
    motors: the back-EMF drives current through the windings' resistance, which only
    dissipates (and so does the friction), so the mechanical energy never rises along the
    motion (1e-9 J for the integration's rounding; RK4 at 1 ms, 2 s)."""
    model = load_model("arduino_pd")
    traj = rk4(lambda s: model.state_derivative(s, np.zeros(2)),
               np.array([0.0, 0.0, 0.0, 0.5, 0.3, 0.0]), 1e-3, 2000)
    energy = model.energy(traj)
    assert np.all(np.diff(energy) <= 1e-9)
    assert energy[0] - energy[-1] > 1e-3            # it really lost energy
