"""What the model layer promises its users, checked at its edges (issue 16, mutation score).

The robot parameters (``twipkit.params``), the nonlinear model's Python wrapper around the
generated equations (``twipkit.model.dynamics``) and the linear models
(``twipkit.model.linear``): the metadata a linear model carries into ``twip linearize``'s
JSON, batch broadcasting, the published-linear-model plant, the rank reports and every
bad-input message (naming what was wrong, what was expected and what was given). Each
expected value is computed here independently of the code under test (a hand formula, a
definition, scipy).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from twipkit.errors import DesignError, ParameterError, SimulationError
from twipkit.model import load_model, load_robot
from twipkit.model.dynamics import LinearPlant, TwipModel, linear_model_from_dict
from twipkit.model.linear import LinearModel, discretize_zoh, observability_report
from twipkit.names import STATE_INDEX, STATE_NAMES
from twipkit.params import (
    PARAM_NAMES,
    list_presets,
    load_params,
    params_from_dict,
    preset_path,
)

RNG = np.random.default_rng(16)


@pytest.fixture(scope="module")
def torque():
    return load_model("muhammad2013")


@pytest.fixture(scope="module")
def motor():
    return load_model("arduino_pd")


@pytest.fixture(scope="module")
def published():
    return load_model("lee_kaist")


# =========================================================================== parameters
# the unit of every robot-file key (docs/reference/robot.md), written out here independently
UNITS = {
    "name": "", "source": "", "gravity": "m/s^2", "body.mass": "kg", "body.com_height": "m",
    "body.inertia_pitch": "kg m^2", "body.inertia_yaw": "kg m^2", "body.inertia_roll": "kg m^2",
    "wheel.mass": "kg", "wheel.radius": "m", "wheel.half_track": "m",
    "wheel.inertia_spin": "kg m^2", "wheel.inertia_diameter": "kg m^2",
    "motor.gear_ratio": "", "motor.rotor_inertia": "kg m^2", "motor.torque_constant": "N m/A",
    "motor.back_emf_constant": "V s/rad", "motor.resistance": "ohm", "motor.voltage_limit": "V",
    "friction.body_wheel": "N m s/rad", "friction.wheel_ground": "N m s/rad",
    "ground.slope": "rad",
}


def _file_value(params, key):
    """The value a robot file's ``section.key`` holds, read from the document."""
    if "." not in key:
        return params.document()["robot"][key]
    section, name = key.split(".")
    return params.document()[section][name]


@pytest.mark.parametrize("preset", ["muhammad2013", "arduino_pd"])
def test_parameter_table_lists_every_file_key_with_its_value_and_unit(preset):
    """The table ``twip robot`` prints: one row per robot-file key, in file order, each with
    the value the file gives and that key's unit; motor rows only for a motor robot."""
    p = dataclasses.replace(load_params(preset), friction_body_wheel=0.01,
                            friction_wheel_ground=0.02, slope=0.03)
    rows = p.table()
    keys = [k for k in UNITS if p.motor is not None or not k.startswith("motor.")]
    assert [r[0] for r in rows] == keys
    for key, value, unit in rows:
        assert unit == UNITS[key], key
        assert value == _file_value(p, key), key


def test_document_round_trips_through_the_robot_file_schema():
    """A robot's document read back gives the same robot: every key, the motor, friction,
    slope and notes included (a robot written out by ``twip`` and loaded again)."""
    for preset in ("muhammad2013", "arduino_pd"):
        p = dataclasses.replace(load_params(preset), friction_body_wheel=0.011,
                                friction_wheel_ground=0.022, slope=0.033)
        again = params_from_dict(p.document(), "round trip")
        assert again == p


def test_a_motorless_robot_gives_neutral_motor_entries_in_the_parameter_vector():
    """The vector the generated code (and the compiled engine, and exported C) takes: for a
    torque robot the motor entries are gear ratio 1, no rotor inertia, no torque or back-EMF
    constant, resistance 1 (a divisor, so never 0), in PARAM_NAMES order."""
    p = load_params("muhammad2013")
    vec = dict(zip(PARAM_NAMES, p.vector(), strict=True))
    assert (vec["gear_ratio"], vec["rotor_inertia"], vec["torque_constant"],
            vec["back_emf_constant"], vec["resistance"]) == (1.0, 0.0, 0.0, 0.0, 1.0)
    assert vec["body_mass"] == p.body_mass and vec["slope"] == p.slope
    m = load_params("arduino_pd")
    vec = dict(zip(PARAM_NAMES, m.vector(), strict=True))
    assert vec["gear_ratio"] == m.motor.gear_ratio and vec["resistance"] == m.motor.resistance


