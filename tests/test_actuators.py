"""Actuators: torque limit and lag, PWM duty quantisation, deadzone, battery voltage and sag
(twipkit.sim.actuators). The laws run compiled in the engine; ActuatorSteps runs them here on
requests and states given by hand (the same compiled functions the tick kernel calls)."""

from __future__ import annotations

import numpy as np
import pytest

from twipkit.errors import ConfigError
from twipkit.model import load_model
from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator
from twipkit.sim.engine import ActuatorSteps


@pytest.fixture(scope="module")
def motor_robot():
    return load_model("arduino_pd")


@pytest.fixture(scope="module")
def torque_robot():
    return load_model("muhammad2013")


def test_torque_limit_clips(torque_robot):
    act = ActuatorSteps(TorqueActuator(torque_limit=2.0), torque_robot, batch=2, h=1e-3)
    act.set_request(np.array([[5.0, -1.0], [-7.0, 2.5]]))
    np.testing.assert_array_equal(act.apply(np.zeros((2, 6))), [[2.0, -1.0], [-2.0, 2.0]])


def test_torque_lag_is_exact_first_order(torque_robot):
    """A step request through T = 20 ms: each substep's applied value is the exact mean of
    1 - exp(-t/T) over that substep (so the lag state it carries on is exact too)."""
    T, h = 0.02, 1e-3
    act = ActuatorSteps(TorqueActuator(torque_limit=None, time_constant=T), torque_robot,
                        h=h)
    act.set_request(np.array([[1.0, 1.0]]))
    means = [act.apply(np.zeros((1, 6)))[0, 0] for _ in range(40)]
    k = np.arange(40)
    exact = 1 - (T / h) * (np.exp(-k * h / T) - np.exp(-(k + 1) * h / T))
    np.testing.assert_allclose(means, exact, rtol=1e-12)


def _duty(drv, request):
    """The duty the compiled PWM law latches for requests (N, 2), V."""
    request = np.asarray(request, dtype=float)
    return ActuatorSteps(drv, load_model("arduino_pd"), batch=request.shape[0],
                         h=1e-3).duty(request)


def test_pwm_duty_quantised_to_bits(motor_robot):
    drv = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=8)
    np.testing.assert_allclose(_duty(drv, [[6.0, -6.0]]), [[128 / 255, -128 / 255]])
    np.testing.assert_allclose(_duty(drv, [[0.02, 20.0]]), [[0.0, 1.0]])
    # every duty is a whole number of 1/255 steps
    duties = _duty(drv, np.linspace(-13, 13, 1001)[:, None].repeat(2, axis=1))
    np.testing.assert_allclose(duties * 255, np.round(duties * 255), atol=1e-9)
    assert np.max(np.abs(duties)) == 1.0
    fine = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=None)
    assert _duty(fine, [[6.01, 0]])[0, 0] == pytest.approx(6.01 / 12)


def test_applied_voltage_uses_actual_battery(motor_robot):
    """The firmware scales by the nominal 12 V; a battery at 10.5 V delivers less (the Arduino
    adaptive-PD robot's dependence on the battery voltage)."""
    drv = ActuatorSteps(PWMMotorDriver(nominal_voltage=12.0, battery_voltage=10.5,
                                       pwm_bits=None), motor_robot, h=1e-3)
    drv.set_request(np.array([[12.0, 6.0]]))
    np.testing.assert_allclose(drv.apply(np.zeros((1, 6))), [[10.5, 5.25]])


def test_deadzone(motor_robot):
    drv = ActuatorSteps(PWMMotorDriver(nominal_voltage=12.0, pwm_bits=None, deadzone=0.5),
                        motor_robot, h=1e-3)
    drv.set_request(np.array([[0.4, -0.6]]))
    np.testing.assert_allclose(drv.apply(np.zeros((1, 6))), [[0.0, -0.6]])


def test_battery_sag_from_previous_current(motor_robot):
    """At rest (no back-EMF) each motor draws V / R_a. The first substep sees no current yet;
    the second sags by R_int * sum(duty * i) with the first substep's currents."""
    Ra = motor_robot.params.motor.resistance
    drv = ActuatorSteps(PWMMotorDriver(nominal_voltage=12.0, internal_resistance=0.3,
                                       pwm_bits=None), motor_robot, h=1e-3)
    drv.set_request(np.array([[6.0, 12.0]]))
    x = np.zeros((1, 6))
    first = drv.apply(x)
    np.testing.assert_allclose(first, [[6.0, 12.0]])
    second = drv.apply(x)
    i_batt = 0.5 * 6.0 / Ra + 1.0 * 12.0 / Ra
    v = 12.0 - 0.3 * i_batt
    np.testing.assert_allclose(drv.supply_voltage, [v])
    np.testing.assert_allclose(second, [[0.5 * v, v]])
    np.testing.assert_allclose(motor_robot.motor_current(x, first), [[6.0 / Ra, 12.0 / Ra]])


