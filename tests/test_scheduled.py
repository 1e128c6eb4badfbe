"""Gain scheduling across the operating points of Muhammad et al. 2013 (section IV.1)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tests.closed_loop import balance
from twipkit.control.scheduled import (
    MUHAMMAD2013_PREMISE_POINTS,
    GainSchedule,
    ScheduledController,
    conventional_controller,
    design_schedule,
    muhammad2013_schedule,
    muhammad2013_scheduled_controller,
)
from twipkit.errors import ConfigError, DesignError
from twipkit.sim.engine import ControllerSteps

# Muhammad et al. 2013, section IV printed K_i (per wheel, magnitudes, order phi', phi, psi', psi,
# v, x), see published-values.md; K11/K12 omitted (they inherit the B11/B12 misprint, checked in
# test_state_feedback.py).
K_PRINTED = {
    1: [3.0746, 14.3532, 2.1713, 5.7902, 1.0068, 0.4744],
    2: [2.9521, 10.3608, 2.1713, 5.7902, 0.7249, 0.3416],
    4: [3.0405, 14.5391, 2.2360, 5.9626, 1.0227, 0.4844],
    7: [3.8274, 16.7434, 2.7072, 7.2192, 1.1943, 0.5627],
    10: [4.0533, 18.3066, 3.0570, 8.1520, 1.3048, 0.6282],
    14: [6.0109, 24.2382, 3.7793, 10.0781, 1.6477, 0.8020],
}
ORDER = [5, 4, 3, 2, 1, 0]


@pytest.fixture(scope="module")
def full(model):
    return muhammad2013_schedule(model, mirror="full")


def test_muhammad2013_points_and_gains(model):
    s = muhammad2013_schedule(model, mirror="none")
    assert len(s.designs) == 14 and s.labels[3] == "model 4"
    np.testing.assert_allclose(s.premises, np.array(MUHAMMAD2013_PREMISE_POINTS))
    for i, k in K_PRINTED.items():
        # our sector model's A, B agree with the printed ones to ~2e-4 -> 1e-3 on gains
        np.testing.assert_allclose(np.abs(s.K[i - 1, 1, ORDER]), k, rtol=1e-3)


def test_mirrors(model, full):
    point = muhammad2013_schedule(model, mirror="point")
    assert len(point.designs) == 27 and len(full.designs) == 39
    # the sector model is point-symmetric: (-phi, -phi_dot) gives the same gains
    for lab, (phi, rate), K in zip(point.labels, point.premises, point.K):
        if "mirrored" in lab:
            j = int(np.argmin(np.hypot(full.premises[:, 0] + phi, full.premises[:, 1] + rate)))
            np.testing.assert_allclose(K, full.K[j], rtol=1e-9, atol=1e-12)
    # ... but (phi, -phi_dot) is a different model: the phi_dot^2 column changes sign
    a = full.nearest(np.pi / 6, 6.0)
    b = full.nearest(np.pi / 6, -6.0)
    assert abs(full.K[a, 0, 5] - full.K[b, 0, 5]) > 0.1
    phis, rates, index = full.grid()
    assert phis.size == 13 and rates.tolist() == [-6.0, 0.0, 6.0] and np.all(index >= 0)


def test_nearest_selection(full):
    c = ScheduledController(full, dt=1e-3)
    obs = np.zeros((4, 6))
    obs[:, 4] = [0.1, 0.08, -0.1, 0.3]
    obs[:, 5] = [2.9, 3.1, -3.1, 0.0]
    assert c.active_labels(obs) == ["model 3", "model 2", "model 4 mirrored (-phi, -phi_dot)",
                                    "model 5"]
    u = ControllerSteps(c, batch=4).step(0.0, obs, np.zeros((4, 6)))
    K = full.K[full.nearest(obs[:, 4], obs[:, 5])]
    np.testing.assert_allclose(u, -np.einsum("nij,nj->ni", K, obs))


def test_linear_interpolation(model, full):
    K0, _ = full.gains(np.array([np.pi / 18]), np.array([6.0]), interpolation="linear")
    np.testing.assert_allclose(K0[0], full.K[full.nearest(np.pi / 18, 6.0)], rtol=1e-12)
    mid_phi, mid_rate = 1.5 * np.pi / 18, 3.0
    K, N = full.gains(np.array([mid_phi]), np.array([mid_rate]), interpolation="linear")
    corners = [full.nearest(p, r) for p in (np.pi / 18, np.pi / 9) for r in (0.0, 6.0)]
    np.testing.assert_allclose(K[0], full.K[corners].mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(N[0], full.N[corners].mean(axis=0), rtol=1e-12)
    # held at the edge beyond the grid
    Ke, _ = full.gains(np.array([2.0]), np.array([20.0]), interpolation="linear")
    np.testing.assert_allclose(Ke[0], full.K[full.nearest(np.pi / 3, 6.0)], rtol=1e-12)
    # interpolated gains stabilise the frozen sector model at cell centres
    for p in np.arange(0.5, 6.5) * np.pi / 18:
        for r in (-3.0, 3.0):
            Kc, _ = full.gains(np.array([p]), np.array([r]), interpolation="linear")
            sm = model.sector_model(p, r)
            assert np.max(np.linalg.eigvals(sm.A - sm.B @ Kc[0]).real) < 0


def test_conventional_is_model_1(model, full):
    c = conventional_controller(model, dt=1e-3)
    np.testing.assert_allclose(c.design.K, full.K[0], rtol=1e-12)
    assert c.kind == "conventional"


def test_bad_input(model, full):
    with pytest.raises(DesignError, match="rectangular grid"):
        ScheduledController(muhammad2013_schedule(model, mirror="point"), dt=1e-3,
                            interpolation="linear")
    with pytest.raises(ConfigError, match="interpolation must be"):
        ScheduledController(full, dt=1e-3, interpolation="cubic")
    with pytest.raises(ConfigError, match="mirror must be"):
        muhammad2013_schedule(model, mirror="left")
    with pytest.raises(DesignError, match="one design and one label per premise point"):
        GainSchedule(premises=full.premises[:2], designs=full.designs[:1],
                     labels=full.labels[:2], scales=full.scales)
    with pytest.raises(DesignError, match="premise points must be distinct"):
        GainSchedule(premises=np.zeros((2, 2)), designs=full.designs[:2],
                     labels=("a", "b"), scales=full.scales)
    with pytest.raises(DesignError, match="needs a model with sector_model"):
        design_schedule(object(), points=[(0.0, 0.0)])


def test_scheduled_and_conventional_balance_nonlinear_model(model, full):
    # 0.2 rad initial tilt, 1 ms ZOH ticks, 15 s: Muhammad et al. (2013)'s slow dominant pair
    # (-0.4 +/- 0.55j) decays as exp(-0.4 t), 0.2 e^-6 = 5e-4 < 0.01 rad; never beyond 1 rad.
    ctrls = [ScheduledController(full, dt=1e-3),
             ScheduledController(full, dt=1e-3, interpolation="linear"),
             ScheduledController(muhammad2013_schedule(model, mirror="none"), dt=1e-3),
             conventional_controller(model, dt=1e-3)]
    phis = balance(model, ctrls, t_end=15.0)
    assert np.all(np.isfinite(phis)) and np.all(np.abs(phis) < 1.0)
    np.testing.assert_array_less(np.abs(phis[:, -1]), 0.01)


# ------------------------------------------------------------------ summaries and defaults
def test_schedule_summary_lists_every_point_with_its_gains(model):
    """GainSchedule.to_dict (the scheduled controller's part of a run's description): one
    entry per premise point, in order, with its label, premise, K, N and closed-loop poles as
    the point's own design gives them, and the distance scales."""
    s = design_schedule(model, points=[(0.0, 0.0), (0.2, 0.0), (0.2, 1.0)],
                        labels=["upright", "leaning", "leaning, turning"], scales=(0.1, 2.0))
    d = s.to_dict()
    assert list(d) == ["points", "scales"] and d["scales"] == [0.1, 2.0]
    assert [p["label"] for p in d["points"]] == ["upright", "leaning", "leaning, turning"]
    assert [(p["phi"], p["phi_dot"]) for p in d["points"]] == [(0.0, 0.0), (0.2, 0.0),
                                                               (0.2, 1.0)]
    for p, design in zip(d["points"], s.designs):
        assert set(p) == {"label", "phi", "phi_dot", "K", "N", "closed_loop_poles"}
        own = design.to_dict()
        assert p["K"] == own["K"] and p["N"] == own["N"]
        assert p["closed_loop_poles"] == own["closed_loop_poles"]
        assert isinstance(p["phi"], float) and isinstance(p["phi_dot"], float)


