"""``twip export mjcf``: write a robot as a MuJoCo model (:mod:`twipkit.export.mjcf`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

__all__ = ["export_app", "register"]

export_app = typer.Typer(help="Export a robot to other tools (MuJoCo).", no_args_is_help=True)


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

    app.add_typer(export_app, name="export")
