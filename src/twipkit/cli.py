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
    rich_markup_mode="markdown",   # single newlines in docstrings join (wrapped text)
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
        import warnings

        try:
            # numeric warnings never reach the terminal: bad values are refused by the
            # checks (non-finite designs, models, results) with one line instead
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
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
    from twipkit.model import load_robot
    from twipkit.params import list_presets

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
    from twipkit.model import load_robot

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
    from twipkit.commands import identify as identify_commands

    if fmt == "json":
        _print_json({name: value for name, value, _ in rows} | {"notes": list(loaded.notes)}
                    | {"derived": identify_commands.derived_json(loaded)})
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
    identify_commands.print_derived(loaded, _out)


# ----------------------------------------------------------------------------- linearize
def _linear_model(robot: str, at: str | None, method: str):
    from twipkit.control.factory import design_linear_model
    from twipkit.model import load_model

    config = {"method": method, "at": parse_assignments(at, option="--at")}
    return design_linear_model(load_model(robot), config, where="--at/--method")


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


# ----------------------------------------------------------------------------- design
def _design_config(kind: str, *, at: str | None, method: str, poles: str | None,
                   overshoot: float | None, settling: float | None, structure: str,
                   q: str | None, r: str | None, discrete: bool, interpolation: str,
                   mirror: str, outputs: str | None, qvalue: str | None,
                   gains: str | None, K: str | None = None) -> dict[str, Any]:
    from twipkit.control.factory import CONTROLLER_KINDS

    if kind not in CONTROLLER_KINDS:
        raise ConfigError(f"unknown controller kind {kind!r}; expected one of "
                          f"{', '.join(CONTROLLER_KINDS)}")
    config: dict[str, Any] = {"kind": kind}
    if kind in ("pole-placement", "lqr", "state-feedback"):
        config["method"] = method
        config["at"] = parse_assignments(at, option="--at")
    if kind == "pole-placement":
        if poles:
            config["poles"] = [p for p in poles.split(",") if p.strip()]
        elif overshoot is not None and settling is not None:
            config["overshoot"], config["settling"] = overshoot, settling
        else:
            raise ConfigError("pole-placement needs --poles or both --overshoot and --settling")
        config["structure"] = structure
    if kind == "lqr":
        if not q:
            raise ConfigError("lqr needs --q weights, e.g. --q phi=100,x=1,psi=1")
        config["q"] = parse_assignments(q, option="--q")
        if r:
            config["r"] = (parse_assignments(r, option="--r", allowed=("left", "right"))
                           if "=" in r else parse_value(r, what="--r"))
        config["discrete"] = discrete
    if kind == "scheduled":
        config["interpolation"], config["mirror"] = interpolation, mirror
    if kind == "qparam":
        if outputs:
            config["outputs"] = [o.strip() for o in outputs.split(",") if o.strip()]
        if overshoot is not None or settling is not None:
            config["overshoot"] = 10.0 if overshoot is None else overshoot
            config["settling"] = 0.1 if settling is None else settling
        if qvalue:
            config["q"] = qvalue if qvalue in ("scalar",) else parse_value(qvalue, what="--qvalue")
    if kind == "state-feedback":
        if not K:
            raise ConfigError("state-feedback needs --K, two rows of six gains (left; right) "
                              "in state order, e.g. --K \"1,2,3,4,5,6;1,2,-3,-4,5,6\"")
        rows = [row for row in K.split(";") if row.strip()]
        config["K"] = [[parse_value(v, what="--K") for v in row.split(",")] for row in rows]
    if kind == "pid":
        if gains and "=" in gains:
            config["gains"] = parse_assignments(gains, option="--gains",
                                                allowed=("kp", "ki", "kd"))
        elif gains:
            config["gains"] = gains
    return config