def test_scaling_defaults_to_no_change_and_scales_all_three_body_inertias():
    p = load_params("muhammad2013")
    same = p.scaled()
    assert dataclasses.replace(same, name=p.name) == p
    assert same.name == "muhammad2013 (mass x1, inertia x1)"
    s = p.scaled(body_inertia=3.0)
    assert (s.inertia_pitch, s.inertia_yaw, s.inertia_roll) == (
        p.inertia_pitch * 3.0, p.inertia_yaw * 3.0, p.inertia_roll * 3.0)
    assert s.body_mass == p.body_mass and s.name == "muhammad2013 (mass x1, inertia x3)"
    s = p.scaled(body_mass=0.5)
    assert s.body_mass == 7.5 and s.inertia_yaw == p.inertia_yaw


def test_a_bad_parameter_built_in_code_names_the_robot_and_key():
    p = load_params("muhammad2013")
    with pytest.raises(ParameterError, match=r"^robot 'muhammad2013': \[body\] mass: .*-1\.0"):
        dataclasses.replace(p, body_mass=-1.0)


def test_loading_messages_name_the_file_the_key_and_the_presets(tmp_path):
    with pytest.raises(ParameterError, match=r"^<dict>: \[robot\] name: required"):
        params_from_dict({"robot": {}})
    with pytest.raises(ParameterError, match=r"^<dict>: \[robot\] name: required"):
        linear_model_from_dict({"robot": {}, "linear_model": {}})
    bad = tmp_path / "bad.toml"
    bad.write_text(preset_path("muhammad2013").read_text().replace("mass = 15.0",
                                                                   "mass = -15.0", 1))
    with pytest.raises(ParameterError, match=rf"^{re.escape(str(bad))}: \[body\] mass"):
        load_robot(str(bad))
    lee = tmp_path / "lee.toml"
    lee.write_text(preset_path("lee_kaist").read_text().replace("[robot]", "[robot]\nfoo = 1",
                                                                1))
    with pytest.raises(ParameterError, match=rf"^{re.escape(str(lee))}: \[robot\] foo"):
        load_robot(lee)
    missing = tmp_path / "nothere.toml"
    with pytest.raises(ParameterError,
                       match=rf"^robot file '{re.escape(str(missing))}' does not exist$"):
        load_robot(str(missing))
    broken = tmp_path / "broken.toml"
    broken.write_text("[robot\n")
    with pytest.raises(ParameterError, match=rf"^{re.escape(str(broken))}: not valid TOML"):
        load_robot(broken)
    with pytest.raises(ParameterError) as err:
        preset_path("nope")
    assert f"({', '.join(list_presets())})" in str(err.value)
    with pytest.raises(ParameterError, match=r"lee_kaist is a published linear model without "
                                             r"physical parameters; this needs a physical "
                                             r"robot \(e\.g\. muhammad2013\)$"):
        load_params("lee_kaist")


def test_a_published_linear_robot_file_loads_as_its_matrices():
    lin = load_robot("lee_kaist")
    assert isinstance(lin, LinearModel)
    assert lin.A.dtype == float and lin.B.dtype == float
    assert lin.robot == "lee_kaist" and lin.input_unit == "N m" and lin.method == "published"
    assert lin.operating_point == {} and lin.operating_input.tolist() == [0.0, 0.0]
    assert "KAIST" in lin.source and lin.E is None
    plant = load_model("lee_kaist")
    assert isinstance(plant, LinearPlant) and plant.linear.A.tolist() == lin.A.tolist()
    assert load_model(lin).linear is lin