def test_default_distance_scales_are_the_smallest_grid_spacings(model):
    """Without given scales, nearest-point selection measures each axis in its smallest
    spacing between premise values (rad, rad/s); an axis with one value gets 1."""
    s = design_schedule(model, points=[(0.0, 0.0), (0.1, 0.0), (0.25, 0.0), (0.25, 2.0)])
    assert s.scales.tolist() == pytest.approx([0.1, 2.0], rel=1e-12)
    one = design_schedule(model, points=[(0.0, 0.5), (0.3, 0.5)])
    assert one.scales.tolist() == pytest.approx([0.3, 1.0], rel=1e-12)
    labels = design_schedule(model, points=[(0.1, -0.25)]).labels
    assert labels == ("phi=0.1, phi_dot=-0.25",)


def test_muhammad2013_controller_passes_its_options_on(model):
    """muhammad2013_scheduled_controller: the paper's schedule at 1/dt, with the given
    interpolation and mirroring; describe() says so and carries the schedule."""
    c = muhammad2013_scheduled_controller(model, dt=2e-3, interpolation="linear",
                                          mirror="full")
    assert c.dt == 2e-3 and c.interpolation == "linear"
    assert len(c.schedule.designs) == len(muhammad2013_schedule(model, mirror="full").designs)
    d = c.describe()
    assert (d["kind"], d["dt"], d["interpolation"]) == ("scheduled", 2e-3, "linear")
    assert d["points"] == c.schedule.to_dict()["points"]
    assert d["scales"] == c.schedule.to_dict()["scales"]
    c = muhammad2013_scheduled_controller(model, dt=1e-3, mirror="none")
    assert c.interpolation == "nearest" and len(c.schedule.designs) == 14


