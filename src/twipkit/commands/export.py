"""``twip export mjcf``: a robot as a MuJoCo model (:mod:`twipkit.export.mjcf`);
``twip export firmware``: a scenario's controller and estimator as C / Arduino firmware
(:mod:`twipkit.export.firmware`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

__all__ = ["export_app", "firmware_command", "register"]

export_app = typer.Typer(help="Export a robot or a design to other tools: MuJoCo, C / Arduino "
                         "firmware.", no_args_is_help=True)


def register(app: typer.Typer, cli_errors: Callable[[Any], Any], out: Any) -> None:
    """Add ``twip export ...`` to ``app``; ``cli_errors`` turns a TwipError into exit 2."""

    @export_app.command("mjcf")
    @cli_errors
    def mjcf_command(
        robot: str = typer.Argument(..., help="Preset name or path to a robot TOML."),
        out_file: Path = typer.Option(..., "--out", help="MJCF file to write (.xml)."),
        timestep: float = typer.Option(0.0001, "--timestep", help="MuJoCo timestep, s."),
    ) -> None:
        """Write a MuJoCo model (MJCF) of a robot: body, wheels rolling on the ground,
        motors as actuators, the slope.

        Example: twip export mjcf muhammad2013 --out robot.xml
        """
        from twipkit.export.mjcf import MjcfOptions, write_mjcf

        options = MjcfOptions(timestep=timestep, solref=(2 * timestep, 1.0))
        path = write_mjcf(robot, out_file, options=options)
        out.print(f"wrote {path} (MuJoCo model of robot {robot}; load it with "
                  f"mujoco.MjModel.from_xml_path)", markup=False)

    export_app.command("firmware")(cli_errors(firmware_command))
    app.add_typer(export_app, name="export")


def firmware_command(
    scenario: Path = typer.Argument(..., help="Scenario TOML file (see examples/)."),
    out: Path = typer.Option(..., "--out", help="Output folder (replaced whole; must not be "
                             "a file)."),
    target: str = typer.Option("c", "--target", help="c: the C99 library; arduino: the "
                               "library plus an Arduino UNO sketch (MPU-6050, encoders, "
                               "H-bridges), its README and telemetry sidecar."),
    precision: str = typer.Option("float", "--precision", help="float or double (twip_real);"
                                  " an ATmega328P has 32-bit doubles: use float there."),
    measure: bool = typer.Option(True, "--measure/--no-measure", help="Build for the "
                                 "ATmega328P and report flash, RAM and cycles per step "
                                 "(needs gcc-avr, avr-libc and simavr)."),
) -> None:
    """Generate C firmware of a scenario's controller and estimator at its rate.

    Example: twip export firmware examples/arduino_pd.toml --out fw/ --target arduino
    """
    from rich.console import Console

    from twipkit.export.firmware import export_firmware

    report = export_firmware(scenario, out, target=target, precision=precision,
                             measure=measure)
    console = Console(soft_wrap=True)
    console.print(f"{report['title']}: {report['controller']}, estimator "
                  f"{report['estimator']}, {1.0 / report['dt']:g} Hz, {precision}; wrote "
                  f"{out}/ ({', '.join(report['files'])})", markup=False, highlight=False)
    budget = report.get("budget")
    if budget:
        for line in budget["lines"]:
            console.print(line, markup=False, highlight=False)