def test_a_published_linear_model_keeps_its_input_unit(tmp_path):
    """A published model driven by motor voltages says so (the engine and the exporters read
    the unit); the default, torques, is not assumed."""
    path = tmp_path / "volts.toml"
    path.write_text(preset_path("lee_kaist").read_text().replace('input_unit = "N m"',
                                                                 'input_unit = "V"', 1))
    lin = load_robot(path)
    assert lin.input_unit == "V" and load_model(path).input_unit == "V"


# =========================================================================== the nonlinear model
def test_state_derivative_broadcasts_states_inputs_and_forces_batch_first(torque):
    """One state with a batch of inputs, a batch of states with one input, and a batch of
    forces: each row equals the single evaluation."""
    x = np.array([0.1, 0.2, 0.3, 0.4, 0.05, -0.2])
    U = RNG.normal(size=(4, 2))
    D = RNG.normal(size=(4, 3))
    out = torque.state_derivative(x, U)
    assert out.shape == (4, 6)
    for i in range(4):
        assert out[i].tolist() == torque.state_derivative(x, U[i]).tolist()
    X = x + RNG.normal(scale=0.1, size=(3, 6))
    out = torque.state_derivative(X, U[0])
    assert out.shape == (3, 6)
    for i in range(3):
        assert out[i].tolist() == torque.state_derivative(X[i], U[0]).tolist()
    out = torque.state_derivative(x, U[0], D)
    assert out.shape == (4, 6)
    for i in range(4):
        assert out[i].tolist() == torque.state_derivative(x, U[0], D[i]).tolist()
    # integer states are numbers like any other
    assert torque.state_derivative([0, 1, 0, 0, 0, 0], [0, 0]).tolist() == \
        torque.state_derivative(np.array([0.0, 1, 0, 0, 0, 0]), np.zeros(2)).tolist()


def test_per_robot_parameter_arrays_need_every_parameter(torque):
    p = np.tile(torque.param_vector(), (2, 1))
    with pytest.raises(SimulationError, match=r"19 entries per robot \(PARAM_NAMES\); got "
                                              r"shape \(2, 18\)"):
        torque.state_derivative(np.zeros((2, 6)), np.zeros((2, 2)), p=p[:, :18])


def test_mass_matrix_of_a_batch_of_tilts_is_the_stack_of_each(torque):
    phis = np.array([0.0, 0.3, -0.7])
    M = torque.mass_matrix(phis)
    assert M.shape == (3, 3, 3)
    for i, phi in enumerate(phis):
        Mi = torque.mass_matrix(float(phi))
        assert Mi.shape == (3, 3)
        assert np.array_equal(M[i], Mi)
        assert np.allclose(Mi, Mi.T) and np.all(np.linalg.eigvalsh(Mi) > 0)


def test_energy_is_per_row_and_its_position_argument_defaults_to_zero():
    """On a slope the height (so the energy) depends on the distance X along it; X = 0 by
    default. A batch gives one energy per row."""
    sloped = TwipModel(dataclasses.replace(load_params("muhammad2013"), slope=0.1))
    x = np.array([0.0, 0.5, 0.0, 0.2, 0.1, 0.3])
    assert sloped.energy(x) == sloped.energy(x, 0.0)
    assert sloped.energy(x, 1.0) != sloped.energy(x)
    X = np.tile(x, (4, 1)) * np.arange(1, 5)[:, None]
    e = sloped.energy(X)
    assert e.shape == (4,)
    assert [float(v) for v in e] == [float(sloped.energy(row)) for row in X]


def test_motor_current_uses_the_per_robot_parameters_and_broadcasts(motor):
    """Standstill, voltage u: the current is u / R_a (no back-EMF); doubling R_a in a
    per-robot parameter row halves it."""
    p = motor.param_vector()
    ra = p[PARAM_NAMES.index("resistance")]
    x = np.zeros(6)
    cur = motor.motor_current(x, np.array([6.0, -3.0]))
    assert cur.tolist() == pytest.approx([6.0 / ra, -3.0 / ra], rel=1e-12)
    p2 = p.copy()
    p2[PARAM_NAMES.index("resistance")] = 2 * ra
    cur2 = motor.motor_current(x, np.array([6.0, -3.0]), p=p2)
    assert cur2.tolist() == pytest.approx([3.0 / ra, -1.5 / ra], rel=1e-12)
    U = RNG.normal(size=(5, 2))
    assert motor.motor_current(x, U).shape == (5, 2)
    X = RNG.normal(size=(5, 6))
    out = motor.motor_current(X, np.array([1.0, 2.0]))
    assert out.shape == (5, 2)
    for i in range(5):
        assert out[i].tolist() == motor.motor_current(X[i], np.array([1.0, 2.0])).tolist()