def _print_description(data: dict[str, Any]) -> None:
    states = list(STATE_NAMES)
    for key, value in data.items():
        if key in ("K", "N") and isinstance(value, list) and value and isinstance(value[0], list):
            _out.print(_matrix_table(f"{key} (u = -K x + N r)" if key == "K" else key,
                                     ["left", "right"], states, np.asarray(value)))
        elif key == "closed_loop_poles":
            text = ", ".join(f"{re:.5g}{im:+.5g}j" if im else f"{re:.5g}" for re, im in value)
            dt = data.get("dt")
            if dt and data.get("max_pole_times_dt") is None:
                # a discrete design's poles are z-plane values; s = ln(z) / dt
                z = np.array([complex(re, im) for re, im in value])
                with np.errstate(divide="ignore"):
                    s_plane = np.log(z.astype(complex)) / dt
                s_text = ", ".join(f"{p.real:.5g}{p.imag:+.5g}j" if abs(p.imag) > 1e-12
                                   else f"{p.real:.5g}" for p in s_plane)
                _out.print(f"closed-loop poles (z-plane, discrete at dt = {dt:g} s): {text}",
                           markup=False)
                _out.print(f"  equivalent s-plane poles, ln(z)/dt (1/s): {s_text}",
                           markup=False)
            else:
                _out.print(f"closed-loop poles (s-plane, 1/s): {text}", markup=False)
        elif key == "points":
            for point in value:
                _out.print(f"point {point.get('label', '')}: phi={point['phi']:.5g} rad, "
                           f"phi_dot={point['phi_dot']:.5g} rad/s", markup=False)
                _out.print(_matrix_table("K", ["left", "right"], states, np.asarray(point["K"])))
        else:
            _out.print(f"{key}: {json.dumps(value)}", markup=False)


@app.command("design")
@_cli_errors
def design_command(
    kind: str = typer.Argument(..., help="pole-placement, lqr, scheduled, conventional, "
                               "qparam or pid"),
    robot: str = typer.Argument(..., help="Preset name or path to a robot TOML."),
    at: str = typer.Option(None, "--at", help="Design point, e.g. phi=10deg,phi_dot=6."),
    method: str = typer.Option("jacobian", "--method", help="jacobian or sector"),
    poles: str = typer.Option(None, "--poles", help='e.g. "-0.4+0.5458j,-0.4-0.5458j,-4,-4,-8,-8"'),
    overshoot: float = typer.Option(None, "--overshoot", help="Percent overshoot (with "
                                    "--settling)."),
    settling: float = typer.Option(None, "--settling", help="Settling time, s."),
    structure: str = typer.Option("decoupled", "--structure", help="decoupled or mimo"),
    q: str = typer.Option(None, "--q", help="LQR state weights, e.g. phi=100,x=1,psi=1"),
    r: str = typer.Option(None, "--r", help="LQR input weight, a number or left=..,right=.."),
    discrete: bool = typer.Option(False, "--discrete", help="Discrete LQR at the rate."),
    interpolation: str = typer.Option("nearest", "--interpolation", help="nearest or linear"),
    mirror: str = typer.Option("full", "--mirror", help="full, point or none"),
    outputs: str = typer.Option(None, "--outputs", help="qparam measured states, e.g. x,phi"),
    qvalue: str = typer.Option(None, "--qvalue", help="qparam Q: 'scalar' or a number"),
    gains: str = typer.Option(None, "--gains", help="pid: an Arduino adaptive-PD set "
                              "(P, PD_7_20, ...) or kp=..,kd=.."),
    gain_matrix: str = typer.Option(None, "--K", help="state-feedback: the 2x6 gain, rows "
                                    "left;right, u = -K x + N r, e.g. \"1,2,3,4,5,6;...\""),
    rate: float = typer.Option(1000.0, "--rate", help="Controller rate, Hz."),
    fmt: str = typer.Option("table", "--format", help="table or json"),
) -> None:
    """Design a controller and print its gains and closed-loop poles.

    Example: twip design pole-placement muhammad2013 --at phi=10deg,phi_dot=6 --method sector
    --poles "-0.4+0.5458j,-0.4-0.5458j,-4,-4,-8,-8"
    """
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model

    fmt = _format_option(fmt)
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"--rate: expected a positive number of Hz; got {rate}")
    config = _design_config(kind, at=at, method=method, poles=poles, overshoot=overshoot,
                            settling=settling, structure=structure, q=q, r=r,
                            discrete=discrete, interpolation=interpolation, mirror=mirror,
                            outputs=outputs, qvalue=qvalue, gains=gains, K=gain_matrix)
    model = load_model(robot)
    controller = build_controller(model, config, 1.0 / rate)
    data = {"robot": model.name, "states": list(STATE_NAMES), "inputs": ["left", "right"],
            **controller.describe()}
    if fmt == "json":
        _print_json(data)
        return
    _out.print(f"{kind} controller for {model.name} at {rate:g} Hz", markup=False)
    _print_description({k: v for k, v in data.items() if k not in ("states", "inputs", "robot")})


