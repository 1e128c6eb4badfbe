"""The MuJoCo export against twipkit's own simulation (issue 14: agreement within 0.1 % of
each signal's range).

MuJoCo's model is an independent implementation: its own multibody algorithm, its own
integrator, and rolling by soft frictional contact instead of twipkit's exact no-slip
constraints. Both runs here hold the same command over each 5 ms tick; in closed loop the
command comes from twipkit's controller object fed with MuJoCo's own state each tick.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from twipkit.control.state_feedback import StateFeedbackController, design_from_gains, lqr  # noqa: E402
from twipkit.errors import ParameterError  # noqa: E402
from twipkit.export.mjcf import (  # noqa: E402
    MjcfOptions,
    mjcf_xml,
    set_twip_state,
    twip_state,
    write_mjcf,
)
from twipkit.model import TwipModel, load_model  # noqa: E402
from twipkit.params import load_params  # noqa: E402
from twipkit.sim.engine import simulate  # noqa: E402

DT = 0.005          # s: the controller tick of both runs
# Issue 14's bar: every signal within 0.1 % of its range over the run. The export reaches
# about 1e-4 (soft contact: MuJoCo's wheels sink ~5e-5 m and creep ~1e-5 m/s), so 1e-3
# fails on any real modelling difference (a missing rotor coupling term gives ~1e-2).
TOLERANCE = 1e-3
SIGNALS = ("x", "v", "psi", "psi_dot", "phi", "phi_dot", "X", "Y")


def _both(robot, controller, x0, duration, reference=None):
    """twipkit's run and MuJoCo's, sampled at the ticks twipkit recorded."""
    reference = np.zeros(6) if reference is None else reference
    model = robot if isinstance(robot, TwipModel) else load_model(robot)
    res = simulate(model, controller, duration=duration, x0=x0, reference=reference)
    m = mujoco.MjModel.from_xml_string(mjcf_xml(model.params))
    d = mujoco.MjData(m)
    set_twip_state(m, d, x0)
    from twipkit.sim.engine import ControllerSteps

    steps = ControllerSteps(controller)       # the engine's compiled law, on MuJoCo's state
    n_sub = round(DT / m.opt.timestep)
    # the last recorded sample of a fallen robot is mid-tick (frozen where it fell): compare
    # the whole ticks before it
    end = res.end_index[0] if res.status[0] == "ok" else res.end_index[0] - 1
    mj = np.empty((end + 1, 8))
    for k in range(end + 1):
        mj[k] = twip_state(m, d)
        d.ctrl[:] = steps.step(k * DT, mj[k, None, :6], reference[None, :])[0]
        mujoco.mj_step(m, d, nstep=n_sub)
    tw = np.concatenate([res.states[0], res.X[0][:, None], res.Y[0][:, None]], axis=1)
    return tw[:end + 1], mj, res


def _relative_errors(tw, mj):
    span = tw.max(axis=0) - tw.min(axis=0)
    err = np.abs(tw - mj).max(axis=0)
    moving = span > 1e-9        # a signal that never moves (psi of a straight run) has no range
    return {name: float(e / s) for name, e, s, mv in zip(SIGNALS, err, span, moving) if mv}


def _zero(model):
    lin = model.linearize()
    return StateFeedbackController(design_from_gains(lin, np.zeros((2, 6)), N=np.zeros((2, 6))),
                                   dt=DT)


def _lqr(model):
    design = lqr(model.linearize(), q={"x": 1, "v": 1, "psi": 1, "psi_dot": 1, "phi": 100,
                                       "phi_dot": 1}, r=1.0)
    return StateFeedbackController(design, dt=DT)


@pytest.mark.parametrize(("robot", "x0"), [
    ("muhammad2013", [0, 0, 0, 0, 0.1, 0]),            # torque inputs, straight fall
    ("muhammad2013", [0, 0.3, 0, 0.8, 0.05, 0]),       # falling while turning
    ("arduino_pd", [0, 0, 0, 0.5, 0.1, 0]),            # motors shorted: back-EMF, rotors
])
def test_passive_fall_agrees(robot, x0):
    model = load_model(robot)
    tw, mj, res = _both(model, _zero(model), np.array(x0, float), 5.0)
    assert res.status[0] == "fallen"      # a real fall, compared up to the fall limit
    errors = _relative_errors(tw, mj)
    assert {"x", "v", "phi", "phi_dot"} <= set(errors)
    assert max(errors.values()) < TOLERANCE, errors


def test_passive_fall_on_a_slope_agrees():
    params = dataclasses.replace(load_params("muhammad2013"), slope=0.1)
    model = TwipModel(params)
    tw, mj, res = _both(model, _zero(model), np.zeros(6), 5.0)
    # upright at rest on a slope the robot rolls downhill (-x) and falls
    assert res.status[0] == "fallen" and tw[-1, 0] < 0
    errors = _relative_errors(tw, mj)
    assert max(errors.values()) < TOLERANCE, errors


@pytest.mark.parametrize(("robot", "phi0", "reference"), [
    ("muhammad2013", 0.2, [1.0, 0, 1.0, 0, 0, 0]),     # drive 1 m and turn 1 rad
    # smaller steps for the 12 V robot: MuJoCo clamps the voltage at its ctrlrange, twipkit's
    # ideal drive does not (its PWM driver would), so the commands stay inside +-12 V
    ("arduino_pd", 0.05, [0.3, 0, 0.5, 0, 0, 0]),
])
def test_lqr_closed_loop_agrees_over_5_s(robot, phi0, reference):
    model = load_model(robot)
    reference = np.array(reference)
    tw, mj, res = _both(model, _lqr(model), np.array([0, 0, 0, 0, phi0, 0]), 5.0, reference)
    assert res.status[0] == "ok" and res.t[-1] == pytest.approx(5.0)
    if model.params.motor is not None:
        assert np.abs(res.commands).max() < model.params.motor.voltage_limit
    errors = _relative_errors(tw, mj)
    assert set(errors) == set(SIGNALS)
    assert max(errors.values()) < TOLERANCE, errors


def _passive_errors(xml, model, x0):
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    res = simulate(model, _zero(model), duration=5.0, x0=x0)
    set_twip_state(m, d, x0)
    end = res.end_index[0] - 1
    mj = []
    for _ in range(end + 1):
        mj.append(twip_state(m, d))
        mujoco.mj_step(m, d, nstep=round(DT / m.opt.timestep))
    tw = np.concatenate([res.states[0], res.X[0][:, None], res.Y[0][:, None]], axis=1)
    return max(_relative_errors(tw[:end + 1], np.array(mj)).values())


def test_rotor_coupling_matters():
    # The rotor tendon against the usual shortcut, a joint armature N^2 J_r (which drops the
    # rotor's coupling with pitch): the shortcut is visibly further from twipkit's model.
    model = load_model("arduino_pd")
    x0 = np.array([0, 0, 0, 0, 0.1, 0])
    good = mjcf_xml("arduino_pd")
    assert mujoco.MjModel.from_xml_string(good).tendon_armature.tolist() == [5e-6, 5e-6]
    N, Jr = 46.0, 5e-6
    xml = good.replace('armature="5e-06"', 'armature="0.0"')
    xml = xml.replace('<joint name="wheel_left" type="hinge" axis="0 1 0"',
                      f'<joint name="wheel_left" type="hinge" axis="0 1 0" armature="{N*N*Jr}"')
    xml = xml.replace('<joint name="wheel_right" type="hinge" axis="0 1 0"',
                      f'<joint name="wheel_right" type="hinge" axis="0 1 0" armature="{N*N*Jr}"')
    shortcut, exact = _passive_errors(xml, model, x0), _passive_errors(good, model, x0)
    assert exact < TOLERANCE
    assert shortcut > 10 * exact, (shortcut, exact)


def test_model_contents():
    m = mujoco.MjModel.from_xml_string(mjcf_xml("arduino_pd"))
    p = load_params("arduino_pd")
    chassis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "wheel_left")
    assert m.body_mass[chassis] == pytest.approx(p.body_mass)
    assert m.body_ipos[chassis][2] == pytest.approx(p.com_height)
    assert m.body_inertia[wheel].tolist() == pytest.approx(
        [p.wheel_inertia_diameter, p.wheel_inertia_spin, p.wheel_inertia_diameter])
    assert m.actuator_gear[:, 0].tolist() == [46.0, 46.0]
    assert m.actuator_ctrlrange.tolist() == [[-12.0, 12.0]] * 2
    # voltage in, torque out: N Kt / Ra per volt at rest
    assert m.actuator_gainprm[0, 0] * m.actuator_gear[0, 0] == pytest.approx(46 * 0.0375 / 2.5)


def test_write_and_bad_input(tmp_path):
    out = write_mjcf("muhammad2013", tmp_path / "robot.xml")
    assert mujoco.MjModel.from_xml_path(str(out)).nu == 2
    with pytest.raises(ParameterError, match=r"ending in \.xml"):
        write_mjcf("muhammad2013", tmp_path / "robot.txt")
    with pytest.raises(ParameterError, match="published linear model"):
        mjcf_xml("lee_kaist")
    with pytest.raises(ParameterError, match="solref"):
        MjcfOptions(timestep=0.001, solref=(0.001, 1.0))
    bad = dataclasses.replace(load_params("muhammad2013"), inertia_pitch=5.0)
    with pytest.raises(ParameterError, match="not those of a rigid body"):
        mjcf_xml(bad)


def test_cli_export_mjcf(tmp_path):
    from typer.testing import CliRunner

    from twipkit.cli import app

    runner = CliRunner()
    out = tmp_path / "robot.xml"
    ok = runner.invoke(app, ["export", "mjcf", "arduino_pd", "--out", str(out)])
    assert ok.exit_code == 0, ok.output
    assert mujoco.MjModel.from_xml_path(str(out)).actuator_ctrlrange[0, 1] == 12.0
    bad = runner.invoke(app, ["export", "mjcf", "lee_kaist", "--out", str(tmp_path / "b.xml")])
    assert bad.exit_code == 2 and "published linear model" in bad.output
    assert not (tmp_path / "b.xml").exists()