def test_wheel_rates_are_the_rolling_kinematics(torque):
    """Wheel spin relative to the body: (v -/+ L psi_dot) / R - phi_dot (left, right)."""
    R, L = torque.params.wheel_radius, torque.params.half_track
    X = RNG.normal(size=(3, 6))
    w = torque.wheel_rates(X)
    assert w.shape == (3, 2)
    for i, (_, v, _, wd, _, pd) in enumerate(X):
        assert w[i].tolist() == pytest.approx([(v - L * wd) / R - pd, (v + L * wd) / R - pd],
                                              rel=1e-14)
    assert torque.wheel_rates(X[0]).shape == (2,)


def test_a_jacobian_model_carries_its_operating_point_input_and_source(motor):
    """The metadata ``twip linearize`` prints (LinearModel.to_dict), as given."""
    u = [1.5, -0.5]
    lin = motor.linearize({"phi": 0.1, "v": 0.2}, u_op=u)
    assert lin.operating_point == {n: {"phi": 0.1, "v": 0.2}.get(n, 0.0) for n in STATE_NAMES}
    assert lin.operating_input.dtype == float and lin.operating_input.tolist() == u
    assert (lin.method, lin.robot, lin.input_unit) == ("jacobian", "arduino_pd", "V")
    assert lin.source == "exact Jacobian of the Kane's-method model"
    # E: d(accelerations)/d(forces), rows v', psi_dot'', phi_dot'' of the Jacobian; a push
    # on the body accelerates the robot forwards, and the wheels' forces yaw it oppositely
    assert lin.E.shape == (6, 3) and lin.E[1, 0] > 0
    assert lin.E[3, 1] == pytest.approx(-lin.E[3, 2], rel=1e-9) and lin.E[3, 1] != 0
    # the force columns are the finite-difference response of the nonlinear model
    x0 = lin.state_vector()
    for j in range(3):
        d = np.zeros(3)
        d[j] = 1e-4
        fd = (motor.state_derivative(x0, u, d) - motor.state_derivative(x0, u, -d)) / 2e-4
        assert lin.E[:, j] == pytest.approx(fd, abs=1e-6)
    # a (1, 2) array is two numbers too; three numbers or a NaN are not
    assert motor.linearize(u_op=np.array([[1.5, -0.5]])).operating_input.tolist() == u
    for bad in ([1.0, 2.0, 3.0], [float("nan"), 0.0]):
        with pytest.raises(ParameterError, match=r"^operating input must be 2 finite numbers "
                                                 r"\(left, right\); got \["):
            motor.linearize(u_op=bad)


def test_operating_points_from_dicts_and_arrays_and_their_errors(torque):
    a = torque.linearize([0, 0, 0, 0, 0.1, 0])
    b = torque.linearize({"phi": 0.1})
    c = torque.linearize(np.array([[0, 0, 0, 0, 0.1, 0]]))
    assert a.A.tolist() == b.A.tolist() == c.A.tolist()
    with pytest.raises(ParameterError, match=r"^unknown state 'theta' in operating point; "
                                             r"expected names from x, v, psi, psi_dot, phi, "
                                             r"phi_dot$"):
        torque.linearize({"theta": 1.0})
    with pytest.raises(ParameterError, match=r"^an operating point has 6 states; got shape "
                                             r"\(5,\)$"):
        torque.linearize(np.zeros(5))


