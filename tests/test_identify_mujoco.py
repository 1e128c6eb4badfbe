"""Round trip through an INDEPENDENT simulator: MuJoCo (twipkit.export.mjcf) runs a robot
whose parameters the fit does not know, closed loop (twipkit's LQR designed on the builder's
estimate) with the planned excitation on the wheel commands; the gyro and encoder readings
are taken from MuJoCo's own joints with noise, bias and quantisation written here (test
oracles, not twipkit's sensor code). twip identify must recover the identifiable parameters
within 3 % and flag the roll inertia."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from twipkit.identify.fit import fit_log
from twipkit.identify.log import RobotLog, read_log, write_log_arrays
from twipkit.params import load_params

mujoco = pytest.importorskip("mujoco")

START = Path(__file__).resolve().parents[1] / "examples" / "identify" / "hobby_robot.toml"
COUNTS = 1024
GYRO_NOISE = 0.002     # rad/s per sample (about an MPU-6050's at 100 Hz)
GYRO_BIAS = 0.01       # rad/s


def _mujoco_log(truth, exp, *, seed=5):
    from twipkit.control.factory import build_controller
    from twipkit.export.mjcf import mjcf_xml, set_twip_state, twip_state
    from twipkit.model import load_model

    m = mujoco.MjModel.from_xml_string(mjcf_xml(truth))
    d = mujoco.MjData(m)
    set_twip_state(m, d, np.zeros(6))
    dt = 1.0 / exp.rate_hz
    n_sub = round(dt / m.opt.timestep)
    ctrl = build_controller(load_model(exp.robot), {"kind": exp.controller["kind"],
                                                    **exp.controller["options"]}, dt)
    from twipkit.sim.engine import ControllerSteps

    ctrl = ControllerSteps(ctrl)              # the engine's compiled law, on MuJoCo's state
    rng = np.random.default_rng(seed)
    qa = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
          for j in ("wheel_left", "wheel_right")]
    n = round(exp.duration / dt) + 1
    t = np.arange(n) * dt
    exc = exp.excitation(t)
    q = 2 * math.pi / COUNTS
    rows = {"gyro_pitch": np.empty(n), "gyro_yaw": np.empty(n), "wheel_left": np.empty(n),
            "wheel_right": np.empty(n)}
    u_log = np.empty((n, 2))
    limit = truth.motor.voltage_limit
    for k in range(n):
        s = twip_state(m, d)
        rows["gyro_pitch"][k] = s[5] + GYRO_BIAS + GYRO_NOISE * rng.standard_normal()
        rows["gyro_yaw"][k] = s[3] * math.cos(s[4]) + GYRO_NOISE * rng.standard_normal()
        for key, adr in zip(("wheel_left", "wheel_right"), qa):
            rows[key][k] = math.floor(d.qpos[adr] / q) * q       # a counter of whole counts
        u = np.clip(ctrl.step(t[k], s[None, :6], np.zeros((1, 6)))[0] + exc[k], -limit, limit)
        u_log[k] = u
        d.ctrl[:] = u
        for _ in range(n_sub):
            mujoco.mj_step(m, d)
        assert abs(s[4]) < 0.5, "the robot fell in MuJoCo"
    return RobotLog(path=Path("mujoco.csv"), t=t, commands=u_log, command_unit="voltage",
                    battery_voltage=None, readings=rows,
                    sensors={"encoders": {"counts_per_rev": COUNTS}, "gyro": {}},
                    robot="hobby_robot (MuJoCo truth)")


def test_mujoco_round_trip(tmp_path):
    import dataclasses

    from twipkit.identify.plan import plan_experiment

    start = load_params(START)
    motor = dataclasses.replace(start.motor, torque_constant=0.9 * start.motor.torque_constant,
                                back_emf_constant=0.92 * start.motor.back_emf_constant)
    truth = dataclasses.replace(start, body_mass=1.12 * start.body_mass,
                                com_height=0.92 * start.com_height,
                                inertia_pitch=1.2 * start.inertia_pitch,
                                inertia_roll=1.3 * start.inertia_roll, motor=motor)
    free = ("mass", "com_height", "inertia_pitch", "torque_constant", "back_emf_constant",
            "inertia_roll", "gyro_pitch_bias")
    exp = plan_experiment(start, duration=8.0, free=free)
    path = tmp_path / "mujoco.csv"
    write_log_arrays(_mujoco_log(truth, exp), path)
    fit = fit_log(read_log(path), start, free, max_segments=12)
    true = {"mass": truth.body_mass, "com_height": truth.com_height,
            "inertia_pitch": truth.inertia_pitch,
            "torque_constant": truth.motor.torque_constant,
            "back_emf_constant": truth.motor.back_emf_constant}
    for name, value in true.items():
        # the 3 %; MuJoCo's soft contact agrees with twipkit's rigid rolling to
        # about 1e-4 of each signal (test_export_mjcf), far inside it
        assert fit.values[name] == pytest.approx(value, rel=0.03), (name, fit.values[name])
        assert name not in fit.poorly_determined
    assert "inertia_roll" in fit.poorly_determined
    # The gyro bias is fitted with every segment's initial state, and a constant rate offset
    # trades against each segment's initial tilt rate, so its error is the fit's standard
    # error (Jacobian-based; calibrated over noise seeds in test_identify_fit.py), not the
    # GYRO_NOISE / sqrt(801 samples) = 7e-5 rad/s of a plain mean: 9.3e-4 rad/s for this
    # 8 s, 100 Hz, 12-segment log. MuJoCo's soft contact adds ~1e-4 of the pitch-rate signal
    # (test_export_mjcf; 0.17 rad/s RMS here: 2e-5 rad/s). Band: 4 standard errors
    # (two-sided Gaussian false alarm 6e-5, as test_identify_fit.py) plus that. The band
    # before, 2e-3, was 2.1 standard errors (a 3.5 % false alarm for another noise seed),
    # so the derivation widens it (to 3.7e-3, still 37 % of the bias itself); the standard
    # error is held to its design value + 25 %, so a fit that lost the bias's information
    # cannot widen its own band.
    bias_se = fit.std["gyro_pitch_bias"]
    assert bias_se < 1.25 * 9.3e-4
    assert fit.values["gyro_pitch_bias"] == pytest.approx(GYRO_BIAS,
                                                          abs=4 * bias_se + 2e-5)