def test_bilinear_gains_on_a_two_by_two_grid_and_held_at_its_edges(model):
    """Linear interpolation (bilinear on the premise grid): at the centre of a 2 x 2 grid the
    gains are the mean of the four corners' (weights 1/4 each, by definition); beyond the
    grid they are held at the nearest edge, and a one-value axis interpolates only along
    the other."""
    s = design_schedule(model, points=[(0.0, 0.0), (0.2, 0.0), (0.0, 1.0), (0.2, 1.0)])
    K, N = s.gains(np.array([0.1]), np.array([0.5]), interpolation="linear")
    assert K[0] == pytest.approx(s.K.mean(axis=0), rel=1e-12)
    assert N[0] == pytest.approx(s.N.mean(axis=0), rel=1e-12)
    K_out, _ = s.gains(np.array([-1.0, 5.0]), np.array([0.0, 1.0]), interpolation="linear")
    assert K_out[0] == pytest.approx(s.K[0], rel=1e-12)      # (0, 0): held below
    assert K_out[1] == pytest.approx(s.K[3], rel=1e-12)      # (0.2, 1): held above
    line = design_schedule(model, points=[(0.0, 0.5), (0.2, 0.5)])
    K_line, _ = line.gains(np.array([0.05]), np.array([3.0]), interpolation="linear")
    assert K_line[0] == pytest.approx(0.75 * line.K[0] + 0.25 * line.K[1], rel=1e-12)


def test_conventional_controller_passes_its_design_options_on(model):
    """The conventional controller is the decoupled design on model 1 (upright, at rest)
    with the poles and reference scaling given, not the defaults."""
    from twipkit.control.state_feedback import pole_placement_decoupled

    drive, yaw = [-1.0, -2.0, -3.0, -4.0], [-5.0, -6.0]
    c = conventional_controller(model, dt=1e-3, drive_poles=drive, yaw_poles=yaw,
                                reference_scaling="steady-state")
    ref = pole_placement_decoupled(model.sector_model(0.0, 0.0), drive_poles=drive,
                                   yaw_poles=yaw, reference_scaling="steady-state")
    assert c.kind == "conventional"
    assert c.design.K == pytest.approx(ref.K, rel=1e-12)
    assert c.design.N == pytest.approx(ref.N, rel=1e-12)
    with pytest.raises(DesignError, match=r"^the conventional controller needs a model with "
                                          r"sector_model; got object$"):
        conventional_controller(object(), dt=1e-3)