def test_a_sector_model_carries_its_premise_point_and_source(motor):
    lin = motor.sector_model(0.2, 0.5, v=0.1, psi_dot=0.3)
    assert lin.operating_point == {"x": 0.0, "v": 0.1, "psi": 0.0, "psi_dot": 0.3,
                                   "phi": 0.2, "phi_dot": 0.5}
    assert lin.operating_input.tolist() == [0.0, 0.0] and lin.E is None
    assert (lin.method, lin.robot, lin.input_unit) == ("sector", "arduino_pd", "V")
    assert lin.source == ("Muhammad et al. 2013, eq. 10-11 sector form of the Kane's-method "
                          "model")
    # phi_dot defaults to 0: the paper's premise points are at rest
    assert motor.sector_model(0.2).operating_point["phi_dot"] == 0.0
    assert motor.sector_model(0.2).A.tolist() == motor.sector_model(0.2, 0.0).A.tolist()
    # sector form: A x + B u equals the nonlinear derivative at the premise point itself
    x = lin.state_vector()
    u = np.array([0.7, 0.2])
    assert lin.A @ x + lin.B @ u == pytest.approx(motor.state_derivative(x, u), abs=1e-9)


# =========================================================================== the published plant
def test_a_published_linear_plant_is_its_matrices(published):
    lin = published.linear
    assert published.name == "lee_kaist" and published.params is None
    assert published.input_unit == "N m" and published.param_vector().shape == (0,)
    X = RNG.normal(size=(4, 6))
    U = RNG.normal(size=(4, 2))
    assert published.state_derivative(X, U) == pytest.approx(X @ lin.A.T + U @ lin.B.T,
                                                             rel=1e-13)
    # no E in the paper: forces are ignored, not an error
    assert published.state_derivative(X, U, np.ones((4, 3))).tolist() == \
        published.state_derivative(X, U).tolist()
    with_e = LinearPlant(dataclasses.replace(lin, E=np.ones((6, 3))))
    assert with_e.state_derivative(X, U, np.ones((4, 3))) == pytest.approx(
        X @ lin.A.T + U @ lin.B.T + 3.0, rel=1e-13)
    assert published.motor_current(X, U).tolist() == np.zeros((4, 2)).tolist()
    assert published.motor_current(X[0], U).shape == (4, 2)
    assert published.motor_current(X, U[0]).shape == (4, 2)
    assert published.linearize() is lin and published.linearize({"x": 0.0}, [0, 0]) is lin
    msg = (r"^robot 'lee_kaist' is a published linear model, valid only about upright at "
           r"rest; it cannot be linearised elsewhere$")
    with pytest.raises(DesignError, match=msg):
        published.linearize({"phi": 0.1})
    with pytest.raises(DesignError, match=msg):
        published.linearize(u_op=[1.0, 0.0])
    with pytest.raises(DesignError, match=r"^robot 'lee_kaist' is a published linear model; "
                                          r"sector models need the nonlinear equations of a "
                                          r"physical robot$"):
        published.sector_model(0.1)


# =========================================================================== linear models
def _lin(A, B, **kw):
    return LinearModel(A=A, B=B, E=kw.pop("E", None), operating_point={},
                       operating_input=kw.pop("u", np.zeros(2)), method="published",
                       robot="test", **kw)


def test_a_linear_model_takes_numbers_and_refuses_bad_matrices():
    A = [[0] * 6 for _ in range(6)]
    A[0][1] = 1
    B = [[0, 0]] * 6
    lin = _lin(A, B, E=[[0, 0, 0]] * 6, u=[1, 2])
    assert lin.A.dtype == float and lin.B.dtype == float and lin.E.dtype == float
    assert lin.operating_input.dtype == float and lin.operating_input.tolist() == [1.0, 2.0]
    # negative zeros print as 0 (the "+ 0.0"): no -0 in the stored matrices
    neg = _lin(-np.zeros((6, 6)), -np.zeros((6, 2)))
    assert not np.signbit(neg.A).any() and not np.signbit(neg.B).any()
    for A_bad, B_bad, shapes in ((np.zeros((5, 6)), np.zeros((6, 2)), r"\(5, 6\) and B \(6, 2\)"),
                                 (np.zeros((6, 6)), np.zeros((6, 3)), r"\(6, 6\) and B \(6, 3\)")):
        with pytest.raises(DesignError, match=r"^a linear model needs A of shape \(6, 6\) and B "
                                              r"of shape \(6, 2\); got A " + shapes + "$"):
            _lin(A_bad, B_bad)
    for A_bad, B_bad in ((np.full((6, 6), np.nan), np.zeros((6, 2))),
                         (np.zeros((6, 6)), np.full((6, 2), np.inf))):
        with pytest.raises(DesignError, match=r"^a linear model's A and B must be finite; got "
                                              r"NaN or inf entries$"):
            _lin(A_bad, B_bad)