# ----------------------------------------------------------------------------- simulate
def _progress_bar(description: str):
    """A rich progress bar as a (done, total) callback; a no-op when not on a terminal."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    progress = Progress(TextColumn(description), BarColumn(),
                        TextColumn("{task.percentage:>3.0f}%"), TimeRemainingColumn(),
                        console=_err, transient=True,
                        disable=not _err.is_terminal)
    task = progress.add_task(description, total=1.0)

    def update(done: int, total: int) -> None:
        progress.update(task, completed=done, total=max(total, 1))

    return progress, update


@app.command("simulate")
@_cli_errors
def simulate_command(
    scenario: Path = typer.Argument(..., help="Scenario TOML file (see examples/)."),
    out: Path = typer.Option(..., "--out", help="Folder for trajectory.csv, metrics.json and "
                             "the plots (replaced atomically)."),
    duration: float = typer.Option(None, "--duration", help="Override the scenario's "
                                   "duration, s."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write PNG plots."),
    animate: bool = typer.Option(False, "--animate", help="Also write DIR/animation.gif "
                                 "(a batch: every robot in the top view)."),
    controller_from: Path = typer.Option(None, "--controller-from", help="A folder written "
                                         "by `twip export firmware`: its C library (built "
                                         "with the host gcc) runs as the controller and "
                                         "estimator."),
) -> None:
    """Simulate a scenario and write its trajectory, metrics and plots.

    Example: twip simulate examples/muhammad2013_scheduled.toml --out run/
    """
    from twipkit.analysis.metrics import simulation_metrics
    from twipkit.config.assembly import run_scenario
    from twipkit.io import check_output_dir
    from twipkit.report.simulation import write_simulation
    from twipkit.sim.scenario import load_scenario

    check_output_dir(out, what="--out")
    spec = load_scenario(scenario)
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigError(f"--duration: expected a positive number of seconds; got "
                              f"{duration}")
        spec = spec.with_duration(duration)
    firmware = None
    if controller_from is not None:
        from twipkit.export.sil import load_exported

        firmware = load_exported(controller_from)
    bar, update = _progress_bar(f"simulating {scenario.name}")
    with bar:
        if firmware is None:
            result = run_scenario(spec, progress=update)
        else:
            from twipkit.export.sil import run_with_firmware

            result, _ = run_with_firmware(spec, firmware, progress=update)
    metrics = simulation_metrics(result)
    write_simulation(result, metrics, out, plots=plots)
    if animate:
        from twipkit.report.animation import animate_scenario_run

        animate_scenario_run(spec, result, out / "animation.gif")
    status = ", ".join(sorted(set(result.status)))
    _out.print(f"{spec.name}: {status}, {result.t[-1]:.3g} s simulated; wrote {out}/",
               markup=False)


# ----------------------------------------------------------------------------- reproduce
@app.command("reproduce")
@_cli_errors
def reproduce_command(
    study: str = typer.Argument(None, help="A study name (see --list) or 'all'."),
    out: Path = typer.Option(Path("report"), "--out", help="Folder for the reports."),
    quick: bool = typer.Option(False, "--quick", help="Shortened simulations (for CI)."),
    list_: bool = typer.Option(False, "--list", help="List the studies and exit."),
    pdf: bool = typer.Option(False, "--pdf", help="Also print OUT/report.pdf (the dashboard "
                             "and every study page) with a headless Chromium."),
) -> None:
    """Reproduce a published paper's study: figures, results.json, report.md and report.html.

    Example: twip reproduce all --out report/ --pdf
    """
    from twipkit.studies.base import STUDIES, run_studies
    from twipkit.studies.claims import tally_text

    if list_:
        for name, (_module, paper) in STUDIES.items():
            _out.print(f"{name:14s} {paper}", markup=False)
        return
    if not study:
        raise ConfigError("name a study (twip reproduce --list) or 'all'")
    names = list(STUDIES) if study == "all" else [study]
    for name in names:
        if name not in STUDIES:
            raise ConfigError(f"unknown study {name!r}; expected one of "
                              f"{', '.join(STUDIES)} or 'all'")
    from twipkit.io import check_output_dir

    check_output_dir(out, what="--out")
    for name in names:
        check_output_dir(out / name, what="--out")
    if pdf:
        from twipkit.report.pdf import require_browser, write_pdf

        browser = require_browser()          # before any work: no browser, no run

    def report(message: str) -> None:
        _err.print(f"  {message}", markup=False, highlight=False)

    done = run_studies(names, out, quick=quick, progress=report)
    for name, outcome in done:
        _out.print(f"{name}: {tally_text(outcome.claims)} -> {out / name / 'report.html'}",
                   markup=False)
    if len(done) > 1:
        _out.print(f"index: {out / 'index.html'}", markup=False)
    if pdf:
        from twipkit.report.pdf import pdf_page_count

        written = write_pdf(out, names, browser=browser)
        _out.print(f"pdf: {written} ({pdf_page_count(written)} pages)", markup=False)



# ----------------------------------------------------------------------------- sweep, roa
def _run_sweep_cli(sweep: Path, out: Path, *, workers: int | None, scheduler: str | None,
                   plots: bool, monte_carlo: bool, roa: bool) -> dict[str, Any]:
    """Run or resume a sweep with a progress bar (ETA); dask when asked."""
    import contextlib

    from twipkit.analysis.sweeps import dask_client, load_sweep, run_sweep

    if workers is not None and scheduler is not None:
        raise ConfigError("give --workers (a local cluster) or --scheduler (an existing "
                          "one), not both")
    spec = load_sweep(sweep)
    if roa and not monte_carlo and spec.roa is None:
        raise ConfigError(f"{sweep}: twip roa needs a [roa] table (phi, phi_dot grids)")
    cluster = (dask_client(workers=workers, scheduler=scheduler)
               if workers is not None or scheduler is not None else contextlib.nullcontext())
    bar, update = _progress_bar(f"sweep {spec.name}")
    first = [True]

    def report(done: int, total: int) -> None:
        if first[0]:      # finished chunks found on resume must not count toward the speed
            first[0] = False
            bar.reset(bar.task_ids[0], total=max(total, 1), completed=done)
            return
        update(done, total)

    plotter = None
    if plots:
        from twipkit.report.grid_plots import save_all_sweep_plots as plotter
    with cluster as client, bar:
        outcome = run_sweep(spec, out, progress=report, client=client, plots=plotter,
                            monte_carlo=monte_carlo, roa=roa)
    return outcome.summary | {"_computed": outcome.computed, "_reused": outcome.reused,
                              "_wall": outcome.wall_time}


def _print_sweep(summary: dict[str, Any], out: Path) -> None:
    from twipkit.analysis.sweeps import summary_lines

    for line in summary_lines(summary):
        _out.print(line, markup=False, highlight=False)
    _out.print(f"{summary['_computed']} chunks computed, {summary['_reused']} reused, "
               f"{summary['_wall']:.1f} s; wrote {out}/", markup=False, highlight=False)


@app.command("sweep")
@_cli_errors
def sweep_command(
    sweep: Path = typer.Argument(..., help="Sweep TOML file (see examples/sweep_small.toml)."),
    out: Path = typer.Option(..., "--out", help="Result folder; re-running into it resumes "
                             "an interrupted sweep."),
    workers: int = typer.Option(None, "--workers", help="Run on a local dask cluster of N "
                                "processes."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run on an existing dask "
                                  "cluster, e.g. tcp://10.0.0.5:8786."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write PNG plots."),
) -> None:
    """Monte Carlo robustness sweep: success rates with 95 % intervals, metric
    distributions, worst cases as scenario files, plots, and the region of attraction when
    the file has a "roa" table.

    Example: twip sweep examples/sweep_small.toml --out sweep-small/ --workers 2
    """
    summary = _run_sweep_cli(sweep, out, workers=workers, scheduler=scheduler, plots=plots,
                             monte_carlo=True, roa=True)
    _print_sweep(summary, out)


@app.command("roa")
@_cli_errors
def roa_command(
    sweep: Path = typer.Argument(..., help="Sweep TOML file with a [roa] table."),
    out: Path = typer.Option(..., "--out", help="Result folder (shared with twip sweep)."),
    workers: int = typer.Option(None, "--workers", help="Run on a local dask cluster of N "
                                "processes."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run on an existing dask "
                                  "cluster."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write PNG heat maps."),
) -> None:
    """Region of attraction over (phi_0, phi_dot_0) per controller: the [roa] grid of a
    sweep file, heat maps of the fraction balanced and the time to fall.

    Example: twip roa examples/sweep_small.toml --out sweep-small/
    """
    summary = _run_sweep_cli(sweep, out, workers=workers, scheduler=scheduler, plots=plots,
                             monte_carlo=False, roa=True)
    _print_sweep(summary, out)


# ----------------------------------------------------------------------------- export, animate
from twipkit.commands import animate as _animate_commands  # noqa: E402
from twipkit.commands import export as _export_commands  # noqa: E402

_export_commands.register(app, _cli_errors, _out)
_animate_commands.register(app, _cli_errors, _out)


# ----------------------------------------------------------------------------- identify
def _register_identify() -> None:
    from twipkit.commands import identify as cmds

    app.command("motor")(_cli_errors(cmds.motor))
    app.command("assess")(_cli_errors(cmds.assess))
    app.command("identify")(_cli_errors(cmds.identify))


_register_identify()


# ----------------------------------------------------------------------------- files
scenario_app = typer.Typer(help="Start scenario files.", no_args_is_help=True)
app.add_typer(scenario_app, name="scenario")


@app.command("precompile")
@_cli_errors
def precompile_command() -> None:
    """Compile the simulator's kernel now, into numba's on-disk cache.

    Not needed: the first run on a machine compiles it (about 10 s, part of it in a
    background process), and later runs, of any combination of laws, load it from the
    cache. Use it to fill the cache ahead of time (a container image, a CI cache). Prints
    the kernel, whether it was compiled or loaded, and where the cache is.

    Example: twip precompile
    """
    from twipkit.sim.engine import warm

    where = warm.cache_dir()
    if where is None:
        _out.print("numba cannot cache here (NUMBA_DISABLE_JIT=1, or no writable cache "
                   "directory): each process compiles on first use", markup=False)
        return

    def show(row: dict[str, Any]) -> None:
        how = "compiled" if row["compiled"] else "loaded from the cache"
        _out.print(f"{row['kernel']}: {how} in {row['wall_s']:.1f} s "
                   f"({row['cpu_s']:.1f} s CPU)", markup=False)

    warm.precompile(report=show)
    _out.print(f"cache: {where}", markup=False)


@app.command("schema")
@_cli_errors
def schema_command(
    kind: str = typer.Argument(..., help="robot, scenario or sweep"),
) -> None:
    """Print the JSON Schema of a robot, scenario or sweep file (for editors: save it and put
    "#:schema ./NAME.schema.json" on the TOML file's first line).

    Example: twip schema scenario > scenario.schema.json
    """
    from twipkit.commands.files import schema_app_command

    schema_app_command(kind)


@robot_app.command("new")
@_cli_errors
def robot_new(path: Path = typer.Argument(..., help="The robot TOML file to write."),
              force: bool = typer.Option(False, "--force", help="Replace an existing file.")
              ) -> None:
    """Write a commented robot file template (every key, its unit and bounds).

    Example: twip robot new my_robot.toml
    """
    from twipkit.commands.files import write_template

    _out.print(f"wrote {write_template('robot', path, force=force)}", markup=False)


@scenario_app.command("new")
@_cli_errors
def scenario_new(path: Path = typer.Argument(..., help="The scenario TOML file to write."),
                 force: bool = typer.Option(False, "--force", help="Replace an existing "
                                            "file.")) -> None:
    """Write a commented scenario template that runs (twip simulate FILE --out run/).

    Example: twip scenario new my_scenario.toml
    """
    from twipkit.commands.files import write_template

    _out.print(f"wrote {write_template('scenario', path, force=force)}", markup=False)


def _click_exceptions() -> Any:
    """The click exception module typer raises from (vendored by typer >= 0.20)."""
    try:
        from typer._click import exceptions
    except ImportError:  # pragma: no cover - typer on the click package
        from click import exceptions
    return exceptions


def _usage_line(exc: Exception) -> str:
    """A usage error as one line: the command, the option, expected and given."""
    errors = _click_exceptions()
    ctx = getattr(exc, "ctx", None)
    command = ctx.command_path if ctx is not None else "twip"
    param = getattr(exc, "param", None)
    message = " ".join(exc.format_message().split())
    if isinstance(exc, errors.MissingParameter) and param is not None:
        name = (param.opts[0] if getattr(param, "opts", None) else param.name) or "value"
        return f"{command}: {name.upper() if not name.startswith('-') else name}: " \
               f"required, missing (see {command} --help)"
    if isinstance(exc, errors.BadParameter) and param is not None:
        name = (param.opts[0] if getattr(param, "opts", None) else param.name) or "value"
        kind = getattr(getattr(param, "type", None), "name", "")
        cause = exc.__cause__
        given, error_type = None, ""
        if cause is not None and hasattr(cause, "errors"):
            try:
                first = cause.errors()[0]
                given, error_type = first.get("input"), first.get("type", "")
            except Exception:    # not a pydantic error: keep the message
                given = None
        words = {"float": "a number", "integer": "an integer", "int": "an integer",
                 "boolean": "true or false", "bool": "true or false", "path": "a path"}
        expected = (words.get(kind) or words.get(error_type.split("_")[0])
                    or message.split(":", 1)[-1].strip().removeprefix("Input should be "))
        shown = repr(given) if given is not None else message
        return f"{command}: {name}: expected {expected}; got {shown} (see {command} --help)"
    return f"{command}: {message} (see {command} --help)"


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: usage errors are one line on stderr, exit code 2."""
    errors = _click_exceptions()
    try:
        code = app(args=argv, prog_name="twip", standalone_mode=False)
    except errors.UsageError as exc:
        sys.stderr.write(f"error: {_usage_line(exc)}\n")
        raise SystemExit(2) from None
    except (getattr(errors, "Abort", KeyboardInterrupt), KeyboardInterrupt):
        # typer's vendored click (>= 0.20) has no Abort: Ctrl-C arrives as KeyboardInterrupt
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None
    except errors.ClickException as exc:
        sys.stderr.write(f"error: {' '.join(exc.format_message().split())}\n")
        raise SystemExit(exc.exit_code) from None
    raise SystemExit(code if isinstance(code, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    main()