# ------------------------------------------------------------------ the checks, exactly as stated
def _design(model, phi=0.0, rate=0.0):
    from twipkit.control.state_feedback import pole_placement_decoupled
    return pole_placement_decoupled(model.sector_model(phi, rate))


def test_gain_schedule_refuses_malformed_points_designs_and_scales(model):
    """Each of GainSchedule's checks refuses what it names, with the whole message: a
    premise array that is not a non-empty (n, 2) list (a 3-column, a 3-D and an empty one),
    a count that does not match, an entry that is not a design, a discrete or integral
    design, duplicate points (within 1e-12 after rounding), and distance scales that are
    not two positive numbers."""
    import dataclasses

    d = _design(model)
    for bad, shape in ((np.zeros((2, 3)), "(2, 3)"), (np.zeros((1, 2, 2)), "(1, 2, 2)"),
                       (np.zeros((0, 2)), "(0, 2)")):
        with pytest.raises(DesignError, match=r"^premise points must be a non-empty list of "
                                              r"\(phi, phi_dot\) pairs; got shape "
                                              + re.escape(shape) + "$"):
            GainSchedule(premises=bad, designs=(d, d), labels=("a", "b"), scales=(1.0, 1.0))
    with pytest.raises(DesignError, match=r"^a schedule needs one design and one label per "
                                          r"premise point; got 3 points, 2 designs, 3 labels$"):
        GainSchedule(premises=[(0.0, 0.0), (0.1, 0.0), (0.2, 0.0)], designs=(d, d),
                     labels=("a", "b", "c"), scales=(1.0, 1.0))
    with pytest.raises(DesignError, match=r"^schedule entry 1 must be a StateFeedbackDesign; "
                                          r"got str$"):
        GainSchedule(premises=[(0.0, 0.0), (0.1, 0.0)], designs=(d, "K"), labels=("a", "b"),
                     scales=(1.0, 1.0))
    discrete = dataclasses.replace(d, dt=0.01)
    integral = dataclasses.replace(d, integral_states=("x",), K_integral=np.zeros((2, 1)))
    for bad in (discrete, integral):
        with pytest.raises(DesignError, match=r"^schedule entry 1 \(b\): scheduled gains must "
                                              r"be continuous static designs without integral "
                                              r"action$"):
            GainSchedule(premises=[(0.0, 0.0), (0.1, 0.0)], designs=(d, bad),
                         labels=("a", "b"), scales=(1.0, 1.0))
    with pytest.raises(DesignError, match=r"^premise points must be distinct; got duplicates "
                                          r"in \[\[0\.0, 0\.0\], \[0\.0, 0\.0\]\]$"):
        GainSchedule(premises=np.zeros((2, 2)), designs=(d, d), labels=("a", "b"),
                     scales=(1.0, 1.0))
    # 3e-13 rad apart: the same point after rounding to 1e-12 (nearest-point selection
    # between them would be decided by rounding noise)
    with pytest.raises(DesignError, match="premise points must be distinct"):
        GainSchedule(premises=[(0.0, 0.0), (3e-13, 0.0)], designs=(d, d), labels=("a", "b"),
                     scales=(1.0, 1.0))
    for scales in ((1.0, 1.0, 1.0), (0.0, 1.0), (1.0, -2.0)):
        with pytest.raises(DesignError, match=r"^distance scales must be two positive numbers "
                                              r"\(rad, rad/s\); got "
                                              + re.escape(repr(scales)) + "$"):
            GainSchedule(premises=[(0.0, 0.0), (0.1, 0.0)], designs=(d, d), labels=("a", "b"),
                         scales=scales)