def test_actuator_must_match_input_unit(motor_robot, torque_robot):
    with pytest.raises(ConfigError, match="'N m'"):
        TorqueActuator(torque_limit=1.0).reset(1, model=motor_robot)
    with pytest.raises(ConfigError, match="'V'"):
        PWMMotorDriver(nominal_voltage=12.0).reset(1, model=torque_robot)


@pytest.mark.parametrize("kwargs, match", [
    ({"nominal_voltage": -1.0}, "nominal_voltage"),
    ({"nominal_voltage": 12.0, "pwm_bits": 0}, "pwm_bits"),
    ({"nominal_voltage": 12.0, "deadzone": -0.1}, "deadzone"),
])
def test_bad_pwm_settings(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        PWMMotorDriver(**kwargs)


def _rolling(v: float = 0.3) -> np.ndarray:
    x = np.zeros((1, 6))
    x[0, 1] = v     # rolling forward, upright: both motors turn, back-EMF > 0
    return x


def test_coast_decay_at_full_and_zero_duty(motor_robot):
    """Full duty: the bridge always conducts, as in brake mode. Zero duty: the motor is open,
    it sees its own back-EMF and carries no current (no braking at all)."""
    x = _rolling()
    for request, same in ((12.0, True), (0.0, False)):
        brake = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=None, decay="brake")
        coast = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=None, decay="coast")
        out = {}
        for drv in (brake, coast):
            steps = ActuatorSteps(drv, motor_robot, h=1e-3)
            steps.set_request(np.full((1, 2), request))
            out[drv.decay] = steps.apply(x)
        if same:
            np.testing.assert_allclose(out["coast"], out["brake"], rtol=1e-12)
        else:
            np.testing.assert_allclose(motor_robot.motor_current(x, out["coast"]), 0.0,
                                       atol=1e-12)
            assert np.all(motor_robot.motor_current(x, out["brake"]) < 0)  # brake mode brakes


def test_coast_decay_brakes_less_at_part_duty(motor_robot):
    """At 20 % duty against a rolling robot's back-EMF, coast decay's average current is the
    on-time current times the duty: |d| (V - e) / R, far less braking than (d V - e) / R."""
    x = _rolling(0.3)
    R = motor_robot.params.motor.resistance
    emf = -R * motor_robot.motor_current(x, np.zeros((1, 2)))
    currents = {}
    for decay in ("brake", "coast"):
        drv = ActuatorSteps(PWMMotorDriver(nominal_voltage=12.0, pwm_bits=None, decay=decay),
                            motor_robot, h=1e-3)
        drv.set_request(np.full((1, 2), 0.2 * 12.0))
        currents[decay] = motor_robot.motor_current(x, drv.apply(x))
    np.testing.assert_allclose(currents["brake"], (0.2 * 12.0 - emf) / R, rtol=1e-12)
    np.testing.assert_allclose(currents["coast"], 0.2 * (12.0 - emf) / R, rtol=1e-12)
    with pytest.raises(ConfigError, match="decay must be 'brake' or 'coast'"):
        PWMMotorDriver(nominal_voltage=12.0, decay="regen")


def test_coast_decay_runs_compiled(motor_robot):
    from twipkit.control.factory import build_controller
    from twipkit.sim.engine.codes import why_not

    ctrl = build_controller(motor_robot, {"kind": "pid", "gains": "P", "battery_voltage": 12.0},
                            0.01)
    assert why_not(motor_robot, ctrl, actuator=PWMMotorDriver(nominal_voltage=12.0,
                                                              decay="coast")) is None


# ------------------------------------------------------------------ settings at their edges
# (the actuators' settings checks; the mutation score of sim/actuators.py, docs/mutation.md)
def test_pwm_bits_accepts_1_to_32_and_none_and_rejects_the_rest():
    for bits, levels in ((1, 1), (8, 255), (32, 2**32 - 1), (np.int64(10), 1023)):
        drv = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=bits)
        assert drv.pwm_bits == int(bits) and type(drv.pwm_bits) is int
        assert drv.levels == levels
    assert PWMMotorDriver(nominal_voltage=12.0, pwm_bits=None).levels is None
    for bad in (0, 33, -8, True, 8.0, "8"):
        with pytest.raises(ConfigError) as err:
            PWMMotorDriver(nominal_voltage=12.0, pwm_bits=bad)
        assert str(err.value) == ("actuator pwm_bits must be an integer from 1 to 32 (or None "
                                  f"for a continuous duty); got {bad!r}")


def test_one_bit_pwm_is_full_on_or_off_with_the_half_duty_rounding_up():
    # levels = 1: duty 0.5 (6 V of 12) rounds half away from zero to 1, just below to 0
    drv = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=1)
    np.testing.assert_array_equal(_duty(drv, [[6.0, -6.0], [5.999, -5.999]]),
                                  [[1.0, -1.0], [0.0, 0.0]])


