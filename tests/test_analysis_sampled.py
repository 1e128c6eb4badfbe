"""Sampled linear loops (twipkit.analysis.sampled), inverse LQR (twipkit.analysis.inverse_lqr)
and the one zero-order-hold discretisation (twipkit.model.linear.discretize_zoh), each against
an independent oracle: SciPy's cont2discrete, python-control's lqr, a hand-built loop."""

import control
import numpy as np
import pytest
from scipy.signal import cont2discrete

from twipkit.analysis.inverse_lqr import fit_lqr_weights, lqr_for_weights
from twipkit.analysis.sampled import direct_sensing_loop_poles, lti_response, pid_loop_radius
from twipkit.control.pid import ControllerUnits, PIDGains
from twipkit.model import load_model
from twipkit.model.linear import discretize_zoh
from twipkit.names import STATE_INDEX


@pytest.fixture(scope="module")
def upright():
    return load_model("muhammad2013").linearize()


def test_zoh_matches_scipy_cont2discrete(upright):
    # SciPy's ZOH is an independent implementation; both are one expm of the same block,
    # so they agree to rounding (1e-12 relative to entries of order 1)
    for dt in (1e-3, 5e-3, 0.05):
        Ad, Bd = discretize_zoh(upright.A, upright.B, dt)
        Ad_ref, Bd_ref, *_ = cont2discrete((upright.A, upright.B, np.eye(6), np.zeros((6, 2))),
                                           dt, method="zoh")
        np.testing.assert_allclose(Ad, Ad_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Bd, Bd_ref, rtol=1e-12, atol=1e-12)


def test_no_second_zoh_in_the_package():
    # "ZOH discretisation exists once": only model/linear.py calls the matrix exponential
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src" / "twipkit"
    users = sorted(str(p.relative_to(src)) for p in src.rglob("*.py")
                   if "expm(" in p.read_text() or "cont2discrete" in p.read_text())
    assert users == ["model/linear.py"], users


def test_lti_response_is_the_exact_sampled_solution(upright):
    # a held input over each step: the response at the samples equals scipy's dlsim of the
    # ZOH system (independent), and an impulse jump adds its free response
    dt, n = 0.01, 50
    rng = np.random.default_rng(0)
    d = rng.normal(size=(n, 2))
    z0 = np.array([0, 0, 0, 0, 0.05, 0])
    z = lti_response(upright.A, upright.B, z0, dt=dt, steps=n, input_of_step=lambda k: d[k])
    sys_d = cont2discrete((upright.A, upright.B, np.eye(6), np.zeros((6, 2))), dt)
    from scipy.signal import dlsim

    _, y, _ = dlsim(sys_d, np.vstack([d, np.zeros((1, 2))]), x0=z0)
    np.testing.assert_allclose(z, y, rtol=1e-9, atol=1e-12)
    kick = np.zeros(6)
    kick[STATE_INDEX["phi_dot"]] = 0.1
    zj = lti_response(upright.A, upright.B, z0, dt=dt, steps=n, input_of_step=lambda k: d[k],
                      jumps={10: kick})
    np.testing.assert_allclose(zj[:10], z[:10])
    free = lti_response(upright.A, upright.B, kick, dt=dt, steps=n - 10,
                        input_of_step=lambda k: np.zeros(2))
    np.testing.assert_allclose(zj[10:], z[10:] + free, rtol=1e-9, atol=1e-12)


def test_direct_sensing_loop_ideal_and_unfiltered_cases():
    lin = load_model("lee_kaist").linearize()
    K = np.asarray(control.lqr(lin.A, lin.B, np.diag([1, 0, 1, 0, 100, 0]), np.eye(2))[0])
    dt = 5e-3
    Ad, Bd, *_ = cont2discrete((lin.A, lin.B, np.eye(6), np.zeros((6, 2))), dt)
    ideal = direct_sensing_loop_poles(lin, K, dt, gyro_hz=None, tilt_hz=None, wheel_radius=0.1,
                                      ideal=True)
    np.testing.assert_allclose(np.sort_complex(ideal), np.sort_complex(np.linalg.eigvals(
        Ad - Bd @ K)), rtol=1e-9, atol=1e-12)
    # readings as read without filters: the loop has 10 poles, the ideal loop's delayed
    # differences add two; at a fast rate it stays stable like the ideal loop
    z = direct_sensing_loop_poles(lin, K, dt, gyro_hz=None, tilt_hz=None, wheel_radius=0.1)
    assert z.shape == (10,) and np.abs(z).max() < 1.0
    # a slow gyro filter (0.2 Hz) in the loop makes the same gain unstable: the analysis sees it
    slow = direct_sensing_loop_poles(lin, K, dt, gyro_hz=0.2, tilt_hz=None, wheel_radius=0.1)
    assert np.abs(slow).max() > 1.0


def test_pid_loop_radius_p_only_equals_the_hand_built_loop(upright):
    # P only, no speed loop: u = c kp a (-phi) on both wheels, so the sampled loop is
    # Ad + (Bd 1) c kp a e_phi^T (the PID's own states are idle: eigenvalues 0 and 1 dropped)
    dt, kp = 0.01, 150.0
    Ad, Bd = discretize_zoh(upright.A, upright.B, dt)
    units = ControllerUnits.arduino_pwm(battery_voltage=12.0)
    a, c = units.angle_per_rad, units.command_per_output
    row = np.zeros(6)
    row[STATE_INDEX["phi"]] = -a
    M = Ad + np.outer(Bd.sum(axis=1), -c * kp * row)
    ev = np.linalg.eigvals(M)
    expected = np.abs(ev[np.abs(ev - 1.0) > 1e-9]).max()
    got = pid_loop_radius(Ad, Bd, PIDGains(kp=kp), speed_gain=0.0, dt=dt, units=units)
    assert got == pytest.approx(max(expected, 0.0), rel=1e-12)


def test_lqr_for_weights_is_python_controls_lqr():
    lin = load_model("lee_kaist").linearize()
    q = np.array([20.0, 5.0, 5.0, 1.0, 100.0, 0.0])
    K, poles = lqr_for_weights(lin, q)
    K_ref, _, poles_ref = control.lqr(lin.A, lin.B, np.diag(q), np.eye(2))
    np.testing.assert_allclose(K, K_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(poles_ref), rtol=1e-9)


def test_fit_lqr_weights_recovers_the_weights_behind_poles():
    # poles of a known design: matching the characteristic polynomial recovers the design's
    # poles (the weights themselves need not be unique; what is compared is what they give)
    lin = load_model("lee_kaist").linearize()
    _, target = lqr_for_weights(lin, [3.0, 2.0, 2.0, 1.0, 60.0, 0.5])
    poly = np.real(np.poly(target))

    def residual(_K, poles):
        return (np.real(np.poly(poles))[1:] - poly[1:]) / poly[1:]

    q = fit_lqr_weights(lin, residual, [10.0, 1.0, 1.0, 1.0, 10.0, 1.0])
    assert np.all(q >= 0)
    _, got = lqr_for_weights(lin, q)
    # a numerical fit (least squares on the polynomial's coefficients, stopped at the
    # optimiser's tolerance), not an identity: the poles agree to its convergence
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(target), rtol=1e-5)
