"""``twip animate RUN_DIR --out run.gif``: animate a result folder of ``twip simulate``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

__all__ = ["register"]


def register(app: typer.Typer, cli_errors: Callable[[Any], Any], out: Any) -> None:
    """Add ``twip animate`` to ``app``; ``cli_errors`` turns a TwipError into exit 2."""

    @app.command("animate")
    @cli_errors
    def animate_command(
        run_dir: Path = typer.Argument(..., help="Result folder of twip simulate."),
        out_file: Path = typer.Option(..., "--out", help="Animation to write: .gif or .mp4."),
        fps: float = typer.Option(20.0, "--fps", help="Frames per second."),
        speed: float = typer.Option(1.0, "--speed", help="Simulated seconds per second of "
                                    "animation."),
        dpi: int = typer.Option(80, "--dpi", help="Resolution: 10 x 6 inch frames (wider "
                                "with side-by-side views) at this many dots per inch."),
        robots: str = typer.Option("0", "--robots", "--robot", help="A batch's robots to "
                                   "draw: one index (3), a list (0,5,7) or all. Up to 4 get "
                                   "side views side by side, more are overlaid on one axle; "
                                   "each is labelled in the top view and the tilt plot. A "
                                   "result folder keeps a batch's first 64 robots."),
    ) -> None:
        """Animate a run: side view (tilt, wheels, command arrow), top view (path, heading,
        course) and the tilt/command plots with a time cursor.

        Example: twip animate run/ --out run.gif --robots 0,5,7
        """
        from twipkit.report.animation import animate, animation_data_from_run, select_robots

        data = animation_data_from_run(run_dir)
        picked = select_robots(robots, data)          # bad input: before any work
        path = animate(data, out_file, robots=picked, fps=fps, speed=speed, dpi=dpi)
        out.print(f"wrote {path}", markup=False)
