"""PID family of the Arduino adaptive-PD robot (twipkit.control.pid): eq. 3-6, adaptive PD,
loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.control.base import Controller
from twipkit.control.pid import (
    ADAPTIVE_PD_KINDS,
    ControllerUnits,
    DiscretePID,
    PIDBalanceController,
    PIDGains,
    SpeedLoop,
    TwoLevelSchedule,
    YawLoop,
    adaptive_pd_controller,
    adaptive_pd_gains,
)
from twipkit.errors import ConfigError, SimulationError
from twipkit.model import load_robot
from twipkit.model.linear import discretize_zoh
from twipkit.names import STATE_INDEX
from twipkit.sim.engine import ControllerSteps

PHI, PHI_DOT, V, PSI = (STATE_INDEX[n] for n in ("phi", "phi_dot", "v", "psi"))
DEG = math.pi / 180


def state(n: int = 1, **values: float) -> np.ndarray:
    x = np.zeros((n, 6))
    for name, value in values.items():
        x[:, STATE_INDEX[name]] = value
    return x


# ---------------------------------------------------------------------------- eq. 3-6
# The PID law runs compiled in the engine; these tests step it through the balance loop of a
# PIDBalanceController in SI units with no outer loops (ControllerSteps): with a zero
# reference and the tilt phi = -e, the balance PID's input is e (eq. 3) and its output u
# comes out as the command -u on both wheels.
ERRORS = [1.0, 3.0, -2.0, 4.0]


def _balance_pid(gains, dt, *, output_limit=None, batch=1, **options):
    ctrl = PIDBalanceController(dt=dt, balance=gains,
                                units=ControllerUnits.si(output_limit=output_limit), **options)
    steps = ControllerSteps(ctrl, batch=batch)
    k = [0]

    def step(e, rate=None):
        """The PID's output u(k) for errors e (N,); ``rate``: the error's measured rate."""
        obs = np.zeros((batch, 6))
        obs[:, PHI] = -np.asarray(e, dtype=float)
        if rate is not None:
            obs[:, PHI_DOT] = -np.asarray(rate, dtype=float)
        u = -steps.step(k[0] * dt, obs, np.zeros((batch, 6)))
        k[0] += 1
        assert np.array_equal(u[:, 0], u[:, 1])          # no yaw loop: equal wheels
        return u[:, 0]

    return step


def test_paper_indexing_matches_hand_computed_eq_3_to_6() -> None:
    # kp = 2, ki = 0.5, kd = 0.1, dt = 0.1. Literal eq. 6: u(k) uses e_i(k), e_d(k) from the
    # previous tick; e(-1) := e(0), so e_d(1) = 0.
    #   k=0: u = 2*1                     = 2      -> e_i = 0.1, e_d = 0
    #   k=1: u = 2*3 + 0.5*0.1 + 0.1*0   = 6.05   -> e_i = 0.4, e_d = (3-1)/0.1 = 20
    #   k=2: u = 2*-2 + 0.5*0.4 + 0.1*20 = -1.8   -> e_i = 0.2, e_d = -50
    #   k=3: u = 2*4 + 0.5*0.2 - 0.1*50  = 3.1    -> e_i = 0.6, e_d = (4 - -2)/0.1 = 60
    #   k=4 (e = 0): u = 0.5*0.6 + 0.1*60 = 6.3: the state eq. 4-5 left after k=3
    pid = _balance_pid(PIDGains(kp=2.0, ki=0.5, kd=0.1), 0.1, indexing="paper")
    out = [pid([e])[0] for e in [*ERRORS, 0.0]]
    assert out == pytest.approx([2.0, 6.05, -1.8, 3.1, 6.3], abs=1e-12)


def test_immediate_indexing_matches_hand_computed_values() -> None:
    # same gains, u(k) = kp e(k) + ki e_i(k+1) + kd e_d(k+1):
    #   k=0: 2 + 0.05 + 0 = 2.05; k=1: 6 + 0.2 + 2 = 8.2; k=2: -4 + 0.1 - 5 = -8.9;
    #   k=3: 8 + 0.3 + 6 = 14.3
    pid = _balance_pid(PIDGains(kp=2.0, ki=0.5, kd=0.1), 0.1, indexing="immediate")
    out = [pid([e])[0] for e in ERRORS]
    assert out == pytest.approx([2.05, 8.2, -8.9, 14.3], abs=1e-12)


def test_batch_rows_are_independent() -> None:
    pid = _balance_pid(PIDGains(kp=2.0, ki=0.5, kd=0.1), 0.1, batch=3)
    rows = np.array([pid([e, -e, 0.0]) for e in ERRORS])
    assert rows[:, 0] == pytest.approx([2.0, 6.05, -1.8, 3.1])
    assert rows[:, 1] == pytest.approx([-2.0, -6.05, 1.8, -3.1])
    assert np.all(rows[:, 2] == 0)


def test_rate_input_replaces_the_difference() -> None:
    # derivative = "rate": the measured error rate stands in for eq. 5's difference
    pid = _balance_pid(PIDGains(kp=1.0, kd=1.0), 0.01, batch=2, indexing="immediate",
                       derivative="rate")
    u = pid([1.0, 1.0], rate=[0.5, -0.5])
    assert u == pytest.approx([1.0 + 0.5, 1.0 - 0.5])


# ---------------------------------------------------------------------------- saturation
def test_output_saturation_and_conditional_integration() -> None:
    gains = PIDGains(kp=1.0, ki=10.0)
    held = _balance_pid(gains, 0.1, output_limit=1.0, anti_windup="conditional")
    wound = _balance_pid(gains, 0.1, output_limit=1.0, anti_windup="none")
    for _ in range(20):                                   # e = 2: saturated from the start
        assert held([2.0])[0] == 1.0
        assert wound([2.0])[0] == 1.0
    # the error reverses: the clamped PID (its integrator never grew) answers at once, the
    # wound-up one (20 * 0.1 * 2 = 4) stays saturated: -0.5 + 10 * 4 clipped
    assert held([-0.5])[0] == pytest.approx(-0.5)
    assert wound([-0.5])[0] == 1.0
    # integrating toward leaving saturation is allowed: e_i = -0.05, so at e = 0 the output
    # is ki e_i = -0.5
    assert held([0.0])[0] == pytest.approx(-0.5)


def test_integrator_stops_at_the_limit_and_resumes() -> None:
    pid = _balance_pid(PIDGains(kp=1.0, ki=1.0), 0.1, output_limit=1.0, indexing="immediate")
    out = np.array([pid([0.5])[0] for _ in range(50)])
    # u = 0.5 + e_i(k+1): e_i grows 0.05 per tick until 0.5 + e_i would exceed 1, then holds
    assert np.all(out <= 1.0) and np.all(out[-10:] == 1.0)
    assert out[:5] == pytest.approx([0.55, 0.6, 0.65, 0.7, 0.75])
    # the held integral is what is left when the error goes: ki e_i <= 0.5, not a wound-up
    # 0.05 * 50 = 2.5
    rest = pid([0.0])[0]
    assert 0.45 - 1e-12 <= rest <= 0.5 + 1e-12


# ---------------------------------------------------------------------------- adaptive PD
def _levels(signal: np.ndarray, sched: TwoLevelSchedule) -> np.ndarray:
    """The gain level (True: far) the compiled two-level switch picks at each tick for the
    switching signals (ticks, N) of the tilt error (rad): with P-only gain sets the command
    is kp e, so the active kp is |command / e|."""
    ticks, n = signal.shape
    ctrl = ControllerSteps(PIDBalanceController(dt=0.01, balance=sched,
                                                units=ControllerUnits.si()), batch=n)
    out = np.empty((ticks, n), dtype=bool)
    for k in range(ticks):
        obs = np.zeros((n, 6))
        obs[:, PHI] = -signal[k]
        u = ctrl.step(0.01 * k, obs, np.zeros((n, 6)))[:, 0]
        kp = np.abs(u / signal[k])
        assert np.allclose(kp, np.where(kp > 5.5, sched.far.kp, sched.near.kp), rtol=1e-12)
        out[k] = kp > 5.5
    return out


def test_hysteresis_switches_once_per_crossing_and_never_inside_the_band() -> None:
    sched = TwoLevelSchedule(near=PIDGains(kp=4), far=PIDGains(kp=7), enter_far=3 * DEG,
                             exit_far=1.5 * DEG)
    signal = np.array([0.5, 1, 2.9, 3.1, 2.0, 1.6, 2.9, 1.6, 1.4, 2.9, 2.0]) * DEG
    levels = _levels(signal[:, None], sched)[:, 0].tolist()
    assert levels == [False, False, False, True, True, True, True, True, False, False, False]


def test_noise_inside_the_band_does_not_chatter() -> None:
    rng = np.random.default_rng(3)
    n_robots, ticks = 1000, 500
    sched = TwoLevelSchedule(near=PIDGains(kp=4), far=PIDGains(kp=7), enter_far=3 * DEG,
                             exit_far=1.5 * DEG)
    # a tilt error that jumps above 3 deg once, then dithers +/-0.7 deg around 2.5 deg: it
    # crosses enter_far hundreds of times but never falls to exit_far
    base = np.where(np.arange(ticks) < 50, 0.8, np.where(np.arange(ticks) < 60, 4.0, 2.5))
    signal = (base[:, None] + rng.uniform(-0.7, 0.7, (ticks, n_robots))) * DEG
    levels = _levels(signal, sched)
    switches = np.sum(levels[1:] != levels[:-1], axis=0) + levels[0]
    assert np.all(switches == 1) and np.all(levels[-1])
    # the same signal without hysteresis (exit just below enter) chatters
    bare = TwoLevelSchedule(near=sched.near, far=sched.far, enter_far=2.5 * DEG,
                            exit_far=2.5 * DEG - 1e-9)
    levels = _levels(signal, bare)
    switches = np.sum(levels[1:] != levels[:-1], axis=0) + levels[0]
    assert switches.min() > 100


def test_adaptive_controller_uses_far_gains_after_a_push_and_near_gains_when_upright() -> None:
    units = ControllerUnits.arduino_pwm(battery_voltage=12.0)
    sched = adaptive_pd_gains("adaptive_untuned")                  # near 4/40, far 7/20; 3/1.5 deg
    ctrl = ControllerSteps(PIDBalanceController(dt=0.01, balance=sched, units=units))
    u = ctrl.step(0.0, state(phi=5 * DEG), state())
    # first tick: no derivative yet (paper indexing), u = kp_far * 5 deg counts, in volts
    assert u[0] == pytest.approx([7 * 5 * 12 / 255] * 2)
    # inside the band: stays far; the D term still holds tick 0's zero derivative, so
    # u = kp_far * 2 deg counts (near gains would give 4 * 2)
    u = ctrl.step(0.01, state(phi=2 * DEG), state())
    assert u[0] == pytest.approx([7 * 2 * 12 / 255] * 2)
    for k in (2, 3):                                            # below exit: near
        ctrl.step(0.01 * k, state(phi=1 * DEG), state())        # (D kicks saturate here)
    # the lean held still since tick 2: the derivative of tick 3 is zero, u = kp_near * 1
    u = ctrl.step(0.04, state(phi=1 * DEG), state())
    assert u[0] == pytest.approx([4 * 1 * 12 / 255] * 2)


def test_reference_signal_switching_follows_the_reference_angle() -> None:
    sched = adaptive_pd_gains("adaptive_tuned", signal="reference")
    ctrl = ControllerSteps(PIDBalanceController(dt=0.01, balance=sched,
                                                units=ControllerUnits.si()), batch=2)
    # robot 0 balances at 0 reference with a large tilt: the paper's rule does not switch;
    # robot 1 is asked for a 3 deg reference angle: it does
    ref = np.zeros((2, 6))
    ref[1, PHI] = 3 * DEG
    obs = state(2, phi=5 * DEG)
    u = ctrl.step(0.0, obs, ref)
    # the first tick is P alone: u = -kp (phi_r - phi), near gains for robot 0, far for 1
    assert sched.near.kp != sched.far.kp
    assert u[:, 0] == pytest.approx([sched.near.kp * 5 * DEG, sched.far.kp * 2 * DEG],
                                    rel=1e-12)


# ---------------------------------------------------------------------------- loops
def test_speed_loop_output_is_limited_by_the_error_limit() -> None:
    loop = SpeedLoop(kp=2.0, error_limit=0.1)
    # an upright robot under a unit P balance loop: the command is -(tilt reference)
    ctrl = ControllerSteps(PIDBalanceController(dt=0.01, balance=PIDGains(kp=1.0),
                                                units=ControllerUnits.si(), speed_loop=loop),
                           batch=3)
    ref = np.zeros((3, 6))
    ref[:, V] = [5.0, -5.0, 0.02]
    u = ctrl.step(0.0, state(3), ref)
    # |error| clipped to 0.1 m/s -> tilt reference 2 * 0.1 = 0.2 rad; a small error passes
    assert -u[:, 0] == pytest.approx([0.2, -0.2, 0.04])
    limited = ControllerSteps(PIDBalanceController(
        dt=0.01, balance=PIDGains(kp=1.0), units=ControllerUnits.si(),
        speed_loop=SpeedLoop(kp=2.0, error_limit=0.1, tilt_limit=0.15)))
    u = limited.step(0.0, state(), state(v=5.0))
    assert -u[:, 0] == pytest.approx([0.15])


def test_speed_loop_integrates_the_saturated_error() -> None:
    ctrl = ControllerSteps(PIDBalanceController(
        dt=0.1, balance=PIDGains(kp=1.0), units=ControllerUnits.si(),
        speed_loop=SpeedLoop(kp=0.0, ki=1.0, error_limit=0.1), indexing="immediate"))
    for k in range(10):
        u = ctrl.step(0.1 * k, state(), state(v=5.0))
    # integral of the limited error: 10 ticks * 0.1 s * 0.1 m/s, not 5 m/s (the unit P
    # balance loop of an upright robot commands -(tilt reference))
    assert -u[:, 0] == pytest.approx([0.1])


def test_sign_leaning_forward_drives_forward_and_the_d_term_adds_one_tick_late() -> None:
    """Forward lean drives forward (positive command, left = right without a yaw loop); a
    growing lean adds forward command through the D term, which in the paper's indexing
    (the Arduino adaptive-PD paper, eq. 5: the derivative of the previous loop) acts one tick
    late. Hand values in SI units (kp = 7 N m/rad, kd = 20 N m s/rad, dt = 0.01 s)."""
    kp, kd, dt = 7.0, 20.0, 0.01
    for units in (ControllerUnits.si(), ControllerUnits.arduino_pwm(battery_voltage=12.0)):
        ctrl = ControllerSteps(PIDBalanceController(dt=dt, balance=PIDGains(kp=kp, kd=kd),
                                                    units=units), batch=2)
        obs = state(2)
        obs[:, PHI] = [0.1, -0.1]
        u = ctrl.step(0.0, obs, state(2))
        assert np.all(u[0] > 0) and np.all(u[1] < 0)
        assert u[0, 0] == u[0, 1]                          # no yaw loop: equal wheels
        np.testing.assert_array_equal(u[1], -u[0])         # mirror lean, mirror command
        # falling further forward (phi grows by 0.02 rad in one tick)
        obs[:, PHI] = [0.12, -0.12]
        u2 = ctrl.step(dt, obs, state(2))
        u3 = ctrl.step(2 * dt, obs, state(2))
        u4 = ctrl.step(3 * dt, obs, state(2))
        assert np.all(u2[0] > u[0]) and np.all(u3[0] > u2[0])
        assert np.all(u4[0] < u3[0])                       # the lean stopped growing
        if units.name == "si":
            # tick 1: P only (the D term still holds tick 0's zero derivative)
            assert u2[0] == pytest.approx([kp * 0.12] * 2, rel=1e-12)
            # tick 2: P plus the derivative of tick 1, kd * 0.02 / dt
            assert u3[0] == pytest.approx([kp * 0.12 + kd * 0.02 / dt] * 2, rel=1e-12)
            # tick 3: the lean held still; the derivative of tick 2 is zero
            assert u4[0] == pytest.approx([kp * 0.12] * 2, rel=1e-12)
        else:   # PWM units: the D kick saturates at 255 counts = the battery's 12 V
            assert u3[0] == pytest.approx([12.0, 12.0], rel=1e-12)


def test_sign_speed_and_yaw_loops() -> None:
    ctrl = ControllerSteps(PIDBalanceController(
        dt=0.01, balance=PIDGains(kp=5.0), units=ControllerUnits.si(),
        speed_loop=SpeedLoop(kp=0.1, error_limit=1.0), yaw_loop=YawLoop(kp=2.0, kd=0.5)))
    u = ctrl.step(0.0, state(), state(v=1.0))
    # too slow: lean forward (positive tilt reference 0.1 rad), which an upright robot
    # starts by driving its wheels backward (the non-minimum-phase first move): -5 * 0.1
    assert u[0] == pytest.approx([-0.5, -0.5])
    ctrl.reset()
    u = ctrl.step(0.0, state(), state(psi=0.2))
    # turn left (counter-clockwise): right wheel forward, left backward, equal and opposite
    assert u[0, 1] == pytest.approx(2.0 * 0.2) and u[0, 0] == pytest.approx(-2.0 * 0.2)


def test_pwm_units_convert_counts_to_volts_and_saturate_at_255() -> None:
    units = ControllerUnits.arduino_pwm(battery_voltage=12.0)
    assert units.volts_per_count == pytest.approx(12.0 / 255)
    ctrl = ControllerSteps(PIDBalanceController(dt=0.01, balance=PIDGains(kp=7.0),
                                                units=units), batch=2)
    obs = state(2)
    obs[:, PHI] = [1.0 * DEG, 60.0 * DEG]               # 7 counts; 420 counts -> 255
    u = ctrl.step(0.0, obs, state(2))
    assert u[0] == pytest.approx([7 * 12 / 255] * 2)
    assert u[1] == pytest.approx([12.0, 12.0])


def _simulate(ctrl: Controller, x0: np.ndarray, ref: np.ndarray, steps: int) -> np.ndarray:
    # Lee, Kim and Kwak's published linear model (preset lee_kaist, torque inputs), ZOH at ctrl.dt
    model = load_robot("lee_kaist")
    Ad, Bd = discretize_zoh(model.A, model.B, ctrl.dt)
    ctrl = ControllerSteps(ctrl, batch=x0.shape[0])      # the engine's compiled law
    x = x0.copy()
    history = np.empty((steps, *x0.shape))
    for k in range(steps):
        u = ctrl.step(k * ctrl.dt, x, ref)
        x = x @ Ad.T + u @ Bd.T
        history[k] = x
    return history


def _lee_controller() -> PIDBalanceController:
    # SI gains for the lee_kaist torque robot (chosen in this test: the tilt loop gives
    # phi'' = (25.77 - 24.38 kp) phi - 24.38 kd phi', about wn = 8.5 rad/s, zeta = 0.57)
    return PIDBalanceController(
        dt=0.01, balance=PIDGains(kp=4.0, kd=0.4), units=ControllerUnits.si(output_limit=5.0),
        speed_loop=SpeedLoop(kp=0.1, error_limit=0.5, tilt_limit=0.2),
        yaw_loop=YawLoop(kp=0.5, kd=0.1), derivative="rate")


def test_closed_loop_balances_lee_kaist_linear_model_and_turns() -> None:
    x0 = state(phi=0.1)
    ref = state(psi=0.3)
    hist = _simulate(_lee_controller(), x0, ref, steps=1000)       # 10 s
    final = hist[-1, 0]
    assert abs(final[PHI]) < 1e-3 and abs(final[V]) < 1e-3
    # the yaw PD loop on a linear model decays exponentially: 2.7e-8 rad off at 5 s, 1e-14
    # at 10 s (measured); 1e-9 at 10 s refuses a loop that only approaches the reference
    assert final[PSI] == pytest.approx(0.3, abs=1e-9)
    # it caught the forward lean by driving forward
    assert final[STATE_INDEX["x"]] > 0.05
    assert np.max(np.abs(hist[:, 0, PHI])) <= 0.1 + 1e-9


def test_batch_closed_loop_equals_one_robot_at_a_time() -> None:
    x0 = state(4)
    x0[:, PHI] = [0.1, -0.05, 0.0, 0.15]
    x0[:, V] = [0.0, 0.3, -0.2, 0.0]
    ref = state(4)
    ref[:, V] = [0.0, 0.5, 0.0, -0.3]
    together = _simulate(_lee_controller(), x0, ref, steps=1000)
    for i in range(4):
        alone = _simulate(_lee_controller(), x0[i:i + 1], ref[i:i + 1], steps=1000)
        np.testing.assert_allclose(together[:, i], alone[:, 0], rtol=1e-12, atol=1e-14)
    # a velocity reference is tracked (speed loop drives v to v_ref)
    # its slowest mode has a time constant of about 1.4 s: measured 6.5e-3 m/s off at 5 s
    # and 1.9e-4 at 10 s (the end here); 1e-3 at 10 s is five times that
    assert together[-1, 1, V] == pytest.approx(0.5, abs=1e-3)


# ---------------------------------------------------------------------------- presets
def test_adaptive_pd_gains_published_and_chosen() -> None:
    pd1 = adaptive_pd_gains("PD_7_20")
    pd2 = adaptive_pd_gains("PD_4_40")
    assert (pd1.kp, pd1.ki, pd1.kd) == (7.0, 0.0, 20.0) and "published" in pd1.note
    assert (pd2.kp, pd2.kd) == (4.0, 40.0) and "published" in pd2.note
    for kind in ("P", "PI", "PID"):
        gains = adaptive_pd_gains(kind)
        assert gains.kind == kind and gains.note.startswith("chosen (not published)")
    for kind in ("adaptive_untuned", "adaptive_tuned"):
        sched = adaptive_pd_gains(kind)
        assert isinstance(sched, TwoLevelSchedule) and "chosen" in sched.note
        assert sched.exit_far < sched.enter_far
    assert adaptive_pd_gains("PD_7_20", loop_period=0.01).kd == pytest.approx(0.2)
    assert len(ADAPTIVE_PD_KINDS) == 7


def test_adaptive_pd_controller_builder_runs_in_batch() -> None:
    ctrl = adaptive_pd_controller(dt=0.01, battery_voltage=12.0, kind="adaptive_tuned")
    obs = np.zeros((100_000, 6))
    obs[:, PHI] = np.linspace(-0.2, 0.2, 100_000)
    u = ControllerSteps(ctrl, batch=100_000).step(0.0, obs, np.zeros((100_000, 6)))
    assert u.shape == (100_000, 2)
    assert np.all(np.sign(u[:, 0]) == np.sign(obs[:, PHI]))
    assert np.max(np.abs(u)) <= 12.0 + 1e-12
    d = ctrl.describe()
    assert d["kind"] == "pid" and d["units"]["output_unit"] == "PWM counts"


def test_adaptive_pd_p_controller_defaults_balance_the_arduino_preset_linearisation() -> None:
    # the arduino_pd preset (the Arduino adaptive-PD robot, DC motors, volts) linearised upright,
    # ZOH at 100 Hz; kind "P" with the builder's default speed and yaw loops, from a 0.02 rad tilt
    from twipkit.model import load_model

    model = load_model("arduino_pd").linearize()
    assert model.input_unit == "V"
    dt = 0.01
    Ad, Bd = discretize_zoh(model.A, model.B, dt)
    ctrl = ControllerSteps(adaptive_pd_controller(dt=dt, battery_voltage=12.0, kind="P"))
    x = state(phi=0.02)
    ref = state()
    peak = 0.0
    for k in range(1000):                                   # 10 s
        u = ctrl.step(k * dt, x, ref)
        peak = max(peak, float(np.max(np.abs(u))))
        x = x @ Ad.T + u @ Bd.T
    # measured: |phi| 8e-10 rad and |v| 3e-9 m/s after 10 s; peak command 1.4 V of 12 V
    assert abs(x[0, PHI]) < 1e-4 and abs(x[0, V]) < 1e-4
    assert peak < 12.0


def test_bad_configuration_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="exit_far < enter_far"):
        TwoLevelSchedule(near=PIDGains(kp=1), far=PIDGains(kp=2), enter_far=0.01,
                         exit_far=0.02)
    with pytest.raises(ConfigError, match="must be one of"):
        adaptive_pd_gains("LQR")
    with pytest.raises(ConfigError, match="PID gain kd must be finite"):
        PIDGains(kp=1.0, kd=float("nan"))
    with pytest.raises(ConfigError, match="error_limit"):
        SpeedLoop(kp=1.0, error_limit=0.0)
    with pytest.raises(ConfigError, match="battery_voltage"):
        ControllerUnits.arduino_pwm(battery_voltage=-12.0)
    ctrl = ControllerSteps(PIDBalanceController(dt=0.01, balance=PIDGains(kp=1.0),
                                                units=ControllerUnits.si()), batch=2)
    with pytest.raises(SimulationError, match=r"shape \(2, 6\) for the 2 robots"):
        ctrl.step(0.0, np.zeros((3, 6)), np.zeros((3, 6)))
    with pytest.raises(ConfigError, match="indexing must be one of"):
        DiscretePID(gains=PIDGains(kp=1.0), dt=0.01, indexing="late")


def test_pid_family_balances_the_nonlinear_muhammad2013_robot():
    """Issue 3's done-when for the PID kind: from a 0.2 rad tilt on the nonlinear
    muhammad2013 model (1 ms ZOH ticks, RK4), a PD tilt loop with the outer speed loop (SI
    gains, as examples/muhammad2013_pid.toml) is upright within 0.01 rad after 15 s and never
    passes 0.5 rad. The speed loop is what stops the drift a tilt-only PD leaves."""
    from tests.closed_loop import balance
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model

    model = load_model("muhammad2013")
    ctrl = build_controller(model, {
        "kind": "pid", "units": "si", "gains": {"kp": 200.0, "kd": 40.0},
        "speed_loop": {"kp": 0.2, "error_limit": 1.0, "tilt_limit": 0.3},
        "yaw_loop": {"kp": 10.0, "kd": 2.0}, "derivative": "rate"}, 1e-3)
    phis = balance(model, [ctrl], t_end=15.0)
    assert np.all(np.isfinite(phis)) and np.max(np.abs(phis)) < 0.5
    assert abs(phis[0, -1]) < 0.01
