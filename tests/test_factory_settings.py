"""Every option of a controller or estimator table reaches its design (control/factory.py):
the factory's controller equals the library call with the same arguments written out, and
each refusal says what the docs say (the mutation group ``control``)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from twipkit.control import factory
from twipkit.control import state_feedback as sf
from twipkit.control.base import check_step_arrays
from twipkit.control.factory import build_controller, build_estimator, design_linear_model
from twipkit.errors import ConfigError, DesignError, SimulationError
from twipkit.model import load_model

MODEL = load_model("muhammad2013")
ARDUINO = load_model("arduino_pd")
DT = 1e-3
Q = {"x": 1.0, "v": 1.0, "psi": 1.0, "psi_dot": 1.0, "phi": 100.0, "phi_dot": 1.0}


# ------------------------------------------------------------------ the operating point
def test_at_must_be_a_table_of_state_names():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "lqr", "q": Q, "at": 3}, DT)
    assert str(exc.value) == "controller lqr: 'at' must be a table of state names; got 3"
    with pytest.raises(ConfigError) as exc:
        design_linear_model(MODEL, {"at": {"theta": 0.1}}, "controller pole-placement")
    assert str(exc.value) == ("controller pole-placement: unknown state 'theta' in 'at'; "
                              "expected x, v, psi, psi_dot, phi, phi_dot")


def test_the_design_model_is_taken_at_every_coordinate_of_at():
    at = {"phi": 0.1, "phi_dot": 0.2, "v": 0.5, "psi_dot": 0.3}
    jac = design_linear_model(MODEL, {"at": at})
    want = MODEL.linearize(at)
    np.testing.assert_array_equal(jac.A, want.A)
    np.testing.assert_array_equal(jac.B, want.B)
    sector = design_linear_model(MODEL, {"method": "sector", "at": at})
    want = MODEL.sector_model(0.1, 0.2, v=0.5, psi_dot=0.3)
    np.testing.assert_array_equal(sector.A, want.A)
    np.testing.assert_array_equal(sector.B, want.B)
    # and each coordinate matters here (a dropped one would give another model)
    assert not np.array_equal(want.A, MODEL.sector_model(0.1, 0.2, v=0.5).A)
    assert not np.array_equal(want.A, MODEL.sector_model(0.1, 0.2, psi_dot=0.3).A)
    assert not np.array_equal(want.A, MODEL.sector_model(0.0, 0.2, v=0.5, psi_dot=0.3).A)


# ------------------------------------------------------------------ state feedback
@pytest.mark.parametrize("q", [None, {}, [1, 2]])
def test_lqr_needs_a_non_empty_table_of_weights(q):
    config = {"kind": "lqr"} if q is None else {"kind": "lqr", "q": q}
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, config, DT)
    assert str(exc.value) == ("controller lqr: 'q' must be a table of state weights, e.g. "
                              "{phi = 100, x = 1}")


@pytest.mark.parametrize("options, call", [
    ({"r": 10.0}, {"r": 10.0}),
    ({"discrete": True}, {"dt": DT}),
    ({"reference_scaling": "steady-state"}, {"reference_scaling": "steady-state"}),
])
def test_each_lqr_option_reaches_the_design(options, call):
    got = build_controller(MODEL, {"kind": "lqr", "q": Q, **options}, DT).design
    want = sf.lqr(MODEL.linearize(), q=Q, **call)
    default = sf.lqr(MODEL.linearize(), q=Q)
    np.testing.assert_array_equal(got.K, want.K)
    np.testing.assert_array_equal(got.N, want.N)
    assert got.dt == want.dt
    # the option changes the design (a silently dropped option would give the default)
    assert not (np.array_equal(want.K, default.K) and np.array_equal(want.N, default.N)
                and want.dt == default.dt and want.integral_states == default.integral_states)


def test_pole_placement_reference_scaling_and_structure_reach_the_design():
    poles = [-1 + 1j, -1 - 1j, -4, -4, -8, -8]
    got = build_controller(MODEL, {"kind": "pole-placement", "poles": poles,
                                   "reference_scaling": "steady-state"}, DT).design
    want = sf.pole_placement(MODEL.linearize(), poles=poles, reference_scaling="steady-state")
    np.testing.assert_array_equal(got.N, want.N)
    assert got.reference_scaling == "steady-state"


# ------------------------------------------------------------------ design checks
@pytest.mark.parametrize("name", ["K", "N", "K_integral", "Ak", "Bk", "Ck", "Dk"])
def test_a_non_finite_gain_is_named(name):
    design = SimpleNamespace(**{name: np.array([[1.0, math.inf]])}, dt=DT,
                             closed_loop_poles=np.array([0.5]))
    with pytest.raises(DesignError) as exc:
        factory.check_design(design, DT, "controller lqr")
    assert str(exc.value) == (f"controller lqr: the designed {name} is not finite (the "
                              "design overflowed; check the poles or weights)")


def test_non_finite_poles_and_absurd_discrete_poles_are_refused():
    bad = SimpleNamespace(dt=None, closed_loop_poles=np.array([-1.0, math.nan]))
    with pytest.raises(DesignError) as exc:
        factory.check_design(bad, DT, "controller lqr")
    assert str(exc.value) == ("controller lqr: the closed-loop poles are not finite (the "
                              "design overflowed; check the poles or weights)")
    absurd = SimpleNamespace(dt=DT, closed_loop_poles=np.array([0.5, -2e6 + 0j, 3e6j]))
    with pytest.raises(DesignError) as exc:
        factory.check_design(absurd, DT, "controller qparam")
    assert str(exc.value) == ("controller qparam: discrete closed-loop pole z = 0+3e+06j is "
                              "absurd (|z| > 1e6); check the design")
    # |z| = 1e6 exactly is the bound, not beyond it; a continuous design is held to
    # |pole| dt instead
    factory.check_design(SimpleNamespace(dt=DT, closed_loop_poles=np.array([1e6])), DT, "c")
    with pytest.raises(DesignError, match=r"has \|pole\| dt = 60 at 1000 Hz"):
        factory.check_design(SimpleNamespace(dt=None, closed_loop_poles=np.array([-6e4])),
                             DT, "c")


def test_closed_loop_poles_of_a_state_feedback_design_and_none_without_one():
    c = build_controller(MODEL, {"kind": "lqr", "q": Q}, DT)
    np.testing.assert_array_equal(factory.closed_loop_poles(MODEL, c),
                                  np.asarray(c.design.closed_loop_poles))
    pid = build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1, "kd": 0.1}}, DT)
    assert factory.closed_loop_poles(MODEL, pid) is None
    # a controller of one's own whose design has no closed-loop poles: none either
    own = SimpleNamespace(design=SimpleNamespace(K=np.zeros((2, 6))))
    assert factory.closed_loop_poles(MODEL, own) is None


# ------------------------------------------------------------------ scheduled
def test_scheduled_interpolation_and_mirror_reach_the_controller():
    c = build_controller(MODEL, {"kind": "scheduled", "interpolation": "linear"}, DT)
    assert c.interpolation == "linear"
    # Muhammad et al. (2013)'s 14 points and their 13 point mirrors (phi = 0 is its own)
    m = build_controller(MODEL, {"kind": "scheduled", "mirror": "point"}, DT)
    assert len(m.schedule.premises) == 27
    d = build_controller(MODEL, {"kind": "scheduled"}, DT)
    assert d.interpolation == "nearest" and len(d.schedule.premises) == 39   # 13 x 3


# ------------------------------------------------------------------ qparam
MODERATE = {"overshoot": 10.0, "settling": 2.0, "observer_poles": [-30, -40, -50, -60]}


def test_an_optimised_q_needs_its_effort_limit():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "qparam", "q": "optimized", **MODERATE}, DT)
    assert str(exc.value) == "controller qparam: q = 'optimized' needs h21_limit (N m per m)"


def test_an_optimised_q_is_optimize_q_with_the_tables_settings():
    from twipkit.control import youla
    from twipkit.control.specs import QPARAM2016_EXTRA_FACTORS, design_spec

    c = build_controller(MODEL, {"kind": "qparam", "q": "optimized", "h21_limit": 1e5,
                                 "outputs": ["x", "phi"], **MODERATE}, DT)
    poles = design_spec(overshoot=10.0, settling_time=2.0, zeta_decimals=1).poles(
        QPARAM2016_EXTRA_FACTORS)
    want = youla.optimize_q(MODEL.linearize(), dt=DT, h21_limit=1e5, outputs=("x", "phi"),
                            drive_poles=list(poles), observer_poles=[-30, -40, -50, -60])
    for name in ("Ak", "Bk", "Ck", "Dk"):
        np.testing.assert_array_equal(getattr(c.design, name), getattr(want, name))
    assert c.design.outputs == ("x", "phi") and c.design.optimization.h21_limit == 1e5


# ------------------------------------------------------------------ pid
def test_pid_units_follow_the_gains_unless_given():
    si = build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0, "kd": 0.1}}, DT)
    assert si.units.name == "si" and si.units.output_unit == "N m"
    # named (Arduino) gains are in PWM counts by default; units = "si" overrides it
    pwm = build_controller(ARDUINO, {"kind": "pid", "gains": "PD_7_20"}, DT)
    assert pwm.units.name == "arduino_pwm"
    # the battery from the robot's motor (its voltage limit) unless given
    assert pwm.units.command_per_output == pytest.approx(
        ARDUINO.params.motor.voltage_limit / 255.0, rel=1e-12)
    given = build_controller(ARDUINO, {"kind": "pid", "gains": "PD_7_20",
                                       "battery_voltage": 7.4}, DT)
    assert given.units.command_per_output == pytest.approx(7.4 / 255.0, rel=1e-12)
    forced = build_controller(ARDUINO, {"kind": "pid", "gains": "PD_7_20", "units": "si"}, DT)
    assert forced.units.name == "si"


def test_named_gains_take_the_loop_period_and_switching_signal():
    from twipkit.control import pid

    c = build_controller(ARDUINO, {"kind": "pid", "gains": "PD_7_20", "loop_period": 0.01},
                         DT)
    assert c.balance == pid.adaptive_pd_gains("PD_7_20", loop_period=0.01)
    assert c.balance.kd == pytest.approx(20.0 * 0.01, rel=1e-12)
    default = build_controller(ARDUINO, {"kind": "pid", "gains": "adaptive_tuned"}, DT)
    assert default.balance.signal == "error"
    ref = build_controller(ARDUINO, {"kind": "pid", "gains": "adaptive_tuned",
                                     "signal": "reference"}, DT)
    assert ref.balance.signal == "reference"


# ------------------------------------------------------------------ estimators
def test_estimator_kind_none_is_no_estimator():
    assert build_estimator(MODEL, {"kind": "none"}, DT, ()) is None
    assert build_estimator(MODEL, None, DT, ()) is None


def test_a_complementary_coefficient_given_is_kept():
    sensors = ("accel_forward", "accel_up", "gyro_pitch", "wheel_left", "wheel_right")
    given = build_estimator(MODEL, {"kind": "complementary", "a": 0.95}, DT, sensors)
    assert given.a == 0.95
    # neither a nor tau: the Arduino adaptive-PD robot's 0.80
    assert build_estimator(MODEL, {"kind": "complementary"}, DT, sensors).a == 0.80


def test_an_observer_is_not_held_to_the_odometry_geometry_rule():
    """The odometry's wheel-geometry rule (and its "encoders = false" way out) is for the
    estimators that run odometry; the observer reads the encoders through its own
    measurement model and says so itself."""
    lee = load_model("lee_kaist")
    sensors = ("tilt", "gyro_pitch", "wheel_left", "wheel_right")
    with pytest.raises(ConfigError) as exc:
        build_estimator(lee, {"kind": "observer", "process": {"phi": 1e-4},
                              "measurement": {"tilt": 1e-4}}, DT, sensors)
    assert str(exc.value).startswith("encoder outputs need wheel_radius and half_track (m)")
    measured = {"x": 1e-6, "psi": 1e-6, "phi": 1e-4, "phi_dot": 1e-4}
    process = dict.fromkeys(("x", "v", "psi", "psi_dot", "phi", "phi_dot"), 1e-4)
    est = build_estimator(lee, {"kind": "observer", "process": process,
                                "measurement": measured, "wheel_radius": 0.05,
                                "half_track": 0.1}, DT, sensors)
    assert type(est).__name__ == "LinearKalmanObserver"


# ------------------------------------------------------------------ the controller interface
def test_step_arrays_come_back_float_with_the_reference_broadcast_per_robot():
    obs = np.zeros((3, 6), dtype=int)
    o, r = check_step_arrays(obs, np.arange(6), 3)
    assert o.dtype == float and r.dtype == float
    assert r.shape == (3, 6) and np.all(r == np.arange(6.0))


def test_a_builtin_controller_has_no_python_step_and_says_where_to_step_it():
    c = build_controller(MODEL, {"kind": "lqr", "q": Q}, DT)
    with pytest.raises(SimulationError, match=r"^StateFeedbackController describes a compiled "
                                              r"law and has no "):
        c.step(0.0, np.zeros((1, 6)), np.zeros((1, 6)))


def test_a_qparam_design_gone_absurd_is_refused_by_the_design_check():
    # a static Q of 1e308 N m/m: finite, but the loop it closes has poles beyond any sampled
    # loop (|z| ~ 1e286)
    with pytest.raises(DesignError, match=r"^controller qparam: discrete closed-loop pole "
                                          r"z = .* is absurd \(\|z\| > 1e6\); check the design$"):
        build_controller(MODEL, {"kind": "qparam", "q": 1e308, **MODERATE}, DT)


# ------------------------------------------------------------------ defaults and messages
def test_a_sector_point_leaves_unnamed_speeds_at_zero():
    # "v, psi_dot: 0 as in the paper" (TwipModel.sector_model): a table naming only phi and
    # psi_dot is the model at v = 0 and phi_dot = 0, and one naming only phi and v is the
    # model at psi_dot = 0 (the speed-product terms make each of them matter here)
    got = design_linear_model(MODEL, {"method": "sector", "at": {"phi": 0.1, "psi_dot": 0.3}})
    np.testing.assert_array_equal(got.A, MODEL.sector_model(0.1, 0.0, v=0.0, psi_dot=0.3).A)
    assert not np.array_equal(got.A, MODEL.sector_model(0.1, 0.0, v=1.0, psi_dot=0.3).A)
    got = design_linear_model(MODEL, {"method": "sector", "at": {"phi": 0.1, "v": 0.5}})
    np.testing.assert_array_equal(got.A, MODEL.sector_model(0.1, 0.0, v=0.5, psi_dot=0.0).A)
    assert not np.array_equal(got.A, MODEL.sector_model(0.1, 0.0, v=0.5, psi_dot=1.0).A)


@pytest.mark.parametrize("kind", ["pole-placement", "qparam"])
@pytest.mark.parametrize("given", [{"overshoot": 10.0}, {"settling": 2.0}])
def test_a_spec_needs_both_overshoot_and_settling(kind, given):
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": kind, **given}, DT)
    assert str(exc.value) == (f"controller {kind}: give either poles or both overshoot (%) "
                              "and settling (s)")


@pytest.mark.parametrize("kind, options", [
    ("state-feedback", {"K": [[0.0] * 6] * 2}),
    ("lqr", {"q": Q}),
    ("pole-placement", {"poles": [-1, -2, -3, -4, -5, -6]}),
])
def test_a_bad_design_model_method_is_named_with_the_controller_kind(kind, options):
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": kind, "method": "taylor", **options}, DT)
    assert str(exc.value) == (f"controller {kind}: method: expected 'jacobian' or 'sector'; "
                              "got 'taylor'")


def test_an_unknown_controller_kind_lists_every_kind():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "fuzzy"}, DT)
    # the kinds docs/reference/scenario.md lists, in its order
    assert str(exc.value) == ("controller: unknown kind 'fuzzy'; expected one of "
                              "pole-placement, lqr, state-feedback, scheduled, conventional, "
                              "qparam, pid")


def test_a_qparam_table_without_q_is_the_scalar_q_design():
    from twipkit.control import youla

    got = build_controller(MODEL, {"kind": "qparam", "observer_poles": [-30, -40, -50, -60]},
                           DT).design
    want = youla.qparam_design(MODEL.linearize(), dt=DT, outputs=("x",), q="scalar",
                               observer_poles=[-30, -40, -50, -60])
    for name in ("Ak", "Bk", "Ck", "Dk"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))


def test_pwm_units_without_a_battery_on_a_robot_without_a_motor_are_refused():
    # Muhammad et al. 2013's robot takes wheel torques: no motor, so no voltage limit
    assert getattr(MODEL.params, "motor", None) is None
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "pid", "gains": "PD_7_20"}, DT)
    assert str(exc.value) == ("controller pid: PWM units need battery_voltage (V); the robot "
                              "has no motor to take it from")


def test_an_si_output_limit_reaches_the_units():
    c = build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0}, "output_limit": 2.5},
                         DT)
    assert c.units.output_limit == 2.5
    assert build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0}},
                            DT).units.output_limit is None


def test_an_unknown_estimator_option_is_named_with_the_estimator_kind():
    with pytest.raises(ConfigError) as exc:
        build_estimator(MODEL, {"kind": "direct", "a": 0.5}, DT, ("tilt",))
    # the direct estimator's keys, as docs/reference/scenario.md lists them
    assert str(exc.value) == ("estimator direct: unknown option 'a'; expected tilt_source, "
                              "encoders, rate_tau, wheel_radius, half_track, yaw_rate")


def test_a_pole_of_exactly_the_largest_pole_dt_is_accepted():
    # MAX_POLE_DT = 50 is the largest |pole| dt allowed ("|pole| dt <= 50"): at dt = 0.5 s
    # a pole of -100 1/s is exactly 50 (exact in binary), one just beyond it is refused
    factory.check_design(SimpleNamespace(dt=None, closed_loop_poles=np.array([-100.0])), 0.5,
                         "c")
    with pytest.raises(DesignError, match=r"has \|pole\| dt = 50 at 2 Hz"):
        factory.check_design(SimpleNamespace(dt=None, closed_loop_poles=np.array([-100.0001])),
                             0.5, "c")


def test_a_controller_of_ones_own_describes_its_kind_and_rate():
    from twipkit.control.base import Controller

    class Hold(Controller):
        kind = "hold"

        def step(self, t, observation, reference):
            return np.zeros((len(observation), 2))

    assert Hold(dt=0.02).describe() == {"kind": "hold", "dt": 0.02}


@pytest.mark.parametrize("shape", [(0, 2), (3, 0, 2)])
def test_a_playback_table_without_rows_is_refused(shape):
    from twipkit.control.playback import CommandPlayback

    with pytest.raises(ConfigError) as exc:
        CommandPlayback(np.zeros(shape), dt=DT)
    assert str(exc.value) == ("playback commands must have shape (ticks, 2) or (N, ticks, 2) "
                              f"(left, right at each tick); got {shape}")


# ------------------------------------------------------------------ second round
def test_a_reset_needs_a_positive_batch_and_a_single_observation_is_one_robot():
    c = build_controller(MODEL, {"kind": "lqr", "q": Q}, DT)
    with pytest.raises(ConfigError) as exc:
        c.reset(0)
    assert str(exc.value) == "batch must be a positive number of robots; got 0"
    # one robot's (6,) observation and reference are the (1, 6) batch of one
    o, r = check_step_arrays(np.arange(6.0), np.ones(6), 1)
    assert o.shape == (1, 6) and r.shape == (1, 6)
    np.testing.assert_array_equal(o[0], np.arange(6.0))


@pytest.mark.parametrize("text, pole", [("-0.4+0.5458i", complex(-0.4, 0.5458)),
                                        ("-2-1i", complex(-2.0, -1.0)),
                                        ("-3+2J", complex(-3.0, 2.0))])
def test_a_pole_may_be_written_with_i_or_j(text, pole):
    assert factory.parse_pole(text) == pole


def test_a_pole_that_is_no_number_and_poles_that_are_no_list_are_named():
    with pytest.raises(ConfigError) as exc:
        factory.parse_pole("fast")
    assert str(exc.value) == "a pole must be a number, 'a+bj' or [re, im]; got 'fast'"
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "pole-placement", "poles": "fast"}, DT)
    assert str(exc.value) == "controller pole-placement: poles must be a list; got 'fast'"


def test_a_sector_design_without_at_is_the_upright_sector_model():
    got = design_linear_model(MODEL, {"method": "sector"})
    np.testing.assert_array_equal(got.A, MODEL.sector_model(0.0, 0.0).A)


def test_lqr_integral_states_and_the_pole_placement_structure_reach_the_design():
    got = build_controller(MODEL, {"kind": "lqr", "q": {**Q, "integral_x": 1.0},
                                   "integral": ["x"]}, DT).design
    want = sf.lqr(MODEL.linearize(), q={**Q, "integral_x": 1.0}, integral=("x",))
    assert got.integral_states == ("x",)
    np.testing.assert_array_equal(got.K_integral, want.K_integral)
    poles = [-1 + 1j, -1 - 1j, -4, -5, -8, -9]
    mimo = build_controller(MODEL, {"kind": "pole-placement", "poles": poles,
                                    "structure": "mimo"}, DT).design
    want = sf.pole_placement(MODEL.linearize(), poles=poles, structure="mimo")
    np.testing.assert_array_equal(mimo.K, want.K)
    # the structure matters here (a dropped one would give the decoupled design)
    assert not np.array_equal(want.K, sf.pole_placement(MODEL.linearize(), poles=poles).K)


def test_the_design_check_names_a_fast_pole_in_full_and_holds_a_design_without_dt_to_it():
    fast = SimpleNamespace(dt=None, closed_loop_poles=np.array([-1.0, -6e4]))
    with pytest.raises(DesignError) as exc:
        factory.check_design(fast, DT, "controller lqr")
    assert str(exc.value) == ("controller lqr: closed-loop pole -6e+04+0j 1/s has |pole| dt = "
                              "60 at 1000 Hz; the rate can represent |pole| dt <= 50 (slow the "
                              "pole to |pole| <= 5e+04 1/s or raise the rate)")
    # a design object without dt is a continuous one
    with pytest.raises(DesignError, match=r"has \|pole\| dt = 60 at 1000 Hz"):
        factory.check_design(SimpleNamespace(closed_loop_poles=np.array([-6e4])), DT, "c")
    # the discrete bound |z| <= 1e6 is sharp
    with pytest.raises(DesignError, match=r"is absurd \(\|z\| > 1e6\)"):
        factory.check_design(SimpleNamespace(dt=DT, closed_loop_poles=np.array([1e6 + 0.5])),
                             DT, "c")


def test_a_state_feedback_table_is_held_to_the_design_check():
    # poles of -1e5 1/s at 1 kHz: |pole| dt = 100
    poles = [-1e5, -1e5 + 1, -4, -5, -8, -9]
    with pytest.raises(DesignError, match=r"^controller pole-placement: closed-loop pole "
                                          r".* has \|pole\| dt = 100 at 1000 Hz"):
        build_controller(MODEL, {"kind": "pole-placement", "poles": poles}, DT)


def test_pid_gains_default_to_the_arduino_p_set_their_keys_are_named_and_indexing_is_kept():
    from twipkit.control import pid

    c = build_controller(ARDUINO, {"kind": "pid"}, DT)
    assert c.balance == pid.adaptive_pd_gains("P")
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1, "kx": 2}}, DT)
    assert str(exc.value) == ("controller pid gains: unknown option 'kx'; expected kp, ki, "
                              "kd")
    immediate = build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0},
                                         "indexing": "immediate"}, DT)
    assert immediate.indexing == "immediate"


def test_an_estimator_table_without_kind_is_no_estimator_and_an_observer_needs_its_tables():
    assert build_estimator(MODEL, {"encoders": False}, DT, ("tilt",)) is None
    with pytest.raises(ConfigError) as exc:
        build_estimator(MODEL, {"kind": "observer", "measurement": {"tilt": 1e-4}}, DT,
                        ("tilt",))
    assert str(exc.value) == ("estimator observer: missing table 'process' of variances by "
                              "state name")


def test_a_playback_table_is_kept_as_floats_and_reset_defaults_to_one_robot():
    from twipkit.control.playback import CommandPlayback

    c = CommandPlayback([[1, 2], [3, 4]], dt=DT)
    assert c.table.dtype == float and c.table.shape == (1, 2, 2)
    two = CommandPlayback(np.zeros((2, 3, 2)), dt=DT)
    with pytest.raises(ConfigError) as exc:
        two.reset()
    assert str(exc.value) == ("playback has 2 per-robot tables but the batch has 1 robots; "
                              "give one table or one per robot")


# ------------------------------------------------------------------ third round
@pytest.mark.parametrize("dt", [-1.0, math.inf, 0.0])
def test_a_controller_period_must_be_a_positive_finite_number(dt):
    from twipkit.control.base import Controller

    class Hold(Controller):
        def step(self, t, observation, reference):
            return np.zeros((len(observation), 2))

    with pytest.raises(ConfigError) as exc:
        Hold(dt=dt)
    assert str(exc.value) == ("controller sample period dt must be a positive number of "
                              f"seconds; got {dt!r}")


def test_step_arrays_of_the_wrong_width_or_batch_are_named():
    # a wrong reference alone is refused (the observation is right)
    with pytest.raises(ConfigError) as exc:
        check_step_arrays(np.zeros((1, 6)), np.zeros((1, 5)), 1)
    assert str(exc.value) == ("observation and reference must have 6 entries per robot "
                              "(states x, v, psi, psi_dot, phi, phi_dot); got (1, 6) and (1, 5)")
    with pytest.raises(ConfigError) as exc:
        check_step_arrays(np.zeros((2, 6)), np.zeros(6), 3)
    assert str(exc.value) == "controller was reset for 3 robots but got an observation for 2"


def test_a_missing_kind_and_an_option_of_a_kind_without_options_are_named():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {}, DT)
    assert str(exc.value) == ("controller: missing key 'kind'; expected one of "
                              "pole-placement, lqr, state-feedback, scheduled, conventional, "
                              "qparam, pid")
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "conventional", "poles": [1]}, DT)
    assert str(exc.value) == "controller conventional: unknown option 'poles'; expected no options"


def test_a_design_without_dt_and_with_slow_poles_passes_the_design_check():
    # no dt attribute: a continuous design, and |pole| dt = 1e-3 is far inside the bound
    factory.check_design(SimpleNamespace(closed_loop_poles=np.array([-1.0])), DT, "c")


def test_pid_loop_tables_gain_tables_and_their_messages():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0}, "speed_loop": 3}, DT)
    assert str(exc.value) == "controller pid: speed_loop must be a table; got 3"
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0},
                                 "speed_loop": {"kp": 1.0, "kx": 2.0}}, DT)
    assert str(exc.value) == ("controller pid speed_loop: unknown option 'kx'; expected kp, "
                              "ki, error_limit, tilt_limit")
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "pid", "gains": [1, 2]}, DT)
    # the Arduino adaptive-PD robot's named sets, as docs/reference/scenario.md lists them
    assert str(exc.value) == ("controller pid: gains must be an Arduino adaptive-PD set name "
                              "(P, PD_7_20, PD_4_40, PI, PID, adaptive_untuned, "
                              "adaptive_tuned) or a table {kp, ki, kd}")
    c = build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0}}, DT)
    assert c.balance.note == "given in the configuration"


def test_an_estimators_wheel_geometry_must_be_positive_and_is_named_with_the_kind():
    lee = load_model("lee_kaist")
    with pytest.raises(ConfigError) as exc:
        build_estimator(lee, {"kind": "direct", "wheel_radius": 0, "half_track": 0.1}, DT,
                        ("tilt",))
    assert str(exc.value) == ("estimator direct: wheel_radius must be a positive number of "
                              "metres; got 0")
    with pytest.raises(ConfigError) as exc:
        build_estimator(lee, {"kind": "direct", "wheel_radius": 0.05}, DT, ("tilt",))
    assert str(exc.value) == ("estimator direct: give wheel_radius and half_track (m) "
                              "together; got wheel_radius without half_track")


# ------------------------------------------------------------------ session 8 (full run)
def test_a_qparam_tables_observer_poles_must_be_a_list_named_with_the_controller():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "qparam", "observer_poles": 5}, DT)
    assert str(exc.value) == "controller qparam: poles must be a list; got 5"


def test_pwm_units_without_a_battery_on_a_published_linear_model_are_refused():
    # Lee, Kim and Kwak (KAIST)'s published linear model has no physical parameters at all
    lee = load_model("lee_kaist")
    assert lee.params is None
    with pytest.raises(ConfigError) as exc:
        build_controller(lee, {"kind": "pid", "gains": "PD_7_20"}, DT)
    assert str(exc.value) == ("controller pid: PWM units need battery_voltage (V); the robot "
                              "has no motor to take it from")


def test_si_units_output_in_the_robots_input_unit():
    # the Arduino adaptive-PD robot takes motor voltages, Muhammad et al. 2013's torques
    assert ARDUINO.input_unit == "V" and MODEL.input_unit == "N m"
    for robot in (ARDUINO, MODEL):
        c = build_controller(robot, {"kind": "pid", "gains": {"kp": 1.0}, "units": "si"}, DT)
        assert c.units.output_unit == robot.input_unit


def test_pid_units_are_pwm_or_si():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "pid", "gains": {"kp": 1.0}, "units": "rpm"}, DT)
    assert str(exc.value) == "controller pid: units must be 'pwm' or 'si'; got 'rpm'"


def test_playback_commands_must_be_finite_and_per_robot_tables_are_described_so():
    from twipkit.control.playback import CommandPlayback

    with pytest.raises(ConfigError) as exc:
        CommandPlayback([[0.0, math.nan]], dt=DT)
    assert str(exc.value) == "playback commands must be finite"
    assert CommandPlayback(np.zeros((3, 2)), dt=DT).describe()["per_robot"] is False
    assert CommandPlayback(np.zeros((1, 3, 2)), dt=DT).describe()["per_robot"] is False
    assert CommandPlayback(np.zeros((2, 3, 2)), dt=DT).describe()["per_robot"] is True


def test_a_design_without_closed_loop_poles_is_checked_on_its_gains_alone():
    # check_design reads what a design has: gains alone pass when finite ...
    factory.check_design(SimpleNamespace(K=np.ones((2, 6))), DT, "c")
    # ... and are refused when not
    with pytest.raises(DesignError) as exc:
        factory.check_design(SimpleNamespace(K=np.full((2, 6), math.inf)), DT, "c")
    assert str(exc.value) == ("c: the designed K is not finite (the design overflowed; check "
                              "the poles or weights)")


def test_wheel_geometry_given_for_a_physical_robot_is_named_key_by_key():
    with pytest.raises(ConfigError) as exc:
        build_estimator(MODEL, {"kind": "direct", "wheel_radius": 0.05, "half_track": 0.1},
                        DT, ("tilt",))
    assert str(exc.value) == ("estimator direct: robot 'muhammad2013' has its own wheel radius "
                              "and half track; wheel_radius, half_track are only for a "
                              "published linear model. Remove them")


@pytest.mark.parametrize("radius", [True, "0.05", None])
def test_a_wheel_radius_that_is_no_number_is_refused_by_name(radius):
    lee = load_model("lee_kaist")
    with pytest.raises(ConfigError) as exc:
        build_estimator(lee, {"kind": "direct", "wheel_radius": radius, "half_track": 0.1},
                        DT, ("tilt",))
    assert str(exc.value) == (f"estimator direct: wheel_radius must be a positive number of "
                              f"metres; got {radius!r}")


def test_an_unknown_estimator_kind_is_named_with_every_kind():
    with pytest.raises(ConfigError) as exc:
        build_estimator(MODEL, {"kind": "particle"}, DT, ("tilt",))
    assert str(exc.value) == ("estimator: unknown kind 'particle'; expected one of "
                              f"{', '.join(factory.ESTIMATOR_KINDS)}")
    assert len(factory.ESTIMATOR_KINDS) > 1          # so the separator shows


@pytest.mark.parametrize("given, missing", [
    ({"gyro_variance": 1e-4, "bias_walk": 1e-8}, "angle_variance"),
    ({"gyro_variance": 1e-4}, "bias_walk"),
])
def test_a_kalman_estimator_names_its_first_missing_noise_variance(given, missing):
    with pytest.raises(ConfigError) as exc:
        build_estimator(MODEL, {"kind": "kalman", **given}, DT, ("tilt", "gyro_pitch"))
    assert str(exc.value) == (f"estimator kalman: missing option {missing!r} (noise variances "
                              "are physics, never defaulted)")


def test_the_design_models_messages_name_the_controller_by_default():
    with pytest.raises(ConfigError) as exc:
        design_linear_model(MODEL, {"at": 3})
    assert str(exc.value) == "controller: 'at' must be a table of state names; got 3"


def test_a_state_feedback_table_without_k_is_told_the_gains_shape_and_states():
    with pytest.raises(ConfigError) as exc:
        build_controller(MODEL, {"kind": "state-feedback"}, DT)
    assert str(exc.value) == ("controller state-feedback: missing option 'K', the (2, 6) gain: "
                              "two rows (left, right) of six numbers (x, v, psi, psi_dot, phi, "
                              "phi_dot)")


def test_a_sector_model_names_every_coordinate_it_is_not_scheduled_on():
    with pytest.raises(ConfigError) as exc:
        design_linear_model(MODEL, {"method": "sector", "at": {"x": 0.1, "psi": 0.2}})
    assert str(exc.value) == ("controller: a sector model is scheduled on phi and phi_dot; "
                              "got psi, x in 'at'")


def test_a_controller_counts_no_robots_before_its_first_reset_and_one_by_default():
    from twipkit.control.base import Controller

    class Hold(Controller):
        def step(self, t, observation, reference):
            obs, _ = check_step_arrays(observation, reference, self.batch)
            return np.zeros((obs.shape[0], 2))

    c = Hold(dt=DT)
    assert c.batch == 0
    # not reset yet: any number of robots passes the step arrays' check
    assert c.step(0.0, np.zeros((3, 6)), np.zeros(6)).shape == (3, 2)
    c.reset()
    assert c.batch == 1
    with pytest.raises(ConfigError):
        c.step(0.0, np.zeros((3, 6)), np.zeros(6))