def test_to_dict_is_the_linearize_json_contract(torque):
    lin = torque.linearize({"phi": 0.05}, u_op=[0.1, 0.1])
    d = lin.to_dict()
    assert list(d) == ["robot", "method", "operating_point", "states", "inputs", "input_unit",
                       "A", "B", "eigenvalues", "controllable"]
    assert d["robot"] == "muhammad2013" and d["method"] == "jacobian"
    assert d["operating_point"] == {n: (0.05 if n == "phi" else 0.0) for n in STATE_NAMES}
    assert d["states"] == list(STATE_NAMES) and d["inputs"] == ["left", "right"]
    assert d["input_unit"] == "N m" and d["A"] == lin.A.tolist() and d["B"] == lin.B.tolist()
    ev = sorted(np.linalg.eigvals(lin.A), key=lambda z: (z.real, z.imag))
    assert [complex(*e) for e in d["eigenvalues"]] == pytest.approx(ev, abs=1e-9)
    # sorted by real part, then imaginary part (the order eigenvalues() documents)
    assert d["eigenvalues"] == sorted(d["eigenvalues"])
    assert all(isinstance(v, float) for e in d["eigenvalues"] for v in e)
    assert d["controllable"] is True
    unc = _lin(np.zeros((6, 6)), np.zeros((6, 2))).to_dict()
    assert unc["controllable"] is False and unc["operating_point"] == dict.fromkeys(
        STATE_NAMES, 0.0)


def test_eigenvalues_and_state_vector():
    A = np.diag([3.0, -1.0, 0.0, 2.0, -5.0, 1.0])
    A[0, 3], A[3, 0] = 4.0, -4.0        # 2.5 +- j sqrt(15.75)
    lin = LinearModel(A=A, B=np.zeros((6, 2)), E=None, operating_point={"phi": 0.3, "v": -1.0},
                      operating_input=np.zeros(2), method="jacobian", robot="t")
    ev = lin.eigenvalues()
    assert [round(e.real, 9) for e in ev] == [-5.0, -1.0, 0.0, 1.0, 2.5, 2.5]
    assert ev[4].imag < 0 < ev[5].imag
    assert lin.state_vector().tolist() == [0.0, -1.0, 0.0, 0.0, 0.3, 0.0]


def _chain(gains):
    """x1' = g1 x2, ..., x5' = g5 x6, x6' = u: controllable by one input through the chain,
    and observable from x1 alone; a zero gain cuts the chain."""
    A = np.zeros((6, 6))
    for i, g in enumerate(gains):
        A[i, i + 1] = g
    B = np.zeros((6, 2))
    B[5, 0] = 1.0
    return LinearModel(A=A, B=B, E=None, operating_point={}, operating_input=np.zeros(2),
                       method="published", robot="chain")


def test_rank_reports_count_the_chain_and_give_the_scaled_conditioning():
    """For the chain the controllability matrix's non-zero columns are e6, g5 e5, g4 g5 e4,
    ...: scaled to unit norm they are orthonormal, so every singular value is 1 and the
    condition 1; a cut at link k leaves 6 - k controllable states and an infinite
    condition. Observability from x1 is the mirror image."""
    full = _chain([2.0, 3.0, 0.5, 4.0, 7.0])
    c = full.controllability()
    assert (c.rank, c.full) == (6, True)
    assert c.singular_values.tolist() == pytest.approx([1.0] * 6, rel=1e-12)
    assert c.condition == pytest.approx(1.0, rel=1e-12)
    o = full.observability(["x"])
    assert (o.rank, o.full, o.condition) == (6, True, pytest.approx(1.0, rel=1e-12))
    cut = _chain([2.0, 3.0, 0.0, 4.0, 7.0])     # x4' = 0 * x5: x1..x3 not reached from u
    c = cut.controllability()
    assert (c.rank, c.full, c.condition) == (3, False, math.inf)
    assert c.singular_values.shape == (6,)
    assert c.singular_values.tolist() == pytest.approx([1.0, 1.0, 1.0, 0.0, 0.0, 0.0], abs=1e-12)
    o = cut.observability(["x"])
    assert (o.rank, o.full) == (3, False)
    # an unreached state: no input, all-zero test matrix
    none = _lin(np.zeros((6, 6)), np.zeros((6, 2))).controllability()
    assert (none.rank, none.full) == (0, False)
    assert none.singular_values.tolist() == [0.0] * 6
    # a given tolerance is used as given, in both tests
    assert full.controllability(tolerance=2.0).rank == 0
    assert full.controllability(tolerance=2.0).tolerance == 2.0
    assert full.observability(["x"], tolerance=2.0).rank == 0


