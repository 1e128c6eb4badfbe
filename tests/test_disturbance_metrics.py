"""A disturbance gets its own response metrics, apart from the initial-condition step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twipkit.analysis.metrics import disturbance_response
from twipkit.errors import ConfigError


def test_peak_recovery_and_energy_of_a_known_response():
    # oracle: flat until the 0.1 s pulse at 2 s, a linear rise to 1 at 2.5 s, then
    # exp(-(t - 2.5) / 0.2): |y - 0| <= 0.1 from 2.5 + 0.2 ln 10 = 2.9605 s on, i.e. 0.8605 s
    # after the pulse ends at 2.1 s
    t = np.linspace(0.0, 8.0, 80001)
    y = np.where(t < 2.0, 0.0, np.where(t < 2.5, (t - 2.0) / 0.5,
                                          np.exp(-(t - 2.5) / 0.2)))
    u = np.where((t >= 2.0) & (t < 2.1), 3.0, 0.0)
    r = disturbance_response(t, y, start=2.0, end=2.1, command=u)
    # tolerances from the 1e-4 s sample spacing: the peak sits on a sample (2.5 s is one),
    # the recovery instant is the first sample back inside the band, so it is late by less
    # than one spacing; the trapezoid rule trims half a sample off each edge of the pulse,
    # less than one sample's worth (3^2 N^2 m^2 x 1e-4 s) of energy
    assert r.before == 0.0 and r.peak_deviation == pytest.approx(1.0, abs=1e-15)
    assert r.peak_time == pytest.approx(0.5, abs=1e-12)
    assert r.recovery_time == pytest.approx(0.2 * math.log(10) + 0.4, abs=1e-4)
    assert r.command_energy == pytest.approx(9.0 * 0.1, abs=9.0 * 1e-4)  # 3^2 N^2 m^2 x 0.1 s
    # a held force: recovery is to the new equilibrium, counted from the start
    y_held = np.where(t < 2.0, 0.0, 0.5 * (1 - np.exp(-(t - 2.0) / 0.3)))
    held = disturbance_response(t, y_held, start=2.0, end=math.inf)
    # the final value is the tail's mean: 0.5 (1 - e^(-t/0.3)) at t >= ~5 s is within
    # 0.5 e^-10 = 2e-5 of 0.5 and the mean is closer; recovery within one sample, as above
    assert held.final_value == pytest.approx(0.5, abs=2e-5)
    assert held.recovery_time == pytest.approx(-0.3 * math.log(0.1), abs=1e-4)
    assert held.to_dict()["end"] is None
    # one that never comes back has no recovery time
    grow = disturbance_response(t, np.where(t < 2.0, 0.0, t - 2.0), start=2.0, end=2.1)
    assert grow.recovery_time is None


def test_window_must_hold_samples():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ConfigError, match="fewer than 2 samples"):
        disturbance_response(t, np.zeros(11), start=5.0, end=5.1)


def test_simulation_metrics_keep_the_push_out_of_the_step():
    from twipkit.analysis.metrics import simulation_metrics
    from twipkit.control.state_feedback import StateFeedbackController, lqr
    from twipkit.model import load_model
    from twipkit.sim.disturbances import force_pulse
    from twipkit.sim.engine import simulate

    model = load_model("muhammad2013")
    design = lqr(model.linearize(), q={"x": 1, "v": 1, "psi": 1, "psi_dot": 1, "phi": 100,
                                       "phi_dot": 1}, r=1.0, dt=0.005)
    x0 = np.zeros(6)
    x0[4] = 0.1
    res = simulate(model, StateFeedbackController(design, dt=0.005), duration=12.0, x0=x0,
                   disturbances=(force_pulse(start=3.0, duration=0.1, force=40.0, on="body"),))
    m = simulation_metrics(res)
    # the tilt step from 0.1 rad is measured up to the push, not through it
    assert m["step_window_end"] < 3.0
    assert m["steps"]["phi"]["initial"] == pytest.approx(0.1)
    (push,) = m["disturbances"]
    assert push["kind"] == "pulse" and push["start"] == 3.0
    phi = push["signals"]["phi"]
    assert phi["peak_deviation"] > 0.01 and phi["recovery_time"] is not None
    assert phi["command_energy"] > 0


def test_disturbance_response_reports_its_band():
    """The recovery band is a tenth of the peak deviation (floored at 1e-9), and the result
    says which band its recovery time was measured against."""
    t = np.linspace(0.0, 10.0, 1001)
    y = np.where(t < 2.0, 0.0, 0.3 * np.exp(-(t - 2.0)) * np.sin(3.0 * (t - 2.0)))
    r = disturbance_response(t, y, start=2.0, end=2.1)
    assert r.band == pytest.approx(0.1 * r.peak_deviation, rel=1e-15)
    flat = disturbance_response(t, np.zeros_like(t), start=2.0, end=2.1)
    assert flat.band == 1e-9 and flat.recovery_time == 0.0


def test_back_in_the_band_only_inside_the_averaging_tail_has_no_recovery_time():
    # coarse, uneven samples: the last sample outside the band is at 7 s and the next one,
    # 9.5 s, lies in the window's last tenth (>= 9 s), the tail the final value is averaged
    # over; the signal is not shown to stay back, so no recovery time (the same signal
    # sampled again at 8 s, inside the band, recovers at 8 s - 0.5 s)
    t = np.array([0.0, 1, 2, 3, 4, 5, 6, 7, 9.5, 10])
    y = np.array([0.0, 1, 1, 1, 1, 1, 1, 1, 0.02, 0.0])
    r = disturbance_response(t, y, start=0.0, end=0.5)
    # final = mean(0.02, 0) = 0.01; band = 0.1 x peak 1 = 0.1; the last fifth (>= 8 s) moves
    # by 0.02 < band, so this is not the drift check's None
    assert r.final_value == pytest.approx(0.01, abs=1e-15) and r.band == pytest.approx(0.1)
    assert r.recovery_time is None
    t8 = np.insert(t, 8, 8.0)
    y8 = np.insert(y, 8, 0.02)
    assert disturbance_response(t8, y8, start=0.0, end=0.5).recovery_time == 7.5


def _coarse(extra_t, extra_y):
    """One push that holds y at 1 over 1-7 s, then coarse samples: t = 0..7 s, the extra
    samples, and y = 0 before it."""
    return (np.concatenate([np.arange(8.0), extra_t]),
            np.concatenate([[0.0], np.ones(7), extra_y]))


@pytest.mark.parametrize("extra_t, extra_y, recovery", [
    # the drift check looks at the window's last fifth, t >= 10 - 0.2 x 10 = 8 s: the sample
    # at 7.8 s (inside the band, 0.09 from the final value 0) is before it, the tail's two
    # (+/-0.04) move 0.08 < band 0.1: no drift, back inside at 7.8 s, 7.3 s after the 0.5 s
    # release
    ([7.8, 9.6, 10.0], [0.09, -0.04, 0.04], 7.3),
    # the same samples with the first at 8.04 s: in the last fifth, where the signal moves
    # by 0.13 > band: a drift, no recovery time
    ([8.04, 9.6, 10.0], [0.09, -0.04, 0.04], None),
    # back inside at 9.02 s, within the last tenth (>= 9 s), the averaging tail: no
    # recovery time either (not shown to stay back)
    ([9.02, 9.6, 10.0], [0.0, 0.0, 0.0], None),
])
def test_drift_and_tail_windows_are_fractions_of_the_whole_window(extra_t, extra_y, recovery):
    t, y = _coarse(extra_t, extra_y)
    r = disturbance_response(t, y, start=0.0, end=0.5)
    assert r.peak_deviation == 1.0 and r.band == pytest.approx(0.1, abs=1e-15)
    if recovery is None:
        assert r.recovery_time is None
    else:
        assert r.recovery_time == pytest.approx(recovery, abs=1e-12)


def test_a_window_of_two_samples_is_enough_and_its_end_is_reported():
    t = np.linspace(0.0, 1.0, 11)
    y = np.where(t < 0.95, 0.0, 0.5)
    r = disturbance_response(t, y, start=0.9, end=0.95)
    # the window holds 0.9 and 1.0 s only: the peak is the last sample's 0.5
    assert (r.before, r.peak_deviation, r.window_end) == (0.0, 0.5, 1.0)
    assert r.peak_time == pytest.approx(0.1, abs=1e-12)
    assert disturbance_response(t, y, start=0.0, end=0.1, window_end=0.6).window_end == 0.6
    with pytest.raises(ConfigError, match=r"^disturbance window 1-1 s holds fewer than 2"):
        disturbance_response(t, y, start=1.0, end=1.1)


def test_disturbance_input_errors_name_the_argument():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ConfigError) as exc:
        disturbance_response(t, np.zeros(10), start=0.0, end=0.1)
    assert str(exc.value) == "y must have the shape of t (11,); got (10,)"
    y = np.zeros(11)
    y[5] = np.nan
    with pytest.raises(ConfigError, match=r"^y must be finite; got 1 NaN or inf value\(s\)"):
        disturbance_response(t, y, start=0.0, end=0.1)


# ------------------------------------------------------------------ session 8 (full run)
# Coarse windows that start at 20 s (so that tw[0] is not 0 and a sum or a wrong anchor of
# the window's span shows), with samples on the edges of the averaging tail (the last tenth,
# from 29 s) and of the drift check (the last fifth, from 28 s): both edges are exact in
# binary here (30 - 0.1 x 10 = 29, 30 - 0.2 x 10 = 28).
_T = np.array([0.0, 10.0, *np.arange(20.0, 31.0)])


def test_a_window_away_from_zero_by_hand():
    # before 2 at 20 s; 3 (a deviation of 1) over 21-26 s; back to 2 at 27 s; the tail
    # {29, 30} s averages 2.02 and 2.0: final 2.01, band 0.1; back inside at 27 s, 6.5 s
    # after the 20.5 s release; the last fifth {28, 29, 30} moves by 0.02: no drift. A
    # window_end past the record ends at the record's last sample.
    y = np.array([5.0, 5.0, 2.0, *[3.0] * 6, 2.0, 2.0, 2.02, 2.0])
    r = disturbance_response(_T, y, start=20.0, end=20.5, window_end=100.0)
    assert (r.start, r.end, r.window_end, r.before) == (20.0, 20.5, 30.0, 2.0)
    assert r.peak_deviation == pytest.approx(1.0, abs=1e-15) and r.peak_time == 1.0
    assert r.final_value == pytest.approx(2.01, abs=1e-15)
    assert r.band == pytest.approx(0.1, abs=1e-15)
    assert r.recovery_time == 6.5
    assert r.command_energy is None                       # no command given
    assert r.to_dict()["end"] == 20.5                     # a finite end stays


def test_on_the_band_is_inside_and_a_last_fifth_moving_by_the_band_is_no_drift():
    # before 0, a peak of 1: band 0.1 exactly; 0.1 at 22 s is on the band (inside: the test
    # is |y - final| > band); the last fifth holds -0.05, 0.05, -0.05, which move by 0.1, the
    # band itself (a drift is more than the band); final = mean(0.05, -0.05) = 0
    y = np.array([0.0, 0.0, 0.0, 1.0, 0.1, *[0.0] * 5, -0.05, 0.05, -0.05])
    r = disturbance_response(_T, y, start=20.0, end=20.5)
    assert r.final_value == 0.0 and r.band == 0.1
    assert r.recovery_time == 1.5                          # back inside at 22 s


def test_a_sample_on_the_last_fifths_edge_counts_for_the_drift():
    # 2.15 at 28 s, the last fifth's first sample: it moves by 0.15 > band 0.1 there
    y = np.array([2.0, 2.0, 2.0, 3.0, *[2.0] * 6, 2.15, 2.0, 2.0])
    assert disturbance_response(_T, y, start=20.0, end=20.5).recovery_time is None


@pytest.mark.parametrize("back, recovery", [
    # back inside at 28.5 s, after the last fifth starts (28 s) but before the tail (29 s)
    (28.5, 8.0),
    # back inside at 29 s exactly, the tail's first instant: back before the tail (the
    # test is strict), so it recovers
    (29.0, 8.5),
])
def test_back_inside_just_before_or_on_the_tails_edge_recovers(back, recovery):
    t = np.array([*np.arange(20.0, 28.0), back, *([29.0] if back < 29.0 else []), 30.0])
    y = np.where(t < back, 3.0, 2.0)
    y[0] = 2.0
    r = disturbance_response(t, y, start=20.0, end=20.5)
    assert r.final_value == 2.0 and r.recovery_time == recovery


def test_samples_within_1e_12_s_of_the_windows_ends_belong_to_it():
    # a time axis's round-off: a sample stamped 1e-12 s before the start is the value at
    # the start; one 1e-12 s after window_end is the window's last
    t = np.array([0.0, 20.0 - 1e-12, 21.0, 22.0, 23.0])
    r = disturbance_response(t, np.array([5.0, 2.0, 3.0, 2.0, 2.0]), start=20.0, end=20.5)
    assert r.before == 2.0
    t = np.array([20.0, 21.0, 22.0, 23.0, 24.0, 25.0 + 1e-12, 26.0, 27.0])
    y = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.04, 0.5, 0.0])
    r = disturbance_response(t, y, start=20.0, end=20.5, window_end=25.0)
    # the tail (from 24.5 s) is that last sample alone; 26 s is outside the window
    assert r.window_end == 25.0 and r.final_value == 0.04


def test_a_non_finite_command_is_named():
    t = np.linspace(0.0, 1.0, 11)
    u = np.zeros(11)
    u[5] = np.inf
    with pytest.raises(ConfigError, match=r"^command must be finite; got 1 NaN or inf"):
        disturbance_response(t, np.zeros(11), start=0.0, end=0.1, command=u)
