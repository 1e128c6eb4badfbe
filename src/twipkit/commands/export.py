"""``twip export ...``: a design handed to other tools (``twip export firmware``).

Registered in :mod:`twipkit.cli` as the ``export`` command group; each subcommand is a
function here, wrapped by the CLI's error handler (a TwipError is one line and exit code 2).
"""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["export_app", "firmware_command"]

export_app = typer.Typer(help="Export a design to other tools: C / Arduino firmware.",
                         no_args_is_help=True)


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