def test_rank_reports_test_exactly_n_blocks():
    """[B, AB, ..., A^5 B] and [C; CA; ...; C A^5]: six blocks for six states. With A = I and
    one unit input (one measured state) every block is the same unit column, so the largest
    singular value is sqrt(6) (the zero second input column is left out)."""
    B = np.zeros((6, 2))
    B[0, 0] = 1.0
    lin = _lin(np.eye(6), B)
    assert lin.controllability().singular_values[0] == pytest.approx(math.sqrt(6), rel=1e-12)
    assert lin.observability(["x"]).singular_values[0] == pytest.approx(math.sqrt(6),
                                                                        rel=1e-12)


def test_rank_reports_scale_columns_and_set_the_default_tolerance_from_the_largest():
    """Columns of very different size (metres against radians) are scaled to unit norm
    first; two nearly parallel columns give the conditioning sigma_max / sigma_min of the
    scaled matrix, computed here from its 2x2 Gram matrix. The default tolerance is relative
    to the largest singular value: a singular value 1e-10 of it counts, one 1e-15 of it
    (rounding) does not."""
    for eps, rank in ((1e-10, 6), (1e-15, 5)):
        A = np.zeros((6, 6))
        for i in range(4):
            A[i, i + 1] = 1.0
        # two inputs into x5 and x6: the chain from input 0 (x6 -> x5 .. x1) and input 1
        # along x6 + eps x5 ... nearly parallel to input 0's column, scaled by 1e6
        B = np.zeros((6, 2))
        B[5, 0] = 1.0
        B[5, 1], B[4, 1] = 1e6, 1e6 * eps
        A[5, :] = 0.0
        lin = _lin(A, B)
        rep = lin.controllability()
        assert rep.rank == rank, eps
        assert rep.full == (rank == 6)
        sv = rep.singular_values
        assert list(sv) == sorted(sv, reverse=True)
        if rank == 6:
            assert rep.condition == pytest.approx(sv[0] / sv[5], rel=1e-12)
            assert rep.condition > 1e9
        else:
            assert rep.condition == math.inf
        assert rep.tolerance < 1e-10 * sv[0] and rep.tolerance > 1e-15 * sv[0]


def test_output_matrix_and_python_control_conversion():
    lin = load_model("muhammad2013").linearize()
    C = lin.output_matrix(["phi", "x"])
    assert C.tolist() == [[1.0 if j == STATE_INDEX["phi"] else 0.0 for j in range(6)],
                          [1.0 if j == STATE_INDEX["x"] else 0.0 for j in range(6)]]
    for bad in ([], ["x", "theta"]):
        with pytest.raises(DesignError, match=r"^outputs must be a non-empty list of state names "
                                              r"\['x', 'v', 'psi', 'psi_dot', 'phi', "
                                              r"'phi_dot'\]; got \[.*\]$"):
            lin.output_matrix(bad)
    sys = lin.to_control(["phi", "psi"])
    assert sys.output_labels == ["phi", "psi"] and sys.noutputs == 2
    assert sys.name == "muhammad2013_jacobian"
    assert np.array_equal(sys.C, lin.output_matrix(["phi", "psi"]))
    everything = lin.to_control()
    assert everything.output_labels == list(STATE_NAMES)


