"""The PID controllers' settings (the Arduino adaptive-PD robot's): every check refuses what
it names with its whole message, the settings reach the description and the PIDs the engine
and the C export read as given, and the gain sets are the published ones (the Arduino
adaptive-PD paper, Figs. 13 and 14) or twipkit's stated choices, with their provenance.

The laws run compiled (tests/test_pid.py steps them); this file checks the Python side that
describes them. The messages are those a user sees for bad input, so they are matched whole.
"""

from __future__ import annotations

import math
import re

import pytest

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
from twipkit.errors import ConfigError

DEG = math.pi / 180.0
GAINS = PIDGains(kp=7.0, kd=20.0)
SI = ControllerUnits.si(output_limit=2.0)


def _raises(message: str):
    """pytest.raises(ConfigError) matching the whole message (not a part of it)."""
    return pytest.raises(ConfigError, match="^" + re.escape(message) + "$")


BAD = [
    (lambda: PIDGains(kp="7"), "PID gain kp must be a number; got '7'"),
    (lambda: PIDGains(kp=1.0, ki=math.nan), "PID gain ki must be finite; got nan"),
    (lambda: PIDGains(kp=1.0, kd=True), "PID gain kd must be a number; got True"),
    (lambda: ControllerUnits(name="x", angle_per_rad=0.0, command_per_output=1.0,
                             output_limit=None, angle_unit="rad", output_unit="V"),
     "ControllerUnits.angle_per_rad must be positive; got 0.0"),
    (lambda: ControllerUnits(name="x", angle_per_rad=1.0, command_per_output=-1.0,
                             output_limit=None, angle_unit="rad", output_unit="V"),
     "ControllerUnits.command_per_output must be positive; got -1.0"),
    (lambda: ControllerUnits.si(output_limit=0.0),
     "ControllerUnits.output_limit must be positive; got 0.0"),
    (lambda: ControllerUnits.arduino_pwm(battery_voltage=0.0),
     "battery_voltage (V) must be positive; got 0.0"),
    (lambda: ControllerUnits.arduino_pwm(battery_voltage=12.0, max_count=0),
     "max_count must be positive; got 0"),
    (lambda: DiscretePID(gains={"kp": 1.0}, dt=0.01), "gains must be a PIDGains; got dict"),
    (lambda: DiscretePID(gains=GAINS, dt=0.0),
     "PID sample period dt (s) must be positive; got 0.0"),
    (lambda: DiscretePID(gains=GAINS, dt=0.01, output_limit=-1.0),
     "PID output_limit must be positive; got -1.0"),
    (lambda: DiscretePID(gains=GAINS, dt=0.01, indexing="late"),
     "PID indexing must be one of ['paper', 'immediate']; got 'late'"),
    (lambda: DiscretePID(gains=GAINS, dt=0.01, anti_windup="clamp"),
     "PID anti_windup must be one of ['conditional', 'none']; got 'clamp'"),
    (lambda: TwoLevelSchedule(near={}, far=GAINS, enter_far=0.1, exit_far=0.05),
     "TwoLevelSchedule.near and .far must be PIDGains; got dict and PIDGains"),
    (lambda: TwoLevelSchedule(near=GAINS, far=None, enter_far=0.1, exit_far=0.05),
     "TwoLevelSchedule.near and .far must be PIDGains; got PIDGains and NoneType"),
    (lambda: TwoLevelSchedule(near=GAINS, far=GAINS, enter_far="0.1", exit_far=0.05),
     "TwoLevelSchedule.enter_far (rad) must be a number; got '0.1'"),
    (lambda: TwoLevelSchedule(near=GAINS, far=GAINS, enter_far=0.1, exit_far=math.inf),
     "TwoLevelSchedule.exit_far (rad) must be finite; got inf"),
    (lambda: TwoLevelSchedule(near=GAINS, far=GAINS, enter_far=0.1, exit_far=0.1),
     "the adaptive PD's hysteresis needs 0 <= exit_far < enter_far (rad); got exit_far=0.1, "
     "enter_far=0.1"),
    (lambda: TwoLevelSchedule(near=GAINS, far=GAINS, enter_far=0.1, exit_far=-0.01),
     "the adaptive PD's hysteresis needs 0 <= exit_far < enter_far (rad); got exit_far=-0.01, "
     "enter_far=0.1"),
    (lambda: TwoLevelSchedule(near=GAINS, far=GAINS, enter_far=0.1, exit_far=0.0,
                              signal="tilt"),
     "TwoLevelSchedule.signal must be one of ['error', 'reference']; got 'tilt'"),
    (lambda: SpeedLoop(kp="1", error_limit=0.1), "SpeedLoop.kp (rad per m/s) must be a number; "
                                                 "got '1'"),
    (lambda: SpeedLoop(kp=1.0, ki="1", error_limit=0.1),
     "SpeedLoop.ki (rad per m) must be a number; got '1'"),
    (lambda: SpeedLoop(kp=1.0, error_limit=0.0),
     "SpeedLoop.error_limit (m/s) must be positive; got 0.0"),
    (lambda: SpeedLoop(kp=1.0, error_limit=0.1, tilt_limit=0.0),
     "SpeedLoop.tilt_limit (rad) must be positive; got 0.0"),
    (lambda: YawLoop(kp="2"), "YawLoop.kp must be a number; got '2'"),
    (lambda: YawLoop(kp=2.0, kd="0.2"), "YawLoop.kd must be a number; got '0.2'"),
    (lambda: PIDBalanceController(dt=0.01, balance={}, units=SI),
     "balance must be PIDGains or a TwoLevelSchedule; got dict"),
    (lambda: PIDBalanceController(dt=0.01, balance=GAINS, units="si"),
     "units must be a ControllerUnits; got str"),
    (lambda: PIDBalanceController(dt=0.01, balance=GAINS, units=SI, speed_loop=1.8),
     "speed_loop must be a SpeedLoop or None; got float"),
    (lambda: PIDBalanceController(dt=0.01, balance=GAINS, units=SI, yaw_loop=2.0),
     "yaw_loop must be a YawLoop or None; got float"),
    (lambda: PIDBalanceController(dt=0.01, balance=GAINS, units=SI, derivative="gyro"),
     "derivative must be one of ['difference', 'rate']; got 'gyro'"),
    (lambda: PIDBalanceController(dt=0.01, balance=GAINS, units=SI, indexing="late"),
     "indexing must be one of ['paper', 'immediate']; got 'late'"),
    (lambda: PIDBalanceController(dt=0.01, balance=GAINS, units=SI, anti_windup="clamp"),
     "anti_windup must be one of ['conditional', 'none']; got 'clamp'"),
    (lambda: adaptive_pd_gains("PD_9_9"),
     f"Arduino adaptive-PD controller kind must be one of {list(ADAPTIVE_PD_KINDS)}; got "
     f"'PD_9_9'"),
    (lambda: adaptive_pd_gains("PD_7_20", loop_period=0.0),
     "loop_period (s) must be positive; got 0.0"),
    (lambda: adaptive_pd_gains("adaptive_tuned", signal="tilt"),
     "adaptive switching signal must be one of ['error', 'reference']; got 'tilt'"),
]