def test_gain_schedule_keeps_its_points_and_scales_as_float_arrays(model):
    """Points and scales given as lists of integers are kept as float arrays (the schedule's
    summary and the engine's gain tables read them as numbers of rad and rad/s)."""
    d = _design(model)
    s = GainSchedule(premises=[(0, 0), (1, 0)], designs=(d, d), labels=("a", "b"),
                     scales=[1, 2])
    assert isinstance(s.premises, np.ndarray) and s.premises.dtype == np.float64
    assert isinstance(s.scales, np.ndarray) and s.scales.dtype == np.float64
    assert s.premises.tolist() == [[0.0, 0.0], [1.0, 0.0]] and s.scales.tolist() == [1.0, 2.0]


def test_nearest_point_weighs_each_axis_by_its_own_scale(model):
    """Scattered points (not a grid), where the distance scales decide: at (0.08, 0.5) with
    scales (0.1 rad, 2 rad/s), point A = (0, 0) is at (0.8^2 + 0.25^2) = 0.7025 and point
    B = (0.1, 2) at (0.2^2 + 0.75^2) = 0.6025, so B is nearest (by the scales multiplied, or
    both in rad/s, A would be). The default selection of gains() is this nearest point."""
    da, db = _design(model), _design(model, 0.1, 2.0)
    s = GainSchedule(premises=[(0.0, 0.0), (0.1, 2.0)], designs=(da, db), labels=("A", "B"),
                     scales=(0.1, 2.0))
    assert s.nearest(np.array([0.08, 0.02]), np.array([0.5, 0.5])).tolist() == [1, 0]
    K, N = s.gains([0.08, 0.02], [0.5, 0.5])
    assert K.shape == (2, 2, 6) and N.shape == (2, 2, 6)
    np.testing.assert_array_equal(K[0], db.K)
    np.testing.assert_array_equal(K[1], da.K)
    np.testing.assert_array_equal(N[0], db.N)
    K2, _ = s.gains([0.08], [0.5], interpolation="nearest")
    np.testing.assert_array_equal(K2[0], db.K)
    with pytest.raises(ConfigError, match=r"^gain-schedule interpolation must be 'nearest' or "
                                          r"'linear'; got 'cubic'$"):
        s.gains([0.0], [0.0], interpolation="cubic")


def test_bilinear_gains_in_the_lower_cell_of_a_three_rate_grid(model):
    """On a 2 x 3 grid (tilts 0, 0.2; rates -1, 0, 1) the centre of the lower cell takes the
    mean of its own four corners (weights 1/4 each), not those of the upper cell; on a grid
    with one tilt the interpolation runs along the rate only, at any tilt (held)."""
    pts = [(p, r) for p in (0.0, 0.2) for r in (-1.0, 0.0, 1.0)]
    s = design_schedule(model, points=pts)
    K, N = s.gains(np.array([0.1]), np.array([-0.5]), interpolation="linear")
    lower = [pts.index(c) for c in ((0.0, -1.0), (0.0, 0.0), (0.2, -1.0), (0.2, 0.0))]
    assert K[0] == pytest.approx(s.K[lower].mean(axis=0), rel=1e-12)
    assert N[0] == pytest.approx(s.N[lower].mean(axis=0), rel=1e-12)
    one_tilt = design_schedule(model, points=[(0.1, 0.0), (0.1, 1.0)])
    K1, _ = one_tilt.gains(np.array([0.3]), np.array([0.25]), interpolation="linear")
    assert K1[0] == pytest.approx(0.75 * one_tilt.K[0] + 0.25 * one_tilt.K[1], rel=1e-12)
    with pytest.raises(DesignError, match=r"^linear interpolation needs the premise points to "
                                          r"form a rectangular grid; 2 tilts x 2 rates need 4 "
                                          r"points, got 3 \(use mirror='full'"):
        design_schedule(model, points=[(0.0, 0.0), (0.1, 0.0), (0.0, 1.0)]).grid()


