"""``twip motor``, ``twip assess``, ``twip identify`` and the derived figures of ``twip robot
show``: thin wrappers that parse, call :mod:`twipkit.identify`, print and write.

Registered in :mod:`twipkit.cli`, which turns every TwipError into one line and exit 2.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import typer

from twipkit.errors import ConfigError

__all__ = ["motor", "parse_quantity", "print_derived"]

# suffix -> factor to SI, per kind of quantity; a bare number is SI
_SUFFIXES: dict[str, dict[str, float]] = {
    "speed": {"rpm": 2 * math.pi / 60, "rad/s": 1.0},
    "torque": {"mNm": 1e-3, "Nm": 1.0, "kgcm": 9.80665e-2, "ozin": 7.0615518e-3},
    "current": {"mA": 1e-3, "A": 1.0},
    "voltage": {"V": 1.0},
    "resistance": {"ohm": 1.0},
    "inertia": {"gcm2": 1e-7, "kgm2": 1.0},
}


def parse_quantity(text: str | None, *, kind: str, option: str) -> float | None:
    """A number in SI units, or with one of the suffixes of its kind (``6118rpm``,
    ``2.5kgcm``, ``80mA``, ``12gcm2``); None stays None."""
    if text is None:
        return None
    raw = text.strip().replace(" ", "")
    scale = 1.0
    for suffix, factor in sorted(_SUFFIXES[kind].items(), key=lambda kv: -len(kv[0])):
        if raw.endswith(suffix):
            raw, scale = raw[: -len(suffix)], factor
            break
    try:
        value = float(raw) * scale
    except ValueError:
        units = ", ".join(_SUFFIXES[kind])
        raise ConfigError(f"{option}: expected a number in SI units or with a suffix ({units}); "
                          f"got {text!r}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{option}: expected a finite number; got {text!r}")
    return value


def motor(
    voltage: str = typer.Option(..., "--voltage", help="Rated voltage, V."),
    no_load_speed: str = typer.Option(..., "--no-load-speed",
                                      help="No-load speed: rad/s, or with rpm suffix."),
    stall_torque: str = typer.Option(..., "--stall-torque",
                                     help="Stall torque: N m, or with mNm, kgcm, ozin suffix."),
    gear_ratio: float = typer.Option(..., "--gear-ratio", help="Motor turns per wheel turn."),
    side: str = typer.Option(..., "--side", help="Where speed and torque are quoted: gearbox "
                                                 "(output shaft) or motor."),
    stall_current: str | None = typer.Option(None, "--stall-current", help="A (or mA)."),
    resistance: str | None = typer.Option(None, "--resistance",
                                          help="Measured terminal resistance, ohm."),
    no_load_current: str = typer.Option("0", "--no-load-current", help="A (or mA)."),
    rotor_inertia: str | None = typer.Option(None, "--rotor-inertia",
                                             help="kg m^2, or with gcm2 suffix."),
    voltage_limit: str | None = typer.Option(None, "--voltage-limit",
                                             help="Most the drive applies (battery), V; "
                                                  "default: the rated voltage."),
    out: Path | None = typer.Option(None, "--out", help="Write the motor table here too."),
) -> None:
    """Turn a gear motor's data sheet into the robot file's motor table.

    Checks that the torque constant (stall torque / stall current) and the back-EMF
    constant (voltage / no-load speed) agree in SI units, which catches a torque or speed
    taken on the wrong side of the gearbox or in the wrong unit.

    Example: twip motor --voltage 12 --no-load-speed 251rpm --stall-torque 0.85
    --stall-current 2.1 --gear-ratio 30 --side gearbox
    """
    from twipkit.identify.motor import MotorDatasheet, motor_from_datasheet, motor_toml

    sheet = MotorDatasheet(
        rated_voltage=parse_quantity(voltage, kind="voltage", option="--voltage"),
        no_load_speed=parse_quantity(no_load_speed, kind="speed", option="--no-load-speed"),
        stall_torque=parse_quantity(stall_torque, kind="torque", option="--stall-torque"),
        stall_current=parse_quantity(stall_current, kind="current", option="--stall-current"),
        gear_ratio=gear_ratio, side=side,
        resistance=parse_quantity(resistance, kind="resistance", option="--resistance"),
        no_load_current=parse_quantity(no_load_current, kind="current",
                                       option="--no-load-current"),
        rotor_inertia=parse_quantity(rotor_inertia, kind="inertia", option="--rotor-inertia"),
        voltage_limit=parse_quantity(voltage_limit, kind="voltage", option="--voltage-limit"))
    fit = motor_from_datasheet(sheet)
    text = motor_toml(fit)
    sys.stdout.write(text)
    for warning in fit.warnings:
        sys.stderr.write(f"warning: {warning}\n")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")


def print_derived(robot: Any, console: Any) -> dict[str, Any]:
    """Print the figures a builder checks first (``twip robot show``); returns them."""
    from twipkit.identify.figures import derived_figures

    fig = derived_figures(robot)
    rate = fig["loop_rate"]
    lines = [f"open-loop unstable pole {fig['unstable_pole']:.4g} 1/s: fall time constant "
             f"{fig['fall_time_constant'] * 1e3:.4g} ms",
             f"control loop rate: at least {rate['minimum_hz']:.0f} Hz, recommended "
             f"{rate['recommended_hz']:.0f} Hz ({rate['rule']})"]
    if "wheel_stall_torque" in fig:
        lines.append(f"at the wheel at {robot.motor.voltage_limit:g} V: stall torque "
                     f"{fig['wheel_stall_torque']:.4g} N m per wheel")
    if "wheel_no_load_speed" in fig:
        lines.append(f"no-load wheel speed {fig['wheel_no_load_speed']:.4g} rad/s = "
                     f"{fig['top_ground_speed']:.4g} m/s on the ground (no load, no "
                     "friction; twip assess gives the real top speed)")
    if robot.motor is None:
        lines.append("no [motor] table: the inputs are wheel torques, so stall torque and top "
                     "speed depend on your actuator (twip motor derives the table)")
    for line in lines:
        console.print(line, markup=False, highlight=False)
    return fig


def derived_json(robot: Any) -> dict[str, Any]:
    """The derived figures, JSON-ready (``twip robot show --format json``)."""
    from twipkit.identify.figures import derived_figures

    return json.loads(json.dumps(derived_figures(robot)))


def assess(
    robot: str = typer.Argument(..., help="Preset name or path to a robot TOML."),
    controller: Path | None = typer.Option(None, "--controller", help="A scenario TOML whose "
                                           "[controller] (kind, rate, options) is assessed; "
                                           "default: twipkit's LQR at the recommended rate."),
    torque_limit: float | None = typer.Option(None, "--torque-limit",
                                              help="N m per wheel (torque-input robots)."),
    push_height: float | None = typer.Option(None, "--push-height",
                                             help="m above the axle (default 2 x com_height)."),
    position_resolution: float = typer.Option(1e-3, "--position-resolution",
                                              help="m, for the encoder resolution needed."),
    out: Path | None = typer.Option(None, "--out", help="Write datasheet.md, .json, .png "
                                                        "here."),
    fmt: str = typer.Option("table", "--format", help="table or json (stdout)"),
) -> None:
    """A one-page feasibility datasheet: fall time, loop rate, recoverable tilt and rate,
    push, top speed, slope, sensor needs (engine runs, not linear bounds).

    Example: twip assess arduino_pd --out datasheet/
    """
    from twipkit.identify.assess import assess as run_assess
    from twipkit.io import atomic_directory

    if fmt not in ("table", "json"):
        raise ConfigError(f"--format: expected 'table' or 'json'; got {fmt!r}")
    config = None
    if controller is not None:
        from twipkit.sim.scenario import load_scenario

        sc = load_scenario(controller)
        config = {"kind": sc.controller["kind"], "rate_hz": 1.0 / sc.dt,
                  "options": dict(sc.controller["options"])}
    sheet = run_assess(robot, controller=config, torque_limit=torque_limit,
                       push_height=push_height, position_resolution=position_resolution)
    if out is not None:
        from twipkit.report.identify_plots import save_datasheet_plot

        with atomic_directory(out) as tmp:
            (tmp / "datasheet.md").write_text(sheet.markdown(), encoding="utf-8")
            (tmp / "datasheet.json").write_text(json.dumps(sheet.to_dict(), indent=2) + "\n",
                                                encoding="utf-8")
            save_datasheet_plot(sheet, tmp / "datasheet.png")
    if fmt == "json":
        sys.stdout.write(json.dumps(sheet.to_dict(), indent=2) + "\n")
    else:
        sys.stdout.write(sheet.markdown())


def identify(
    log: Path | None = typer.Argument(None, help="The log CSV (its sidecar TOML beside it)."),
    robot: str | None = typer.Option(None, "--robot", help="Start robot: preset or TOML."),
    free: str | None = typer.Option(None, "--free", help="Comma-separated parameters to fit "
                                    "(mass, com_height, inertia_pitch, torque_constant, ...)."),
    out: Path = typer.Option(..., "--out", help="Folder for the results."),
    plan: str | None = typer.Option(None, "--plan", help="Design an excitation experiment "
                                    "for this robot (preset or TOML) instead of fitting."),
    segment: float | None = typer.Option(None, "--segment", help="Multiple-shooting segment "
                                         "length, s (default 2 / unstable pole)."),
    holdout: float = typer.Option(0.25, "--holdout", help="Fraction of the log held out."),
    duration: float = typer.Option(30.0, "--duration", help="With --plan: experiment "
                                   "length, s."),
    spin_down: bool = typer.Option(False, "--spin-down", help="LOG is a free-wheel "
                                   "spin-down (robot held, wheels off the ground; command 0 "
                                   "= terminals open): fit each wheel's inertia, viscous and "
                                   "Coulomb friction (no --free)."),
) -> None:
    """Fit a robot's physical parameters to a log (output error, multiple shooting), or with
    --plan design the excitation experiment to record, or with --spin-down fit the wheels'
    friction and inertia to a spin-down log.

    Example: twip identify run.csv --robot my_robot.toml --free mass,com_height --out fit/

    Example: twip identify --plan my_robot.toml --out experiment/

    Example: twip identify spin.csv --robot my_robot.toml --spin-down --out friction/
    """
    from twipkit.io import atomic_directory

    if spin_down:
        if plan is not None or free is not None or log is None or robot is None:
            raise ConfigError("twip identify --spin-down needs LOG.csv and --robot START.toml "
                              "(and neither --free nor --plan)")
        from twipkit.identify.log import read_log
        from twipkit.identify.report import write_spin_down
        from twipkit.identify.spindown import fit_spin_down
        from twipkit.params import load_params

        recorded = read_log(log)
        start = load_params(robot)
        recorded.plant_input(start.input_unit)     # a command unit that does not fit: now
        recorded.sample_period()
        found = fit_spin_down(recorded, start)
        with atomic_directory(out) as tmp:
            write_spin_down(found, tmp, log_name=log.name)
        sys.stdout.write(found.summary() + f"\nwritten to {out} (robot.toml, spin_down.md, "
                         "spin_down.json)\n")
        return

    if plan is not None:
        if log is not None:
            raise ConfigError("give a LOG to fit or --plan ROBOT to design an experiment, not "
                              "both")
        from twipkit.identify.plan import plan_experiment, write_plan
        from twipkit.params import load_params

        robot_p = load_params(plan)
        names = None
        if free is not None:
            from twipkit.identify.fit import parse_free

            names = parse_free(free, robot=robot_p)
        experiment = plan_experiment(robot_p, duration=duration, free=names)
        with atomic_directory(out) as tmp:
            write_plan(experiment, tmp)
        sys.stdout.write(experiment.summary() + f"\nwritten to {out}\n")
        return
    if log is None or robot is None or free is None:
        raise ConfigError("twip identify needs LOG.csv, --robot START.toml and --free "
                          "NAMES (or --plan ROBOT.toml)")
    from twipkit.identify.fit import fit_log, parse_free
    from twipkit.identify.log import read_log
    from twipkit.identify.report import write_fit
    from twipkit.params import load_params

    recorded = read_log(log)
    start = load_params(robot)
    names = parse_free(free, robot=start, log=recorded)
    recorded.plant_input(start.input_unit)     # a command unit that does not fit: now
    recorded.sample_period()
    fit = fit_log(recorded, start, names, segment=segment, holdout=holdout)
    with atomic_directory(out) as tmp:
        write_fit(fit, tmp, log_name=log.name)
    for name in fit.free:
        flag = "  POORLY DETERMINED" if name in fit.poorly_determined else ""
        sys.stdout.write(f"{name} = {fit.values[name]:.6g} +/- {fit.std[name]:.2g} "
                         f"(start {fit.start[name]:.6g}){flag}\n")
    sys.stdout.write(f"written to {out} (robot.toml, report.md, report.json, fit.png)\n")