@pytest.mark.parametrize("call, message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_every_pid_setting_refuses_bad_input_with_its_whole_message(call, message):
    with _raises(message):
        call()


def test_gains_units_and_loops_keep_their_settings():
    """Gains are stored as floats and name their kind by which are nonzero; the SI and the
    Arduino PWM units are what their definitions say (12 V over 255 counts per count, 255
    counts the limit, degrees 180/pi per rad); the loops' descriptions carry every field."""
    g = PIDGains(kp=7, ki=0, kd=20, note="n")
    assert (g.kp, g.ki, g.kd) == (7.0, 0.0, 20.0) and all(
        type(v) is float for v in (g.kp, g.ki, g.kd))
    assert g.to_dict() == {"kp": 7.0, "ki": 0.0, "kd": 20.0, "note": "n"}
    assert [PIDGains(kp=1, ki=i, kd=d).kind for i, d in ((0, 0), (1, 0), (0, 1), (1, 1))] == [
        "P", "PI", "PD", "PID"]
    si = ControllerUnits.si()
    assert si.to_dict() == {"name": "si", "angle_per_rad": 1.0, "command_per_output": 1.0,
                            "output_limit": None, "angle_unit": "rad", "output_unit": "N m"}
    assert ControllerUnits.si(output_limit=6.0, output_unit="V").to_dict()["output_limit"] == 6.0
    assert ControllerUnits.si(output_unit="V").output_unit == "V"
    pwm = ControllerUnits.arduino_pwm(battery_voltage=12.0)
    assert pwm.to_dict() == {"name": "arduino_pwm", "angle_per_rad": 180.0 / math.pi,
                             "command_per_output": 12.0 / 255.0, "output_limit": 255.0,
                             "angle_unit": "deg", "output_unit": "PWM counts"}
    assert pwm.volts_per_count == 12.0 / 255.0
    rad = ControllerUnits.arduino_pwm(battery_voltage=7.4, max_count=1023, degrees=False)
    assert (rad.angle_per_rad, rad.angle_unit, rad.output_limit) == (1.0, "rad", 1023.0)
    assert rad.command_per_output == 7.4 / 1023.0
    s = TwoLevelSchedule(near=GAINS, far=PIDGains(kp=9.0), enter_far=1, exit_far=0,
                         signal="reference", note="t")
    assert (s.enter_far, s.exit_far) == (1.0, 0.0) and type(s.enter_far) is float
    assert type(s.exit_far) is float
    assert s.to_dict() == {"near": GAINS.to_dict(), "far": PIDGains(kp=9.0).to_dict(),
                           "enter_far": 1.0, "exit_far": 0.0, "signal": "reference",
                           "note": "t"}
    assert SpeedLoop(kp=1.8, error_limit=0.1, ki=0.5, tilt_limit=0.2).to_dict() == {
        "kp": 1.8, "ki": 0.5, "error_limit": 0.1, "tilt_limit": 0.2}
    assert SpeedLoop(kp=1.8, error_limit=0.1).to_dict()["tilt_limit"] is None
    assert YawLoop(kp=2.0, kd=0.2).to_dict() == {"kp": 2.0, "kd": 0.2}
    pid = DiscretePID(gains=GAINS, dt=0.01, output_limit=255, indexing="immediate",
                      anti_windup="none")
    assert (pid.gains, pid.dt, pid.output_limit, pid.indexing, pid.anti_windup) == (
        GAINS, 0.01, 255.0, "immediate", "none")
    plain = DiscretePID(gains=GAINS, dt=0.01)
    assert (plain.output_limit, plain.indexing, plain.anti_windup) == (
        None, "paper", "conditional")


def test_balance_controller_description_and_its_pids():
    """The controller's description carries every setting; its balance PID (the near set of
    an adaptive schedule) and its speed PID (the speed loop's kp, ki and tilt limit) are
    built with the controller's rate, saturation, indexing and anti-windup."""
    sched = TwoLevelSchedule(near=GAINS, far=PIDGains(kp=9.0, kd=25.0), enter_far=0.05,
                             exit_far=0.02)
    speed, yaw = SpeedLoop(kp=1.5, ki=0.3, error_limit=0.2, tilt_limit=0.1), YawLoop(kp=2.0)
    c = PIDBalanceController(dt=0.005, balance=sched, units=SI, speed_loop=speed,
                             yaw_loop=yaw, derivative="rate", indexing="immediate",
                             anti_windup="none")
    assert c.describe() == {"kind": "pid", "dt": 0.005, "balance": sched.to_dict(),
                            "units": SI.to_dict(), "speed_loop": speed.to_dict(),
                            "yaw_loop": yaw.to_dict(), "derivative": "rate",
                            "indexing": "immediate", "anti_windup": "none"}
    assert (c.balance, c.units, c.speed_loop, c.yaw_loop) == (sched, SI, speed, yaw)
    b, v = c._balance_pid, c._speed_pid
    assert (b.gains, b.dt, b.output_limit, b.indexing, b.anti_windup) == (
        GAINS, 0.005, 2.0, "immediate", "none")
    assert (v.gains.kp, v.gains.ki, v.gains.kd, v.dt, v.output_limit) == (1.5, 0.3, 0.0,
                                                                          0.005, 0.1)
    assert (v.indexing, v.anti_windup) == ("immediate", "none")
    assert c.batch == 1
    bare = PIDBalanceController(dt=0.01, balance=GAINS, units=SI)
    d = bare.describe()
    assert (d["speed_loop"], d["yaw_loop"], d["derivative"], d["indexing"],
            d["anti_windup"]) == (None, None, "difference", "paper", "conditional")
    assert bare._speed_pid is None and bare._balance_pid.gains == GAINS


# the Arduino adaptive-PD paper's gain sets (Figs. 13 and 14) and twipkit's stated choices
PUBLISHED = "published: the Arduino adaptive-PD paper, Fig. {}, counts/deg and counts/(deg/s)"
CHOSEN = "chosen (not published): "
SETS = {
    "PD_7_20": ((7.0, 0.0, 20.0), PUBLISHED.format(13)),
    "PD_4_40": ((4.0, 0.0, 40.0), PUBLISHED.format(14)),
    "P": ((7.0, 0.0, 0.0), CHOSEN + "the larger published kp; the paper gives no P value"),
    "PI": ((7.0, 5.0, 0.0), CHOSEN + "P's kp plus a modest integral; the paper's PI does not "
                                     "balance"),
    "PID": ((7.0, 2.0, 20.0), CHOSEN + "published PD kp=7, kd=20 plus a small integral"),
}


@pytest.mark.parametrize("kind", sorted(SETS))
def test_fixed_gain_sets_and_their_provenance(kind):
    (kp, ki, kd), note = SETS[kind]
    g = adaptive_pd_gains(kind)
    assert (g.kp, g.ki, g.kd, g.note) == (kp, ki, kd, note)
    # firmware without eq. 5's division by dt: kd per loop, converted by the loop period
    s = adaptive_pd_gains(kind, loop_period=0.01)
    assert (s.kp, s.ki) == (kp, ki) and s.kd == pytest.approx(kd * 0.01, rel=1e-15)
    assert s.note == note + "; kd read per loop and scaled by 0.01 s"


def test_adaptive_gain_sets_thresholds_and_signal():
    u = adaptive_pd_gains("adaptive_untuned")
    assert (u.near.kp, u.near.ki, u.near.kd, u.near.note) == (4.0, 0.0, 40.0,
                                                              PUBLISHED.format(14))
    assert (u.far.kp, u.far.ki, u.far.kd, u.far.note) == (7.0, 0.0, 20.0, PUBLISHED.format(13))
    assert u.enter_far == pytest.approx(3.0 * DEG, rel=1e-15)
    assert u.exit_far == pytest.approx(1.5 * DEG, rel=1e-15)
    assert u.signal == "error"
    assert u.note == CHOSEN + "the two published PD sets paired, thresholds 3 / 1.5 deg"
    t = adaptive_pd_gains("adaptive_tuned", signal="reference", loop_period=0.02)
    assert (t.near.kp, t.near.ki, t.far.kp, t.far.ki) == (5.0, 0.0, 9.0, 0.0)
    assert (t.near.kd, t.far.kd) == pytest.approx((30.0 * 0.02, 25.0 * 0.02), rel=1e-15)
    assert t.near.note == CHOSEN + "between the published PD sets; kd read per loop and " \
                                   "scaled by 0.02 s"
    assert t.far.note == CHOSEN + "stiffer for push recovery; kd read per loop and scaled " \
                                  "by 0.02 s"
    assert t.enter_far == pytest.approx(2.0 * DEG, rel=1e-15)
    assert t.exit_far == pytest.approx(1.0 * DEG, rel=1e-15)
    assert t.signal == "reference"
    assert t.note == CHOSEN + "illustrative tuned sets, thresholds 2 / 1 deg"
    assert adaptive_pd_gains("adaptive_untuned", signal="reference").signal == "reference"


def test_adaptive_pd_controller_defaults_and_options():
    """In the firmware's units (degrees, PWM counts of the given battery); default speed loop
    kp 1.8 rad per m/s, error limit 0.1 m/s, tilt limit 0.2 rad, default yaw loop kp 2,
    kd 0.2; given loops, loop period, signal and indexing are passed on."""
    c = adaptive_pd_controller(dt=0.01, battery_voltage=12.0, kind="P")
    assert c.units == ControllerUnits.arduino_pwm(battery_voltage=12.0)
    assert c.balance == adaptive_pd_gains("P")
    assert c.speed_loop == SpeedLoop(kp=1.8, error_limit=0.1, tilt_limit=0.2)
    assert c.speed_loop.ki == 0.0
    assert c.yaw_loop == YawLoop(kp=2.0, kd=0.2)
    assert (c.dt, c.indexing, c.derivative, c.anti_windup) == (0.01, "paper", "difference",
                                                              "conditional")
    speed, yaw = SpeedLoop(kp=1.0, error_limit=0.3), YawLoop(kp=1.0)
    d = adaptive_pd_controller(dt=0.005, battery_voltage=7.4, kind="adaptive_tuned",
                               speed_loop=speed, yaw_loop=yaw, loop_period=0.01,
                               signal="reference", indexing="immediate")
    assert (d.speed_loop, d.yaw_loop, d.indexing, d.dt) == (speed, yaw, "immediate", 0.005)
    assert d.units.command_per_output == 7.4 / 255.0
    assert d.balance == adaptive_pd_gains("adaptive_tuned", loop_period=0.01,
                                          signal="reference")
