"""Step metrics (twipkit.analysis.metrics) against analytic second-order responses."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from twipkit.analysis.metrics import (
    StepMetrics,
    iae,
    ise,
    rms,
    step_metrics,
    step_metrics_batch,
)
from twipkit.errors import ConfigError

DT = 1e-3   # sampling of the analytic responses, s; interpolation errors are well below this


def second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * math.sqrt(1 - zeta * zeta)
    return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta * zeta) * np.sin(
        wd * t + math.acos(zeta))


T = np.arange(0.0, 40.0 + DT / 2, DT)


@pytest.mark.parametrize("zeta", [0.2, 0.3, 0.5, 0.7])
def test_second_order_overshoot_settling_rise(zeta: float) -> None:
    wn = 2.0
    y = second_order(T, zeta, wn)
    m = step_metrics(T, y, target=1.0)
    # textbook overshoot exp(-zeta pi / sqrt(1 - zeta^2)); the sampled peak is within
    # (wn DT)^2 of the true one, far below 1e-3 %
    assert m.overshoot == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)),
                                        abs=1e-3)
    assert m.peak_time == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=DT)
    assert m.settled_2 and m.settled_5 and m.rise_time is not None
    # 4 / (zeta wn) is the envelope rule of thumb: the true 2 % settling time lies within 20 %
    # of it for these damping ratios (measured 0.84-1.05), and never beyond the envelope's
    # exact crossing time -ln(0.02 sqrt(1 - zeta^2)) / (zeta wn)
    assert m.settling_time_2 == pytest.approx(4 / (zeta * wn), rel=0.20)
    envelope = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert m.settling_time_2 <= envelope + DT
    assert m.settling_time_5 < m.settling_time_2
    # python-control's step_info is an independent oracle (2 % band, 10-90 % rise)
    info = control.step_info(y, T)
    assert m.settling_time_2 == pytest.approx(info["SettlingTime"], abs=2 * DT)
    assert m.rise_time == pytest.approx(info["RiseTime"], abs=2 * DT)
    # both take the largest sample; step_info measures it from the last sample y(40 s),
    # ours from the target 1: y(40 s) is within 1.2e-7 of 1 (below), which moves the
    # percentage by at most 100 x 1.2e-7 x peak = 2e-5 (peak < 1.6)
    assert m.overshoot == pytest.approx(info["Overshoot"], abs=2e-5)
    # the envelope exp(-zeta wn t) / sqrt(1 - zeta^2) at the end, 40 s, is at most
    # exp(-16) / 0.98 = 1.2e-7 (zeta = 0.2)
    assert m.steady_state_error == pytest.approx(0.0, abs=2e-7)
    assert m.undershoot == 0.0


def test_negative_step_mirrors_positive_step() -> None:
    y = second_order(T, 0.5, 2.0)
    up = step_metrics(T, y, target=1.0)
    down = step_metrics(T, -y, target=-1.0)
    assert down.overshoot == pytest.approx(up.overshoot, abs=1e-12)
    assert down.settling_time_2 == pytest.approx(up.settling_time_2, abs=1e-12)
    assert down.rise_time == pytest.approx(up.rise_time, abs=1e-12)
    assert down.peak == pytest.approx(-up.peak)       # the most negative value
    assert down.steady_state_error == pytest.approx(-up.steady_state_error, abs=1e-12)


def test_offset_and_scale_do_not_change_the_metrics() -> None:
    y = second_order(T, 0.3, 1.5)
    base = step_metrics(T, y, target=1.0)
    moved = step_metrics(T, 3.0 + 2.0 * y, target=5.0)
    for name in ("overshoot", "settling_time_2", "settling_time_5", "rise_time", "peak_time"):
        assert getattr(moved, name) == pytest.approx(getattr(base, name), abs=1e-9)


def test_start_away_from_target_overshoot_is_relative_to_initial_offset() -> None:
    # Muhammad et al. (2013)'s tilt: released at pi/6, regulated back to 0; the swing past zero is
    # the overshoot, as a percentage of the initial deviation pi/6
    phi0 = math.pi / 6
    zeta = 0.5912                                     # Muhammad et al. (2013)'s specification
    phi = phi0 * (1 - second_order(T, zeta, 0.6767))
    m = step_metrics(T, phi, target=0.0)
    assert m.initial == pytest.approx(phi0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))    # 10.0 %
    assert m.overshoot == pytest.approx(expected, abs=1e-3)
    assert m.peak == pytest.approx(-phi0 * expected / 100, rel=1e-4)       # below zero
    assert m.settling_time_2 == pytest.approx(4 / (zeta * 0.6767), rel=0.20)


def test_undershoot_of_a_non_minimum_phase_start() -> None:
    # first goes the wrong way by 20 % of the step, then settles at the target
    t = np.linspace(0, 10, 10001)
    y = np.where(t < 2, -0.2 * np.sin(np.pi * t / 2), 1 - np.exp(-(t - 2) * 3))
    m = step_metrics(t, y, target=1.0)
    # the dip's bottom, t = 1 s, is a sample: exact up to round-off
    assert m.undershoot == pytest.approx(20.0, abs=1e-12)
    assert m.overshoot == 0.0


def test_a_response_without_undershoot_reports_plus_zero() -> None:
    # z starts at 0, so -min(z) is -0.0 and np.maximum(0.0, -0.0) keeps the -0.0: the
    # metric must read +0.0 (a report or JSON file showing "-0.0 %" undershoot is wrong)
    y = 1 - np.exp(-3.0 * T)
    m = step_metrics(T, y, target=1.0)
    assert m.undershoot == 0.0 and math.copysign(1.0, m.undershoot) == 1.0
    assert json.dumps(m.to_dict()["undershoot"]) == "0.0"


def test_undamped_oscillation_never_settles() -> None:
    y = 1 - np.cos(2.0 * T)
    m = step_metrics(T, y, target=1.0)
    assert not m.settled_2 and not m.settled_5
    assert m.settling_time_2 is None and m.settling_time_5 is None
    assert m.steady_state_error is None and not m.converged
    # the peaks 2 at t = pi/2 + k pi fall between samples: the largest sample is at most
    # DT / 2 off, 1 - cos(2 t) is then below 2 by at most (2 DT/2)^2 / 2 = 5e-7, 5e-5 %
    assert m.overshoot == pytest.approx(100.0, abs=5e-5)
    d = m.to_dict()
    assert d["settling_time_2"] is None and d["settled_2"] is False
    json.dumps(d)


def test_diverging_response_never_settles_and_never_rises_wrong_way() -> None:
    t = np.linspace(0, 5, 501)
    y = -(np.exp(t) - 1)                 # runs away from a target of +1
    m = step_metrics(t, y, target=1.0)
    assert not m.settled_5 and m.settling_time_5 is None
    assert m.rise_time is None           # never reaches 90 %
    assert m.undershoot > 1e4


def test_entering_the_band_only_at_the_end_is_not_settled() -> None:
    # first order with time constant 10 s over 30 s: inside 5 % only after 29.96 s
    t = np.linspace(0, 30, 3001)
    y = 1 - np.exp(-t / 10)
    m = step_metrics(t, y, target=1.0)          # min_hold = 3 s by default
    assert not m.settled_5 and m.settling_time_5 is None
    relaxed = step_metrics(t, y, target=1.0, min_hold=0.0)
    assert relaxed.settled_5
    assert relaxed.settling_time_5 == pytest.approx(10 * math.log(20), abs=0.01)   # 29.957 s


def test_steady_state_error_and_integrals_of_a_first_order_response() -> None:
    tau, gain = 0.5, 0.95
    t = np.linspace(0, 20, 20001)
    y = gain * (1 - np.exp(-t / tau))
    m = step_metrics(t, y, target=1.0)
    # it settles beside its target: converged with a steady-state error, but never inside
    # the target's 2 % band
    assert m.converged and not m.settled_2
    assert m.steady_state_error == pytest.approx(0.05, abs=1e-9)
    # |1 - y| = 0.05 + 0.95 e^(-t/tau): IAE = 0.05 * 20 + 0.95 tau (to e^-40)
    assert m.iae == pytest.approx(0.05 * 20 + 0.95 * tau, rel=1e-6)
    expected_ise = 0.05**2 * 20 + 2 * 0.05 * 0.95 * tau + 0.95**2 * tau / 2
    assert m.ise == pytest.approx(expected_ise, rel=1e-6)
    e = 1 - y
    assert iae(t, e) == pytest.approx(m.iae)
    assert ise(t, e) == pytest.approx(m.ise)


def test_command_peak_and_rms() -> None:
    t = np.linspace(0, 4, 40001)                       # four whole periods
    y = 1 - np.exp(-3 * t)
    u = np.stack([np.sin(2 * np.pi * t), 2 * np.sin(2 * np.pi * t)], axis=1)
    m = step_metrics(t, y, target=1.0, command=u)
    assert m.command_peak == pytest.approx(2.0, abs=1e-12)       # t = 0.25 s is a sample
    # RMS over both channels: sqrt(mean(1/2, 4/2)) = sqrt(1.25); the trapezoid rule on
    # uniform samples of sin^2 over whole periods is exact, so only round-off is left
    assert m.command_rms == pytest.approx(math.sqrt(1.25), rel=1e-12)
    assert rms(t, u[:, 0]) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert step_metrics(t, y, target=1.0).command_peak is None


def test_batch_matches_single_responses() -> None:
    zetas = [0.2, 0.5, 0.9]
    Y = np.stack([second_order(T, z, 2.0) for z in zetas] + [1 - np.cos(2 * T)])
    batch = step_metrics_batch(T, Y, target=1.0)
    assert len(batch) == 4
    for i in range(4):
        single = step_metrics(T, Y[i], target=1.0).to_dict()
        for key, value in batch.item(i).to_dict().items():
            if value is None or isinstance(value, bool):
                assert single[key] == value, key
            else:   # summation order differs between batch sizes: rounding only
                assert single[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
    assert batch.settled_2.tolist() == [True, True, True, False]
    assert np.isnan(batch.settling_time_2[3])
    assert isinstance(batch.item(0), StepMetrics)
    json.dumps(batch.item(3).to_dict())


def test_nan_input_is_a_config_error() -> None:
    y = second_order(T, 0.5, 2.0)
    y[100] = np.nan
    with pytest.raises(ConfigError, match="y must be finite; got 1 NaN"):
        step_metrics(T, y, target=1.0)
    t = T.copy()
    t[5] = np.inf
    with pytest.raises(ConfigError, match="t must be finite"):
        step_metrics(t, second_order(T, 0.5, 2.0), target=1.0)
    with pytest.raises(ConfigError, match="command must be finite"):
        step_metrics(T, second_order(T, 0.5, 2.0), target=1.0,
                     command=np.full(T.size, np.nan))
    with pytest.raises(ConfigError, match="target must be finite"):
        step_metrics(T, second_order(T, 0.5, 2.0), target=float("nan"))


def test_bad_shapes_and_zero_step_are_config_errors() -> None:
    y = second_order(T, 0.5, 2.0)
    with pytest.raises(ConfigError, match="target must differ from the initial value"):
        step_metrics(T, y, target=0.0, initial=0.0)
    with pytest.raises(ConfigError, match="strictly increasing"):
        step_metrics(T[::-1], y, target=1.0)
    with pytest.raises(ConfigError, match=r"y must have shape \(N, 40001\)"):
        step_metrics_batch(T, y[:-1][None, :], target=1.0)
    with pytest.raises(ConfigError, match="min_hold must be between 0"):
        step_metrics(T, y, target=1.0, min_hold=100.0)


# ------------------------------------------------------------------ by hand
# A piecewise-linear record that starts at t0 = 5 s with uneven spacing, so that every
# interpolation, offset and normalisation is visible: a step from 2 to 4 whose normalised
# response z = (y - 2) / 2 is 0, 0.5, 1.2, 0.9, 1.0, 1.0 at t - t0 = 0, 1, 2, 3, 4, 10 s.
HAND_T = 5.0 + np.array([0.0, 1.0, 2.0, 3.0, 4.0, 10.0])
HAND_Z = np.array([0.0, 0.5, 1.2, 0.9, 1.0, 1.0])
HAND_Y = 2.0 + 2.0 * HAND_Z
HAND_U = np.array([[1.0, -1.0], [2.0, 0.0], [0.0, 0.0], [-3.0, 1.0], [0.0, 0.0], [0.0, 0.0]])


def test_step_metrics_by_hand_on_a_piecewise_linear_record():
    m = step_metrics(HAND_T, HAND_Y, target=4.0, command=HAND_U)
    # z crosses 0.1 on [0, 1] at 0.1 / 0.5 = 0.2 s and 0.9 on [1, 2] at 1 + 0.4 / 0.7 s
    assert m.rise_time == pytest.approx(1 + 0.4 / 0.7 - 0.2, abs=1e-12)
    # |z - 1| leaves the 2 % band last at 3 s (0.10 - 0.02 = 0.08 out) and is 0.02 inside at
    # 4 s: linear crossing at 3 + 0.08 / 0.10 = 3.8 s; the 5 % band at 3 + 0.05 / 0.10 = 3.5 s
    assert m.settled_2 and m.settled_5
    assert m.settling_time_2 == pytest.approx(3.8, abs=1e-12)
    assert m.settling_time_5 == pytest.approx(3.5, abs=1e-12)
    assert m.overshoot == pytest.approx(20.0, abs=1e-12)        # z peaks at 1.2
    assert m.undershoot == 0.0
    assert (m.peak, m.peak_time) == (pytest.approx(4.4), pytest.approx(2.0))
    # default hold: 10 % of the 10 s record; only the last sample lies in [14, 15] s
    assert m.min_hold == pytest.approx(1.0)
    assert m.final_value == pytest.approx(4.0) and m.converged
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-12)
    assert (m.initial, m.target) == (2.0, 4.0)
    # error r - y = 2, 1, -0.4, 0.2, 0, 0 over steps of 1, 1, 1, 1, 6 s (trapezoids)
    assert m.iae == pytest.approx((2 + 1) / 2 + (1 + 0.4) / 2 + (0.4 + 0.2) / 2 + 0.2 / 2,
                                  abs=1e-12)
    assert m.ise == pytest.approx((4 + 1) / 2 + (1 + 0.16) / 2 + (0.16 + 0.04) / 2 + 0.04 / 2,
                                  abs=1e-12)
    # command: peak |u| = 3; mean over wheels of u^2 = 1, 2, 0, 5, 0, 0 -> trapezoid 7.5
    # over 10 s
    assert m.command_peak == 3.0
    assert m.command_rms == pytest.approx(math.sqrt(7.5 / 10.0), abs=1e-12)


def test_step_metrics_by_hand_unsettled_undershoot_and_never_risen():
    t = 5.0 + np.array([0.0, 1.0, 2.0, 3.0, 4.0, 10.0])
    # dips to -0.2 first (20 % undershoot), ends 10 % high: outside both bands at the end
    m = step_metrics(t, np.array([0.0, -0.2, 0.5, 1.0, 1.1, 1.1]), target=1.0)
    assert m.undershoot == pytest.approx(20.0, abs=1e-12)
    assert m.overshoot == pytest.approx(10.0, abs=1e-12)
    assert not m.settled_2 and not m.settled_5
    assert m.settling_time_2 is None and m.settling_time_5 is None
    # 0.1 is crossed on [1, 2] s: -0.2 + 0.3 / 0.7 * 0.7; 0.9 on [2, 3] s: 0.4 / 0.5 of it
    assert m.rise_time == pytest.approx((2 + 0.4 / 0.5) - (1 + 0.3 / 0.7), abs=1e-12)
    # never reaching 90 %: no rise time
    slow = step_metrics(t, np.array([0.0, 0.3, 0.5, 0.6, 0.6, 0.6]), target=1.0)
    assert slow.rise_time is None
    # already at the target from the first sample (initial given): settled at once
    at_once = step_metrics(t, np.ones(6), target=1.0, initial=0.0)
    assert at_once.settling_time_2 == 0.0 and at_once.rise_time == 0.0
    # a hold longer than the time since the 2 % crossing (6.2 s) makes it unsettled
    held = step_metrics(HAND_T, HAND_Y, target=4.0, min_hold=7.0)
    assert not held.settled_2 and held.settled_5 is False
    assert step_metrics(HAND_T, HAND_Y, target=4.0, min_hold=6.0).settled_2


def test_integral_metrics_by_hand_with_an_offset_time_axis():
    t = np.array([5.0, 6.0, 8.0])
    # trapezoids: (1 + 3) / 2 * 1 + (3 + 1) / 2 * 2 = 6 for |e| = 1, 3, 1
    assert iae(t, np.array([1.0, -3.0, 1.0])) == pytest.approx(6.0, abs=1e-12)
    assert ise(t, np.array([1.0, -3.0, 1.0])) == pytest.approx((1 + 9) / 2 + (9 + 1), abs=1e-12)
    # time-RMS over the 3 s the record lasts (not over t[-1] or t[-1] + t[0])
    assert rms(t, np.array([2.0, 2.0, 2.0])) == pytest.approx(2.0, abs=1e-12)


# ------------------------------------------------------------------ a run's metrics
def _hand_result(status=("ok", "ok"), end_index=None, disturbances=()):
    """Two robots over 4 s at 1 kHz, built by hand (no simulation): robot 1 tilts back
    from 0.1 rad as 0.1 e^(-2t), rolls to 0.5 m/s as 0.5 (1 - e^(-t)), keeps psi on its
    0.2 rad reference, and commands u = (1 + sin(2 pi t), -2 sin(2 pi t)) N m; robot 0 is
    all zeros (a wrong robot index gives other numbers)."""
    from twipkit.sim.result import SimResult

    t = np.round(np.arange(0, 4001) * 1e-3, 12)
    T = t.size
    states = np.zeros((2, T, 6))
    states[1, :, 4] = 0.1 * np.exp(-2 * t)
    states[1, :, 1] = 0.5 * (1 - np.exp(-t))
    states[1, :, 2] = 0.2
    refs = np.zeros((2, T, 6))
    refs[1, :, 1] = 0.5
    refs[1, :, 2] = 0.2
    u = np.zeros((2, T, 2))
    u[1, :, 0] = 1 + np.sin(2 * np.pi * t)
    u[1, :, 1] = -2 * np.sin(2 * np.pi * t)
    end_index = np.array([T - 1, T - 1] if end_index is None else end_index)
    end_time = t[end_index]
    return SimResult(t=t, states=states, X=np.zeros((2, T)), Y=np.zeros((2, T)), commands=u,
                     requested=u.copy(), references=refs, measurements={}, estimates={},
                     status=tuple(status), end_time=end_time, end_index=end_index,
                     input_unit="N m", dt=1e-3,
                     description={"disturbances": list(disturbances), "scenario": {}})


def test_simulation_metrics_of_a_hand_built_run():
    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result()
    out = simulation_metrics(res, robot=1)
    t = res.t
    assert (out["robot"], out["status"], out["end_time"], out["fall_time"]) == (1, "ok", 4.0,
                                                                                None)
    assert out["input_unit"] == "N m"
    # |u| peaks at 1 + 1 = 2 (t = 0.25 s) and 2 |sin| = 2 on the other wheel
    assert out["command_peak"] == pytest.approx(2.0, abs=1e-12)
    # rms over 4 whole periods, the mean of the two wheels' rms: sqrt(1 + 1/2) and sqrt(2);
    # the trapezoid rule is exact for these trigonometric sums up to the 1e-3 s end effect
    # of the constant 1 (none: the record spans whole periods)
    assert out["command_rms"] == pytest.approx(0.5 * (math.sqrt(1.5) + math.sqrt(2.0)),
                                               rel=1e-9)
    assert out["step_window_end"] == 4.0 and out["disturbances"] == []
    assert out["steps"]["psi"] == {"skipped": "starts on its target (no step)"}
    # phi: from 0.1 to its target 0; v: from 0 to 0.5 (the reference at the last sample)
    phi = out["steps"]["phi"]
    # the final value is the mean over the last min_hold seconds, by hand on the samples
    tail = t >= 4.0 - phi["min_hold"]
    assert phi["final_value"] == pytest.approx(float(np.mean(0.1 * np.exp(-2 * t[tail]))),
                                               rel=1e-12)
    assert phi["undershoot"] == 0.0 and phi["overshoot"] == 0.0
    # IAE of 0.1 e^(-2t) over [0, 4]: 0.05 (1 - e^-8); trapezoid error (h^2/12) |y'|
    # integrated: 1e-6/12 x 0.2 = 1.7e-8
    assert phi["iae"] == pytest.approx(0.05 * (1 - math.exp(-8.0)), abs=2e-8)
    v = out["steps"]["v"]
    # 10-90 % rise of 1 - e^-t: ln 9 = 2.1972 s, to the 1 ms sampling
    assert v["rise_time"] == pytest.approx(math.log(9.0), abs=1e-3)
    assert v["final_value"] == pytest.approx(float(np.mean(0.5 * (1 - np.exp(-t[tail])))),
                                             rel=1e-12)
    np.testing.assert_array_equal(t, res.t)                 # unchanged input
    # the other robot: no step anywhere, no command
    zero = simulation_metrics(res, robot=0)
    assert zero["command_peak"] == 0.0 and zero["command_rms"] == 0.0
    assert all(s == {"skipped": "starts on its target (no step)"}
               for s in zero["steps"].values())


def test_simulation_metrics_of_a_robot_fallen_at_its_first_sample():
    from twipkit.analysis.metrics import simulation_metrics

    # robot 1 ends at index 0 (fallen at t = 0): one sample, u = (1, 0) there
    out = simulation_metrics(_hand_result(status=("ok", "fallen"), end_index=[4000, 0]),
                             robot=1)
    assert (out["status"], out["end_time"], out["fall_time"]) == ("fallen", 0.0, 0.0)
    assert out["command_peak"] == 1.0 and out["command_rms"] is None
    assert out["step_window_end"] == 0.0
    assert out["steps"] == {k: {"skipped": "run ended early (fallen)"}
                            for k in ("phi", "v", "psi")}


def test_simulation_metrics_measure_the_step_up_to_the_first_push_and_each_push_apart():
    from twipkit.analysis.metrics import disturbance_response, simulation_metrics

    pushes = [{"kind": "force", "on": "body", "start": 3.0, "duration": None},
              {"kind": "impulse", "on": "body", "start": 2.0, "duration": 0.1},
              {"kind": "note"}]                        # no start: not a push
    res = _hand_result(disturbances=pushes)
    out = simulation_metrics(res, robot=1)
    # the step window ends at the last sample before 2.0 s
    assert out["step_window_end"] == 1.999
    t, y = res.t[:2000], res.states[1, :2000, 4]
    assert out["steps"]["phi"] == step_metrics(t, y, target=0.0, initial=0.1,
                                               command=res.commands[1, :2000]).to_dict()
    # the pushes sorted by start; each measured until the next (the last until the end)
    assert [d["start"] for d in out["disturbances"]] == [2.0, 3.0]
    first, second = out["disturbances"]
    assert (first["kind"], first["on"], first["duration"]) == ("impulse", "body", 0.1)
    # a robot that stays up: no push is flagged as followed by a fall (the last push's
    # window ends with the record, at the robot's end time)
    assert second["duration"] is None and "fell" not in first and "fell" not in second
    for entry, end, window in ((first, 2.1, 3.0), (second, math.inf, 4.0)):
        for name, j in (("phi", 4), ("v", 1)):
            assert entry["signals"][name] == disturbance_response(
                res.t, res.states[1, :, j], start=entry["start"], end=end,
                window_end=window, command=res.commands[1]).to_dict()


def test_simulation_metrics_of_a_fall_skip_the_steps_and_flag_the_push():
    from twipkit.analysis.metrics import simulation_metrics

    pushes = [{"kind": "force", "on": "body", "start": 1.0, "duration": 0.2},
              {"kind": "force", "on": "body", "start": 3.5, "duration": 0.2}]
    res = _hand_result(status=("ok", "fallen"), end_index=[4000, 2500], disturbances=pushes)
    out = simulation_metrics(res, robot=1)
    assert (out["status"], out["end_time"], out["fall_time"]) == ("fallen", 2.5, 2.5)
    assert all(s == {"skipped": "run ended early (fallen)"} for s in out["steps"].values())
    # the first push is followed by the fall (before the next push): flagged; the second
    # comes after the end of the record
    first, second = out["disturbances"]
    assert first["fell"] is True and set(first["signals"]) == {"phi", "v"}
    assert second == {"kind": "force", "on": "body", "start": 3.5, "duration": 0.2,
                      "signals": {}, "skipped": "the run ended (fallen) before it"}
    # the command statistics stop at the fall: over [0, 2.5] s, 2.5 whole periods
    assert out["command_peak"] == pytest.approx(2.0, abs=1e-12)


def test_simulation_metrics_with_too_few_samples_before_the_first_push():
    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result(disturbances=[{"kind": "force", "start": 0.002, "duration": 0.1}])
    out = simulation_metrics(res, robot=1)
    assert out["steps"]["phi"] == {"skipped": "too few samples before the first disturbance"}
    # a push at the very start does not cut the window
    res = _hand_result(disturbances=[{"kind": "force", "start": 0.0, "duration": 0.1}])
    assert simulation_metrics(res, robot=1)["step_window_end"] == 4.0


# ------------------------------------------------------------------ input checks at the edges
def test_two_samples_are_enough_and_one_or_a_2d_time_axis_is_not():
    m = step_metrics(np.array([0.0, 1.0]), np.array([0.0, 1.0]), target=1.0)
    assert m.overshoot == 0.0 and m.final_value == 1.0
    for t in (np.array([0.0]), np.zeros((2, 2)), np.array(3.0)):
        with pytest.raises(ConfigError) as err:
            iae(t, np.zeros(np.shape(t)))
        assert str(err.value) == ("t must be a 1-D array of at least 2 sample times (s); got "
                                  f"shape {np.shape(t)}")


def test_repeated_or_decreasing_sample_times_are_refused_everywhere():
    for t in (np.array([0.0, 1.0, 1.0, 2.0]), np.array([0.0, 2.0, 1.0, 3.0])):
        for call in (lambda t=t: iae(t, np.zeros(4)), lambda t=t: rms(t, np.zeros(4)),
                     lambda t=t: step_metrics(t, np.arange(4.0), target=5.0)):
            with pytest.raises(ConfigError) as err:
                call()
            assert str(err.value) == ("t must be strictly increasing; got repeated or "
                                      "decreasing times")
    for bad in (np.array([0.0, np.nan, 2.0]), np.array([0.0, 1.0, np.inf])):
        with pytest.raises(ConfigError) as err:
            ise(bad, np.zeros(3))
        assert str(err.value) == "t must be finite; got NaN or inf sample times"


def test_non_finite_values_are_counted_in_the_message():
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ConfigError) as err:
        step_metrics(t, np.array([0.0, np.nan, np.inf, 1.0, 1.0]), target=1.0)
    assert str(err.value) == ("y must be finite; got 2 NaN or inf value(s) (a run that fell "
                              "or diverged should be cut before its metrics are taken)")
    with pytest.raises(ConfigError, match=r"^initial must be finite; got 1 NaN"):
        step_metrics(t, np.linspace(0, 1, 5), target=1.0, initial=math.nan)


def test_batch_shape_checks_name_the_expected_shape():
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ConfigError) as err:
        step_metrics_batch(t, np.zeros(5), target=1.0)
    assert str(err.value) == ("y must have shape (N, 5) (one row per response, one column per "
                              "sample time); got (5,)")
    with pytest.raises(ConfigError) as err:
        step_metrics_batch(t, np.zeros((2, 4)), target=1.0)
    assert str(err.value).endswith("got (2, 4)")
    with pytest.raises(ConfigError) as err:
        step_metrics(t, np.zeros((1, 5)), target=1.0)
    assert str(err.value) == ("y must be a 1-D response (use step_metrics_batch for several); "
                              "got shape (1, 5)")
    with pytest.raises(ConfigError) as err:
        step_metrics_batch(t, np.zeros((2, 5)), target=1.0, command=np.zeros((2, 4)))
    assert str(err.value) == "command must have shape (2, 5) or (2, 5, m); got (2, 4)"
    with pytest.raises(ConfigError) as err:
        step_metrics_batch(t, np.zeros((2, 5)), target=[1.0, 0.0])
    assert str(err.value) == ("step metrics need a step: the target must differ from the "
                              "initial value; got target == initial for 1 response(s) (use "
                              "iae/ise for a regulation run)")


def test_min_hold_edges_zero_and_the_whole_record_are_allowed():
    t = np.linspace(0.0, 2.0, 201)
    y = 1 - np.exp(-5 * t)
    whole = step_metrics(t, y, target=1.0, min_hold=2.0)
    # the final value over the whole record is the mean of every sample
    assert whole.final_value == pytest.approx(float(np.mean(y)), rel=1e-12)
    zero = step_metrics(t, y, target=1.0, min_hold=0.0)
    assert zero.final_value == pytest.approx(y[-1], rel=1e-15)    # the last sample alone
    for bad in (-1e-9, 2.0 + 1e-9, math.inf, math.nan):
        with pytest.raises(ConfigError) as err:
            step_metrics(t, y, target=1.0, min_hold=bad)
        assert str(err.value) == ("min_hold must be between 0 and the record length 2 s; got "
                                  f"{bad!r}")
    # the default hold is a tenth of the record
    assert step_metrics(t, y, target=1.0).min_hold == pytest.approx(0.2, abs=1e-15)


def test_simulation_metrics_of_a_run_described_without_disturbances():
    """A result whose description has no "disturbances" key (a result built in Python, not
    from a scenario file) gets the same metrics as one that lists none."""
    import dataclasses

    from twipkit.analysis.metrics import simulation_metrics

    listed = _hand_result()
    bare = dataclasses.replace(listed, description={"scenario": {}})
    assert simulation_metrics(bare, robot=1) == simulation_metrics(listed, robot=1)


@pytest.mark.parametrize(("fn", "name"), [(iae, "error"), (ise, "error"), (rms, "signal")])
def test_integral_metrics_name_the_non_finite_argument(fn, name):
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ConfigError, match=rf"^{name} must be finite; got 1 NaN or inf"):
        fn(t, np.array([0.0, 1.0, np.nan, 1.0, 0.0]))


# ------------------------------------------------------------------ session 8 (full run)
def _pushes_at(*starts):
    return [{"kind": "force", "on": "body", "start": s, "duration": 0.05} for s in starts]


def test_a_steps_target_is_the_reference_at_the_last_sample():
    """A ramp's target is its final value: the reference at the robot's last sample."""
    import dataclasses

    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result()
    refs = res.references.copy()
    refs[1, -1, 1] = 0.6                         # v's reference moves at the very end
    out = simulation_metrics(dataclasses.replace(res, references=refs), robot=1)
    assert out["steps"]["v"]["target"] == 0.6


def test_a_two_sample_trajectory_has_a_command_rms():
    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result(status=("ok", "fallen"), end_index=[4000, 1])
    out = simulation_metrics(res, robot=1)
    want = np.mean(rms(res.t[:2], res.commands[1, :2].T))
    assert out["command_rms"] == pytest.approx(float(want), rel=1e-12)


@pytest.mark.parametrize("start, window_end, measured", [
    (0.0, 4.0, True),        # a push at the first sample does not cut the step's window
    (0.0005, 0.0, False),    # one between the first two samples leaves one sample
    (0.003, 0.002, True),    # three samples before it are enough
    (0.002, 0.001, False),   # two are not
])
def test_the_step_window_ends_before_the_first_push(start, window_end, measured):
    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result(disturbances=_pushes_at(start))
    out = simulation_metrics(res, robot=1)
    assert out["step_window_end"] == window_end
    phi = out["steps"]["phi"]
    if measured:
        cut = round(window_end / 1e-3) + 1
        assert phi == step_metrics(res.t[:cut], res.states[1, :cut, 4], target=0.0,
                                   initial=0.1, command=res.commands[1, :cut]).to_dict()
    else:
        assert phi == {"skipped": "too few samples before the first disturbance"}


def test_a_run_of_two_samples_has_too_few_for_a_step():
    from twipkit.analysis.metrics import simulation_metrics

    out = simulation_metrics(_hand_result(end_index=[1, 1]), robot=1)
    assert out["status"] == "ok"
    assert out["steps"]["phi"] == {"skipped": "too few samples"}


def test_on_its_target_means_within_1e_12_whatever_the_target():
    import dataclasses

    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result()
    states, refs = res.states.copy(), res.references.copy()
    # psi 1e-13 off its 0.2 rad reference: on it; psi 1e-8 off a 100 rad reference (a part
    # in 1e10): a step, however small against the target
    states[1, :, 2] = 0.2 + 1e-13
    out = simulation_metrics(dataclasses.replace(res, states=states), robot=1)
    assert out["steps"]["psi"] == {"skipped": "starts on its target (no step)"}
    states[1, :, 2] = 100.0 + 1e-8
    states[1, -1, 2] = 100.0
    refs[1, :, 2] = 100.0
    out = simulation_metrics(dataclasses.replace(res, states=states, references=refs),
                             robot=1)
    assert "skipped" not in out["steps"]["psi"]


def test_each_push_is_measured_until_the_next_and_one_at_the_end_is_skipped():
    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result(disturbances=_pushes_at(1.0, 2.0, 3.0, 3.999, 4.0))
    out = simulation_metrics(res, robot=1)
    windows = [d["signals"]["phi"]["window_end"] if d["signals"] else None
               for d in out["disturbances"]]
    # the one at 3.999 s has two samples (3.999 and 4.0 s); the one at the last sample, none
    assert windows == [2.0, 3.0, 3.999, 4.0, None]
    assert out["disturbances"][-1]["skipped"] == "the run ended (ok) before it"


def test_a_fall_at_the_next_pushs_start_is_flagged_on_the_push_before():
    from twipkit.analysis.metrics import simulation_metrics

    res = _hand_result(status=("ok", "fallen"), end_index=[4000, 2500],
                       disturbances=_pushes_at(1.0, 2.5))
    first, second = simulation_metrics(res, robot=1)["disturbances"]
    assert first["fell"] is True and "skipped" in second


def test_a_looped_course_in_the_description_is_measured_as_a_loop():
    import dataclasses

    from twipkit.analysis.course import course_metrics
    from twipkit.analysis.metrics import simulation_metrics
    from twipkit.sim.course import Course

    res = _hand_result()
    T = res.t.size
    # a square lap (0,0) -> (1,0) -> (1,1) -> (0,1) -> back to (0,0), evenly over the run
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float)
    s = np.linspace(0.0, 4.0, T)
    leg = np.minimum(s.astype(int), 3)
    XY = corners[leg] + (s - leg)[:, None] * (corners[leg + 1] - corners[leg])
    X, Y = np.zeros((2, T)), np.zeros((2, T))
    X[1], Y[1] = XY[:, 0], XY[:, 1]
    course = {"waypoints": corners[:4].tolist(), "speed": 0.5, "loop": True,
              "lookahead": 0.3, "reach_radius": 0.1}
    res = dataclasses.replace(res, X=X, Y=Y,
                              description={"disturbances": [], "scenario": {"course": course}})
    got = simulation_metrics(res, robot=1)["course"]
    want = course_metrics(Course(course["waypoints"], 0.5, loop=True, lookahead=0.3,
                                 reach_radius=0.1), res.t, X[1], Y[1])
    assert got == want
    # the loop's return to the start is its fifth waypoint, reached at the end
    assert (got["waypoints_total"], got["waypoints_reached"], got["finished"]) == (5, 5, True)


def test_a_batchs_dictionary_holds_floats_and_nan_where_a_quantity_does_not_exist():
    t = np.arange(11.0)
    # robot 0 never rises past 50 % and keeps moving (no convergence); robot 1 is an
    # integer step that settles; integer commands
    y = np.array([[0, 1, 2, 3, 4, 5, 4, 3, 4, 5, 4], [0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]])
    batch = step_metrics_batch(t, y, target=10.0)
    d = batch.to_dict()
    assert math.isnan(d["rise_time"][0]) and math.isnan(d["steady_state_error"][0])
    assert math.isnan(d["command_rms"][0]) and math.isnan(d["command_peak"][1])
    assert d["min_hold"] == 1.0 and isinstance(d["peak"][1], float)
    u = step_metrics_batch(t, y, target=10.0, command=np.ones((2, 11), dtype=int)).to_dict()
    assert isinstance(u["command_peak"][0], float) and u["command_peak"] == [1.0, 1.0]


def test_the_zero_step_message_counts_the_responses_without_a_step():
    t = np.arange(5.0)
    y = np.zeros((3, 5))
    with pytest.raises(ConfigError) as err:
        step_metrics_batch(t, y, target=np.array([3.0, 0.0, 2.0]))
    assert "got target == initial for 1 response(s)" in str(err.value)


def test_a_plateau_exactly_on_the_10_percent_level_crosses_at_its_first_sample():
    t = np.arange(8.0)
    y = np.array([0.0, 0.1, 0.1, 1.0, 1.0, 1.0, 1.0, 1.0])
    m = step_metrics(t, y, target=1.0)
    # 10 % at 1 s (the plateau's first sample); 90 % between 2 and 3 s: 2 + 0.8 / 0.9
    assert m.rise_time == pytest.approx(2.0 + 0.8 / 0.9 - 1.0, abs=1e-12)


def test_a_response_starting_on_the_10_percent_level_rises_from_its_first_sample():
    t = np.arange(6.0)
    y = np.array([0.1, 0.5, 1.0, 1.0, 1.0, 1.0])
    m = step_metrics(t, y, target=1.0, initial=0.0)
    # 10 % at t = 0 exactly; 90 % at 1 + 0.4 / 0.5
    assert m.rise_time == pytest.approx(1.8, abs=1e-12)


def test_settling_at_the_edges_of_the_record():
    t = np.arange(11.0)
    # inside the band from the first sample, held for the whole record: settled at 0
    whole = step_metrics(t, np.ones(11), target=1.0, initial=0.0, min_hold=10.0)
    assert whole.settled_2 and whole.settling_time_2 == 0.0
    # with no hold asked: back inside only at the last sample settles between the last two
    # (excess 0.08 then -0.02: a fifth of the way); out at the last sample does not settle
    y = np.ones(11)
    y[-2] = 1.1
    m = step_metrics(t, y, target=1.0, initial=0.0, min_hold=0.0)
    assert m.settled_2 and m.settling_time_2 == pytest.approx(9.8, abs=1e-12)
    y = np.ones(11)
    y[-1] = 1.1
    assert not step_metrics(t, y, target=1.0, initial=0.0, min_hold=0.0).settled_2


def test_a_batch_settles_each_response_on_its_own():
    t = np.arange(11.0)
    y = np.vstack([np.ones(11), np.r_[0.0, np.ones(10)]])
    b = step_metrics_batch(t, y, target=1.0, initial=0.0)
    # the first never leaves the 2 % band: settled at 0; the second enters it at 1 s
    assert b.settling_time_2.tolist() == [0.0, pytest.approx(1.0 - 0.02, abs=1e-12)]


def test_convergence_is_within_2_percent_of_the_step_inclusive():
    """``converged``: every sample of the final-value window within 0.02 |step| of the final
    value. A step of 50 makes that 1.0 exactly: the window's samples 100 and 102 (final
    101) are on the edge, converged; 100 and 104 (final 102, 2 away) are not."""
    t = np.arange(11.0)
    y = np.zeros((2, 11))
    y[:, 1:] = 100.0
    y[0, -1], y[1, -1] = 102.0, 104.0
    b = step_metrics_batch(t, y, target=50.0, min_hold=1.0)
    assert b.converged.tolist() == [True, False]


def test_integer_sample_times_give_float_times():
    t = np.arange(11)
    y = np.r_[0.0, np.ones(10)][None, :]
    d = step_metrics_batch(t, y, target=1.0).to_dict()
    assert isinstance(d["peak_time"][0], float) and d["peak_time"] == [1.0]
