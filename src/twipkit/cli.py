"""The ``twip`` command line: parse arguments, call the library, print, return an exit code.

Every :class:`~twipkit.errors.TwipError` becomes one line on stderr and exit code 2.
"""

from __future__ import annotations

import functools
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from twipkit.errors import ConfigError, TwipError
from twipkit.names import STATE_NAMES

app = typer.Typer(
    help="twipkit: two-wheeled inverted pendulum robots, from physics to a verified controller.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
robot_app = typer.Typer(help="Inspect robot parameter sets.", no_args_is_help=True)
app.add_typer(robot_app, name="robot")

_out = Console(soft_wrap=True)
_err = Console(stderr=True, soft_wrap=True)

F = TypeVar("F", bound=Callable[..., Any])


def _cli_errors(func: F) -> F:
    """Turn a TwipError into one line and exit code 2; Ctrl-C into exit code 130."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except TwipError as exc:
            _err.print(f"error: {exc}", markup=False, highlight=False)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            _err.print("interrupted", markup=False)
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]


# ----------------------------------------------------------------------------- parsing
def parse_value(text: str, *, what: str) -> float:
    """A number in SI units; a ``deg`` suffix converts degrees to radians."""
    raw = text.strip()
    scale = 1.0
    if raw.endswith("deg"):
        raw, scale = raw[:-3].strip(), math.pi / 180
    try:
        value = float(raw) * scale
    except ValueError:
        raise ConfigError(f"{what}: expected a number (optionally with a deg suffix); got "
                          f"{text!r}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{what}: expected a finite number; got {text!r}")
    return value


def parse_assignments(text: str | None, *, option: str,
                      allowed: tuple[str, ...] = STATE_NAMES) -> dict[str, float]:
    """``"phi=10deg,phi_dot=6"`` -> ``{"phi": 0.1745, "phi_dot": 6.0}``; names checked."""
    if not text:
        return {}
    out: dict[str, float] = {}
    for item in text.split(","):
        if not item.strip():
            continue
        if "=" not in item:
            raise ConfigError(f"{option}: expected NAME=VALUE pairs separated by commas; got "
                              f"{item.strip()!r}")
        name, value = (s.strip() for s in item.split("=", 1))
        if name not in allowed:
            raise ConfigError(f"{option}: unknown name {name!r}; expected one of "
                              f"{', '.join(allowed)}")
        out[name] = parse_value(value, what=f"{option} {name}")
    return out


def parse_poles(text: str) -> list[complex]:
    """``"-0.4+0.5458j,-0.4-0.5458j,-4"`` -> complex poles (rad/s)."""
    poles = []
    for item in text.split(","):
        item = item.strip().replace("i", "j")
        if not item:
            continue
        try:
            poles.append(complex(item))
        except ValueError:
            raise ConfigError(f"--poles: expected comma-separated numbers such as "
                              f"-0.4+0.5458j; got {item!r}") from None
    return poles


def _format_option(fmt: str) -> str:
    if fmt not in ("table", "json"):
        raise ConfigError(f"--format: expected 'table' or 'json'; got {fmt!r}")
    return fmt


def _matrix_table(title: str, rows: list[str], cols: list[str], M: np.ndarray) -> Table:
    table = Table(title=title, show_lines=False)
    table.add_column("")
    for c in cols:
        table.add_column(c, justify="right")
    for name, row in zip(rows, M):
        table.add_row(name, *(f"{v:.6g}" for v in row))
    return table


def _print_json(data: Any) -> None:
    sys.stdout.write(json.dumps(data, indent=2) + "\n")


# ----------------------------------------------------------------------------- robots
@app.command("robots")
@_cli_errors
def robots_command() -> None:
    """List the robot presets.

    Example: twip robots
    """
    from twipkit.params import list_presets, load_robot

    table = Table(title="twipkit robot presets")
    table.add_column("name")
    table.add_column("inputs")
    table.add_column("source")
    for name in list_presets():
        robot = load_robot(name)
        unit = robot.input_unit
        kind = "published linear model" if hasattr(robot, "A") else f"physical ({unit})"
        table.add_row(name, kind, robot.source)
    _out.print(table)


@robot_app.command("show")
@_cli_errors
def robot_show(robot: str = typer.Argument(..., help="Preset name or path to a robot TOML."),
               fmt: str = typer.Option("table", "--format", help="table or json")) -> None:
    """Print a robot's parameter table.

    Example: twip robot show muhammad2013
    """
    from twipkit.params import load_robot

    fmt = _format_option(fmt)
    loaded = load_robot(robot)
    if hasattr(loaded, "A"):
        if fmt == "json":
            _print_json({"name": loaded.robot, "source": loaded.source, **loaded.to_dict()})
            return
        _out.print(f"{loaded.robot}: published linear model ({loaded.source})")
        _out.print(_matrix_table("A", list(STATE_NAMES), list(STATE_NAMES), loaded.A))
        _out.print(_matrix_table(f"B ({loaded.input_unit})", list(STATE_NAMES),
                                 list(loaded.inputs), loaded.B))
        return
    rows = loaded.table()
    if fmt == "json":
        _print_json({name: value for name, value, _ in rows} | {"notes": list(loaded.notes)})
        return
    table = Table(title=f"robot {loaded.name}")
    table.add_column("parameter")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for name, value, unit in rows:
        table.add_row(name, f"{value:.6g}" if isinstance(value, float) else str(value), unit)
    _out.print(table)
    for note in loaded.notes:
        _out.print(f"note: {note}", markup=False)


# ----------------------------------------------------------------------------- linearize
def _linear_model(robot: str, at: str | None, method: str):
    from twipkit.model import load_model

    if method not in ("jacobian", "sector"):
        raise ConfigError(f"--method: expected 'jacobian' or 'sector'; got {method!r}")
    model = load_model(robot)
    point = parse_assignments(at, option="--at")
    if method == "sector":
        extra = sorted(set(point) - {"phi", "phi_dot", "v", "psi_dot"})
        if extra:
            raise ConfigError(f"--at: a sector model is scheduled on phi and phi_dot (and the "
                              f"speeds v, psi_dot); got {', '.join(extra)}")
        return model.sector_model(point.get("phi", 0.0), point.get("phi_dot", 0.0),
                                  v=point.get("v", 0.0), psi_dot=point.get("psi_dot", 0.0))
    return model.linearize(point)


@app.command("linearize")
@_cli_errors
def linearize_command(
    robot: str = typer.Argument(..., help="Preset name or path to a robot TOML."),
    at: str = typer.Option(None, "--at", help="Operating point, e.g. phi=10deg,phi_dot=6 "
                           "(other states 0)."),
    method: str = typer.Option("jacobian", "--method", help="jacobian or sector"),
    fmt: str = typer.Option("table", "--format", help="table or json"),
) -> None:
    """Linearise a robot about an operating point.

    Example: twip linearize muhammad2013 --at phi=10deg,phi_dot=6 --method sector --format json
    """
    fmt = _format_option(fmt)
    lin = _linear_model(robot, at, method)
    data = lin.to_dict()
    if fmt == "json":
        _print_json(data)
        return
    point = ", ".join(f"{k}={v:.6g}" for k, v in data["operating_point"].items())
    _out.print(f"{lin.robot}: {lin.method} model at {point}", markup=False)
    _out.print(_matrix_table("A (1/s)", list(STATE_NAMES), list(STATE_NAMES), lin.A))
    _out.print(_matrix_table(f"B ({lin.input_unit})", list(STATE_NAMES), list(lin.inputs),
                             lin.B))
    ev = ", ".join(f"{re:.5g}{im:+.5g}j" if im else f"{re:.5g}" for re, im in data["eigenvalues"])
    _out.print(f"eigenvalues: {ev}", markup=False)
    rep = lin.controllability()
    _out.print(f"controllable: {rep.full} (rank {rep.rank}/6, condition {rep.condition:.3g})",
               markup=False)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
