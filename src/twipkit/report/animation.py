"""Animations of a run: a side view and a top view of the robot, beside time plots.

One frame shows, at time ``t``:

* **side view** -- the wheel (its spoke turns with the wheel's absolute angle ``x / R``), the
  body tilted by ``phi`` (a rod from the axle to twice the centre-of-mass height), and the
  commanded wheel input as a horizontal arrow at the axle (its length scaled by the run's
  largest command; the number is printed);
* **top view** -- the path so far, the axle as a bar of the track width, the heading as an
  arrow, and the course to follow (waypoints) when the run had one;
* **time plots** -- tilt and command against time with a cursor at ``t``: the animation is
  synchronised with the plots of ``twip simulate``.

A batch shows one chosen robot, or a swarm (every robot in the top view, the chosen one in
the side view). GIFs need only matplotlib (Pillow writer); MP4 uses imageio-ffmpeg's ffmpeg
(or the system's ``ffmpeg``).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from twipkit.errors import ConfigError
from twipkit.names import STATE_INDEX

__all__ = ["AnimationData", "animate", "animate_scenario_run", "animation_data_from_result",
           "animation_data_from_run"]

_FORMATS = (".gif", ".mp4")


@dataclass(frozen=True)
class AnimationData:
    """What an animation draws, for N robots sampled at T times.

    Attributes
    ----------
    t : numpy.ndarray (T,)
        s.
    states : numpy.ndarray (N, T, 6)
        twipkit states (SI units).
    X, Y : numpy.ndarray (N, T)
        Position, m.
    commands : numpy.ndarray (N, T, 2)
        Wheel inputs (left, right) in ``input_unit``.
    end_index : numpy.ndarray (N,)
        Last sample of each robot's own trajectory.
    status : tuple of str
    input_unit : str
    wheel_radius, half_track, com_height : float
        m: the drawing's geometry.
    course : numpy.ndarray (K, 2) or None
        The course's polyline (m; a loop's first waypoint repeated at the end), drawn in the
        top view.
    title : str
    """

    t: np.ndarray
    states: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    commands: np.ndarray
    end_index: np.ndarray
    status: tuple[str, ...]
    input_unit: str
    wheel_radius: float
    half_track: float
    com_height: float
    course: np.ndarray | None = None
    title: str = ""


def _geometry(robot: Any) -> tuple[float, float, float]:
    """Wheel radius, half track, com height of a robot (a drawing default for a published
    linear model, which has none)."""
    p = getattr(robot, "params", robot)
    if p is not None and getattr(p, "wheel_radius", None) is not None:
        return float(p.wheel_radius), float(p.half_track), float(p.com_height)
    return 0.1, 0.2, 0.2


def animation_data_from_result(result: Any, *, robot: Any = None, course: Any = None,
                               title: str = "") -> AnimationData:
    """:class:`AnimationData` of a :class:`~twipkit.sim.result.SimResult`.

    Parameters
    ----------
    robot : TwipModel or RobotParams, optional
        For the geometry (wheel radius, track, centre-of-mass height).
    course : array_like (K, 2), optional
        Waypoints to draw.
    """
    R, L, d = _geometry(robot)
    return AnimationData(
        t=np.asarray(result.t), states=np.asarray(result.states), X=np.asarray(result.X),
        Y=np.asarray(result.Y), commands=np.asarray(result.commands),
        end_index=np.asarray(result.end_index), status=tuple(result.status),
        input_unit=result.input_unit, wheel_radius=R, half_track=L, com_height=d,
        course=None if course is None else np.asarray(course, dtype=float), title=title)


def animation_data_from_run(run_dir: str | Path) -> AnimationData:
    """:class:`AnimationData` of a ``twip simulate`` result folder (``trajectory.csv`` and
    ``metrics.json``: one robot; the robot's geometry and the course come from the scenario
    recorded in ``metrics.json``)."""
    run_dir = Path(run_dir)
    csv_path = run_dir / "trajectory.csv"
    if not run_dir.is_dir() or not csv_path.is_file():
        raise ConfigError(f"RUN_DIR {str(run_dir)!r}: expected a folder written by twip "
                          f"simulate, with trajectory.csv; not found")
    with csv_path.open(encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    need = ("t", "x", "v", "psi", "psi_dot", "phi", "phi_dot", "X", "Y", "u_left", "u_right")
    missing = [c for c in need if c not in header]
    if missing or not body:
        raise ConfigError(f"{csv_path}: expected columns {', '.join(need)} and at least one "
                          f"row; missing {missing or 'rows'}")
    data = np.array([[float(r[header.index(c)]) for c in need] for r in body])
    metrics: dict[str, Any] = {}
    if (run_dir / "metrics.json").is_file():
        metrics = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
    scenario = metrics.get("description", {}).get("scenario", {})
    robot = None
    source = scenario.get("robot", {})
    name = source.get("preset", source.get("file"))
    if name is not None:
        from twipkit.model import load_robot

        try:
            robot = load_robot(name)
        except Exception:   # the drawing falls back to a default geometry
            robot = None
    course = None
    if isinstance(scenario.get("course"), dict):
        spec = scenario["course"]
        course = list(spec["waypoints"]) + (spec["waypoints"][:1] if spec.get("loop") else [])
    status = metrics.get("metrics", {}).get("status", "ok")
    T = data.shape[0]
    return AnimationData(
        t=data[:, 0], states=data[None, :, 1:7], X=data[None, :, 7], Y=data[None, :, 8],
        commands=data[None, :, 9:11], end_index=np.array([T - 1]), status=(status,),
        input_unit=metrics.get("metrics", {}).get("input_unit", ""),
        **dict(zip(("wheel_radius", "half_track", "com_height"), _geometry(robot))),
        course=None if course is None else np.asarray(course, dtype=float),
        title=str(scenario.get("name", run_dir.name)))


def _frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    step = speed / fps
    return np.arange(t[0], t[-1] + 1e-12, step)


def animate(data: AnimationData, out: str | Path, *, robot: int | str = 0, fps: float = 20.0,
            speed: float = 1.0, dpi: int = 80) -> Path:
    """Write the animation of ``data`` to ``out`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    robot : int or "all"
        The robot the side view and time plots show; ``"all"`` also draws every robot of the
        batch in the top view (a swarm).
    fps : float
        Frames per second of the file.
    speed : float
        Simulated seconds per second of animation (1 = real time).
    dpi : int
        Resolution of the frames.

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    if out.suffix.lower() not in _FORMATS:
        raise ConfigError(f"--out: expected a .gif or .mp4 file name; got {str(out)!r}")
    n = data.states.shape[0]
    swarm = robot == "all"
    if swarm:
        i = 0
    elif isinstance(robot, (int, np.integer)) and not isinstance(robot, bool) and 0 <= robot < n:
        i = int(robot)
    else:
        raise ConfigError(f"--robot: expected a robot index from 0 to {n - 1} or 'all'; got "
                          f"{robot!r}")
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or not 10 <= dpi <= 600:
        raise ConfigError(f"--dpi: expected an integer from 10 to 600; got {dpi!r}")
    for name, value in (("fps", fps), ("speed", speed)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"--{name}: expected a positive number; got {value!r}")
    writer: Any
    if out.suffix.lower() == ".gif":
        writer = PillowWriter(fps=fps)
    else:
        writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
        _ffmpeg_path()
    fig = _build(data, i, swarm)
    frames = _frame_times(data.t, fps, speed)
    update = fig._twip_update  # type: ignore[attr-defined]
    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(out), writer=writer, dpi=dpi)
    return out


def _ffmpeg_path() -> None:
    import matplotlib

    try:
        import imageio_ffmpeg

        matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        return
    except (ImportError, RuntimeError):
        pass
    if shutil.which("ffmpeg") is None:
        raise ConfigError("an .mp4 needs ffmpeg: install imageio-ffmpeg (pip install "
                          "imageio-ffmpeg) or the system's ffmpeg, or write a .gif")


def _sample(t: np.ndarray, values: np.ndarray, tau: float) -> Any:
    """Values at the last sample at or before ``tau`` (the run's zero-order hold)."""
    k = int(np.searchsorted(t, tau + 1e-12) - 1)
    return values[..., max(k, 0), :] if values.ndim == 3 else values[..., max(k, 0)]


def _build(data: AnimationData, i: int, swarm: bool) -> Figure:
    R, L, d = data.wheel_radius, data.half_track, data.com_height
    t = data.t
    end = int(data.end_index[i])
    x_i = data.states[i, :, STATE_INDEX["x"]]
    phi_i = data.states[i, :, STATE_INDEX["phi"]]
    u_i = data.commands[i]
    u_mean = u_i.mean(axis=1)
    u_peak = float(np.max(np.abs(u_i[:end + 1]))) or 1.0

    fig = Figure(figsize=(10.0, 6.0))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, height_ratios=(3, 2))
    side = fig.add_subplot(grid[0, 0])
    top = fig.add_subplot(grid[0, 1])
    plots = fig.add_subplot(grid[1, :])
    fig.suptitle(data.title or "twipkit run")

    # --- side view: follows the robot along x
    side.set_aspect("equal")
    span = max(3.0 * d + 2 * R, 6 * R)
    side.set_ylim(-0.2 * span, 1.0 * span)
    side.set_xlabel("x (m, along the heading)")
    side.set_title("side view")
    side.axhline(0.0, color="saddlebrown", linewidth=2)
    from matplotlib.patches import Circle, FancyArrow

    wheel = Circle((0, R), R, facecolor="0.85", edgecolor="black", linewidth=1.5)
    side.add_patch(wheel)
    (spoke,) = side.plot([], [], color="darkorange", linewidth=2)
    (rod,) = side.plot([], [], color="tab:blue", linewidth=5, solid_capstyle="round",
                       gid="body")
    (com,) = side.plot([], [], "o", color="navy")
    arrow_holder: dict[str, Any] = {"arrow": None}
    label = side.text(0.02, 0.95, "", transform=side.transAxes, va="top", fontsize=9)

    # --- top view: whole path extent
    top.set_aspect("equal", adjustable="box")
    top.set_xlabel("X (m)")
    top.set_ylabel("Y (m)")
    top.set_title("top view")
    robots = range(data.states.shape[0]) if swarm else [i]
    xs = [data.X[j, : data.end_index[j] + 1] for j in robots]
    ys = [data.Y[j, : data.end_index[j] + 1] for j in robots]
    allx = np.concatenate(xs + ([data.course[:, 0]] if data.course is not None else []))
    ally = np.concatenate(ys + ([data.course[:, 1]] if data.course is not None else []))
    pad = 2.5 * L + 0.05 * max(np.ptp(allx), np.ptp(ally))
    top.set_xlim(allx.min() - pad, allx.max() + pad)
    top.set_ylim(ally.min() - pad, ally.max() + pad)
    if data.course is not None:
        top.plot(data.course[:, 0], data.course[:, 1], "--", color="grey", label="course")
        top.plot(data.course[:, 0], data.course[:, 1], "o", color="grey", markersize=4)
        top.legend(loc="upper right", fontsize="small")
    paths, bars, heads = [], [], []
    for j in robots:
        alpha = 1.0 if j == i else 0.35
        (p,) = top.plot([], [], color="tab:green", alpha=alpha, linewidth=1.2)
        (b,) = top.plot([], [], color="black", alpha=alpha, linewidth=3)
        (h,) = top.plot([], [], color="red", alpha=alpha, linewidth=2)
        paths.append((j, p))
        bars.append(b)
        heads.append(h)

    # --- time plots, with a cursor
    deg = 180.0 / math.pi
    plots.plot(t[:end + 1], phi_i[:end + 1] * deg, color="tab:blue", label="tilt phi (deg)")
    plots.set_xlabel("t (s)")
    plots.set_ylabel("tilt (deg)", color="tab:blue")
    plots.grid(True, alpha=0.3)
    twin = plots.twinx()
    twin.step(t[:end + 1], u_mean[:end + 1], where="post", color="tab:red",
              label=f"mean command ({data.input_unit})")
    twin.set_ylabel(f"mean wheel command ({data.input_unit})", color="tab:red")
    cursor = plots.axvline(t[0], color="black", linewidth=1, gid="cursor")
    fig.tight_layout()

    def update(tau: float) -> list[Any]:
        k = min(int(np.searchsorted(t, tau + 1e-12) - 1), end)
        k = max(k, 0)
        x, phi = float(x_i[k]), float(phi_i[k])
        side.set_xlim(x - 0.6 * span, x + 0.6 * span)
        wheel.center = (x, R)
        # absolute wheel angle x / R (rolling without slip); rolling toward +x turns the
        # wheel clockwise in this view (y points into the page)
        c, s_ = R * math.cos(x / R), R * math.sin(x / R)
        spoke.set_data([x - c, x + c], [R + s_, R - s_])
        top_x, top_z = x + 2 * d * math.sin(phi), R + 2 * d * math.cos(phi)
        rod.set_data([x, top_x], [R, top_z])
        com.set_data([x + d * math.sin(phi)], [R + d * math.cos(phi)])
        if arrow_holder["arrow"] is not None:
            arrow_holder["arrow"].remove()
        length = 0.5 * span * float(u_mean[k]) / u_peak
        arrow_holder["arrow"] = side.add_patch(FancyArrow(
            x, R, length, 0.0, width=0.02 * span, head_width=0.06 * span,
            head_length=0.04 * span if abs(length) > 0.04 * span else abs(length) * 0.5,
            length_includes_head=True, color="tab:red"))
        label.set_text(f"t = {t[k]:.2f} s   phi = {phi * deg:+.1f} deg\n"
                       f"command {u_i[k, 0]:+.2f} / {u_i[k, 1]:+.2f} {data.input_unit}")
        for (j, p), b, h in zip(paths, bars, heads):
            kj = min(k, int(data.end_index[j]))
            p.set_data(data.X[j, :kj + 1], data.Y[j, :kj + 1])
            X, Y = float(data.X[j, kj]), float(data.Y[j, kj])
            psi = float(data.states[j, kj, STATE_INDEX["psi"]])
            # the axle, across the heading: (X, Y) +- L (-sin psi, cos psi)
            b.set_data([X + L * math.sin(psi), X - L * math.sin(psi)],
                       [Y - L * math.cos(psi), Y + L * math.cos(psi)])
            h.set_data([X, X + 2.5 * L * math.cos(psi)], [Y, Y + 2.5 * L * math.sin(psi)])
        cursor.set_xdata([t[k], t[k]])
        return [wheel, spoke, rod, com, label, cursor]

    fig._twip_update = update  # type: ignore[attr-defined]
    update(float(t[0]))
    return fig


def animate_scenario_run(scenario: Any, result: Any, out: str | Path, **options: Any) -> Path:
    """Animate a scenario's run (``twip simulate --animate``): the robot's geometry from the
    scenario, its course if it has one, every robot of a batch in the top view."""
    from twipkit.config.assembly import build_model

    course = getattr(scenario, "course", None)
    waypoints = None if course is None else course.vertices
    data = animation_data_from_result(result, robot=build_model(scenario), course=waypoints,
                                      title=scenario.name)
    robot = "all" if result.n_robots > 1 else 0
    return animate(data, out, robot=options.pop("robot", robot), **options)
