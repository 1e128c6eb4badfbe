"""Muhammad et al. 2013: multiple operating points model-based control.

What is reproduced: the 14 sector models (eq. 10-11) from our Kane's-method equations, the
pole-placement gains K_i and reference scaling N_i (section IV), and the three simulations of
section V -- tracking (v_d = 5 m/s, psi_d = pi/18, phi_0 = pi/6), doubled body mass and
inertia, and a 30 N push -- for the gain-scheduled ("proposed") and the single-point
("conventional") controller, both at 1 kHz with ideal sensing and unlimited torque, as the
paper simulates them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.analysis.metrics import step_metrics
from twipkit.control.factory import build_controller
from twipkit.control.state_feedback import (
    MUHAMMAD2013_DRIVE_POLES,
    MUHAMMAD2013_YAW_POLES,
    pole_placement_decoupled,
)
from twipkit.model import load_model
from twipkit.names import STATE_NAMES
from twipkit.sim.compiled import RampReference
from twipkit.sim.disturbances import force_pulse, varied_params
from twipkit.sim.engine import simulate
from twipkit.studies.base import StudyOutcome
from twipkit.studies.claims import (
    Claim,
    compare_bool,
    compare_number,
    format_number,
    matrix_claim,
)
from twipkit.studies.claims import format_number as fmt
from twipkit.studies.published import muhammad2013 as pub

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

TITLE = "Multiple operating points model-based control (Muhammad et al. 2013)"
AUTHORS = "Muhammad et al. 2013"
PAPER = ("Multiple Operating Points Model-Based Control of a Two-Wheeled Inverted Pendulum "
         "Mobile Robot")
CITATION = ("M. Muhammad, S. Buyamin, M. N. Ahmad, S. W. Nawawi, A. A. Bature, 'Multiple "
            "Operating Points Model-Based Control of a Two-Wheeled Inverted Pendulum Mobile "
            "Robot', IJMME-IJENS 13(5), 2013")

DT = 1e-3  # the controller rate of the benchmark "scenario S" (1 kHz)
CONTROLLERS = {"proposed": "scheduled", "conventional": "conventional"}
# Tolerances. The A_i/B_i the paper prints carry 4-5 significant digits and its own rounded
# eq. 7-9 reproduce them only to 1.6e-4; gains amplify that (4.5e-4 seen): 5e-4 for the
# models, 1e-3 for K and N. Settling times read off the paper's plots: 10 %; overshoots:
# 1 percentage point.
MODEL_RTOL = 5e-4
GAIN_RTOL = 1e-3
SETTLING_RTOL = 0.10
OVERSHOOT_ATOL = 1.0

SOURCE_MODELS = "Muhammad et al. 2013 eq. 10-11 (section III.2)"
SOURCE_GAINS = "Muhammad et al. 2013 section IV"
SOURCE_SIM = "Muhammad et al. 2013 section V"


# "track v = 5 m/s" with a state reference that includes position: x ramps at 5 m/s
TRACKING_REFERENCE = RampReference([0.0, 5.0, math.pi / 18, 0.0, 0.0, 0.0],
                                   [5.0, 0.0, 0.0, 0.0, 0.0, 0.0])


X0 = np.array([0.0, 0.0, 0.0, 0.0, math.pi / 6, 0.0])


# ------------------------------------------------------------------------------- models
def _model_claims(model: Plant) -> tuple[list[Claim], list[dict[str, Any]]]:
    """The printed A_i and B_i: one claim for the A's, one for the B's, one for the misprint.

    Printed zeros of A (the rate entries of the phi_dot_i = 0 models) are zero by the model's
    structure and are not counted (matrix_claim's structural_zero).
    """
    section = "Sector models A_i, B_i (eq. 10-11)"
    entries = (("A(v,phi)", 1, 4, -1), ("A(v,phi')", 1, 5, 1), ("A(phi',phi)", 5, 4, 1),
               ("A(phi',phi')", 5, 5, -1))
    a_entries, rows = [], []
    for number, phi, rate, *printed in pub.A_TABLE:
        A = model.sector_model(phi, rate).A
        row = {"model": number, "phi": phi, "phi_dot": rate}
        for (name, i, j, sign), value in zip(entries, printed):
            ours = sign * A[i, j]
            row[name] = ours
            a_entries.append(compare_number(f"model {number} {name}", value, ours,
                                            rel_tol=MODEL_RTOL, abs_tol=1e-9,
                                            source=SOURCE_MODELS, section=section))
        rows.append(row)
    b_entries, misprinted = [], []
    for pair, printed in pub.B_TABLE.items():
        phi = pub.PREMISES[pair[0] - 1][0]
        B = model.sector_model(phi, 0.0).B
        ours = (B[1, 0], B[3, 1], -B[5, 0])
        misprint = pair in pub.MISPRINTED_B
        for name, value, mine in zip(("B(v)", "B(psi')", "B(phi')"), printed, ours):
            c = compare_number(f"models {pair[0]}/{pair[1]} {name} per wheel", value, mine,
                               rel_tol=MODEL_RTOL, source=SOURCE_MODELS, section=section)
            (misprinted if misprint and name != "B(psi')" else b_entries).append(c)
    tol = f"tolerance {fmt(MODEL_RTOL)} relative (the paper prints 4-5 digits)"
    claims = [
        matrix_claim("A_i of the 13 printed sector models (4 entries each)", a_entries,
                     source=SOURCE_MODELS, section=section, reason=tol),
        matrix_claim("B_i per wheel of the 7 model pairs, but the misprinted B_11/B_12 "
                     "entries", b_entries, source=SOURCE_MODELS, section=section, reason=tol),
        matrix_claim("B_11/B_12 B(v) and B(phi') as printed (a misprint)", misprinted,
                     source=SOURCE_MODELS, section=section,
                     reason="misprint: the paper's own eq. 7-9 give 0.759 and 1.422 at "
                            "5 pi/18, and its K11/K12 were computed with B(v) = 0.7590"),
    ]
    return claims, rows


def _gain_claims(model: Plant) -> tuple[list[Claim], dict[str, Any]]:
    """K_i and N_i: one claim each, the misprints and what inherits them apart.

    N_i equals K_i by construction (eq. 21) in every entry but phi, and phi' of the moving
    models (phi_dot_i = 6): those 70 entries are listed but not counted again.
    """
    section = "Gains K_i and reference scaling N_i (section IV), per wheel"
    order = pub.GAIN_ORDER
    names = [STATE_NAMES[i].replace("_dot", "'") for i in order]
    gains = {"K": [], "N": []}
    k_ok, inherited, n_ok, n_copied, n_same = [], [], [], [], []
    for i, (phi, rate) in enumerate(pub.PREMISES):
        design = pole_placement_decoupled(model.sector_model(phi, rate),
                                          drive_poles=MUHAMMAD2013_DRIVE_POLES,
                                          yaw_poles=MUHAMMAD2013_YAW_POLES)
        k_abs = np.abs(design.K[0, list(order)])
        n_abs = np.abs(design.N[0, list(order)])
        for label, ours_row, printed in (("K", k_abs, pub.K[i]),
                                         ("N", n_abs, pub.N[i])):
            gains[label].append(ours_row.tolist())
            for j, (name, value, mine) in enumerate(zip(names, printed, ours_row)):
                c = compare_number(f"{label}_{i + 1} {name}", value, float(mine),
                                   rel_tol=GAIN_RTOL, source=SOURCE_GAINS, section=section)
                # N = K here by eq. 21 (same number to rounding): not counted again
                same = label == "N" and math.isclose(mine, k_abs[j], rel_tol=1e-9)
                if i in (10, 11) and not same:
                    inherited.append(c)
                elif label == "K":
                    k_ok.append(c)
                elif same:
                    n_same.append(c)
                elif i in (3, 5) and name == "phi'":
                    n_copied.append(c)
                else:
                    n_ok.append(c)
    tol = f"tolerance {fmt(GAIN_RTOL)} relative"
    claims = [
        matrix_claim("K_i of the 12 models not touched by the B misprint (6 entries each)",
                     k_ok, source=SOURCE_GAINS, section=section, reason=tol),
        matrix_claim("N_i entries that eq. 21 sets apart from K_i (phi; phi' where phi_i > 0 and "
                     "phi_dot_i = 6)", n_ok, source=SOURCE_GAINS, section=section, reason=tol,
                     by_construction=n_same),
        matrix_claim("N_4 and N_6 phi' as printed (copies of K's entries)", n_copied,
                     source=SOURCE_GAINS, section=section,
                     reason="misprint: the printed value is K's phi' entry; eq. 21 gives the "
                            "value shown"),
        matrix_claim("K_11, K_12, N_11, N_12 as printed (inherit the B_11/B_12 misprint)",
                     inherited, source=SOURCE_GAINS, section=section,
                     reason="computed by the paper from the misprinted B(v) = 0.7590"),
    ]
    return claims, gains


# ------------------------------------------------------------------------------- simulations
def _run(model: Plant, kind: str, *, duration: float, params: Any = None,
         disturbances: tuple = (), batch: int = 1):
    controller = build_controller(model, {"kind": kind}, DT)
    x0 = np.tile(X0, (batch, 1))
    return simulate(model, controller, duration=duration, x0=x0,
                    reference=TRACKING_REFERENCE, params=params, disturbances=disturbances)


def _series(result: Any, robot: int = 0, every: int = 20) -> dict[str, list[float]]:
    end = int(result.end_index[robot]) + 1
    s = result.states[robot, :end:every]
    return {"t": result.t[:end:every].tolist(), "phi": s[:, 4].tolist(),
            "v": s[:, 1].tolist(), "psi": s[:, 2].tolist(),
            "u_left": result.commands[robot, :end:every, 0].tolist(),
            "u_right": result.commands[robot, :end:every, 1].tolist()}


def _tracking(model: Plant, duration: float, progress: Callable[[str], None]):
    section = "Tracking (section V, Fig. 3-6)"
    claims: list[Claim] = []
    data: dict[str, Any] = {}
    paper = pub.TRACKING
    for label, kind in CONTROLLERS.items():
        progress(f"Muhammad et al. 2013: tracking, {label} controller")
        res = _run(model, kind, duration=duration)
        t, s = res.t, res.states[0]
        tilt = step_metrics(t, s[:, 4], target=0.0)
        vel = step_metrics(t, s[:, 1], target=5.0)
        yaw = step_metrics(t, s[:, 2], target=math.pi / 18)
        u0 = res.commands[0, 0]
        data[label] = {"status": res.status[0], "tilt": tilt.to_dict(),
                       "velocity": vel.to_dict(), "yaw": yaw.to_dict(),
                       "initial_torque": u0.tolist(), "series": _series(res)}
        for what, metrics, key in (("tilt", tilt, "tilt"), ("velocity", vel, "velocity"),
                                   ("orientation", yaw, "yaw")):
            claims.append(compare_number(
                f"{what} settling time (2 %), {label}", paper[f"{key}_settling_s"],
                metrics.settling_time_2, unit="s", rel_tol=SETTLING_RTOL, source=SOURCE_SIM,
                section=section))
            claims.append(compare_number(
                f"{what} overshoot, {label}", paper[f"{key}_overshoot_percent"],
                metrics.overshoot, unit="%", abs_tol=OVERSHOOT_ATOL, source=SOURCE_SIM,
                section=section,
                reason=("tilt starts at pi/6: overshoot = swing past 0 as % of pi/6"
                        if key == "tilt" else "")))
        claims.append(compare_number(
            f"largest initial wheel torque, {label}", paper["initial_torque_Nm"],
            float(np.max(np.abs(u0))), unit="N m", rel_tol=0.15, source=SOURCE_SIM,
            section=section, reason="magnitude; the paper's plot reads 'near -4 N m', 15 %"))
    higher = (np.max(np.abs(data["proposed"]["initial_torque"]))
              > np.max(np.abs(data["conventional"]["initial_torque"])))
    claims.append(compare_bool("proposed controller needs a higher starting torque", True,
                               bool(higher), source=SOURCE_SIM, section=section))
    return claims, data


def _doubled(model: Plant, duration: float, progress: Callable[[str], None]):
    section = "Doubled body mass and inertia (section V)"
    params = varied_params(model.param_vector(), mass_scale=2.0, inertia_scale=2.0, batch=1)
    data: dict[str, Any] = {}
    for label, kind in CONTROLLERS.items():
        progress(f"Muhammad et al. 2013: doubled mass, {label} controller")
        res = _run(model, kind, duration=duration, params=params)
        tilt = step_metrics(res.t[: res.end_index[0] + 1],
                            res.states[0, : res.end_index[0] + 1, 4], target=0.0)
        data[label] = {"status": res.status[0], "end_time": float(res.end_time[0]),
                       "tilt_settling_2": tilt.settling_time_2, "series": _series(res)}
    paper = pub.DOUBLED
    proposed, conventional = data["proposed"], data["conventional"]
    claims = [
        compare_bool("conventional controller fails to balance", paper["conventional_falls"],
                     conventional["status"] != "ok", source=SOURCE_SIM, section=section,
                     reason=f"status {conventional['status']} at "
                            f"{conventional['end_time']:.2f} s"),
        compare_bool("proposed controller balances", paper["proposed_balances"],
                     proposed["status"] == "ok", source=SOURCE_SIM, section=section),
        compare_bool("proposed controller's tilt settles in under 14 s", True,
                     proposed["tilt_settling_2"] is not None
                     and proposed["tilt_settling_2"] < paper["proposed_settling_max_s"],
                     source=SOURCE_SIM, section=section,
                     reason="2 % settling time " + format_number(proposed["tilt_settling_2"], "s")),
    ]
    return claims, data


PUSH_START = 5.0      # s: "while moving" -- at 5 s the robot runs at about 5 m/s
PUSH_DURATION = 0.5   # s: not stated in the paper; ASSUMED
PUSH_FORCES = (30.0, 60.0, 100.0, 150.0, 200.0, 300.0, 400.0, 600.0, 800.0)
PUSH_CASES = (  # (label, start s, duration s, height above the axle m or None for G)
    ("0.5 s at G", PUSH_START, 0.5, None),
    ("0.1 s at G", PUSH_START, 0.1, None),
    ("2 s at G", PUSH_START, 2.0, None),
    ("held at G", PUSH_START, 100.0, None),
    ("0.5 s at the top (2d)", PUSH_START, 0.5, "top"),
)


def _push(model: Plant, duration: float, quick: bool, progress: Callable[[str], None]):
    section = "30 N push while moving (section V)"
    d = model.params.com_height
    cases = PUSH_CASES[:2] if quick else PUSH_CASES
    runs = [(c, sign * f) for c in cases for sign in (1.0, -1.0) for f in PUSH_FORCES]
    batch = len(runs)
    disturbances = []
    for k, ((_, start, length, height), force) in enumerate(runs):
        magnitude = np.zeros(batch)
        magnitude[k] = force
        disturbances.append(force_pulse(start=start, duration=length, force=magnitude,
                                        on="body", height=None if height is None else 2 * d,
                                        com_height=d))
    data: dict[str, Any] = {"assumed": {"start_s": PUSH_START, "duration_s": PUSH_DURATION,
                                        "point": "body centre of mass, along the heading"},
                            "thresholds": {}}
    for label, kind in CONTROLLERS.items():
        progress(f"Muhammad et al. 2013: pushes, {label} controller ({batch} runs in one batch)")
        res = _run(model, kind, duration=duration, disturbances=tuple(disturbances),
                   batch=batch)
        fell = {k: res.status[k] != "ok" for k in range(batch)}
        thresholds = {}
        for case in cases:
            for sign, name in ((1.0, "forward"), (-1.0, "backward")):
                fallen = [abs(f) for k, (c, f) in enumerate(runs)
                          if c == case and np.sign(f) == sign and fell[k]]
                thresholds[f"{case[0]}, {name}"] = min(fallen) if fallen else None
        data["thresholds"][label] = thresholds
        k30 = runs.index((cases[0], 30.0))
        data[label] = {"status_30N": res.status[k30], "series": _series(res, k30)}
    conventional_falls = data["conventional"]["status_30N"] != "ok"
    proposed_ok = data["proposed"]["status_30N"] == "ok"
    tc = data["thresholds"]["conventional"]["0.5 s at G, forward"]
    tp = data["thresholds"]["proposed"]["0.5 s at G, forward"]
    claims = [
        compare_bool("conventional controller falls under the 30 N push",
                     pub.PUSH["conventional_falls"], conventional_falls,
                     source=SOURCE_SIM, section=section,
                     reason=(f"assumed 0.5 s at G from t = 5 s; with unlimited torque it first "
                             f"falls at {tc:g} N forward" if tc else
                             f"no tested force up to {fmt(max(PUSH_FORCES), 'N')} topples it")),
        compare_bool("proposed controller withstands the 30 N push",
                     pub.PUSH["proposed_withstands"], proposed_ok,
                     source=SOURCE_SIM, section=section,
                     reason=f"it first falls at {tp:g} N forward" if tp else ""),
        compare_bool("proposed controller is more robust to pushes than the conventional",
                     True,
                     # neither toppled by any tested force: no comparison to make
                     None if tp is None and tc is None else (tp or math.inf) > (tc or math.inf),
                     source=SOURCE_SIM, section=section,
                     reason="smallest toppling force, 0.5 s push at G: "
                            + ", ".join(f"{name} " + (f"none up to {fmt(max(PUSH_FORCES), 'N')}"
                                                      if f is None else fmt(f, "N"))
                                        for name, f in (("proposed", tp), ("conventional", tc)))),
    ]
    return claims, data


def compute(*, quick: bool = False,
            progress: Callable[[str], None] | None = None) -> StudyOutcome:
    """Run the study; ``quick`` shortens the simulations (for CI)."""
    progress = progress or (lambda _msg: None)
    model = load_model("muhammad2013")
    claims, model_rows = _model_claims(model)
    gain_claims, gains = _gain_claims(model)
    claims += gain_claims
    track, track_data = _tracking(model, 12.0 if quick else 20.0, progress)
    doubled, doubled_data = _doubled(model, 16.0 if quick else 30.0, progress)
    push, push_data = _push(model, 8.0 if quick else 12.0, quick, progress)
    claims += track + doubled + push
    notes = [
        "Both controllers run at 1 kHz (zero-order hold) on the nonlinear Kane's-method model "
        "with ideal state measurement and unlimited torque, as the paper simulates them.",
        "The proposed controller selects the nearest of the 14 premise points (plus their "
        "mirror images for negative tilt and tilt rate, which the paper omits).",
        "Tracking reference: x ramps at 5 m/s with v_d = 5 m/s, psi_d = pi/18, phi_d = 0 -- "
        "the consistent reading of 'track 5 m/s' with a state reference that includes x.",
        "Settling times use the 2 % band; the tilt overshoot is the swing past 0 as a percentage "
        "of the initial pi/6.",
        f"The paper does not say how long the 30 N push lasts or where it acts: we ASSUME "
        f"{PUSH_DURATION} s at the body's centre of mass from t = {PUSH_START} s, and report "
        "the smallest toppling force for other durations and a push at the top of the body "
        "(twice the centre-of-mass height) in results.json (thresholds).",
        "Printed gains K11/K12 and N11/N12 follow from the misprinted B11/B12; printed N4 and "
        "N6 phi' entries are copies of the K entries (eq. 21 gives 3.159 and 3.411).",
    ]
    summary = ("Our Kane's-method model reproduces the printed sector models and gains; the "
               "gain-scheduled and conventional controllers are then simulated as in section V.")
    return StudyOutcome(summary=summary, claims=claims,
                        findings=_findings(claims, track_data, doubled_data, push_data),
                        data={"models": model_rows, "gains": gains, "tracking": track_data,
                              "doubled": doubled_data, "push": push_data},
                        notes=notes)


def _findings(claims: list[Claim], track: dict, doubled: dict, push: dict) -> list[str]:
    """The four findings that matter, in words, from the computed claims and runs."""

    by = {c.claim: c for c in claims}
    matrices = [c for c in claims if c.entries]
    held = [c for c in matrices if c.reproduced]
    entries = sum(len(c.entries) - c.uncounted for c in held)
    misprints = [c for c in matrices if not c.reproduced]
    p = track["proposed"]
    tilt_os = by["tilt overshoot, proposed"]
    vel_os = by["velocity overshoot, proposed"]
    tilt_ts = by["tilt settling time (2 %), proposed"]
    vel_ts = by["velocity settling time (2 %), proposed"]
    tc = push["thresholds"]["conventional"].get("0.5 s at G, forward")
    tp = push["thresholds"]["proposed"].get("0.5 s at G, forward")
    conv = doubled["conventional"]
    return [
        f"The printed sector models and gains reproduce from our Kane's-method model: "
        f"{len(held)} of {len(matrices)} printed tables hold entry by entry ({entries} "
        "numbers to 4 digits).",
        "Misprints found: " + "; ".join(c.claim.replace(" as printed", "") for c in misprints)
        + ".",
        f"Tracking (proposed controller): tilt overshoot {fmt(tilt_os.ours, '%')} (paper "
        f"12.8 %), tilt settles in {fmt(tilt_ts.ours, 's')} (paper 8.5 s); velocity overshoot "
        f"{fmt(vel_os.ours, '%')} (paper 25.9 %), settles in {fmt(vel_ts.ours, 's')} (paper "
        f"10.5 s); status {p['status']}.",
        "Doubled body mass and inertia: the conventional controller "
        + (f"falls at {fmt(conv['end_time'], 's')}" if conv["status"] != "ok" else "stays up")
        + f", the scheduled one settles in {fmt(doubled['proposed']['tilt_settling_2'], 's')} "
        "(paper: under 14 s), as published.",
        "The 30 N push topples neither controller with unlimited torque (not reproduced for "
        f"the conventional one): the smallest toppling force of a 0.5 s push at G is "
        f"{fmt(tc, 'N') if tc else 'above ' + fmt(max(PUSH_FORCES), 'N')} (conventional) and "
        f"{fmt(tp, 'N') if tp else 'above ' + fmt(max(PUSH_FORCES), 'N')} (scheduled).",
    ]


def plot(outcome: StudyOutcome, folder: Path) -> list[tuple[str, str]]:
    """The paper's figures regenerated, the paper's numbers drawn on them: tracking, doubled
    mass, push, toppling forces."""
    from twipkit.report.study_plots import bar_figure, panels_figure

    figures = []
    tr = outcome.data["tracking"]
    paper = pub.TRACKING

    def lines(data: dict[str, Any], key: str, scale: float = 1.0):
        return [(data[label]["series"]["t"], np.asarray(data[label]["series"][key]) * scale,
                 label) for label in CONTROLLERS]

    deg = 180 / math.pi
    phi0 = X0[4] * deg
    panels_figure(folder / "tracking.png", title="Tracking: v_d = 5 m/s, psi_d = 10 deg, "
                  "phi_0 = 30 deg (cf. the paper's Fig. 3-6)",
                  note="torques drawn in the paper's sign convention (ours x -1: the paper's "
                       "positive torque tilts the body forward)",
                  panels=[
                      {"ylabel": "tilt phi (deg)", "lines": lines(tr, "phi", deg), "hline": 0,
                       "paper_hlines": [(-paper["tilt_overshoot_percent"] / 100 * phi0,
                                         f"overshoot {paper['tilt_overshoot_percent']} %")],
                       "paper_vlines": [(paper["tilt_settling_s"],
                                         f"settles {paper['tilt_settling_s']} s (2 %)")],
                       "ylim": (-8, 32)},
                      {"ylabel": "velocity v (m/s)", "lines": lines(tr, "v"), "hline": 5,
                       "paper_hlines": [(5.0 * (1 + paper["velocity_overshoot_percent"] / 100),
                                         f"overshoot {paper['velocity_overshoot_percent']} %")],
                       "paper_vlines": [(paper["velocity_settling_s"],
                                         f"settles {paper['velocity_settling_s']} s")]},
                      {"ylabel": "orientation psi (deg)", "lines": lines(tr, "psi", deg),
                       "hline": 10, "paper_vlines": [(paper["yaw_settling_s"],
                                                      f"settles {paper['yaw_settling_s']} s")],
                       "xlim": (0, 6)},
                      {"ylabel": "wheel torque, paper's sign (N m)", "xlim": (0, 6),
                       "lines": [(tr[c]["series"]["t"], -np.asarray(tr[c]["series"][w]),
                                  f"{c} {w[2:]}", {"linestyle": "-" if w == "u_left" else "--"})
                                 for c in CONTROLLERS for w in ("u_left", "u_right")],
                       "paper_points": [(0.0, -paper["initial_torque_Nm"],
                                         f"start near -{paper['initial_torque_Nm']:g} N m")]},
                  ])
    figures.append(("tracking.png", "Tracking with the paper's values drawn in red: the tilt "
                    "overshoot and settling time, the velocity overshoot and settling time, "
                    "the yaw settling time and the starting torque"))
    db = outcome.data["doubled"]
    panels_figure(folder / "doubled_mass.png", title="Doubled body mass and inertia",
                  panels=[{"ylabel": "tilt phi (deg)", "lines": lines(db, "phi", deg),
                           "hline": 0, "ylim": (-60, 60),
                           "paper_vlines": [(pub.DOUBLED["proposed_settling_max_s"],
                                             "proposed settles before 14 s")]},
                          {"ylabel": "velocity v (m/s)", "lines": lines(db, "v"), "hline": 5,
                           "ylim": (-5, 15)}])
    figures.append(("doubled_mass.png", "Doubled body mass and inertia: the conventional "
                    "controller falls (its line ends), the scheduled one settles before the "
                    "paper's 14 s"))
    pu = outcome.data["push"]
    panels_figure(folder / "push.png", title="30 N push at G for 0.5 s from t = 5 s (ASSUMED "
                  "duration and point)",
                  panels=[{"ylabel": "tilt phi (deg)", "lines": lines(pu, "phi", deg),
                           "hline": 0, "paper_vlines": [(PUSH_START, "30 N push")]},
                          {"ylabel": "velocity v (m/s)", "lines": lines(pu, "v"), "hline": 5}])
    figures.append(("push.png", "The 30 N push (assumed 0.5 s at the centre of mass): the "
                    "paper has the conventional controller fall; here both stay up"))
    cats = list(pu["thresholds"]["proposed"])
    bar_figure(folder / "push_thresholds.png",
               title="Smallest toppling force (of 30-800 N tried)",
               note="missing bar: no force tried toppled it", categories=cats,
               groups={label: [pu["thresholds"][label][c] or np.nan for c in cats]
                       for label in CONTROLLERS}, ylabel="force (N, log scale)",
               paper_hlines=[(pub.PUSH["force_N"], "30 N topples the conventional")],
               yscale="log", annotate=True)
    figures.append(("push_thresholds.png",
                    "Smallest force that topples each controller, by push duration, direction "
                    "and point of application, against the paper's 30 N"))
    return figures