def test_design_schedule_passes_its_options_to_every_point(model):
    """design_schedule designs each point with the poles and reference scaling given (here
    not the defaults): each point's design is the decoupled pole placement on that point's
    sector model with those options. Bad points and a failing design say which."""
    from twipkit.control.state_feedback import pole_placement_decoupled

    drive, yaw = [-1.0, -2.0, -3.0, -4.0], [-5.0, -6.0]
    pts = [(0.0, 0.0), (0.2, 1.0)]
    s = design_schedule(model, points=pts, drive_poles=drive, yaw_poles=yaw,
                        reference_scaling="steady-state")
    for (p, r), d in zip(pts, s.designs):
        ref = pole_placement_decoupled(model.sector_model(p, r), drive_poles=drive,
                                       yaw_poles=yaw, reference_scaling="steady-state")
        assert d.K == pytest.approx(ref.K, rel=1e-12) and d.N == pytest.approx(ref.N, rel=1e-12)
        assert d.reference_scaling == "steady-state"
    with pytest.raises(DesignError, match=r"^premise points must be \(phi, phi_dot\) pairs; got "
                                          r"\[\(0\.0, 0\.0, 0\.0\)\]$"):
        design_schedule(model, points=[(0.0, 0.0, 0.0)])
    with pytest.raises(DesignError, match=r"^operating point upright: drive subsystem"):
        design_schedule(model, points=[(0.0, 0.0)], labels=["upright"],
                        drive_poles=[-1 + 1j, -2.0, -3.0, -4.0])
    with pytest.raises(DesignError, match=r"^gain scheduling needs a model with "
                                          r"sector_model\(phi, phi_dot\); got object$"):
        design_schedule(object(), points=[(0.0, 0.0)])


def test_muhammad2013_schedule_defaults_labels_signs_and_scales(model, full):
    """The paper's schedule: mirroring is "full" by default (39 points, for the schedule and
    the controller); every mirrored point's label names the signs that map the paper's model
    onto it ("model k mirrored (s phi, s phi_dot)" with the premise equal to the signed
    premise of model k, each sign given as - or +); no premise is a negative zero; the
    distance scales are the grid's spacings, pi/18 rad and 6 rad/s (the smallest differences
    of the paper's premise values, computed here from them)."""
    assert len(muhammad2013_schedule(model).designs) == 39
    assert len(muhammad2013_scheduled_controller(model, dt=1e-3).schedule.designs) == 39
    base = np.array(MUHAMMAD2013_PREMISE_POINTS)
    seen = set()
    for label, premise in zip(full.labels, full.premises):
        m = re.fullmatch(r"model (\d+)(?: mirrored \(([-+])phi, ([-+])phi_dot\))?", label)
        assert m, label
        k = int(m.group(1))
        signs = (1.0, 1.0) if m.group(2) is None else tuple(
            -1.0 if g == "-" else 1.0 for g in m.group(2, 3))
        assert signs != (1.0, 1.0) or m.group(2) is None, label
        np.testing.assert_array_equal(premise, np.array(signs) * base[k - 1])
        seen.add(m.group(2, 3))
    assert seen == {(None, None), ("-", "-"), ("+", "-"), ("-", "+")}
    assert not np.any(np.signbit(full.premises) & (full.premises == 0.0))
    spacing = [np.min(np.diff(np.unique(base[:, i]))) for i in range(2)]
    for mirror in ("none", "point", "full"):
        s = full if mirror == "full" else muhammad2013_schedule(model, mirror=mirror)
        assert s.scales.tolist() == pytest.approx(spacing, rel=1e-12)
    assert spacing == pytest.approx([np.pi / 18, 6.0], rel=1e-12)


def test_muhammad2013_schedule_passes_its_design_options_on(model):
    """The paper's points designed with other poles and the steady-state scaling: each of
    the 14 designs is the decoupled placement with those options on its sector model."""
    from twipkit.control.state_feedback import pole_placement_decoupled

    drive, yaw = [-1.0, -2.0, -3.0, -4.0], [-5.0, -6.0]
    s = muhammad2013_schedule(model, mirror="none", drive_poles=drive, yaw_poles=yaw,
                              reference_scaling="steady-state")
    for (p, r), d in zip(s.premises, s.designs):
        ref = pole_placement_decoupled(model.sector_model(p, r), drive_poles=drive,
                                       yaw_poles=yaw, reference_scaling="steady-state")
        assert d.K == pytest.approx(ref.K, rel=1e-12) and d.N == pytest.approx(ref.N, rel=1e-12)


def test_scheduled_controller_refuses_what_is_not_a_schedule():
    with pytest.raises(ConfigError, match=r"^ScheduledController needs a GainSchedule; got "
                                          r"dict$"):
        ScheduledController({}, dt=1e-3)