def test_duty_clips_requests_beyond_the_nominal_voltage_both_ways():
    drv = PWMMotorDriver(nominal_voltage=12.0, pwm_bits=None)
    np.testing.assert_array_equal(_duty(drv, [[24.0, -24.0], [12.0, -12.0]]),
                                  [[1.0, -1.0], [1.0, -1.0]])
    # the duty is scaled by the nominal voltage, not by the battery's actual one
    low = PWMMotorDriver(nominal_voltage=12.0, battery_voltage=9.0, pwm_bits=None)
    assert _duty(low, [[3.0, 0.0]])[0, 0] == 0.25


@pytest.mark.parametrize(("key", "value", "message"), [
    ("nominal_voltage", 0.0, "actuator nominal_voltage (V) must be positive; got 0.0"),
    ("battery_voltage", 0.0, "actuator battery_voltage (V) must be positive; got 0.0"),
    ("battery_voltage", -9.0, "actuator battery_voltage (V) must be positive; got -9.0"),
    ("internal_resistance", -1e-9,
     "actuator internal_resistance (ohm) must not be negative; got -1e-09"),
    ("deadzone", -1e-9, "actuator deadzone (V) must not be negative; got -1e-09"),
    ("decay", "Brake", "actuator decay must be 'brake' or 'coast'; got 'Brake'"),
])
def test_pwm_settings_just_beyond_their_ranges_are_refused_by_name(key, value, message):
    kwargs = {"nominal_voltage": 12.0, key: value}
    with pytest.raises(ConfigError) as err:
        PWMMotorDriver(**kwargs)
    assert str(err.value) == message


def test_pwm_settings_at_their_edges_are_kept_as_given():
    drv = PWMMotorDriver(nominal_voltage=12.0, internal_resistance=0.0, deadzone=0.0)
    assert (drv.battery_voltage, drv.internal_resistance, drv.deadzone) == (12.0, 0.0, 0.0)
    # the defaults: the nominal battery, no sag, an 8-bit duty, no dead zone, brake decay
    drv = PWMMotorDriver(nominal_voltage=12.0)
    assert drv.describe() == {"kind": "pwm", "nominal_voltage": 12.0, "battery_voltage": 12.0,
                              "internal_resistance": 0.0, "pwm_bits": 8, "deadzone": 0.0,
                              "decay": "brake"}
    drv = PWMMotorDriver(nominal_voltage=7.4, battery_voltage=6.6, internal_resistance=0.2,
                         pwm_bits=10, deadzone=0.3, decay="coast")
    assert drv.describe() == {"kind": "pwm", "nominal_voltage": 7.4, "battery_voltage": 6.6,
                              "internal_resistance": 0.2, "pwm_bits": 10, "deadzone": 0.3,
                              "decay": "coast"}
    steps = ActuatorSteps(drv, load_model("arduino_pd"), h=1e-3)
    np.testing.assert_array_equal(steps.supply_voltage, [6.6])


def test_pwm_reset_needs_the_model_and_starts_at_the_open_circuit_voltage(motor_robot):
    drv = PWMMotorDriver(nominal_voltage=12.0, battery_voltage=11.0)
    with pytest.raises(ConfigError) as err:
        drv.reset(3)
    assert str(err.value) == "PWMMotorDriver.reset needs the model (for the motor current)"
    drv.reset(3, model=motor_robot)
    assert drv.batch == 3
    steps = ActuatorSteps(drv, motor_robot, batch=3, h=1e-3)
    np.testing.assert_array_equal(steps.supply_voltage, [11.0, 11.0, 11.0])


def test_actuator_unit_mismatch_names_both_units_and_the_robot(motor_robot, torque_robot):
    with pytest.raises(ConfigError) as err:
        TorqueActuator(torque_limit=1.0).reset(1, model=motor_robot)
    assert str(err.value) == (f"TorqueActuator drives robots whose input is 'N m'; robot "
                              f"{motor_robot.name!r} takes 'V'")
    # the matching unit and no model at all are both accepted
    TorqueActuator(torque_limit=1.0).reset(2, model=torque_robot)
    TorqueActuator(torque_limit=1.0).reset(2)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"torque_limit": 0.0}, "actuator torque_limit (N m) must be positive; got 0.0"),
    ({"torque_limit": -2.0}, "actuator torque_limit (N m) must be positive; got -2.0"),
    ({"torque_limit": 1.0, "time_constant": -1e-9},
     "actuator time_constant (s) must not be negative; got -1e-09"),
])
def test_torque_settings_just_beyond_their_ranges_are_refused_by_name(kwargs, message):
    with pytest.raises(ConfigError) as err:
        TorqueActuator(**kwargs)
    assert str(err.value) == message


def test_torque_settings_at_their_edges_and_describe():
    act = TorqueActuator(torque_limit=None)
    assert act.describe() == {"kind": "torque", "torque_limit": None, "time_constant": 0.0}
    act = TorqueActuator(torque_limit=1.5, time_constant=0.02)
    assert act.describe() == {"kind": "torque", "torque_limit": 1.5, "time_constant": 0.02}
    from twipkit.sim.actuators import IdealActuator
    assert IdealActuator().describe() == {"kind": "ideal"}
    assert (IdealActuator.input_unit, TorqueActuator.input_unit,
            PWMMotorDriver.input_unit) == (None, "N m", "V")