# =========================================================================== discretisation
def test_zoh_discretisation_matches_the_integral_definition():
    """A_d = e^(A dt) and B_d = int_0^dt e^(A s) ds B (computed here by scipy's expm and a
    fine Simpson rule on the integral), for the TWIP's singular A."""
    from scipy.integrate import simpson
    from scipy.linalg import expm

    lin = load_model("muhammad2013").linearize()
    dt = 0.01
    Ad, Bd = discretize_zoh(lin.A, lin.B, dt)
    assert Ad.shape == (6, 6) and Bd.shape == (6, 2)
    assert Ad == pytest.approx(expm(lin.A * dt), rel=1e-12, abs=1e-14)
    s = np.linspace(0.0, dt, 201)
    integrand = np.stack([expm(lin.A * si) @ lin.B for si in s])
    # Simpson's rule error on a smooth integrand over 200 panels: ~(dt/200)^4 |f''''| dt,
    # far below 1e-12 here
    assert Bd == pytest.approx(simpson(integrand, x=s, axis=0), rel=1e-9, abs=1e-13)
    # integer matrices are taken as numbers, an input count other than 2 works
    Ad2, Bd2 = discretize_zoh([[0, 1], [0, 0]], [[0], [1]], 0.1)
    assert Ad2.ravel().tolist() == pytest.approx([1.0, 0.1, 0.0, 1.0])
    assert Bd2.ravel().tolist() == pytest.approx([0.005, 0.1])


def test_rank_reports_default_tolerance_is_the_documented_formula():
    """The default threshold is ``max(rows, columns) * eps * sigma_max * 1000`` of the
    column-scaled matrix (the docstring's formula, computed here from numpy's SVD of the
    scaled matrix). With A = I and one unit input every block is the same unit column:
    the scaled 6 x 12 controllability matrix has sigma_max = sqrt(6) and no other
    non-zero singular value, so a formula taking sigma_2 (0) or 1 instead of sigma_max, or
    another factor than 1000, gives another threshold."""
    B = np.zeros((6, 2))
    B[0, 0] = 1.0
    rep = _lin(np.eye(6), B).controllability()
    blocks = np.hstack([B] * 6)
    kept = blocks[:, np.linalg.norm(blocks, axis=0) > 0]
    sigma_max = np.linalg.svd(kept / np.linalg.norm(kept, axis=0), compute_uv=False)[0]
    assert sigma_max == pytest.approx(math.sqrt(6), rel=1e-12)
    # abs=0: the threshold is about 6.5e-12, below pytest.approx's default abs of 1e-12
    assert rep.tolerance == pytest.approx(12 * np.finfo(float).eps * sigma_max * 1000,
                                          rel=1e-12, abs=0.0)
    assert rep.rank == 1


def test_rank_counts_singular_values_strictly_above_the_tolerance():
    """One input into a state that nothing moves (A = 0): the scaled controllability
    matrix is the single column e1, whose one singular value is exactly 1.0. A tolerance of
    exactly 1.0 does not count it ("strictly above"); just under 1.0 does."""
    B = np.zeros((6, 2))
    B[0, 0] = 1.0
    lin = _lin(np.zeros((6, 6)), B)
    assert lin.controllability().singular_values[0] == 1.0
    assert lin.controllability(tolerance=1.0).rank == 0
    assert lin.controllability(tolerance=1.0 - 1e-12).rank == 1


def test_observability_report_sees_the_rank_lost_by_sampling_at_the_nyquist_period():
    """A harmonic oscillator x'' = -w^2 x measured in x is observable; sampled with
    dt = pi / w its transition matrix is exp(A dt) = -I, and the samples x_k = (-1)^k x_0
    no longer show the velocity: the sampled pair has rank 1 (the loss of observability by
    pathological sampling, Kalman, Ho and Narendra 1963: eigenvalues i w and -i w map to
    the one eigenvalue -1)."""
    w = 3.0
    A = np.array([[0.0, 1.0], [-w * w, 0.0]])
    C = np.array([[1.0, 0.0]])
    assert observability_report(A, C).rank == 2
    Ad, _ = discretize_zoh(A, np.zeros((2, 1)), math.pi / w)
    assert np.allclose(Ad, -np.eye(2), atol=1e-12)
    sampled = observability_report(Ad, C)
    assert (sampled.rank, sampled.full) == (1, False)
    # half that period is fine: exp(A pi / (2w)) turns x into the velocity
    Ad, _ = discretize_zoh(A, np.zeros((2, 1)), math.pi / (2 * w))
    assert observability_report(Ad, C).full
