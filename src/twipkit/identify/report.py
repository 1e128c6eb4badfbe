"""Writing what ``twip identify`` found: the fitted robot TOML, the identifiability report
(markdown and JSON). Plots are drawn by :mod:`twipkit.report.identify_plots`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.params import RobotParams

__all__ = ["report_markdown", "robot_toml", "write_fit", "write_spin_down"]


def _value(v: Any) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[\n" + "".join(f"  {_value(x)},\n" for x in v) + "]"
    return repr(float(v))


def robot_toml(robot: RobotParams, *, header: str = "") -> str:
    """A robot file (the schema of ``twip robot show``) for ``robot``, loadable by
    :func:`twipkit.params.load_params`."""
    sections: dict[str, list[str]] = {"robot": []}
    for name, value, unit in robot.table():
        section, key = name.split(".", 1) if "." in name else ("robot", name)
        if section == "ground" and value == 0.0:
            continue
        comment = f"   # {unit}" if unit else ""
        sections.setdefault(section, []).append(f"{key} = {_value(value)}{comment}")
    if robot.notes:
        sections["robot"].append(f"notes = {_value(list(robot.notes))}")
    lines = [f"# {line}" for line in header.splitlines()]
    for section, rows in sections.items():
        lines += ["", f"[{section}]", *rows]
    return "\n".join(lines).lstrip("\n") + "\n"


def report_markdown(fit: Any, *, log_name: str, plots: list[str]) -> str:
    """The identifiability report as markdown."""
    rep = fit.report()
    lines = [f"# Identification of {fit.robot.name} from {log_name}", "",
             f"Method: {rep['method']}; {fit.n_segments} fitted segments, "
             f"{fit.n_holdout_segments} held out. Solver: scipy least_squares (trf), "
             f"{rep['solver']['message']}", "",
             "| parameter | start | fitted | std error | relative | unit |",
             "|---|---|---|---|---|---|"]
    for name, p in rep["parameters"].items():
        rel = "n/a" if p["relative_std"] is None else f"{p['relative_std']:.2%}"
        lines.append(f"| {name} | {p['start']:.5g} | {p['value']:.5g} | {p['std']:.3g} | "
                     f"{rel} | {p['unit']} |")
    lines += ["", "## What the experiment cannot separate", ""]
    if fit.poorly_determined:
        for name, why in fit.poorly_determined.items():
            lines.append(f"- **{name}** is poorly determined: {why}.")
    else:
        lines.append("Every fitted parameter is determined to within "
                     "5 % (relative standard error) and no pair is correlated beyond 0.95.")
    weakest = sorted(fit.weakest_direction.items(), key=lambda kv: -abs(kv[1]))
    lines += ["", "Least determined combination (unit vector of scaled parameters): " +
              ", ".join(f"{v:+.2f} {n}" for n, v in weakest[:4] if abs(v) > 0.05), "",
              "## Correlations", "", "| | " + " | ".join(fit.free) + " |",
              "|---|" + "---|" * len(fit.free)]
    for i, name in enumerate(fit.free):
        lines.append(f"| {name} | " + " | ".join(f"{c:+.2f}" for c in fit.correlation[i])
                     + " |")
    lines += ["", "## Fit and held-out prediction (RMS, SI units)", "",
              "| reading | noise | fit | held out (fitted robot) | held out (start robot) |",
              "|---|---|---|---|---|"]
    for k in fit.sigma:
        hold = fit.rms_holdout.get(k, float("nan"))
        hold0 = fit.rms_holdout_start.get(k, float("nan"))
        lines.append(f"| {k} | {fit.sigma[k]:.3g} | {fit.rms_fit[k]:.3g} | {hold:.3g} | "
                     f"{hold0:.3g} |")
    lines += ["", "The held-out segments start from their own fitted initial states (the "
              "physical parameters fixed), so they test the dynamics over segment-long "
              f"horizons ({fit.segment:g} s).", ""]
    lines += [f"![{p}]({p})" for p in plots]
    lines += ["", "The fitted robot file is `robot.toml` (use it with `twip design`).", ""]
    return "\n".join(lines)


def write_fit(fit: Any, folder: Path, *, log_name: str) -> list[Path]:
    """Write ``robot.toml``, ``report.json``, ``report.md`` and ``fit.png`` into ``folder``."""
    from twipkit.report.identify_plots import save_fit_plots

    folder = Path(folder)
    header = (f"Identified by twip identify from {log_name}; free: {', '.join(fit.free)}."
              "\nFitted values +/- standard errors: " +
              ", ".join(f"{n} {fit.values[n]:.5g} +/- {fit.std[n]:.2g}" for n in fit.free))
    paths = [folder / "robot.toml", folder / "report.json", folder / "report.md"]
    paths[0].write_text(robot_toml(fit.robot, header=header), encoding="utf-8")
    paths[1].write_text(json.dumps(_jsonable(fit.report()), indent=2) + "\n",
                        encoding="utf-8")
    plot = fit.plot
    plots = save_fit_plots(plot["t"], plot["measured"], plot["predicted"], plot["split"],
                           folder)
    paths[2].write_text(report_markdown(fit, log_name=log_name,
                                        plots=[p.name for p in plots]), encoding="utf-8")
    return paths + plots


def write_spin_down(found: Any, folder: Path, *, log_name: str) -> list[Path]:
    """Write ``robot.toml``, ``spin_down.json`` and ``spin_down.md`` (a spin-down fit,
    :mod:`twipkit.identify.spindown`) into ``folder``."""
    folder = Path(folder)
    header = (f"Friction and rotor inertia from the spin-down {log_name} (twip identify "
              "--spin-down):\n" + found.summary())
    paths = [folder / "robot.toml", folder / "spin_down.json", folder / "spin_down.md"]
    paths[0].write_text(robot_toml(found.robot, header=header), encoding="utf-8")
    paths[1].write_text(json.dumps(_jsonable(found.report()), indent=2) + "\n",
                        encoding="utf-8")
    lines = [f"# Spin-down of {found.robot.name} from {log_name}", "",
             "Model (each wheel, body held, wheels off the ground):", "",
             "    J w' = tau - b w - c sign(w),   J = J_s + N^2 J_r", "",
             "tau: the motor torque while driven (twipkit's motor law), 0 while the terminals "
             "are open. Fitted by scipy least_squares on the encoder angles; each standard error "
             "the larger of the white-noise one and a Newey-West one (robust to the "
             "quantisation error's correlation).", "",
             "| wheel | J (kg m^2) | b (N m s/rad) | c (N m) | rotor J_r (kg m^2) | rms (rad) |",
             "|---|---|---|---|---|---|"]
    for key, w in found.wheels.items():
        sd = w["std"]
        rotor = (f"{w['rotor_inertia']:.4g} +/- {w['rotor_inertia_std']:.2g}"
                 if "rotor_inertia" in w else "n/a")
        lines.append(f"| {key} | {w['inertia']:.5g} +/- {sd['inertia']:.2g} | "
                     f"{w['viscous']:.4g} +/- {sd['viscous']:.2g} | {w['coulomb']:.4g} +/- "
                     f"{sd['coulomb']:.2g} | {rotor} | {w['rms']:.3g} |")
    lines += ["", "`robot.toml` gets the mean viscous friction as `[friction] body_wheel` and "
              "the mean rotor inertia; twipkit's plant has no Coulomb friction, so `c` is "
              "reported only (a large `c` against `b w` at the speeds the robot runs says "
              "the viscous model is an approximation).", ""]
    zero = [f"{key}: {n}" for key, w in found.wheels.items()
            for n in w.get("consistent_with_zero", [])]
    if zero:
        lines += ["Consistent with none (value below twice its standard error): "
                  + ", ".join(zero) + ".", ""]
    if found.poorly_determined:
        lines += ["## Poorly determined", ""] + [f"- **{k}**: {v}." for k, v in
                                                 found.poorly_determined.items()] + [""]
    paths[2].write_text("\n".join(lines), encoding="utf-8")
    return paths


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
