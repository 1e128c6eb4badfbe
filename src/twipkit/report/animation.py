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

A batch shows the robots chosen (``robots``): up to :data:`SIDE_BY_SIDE` side views side by
side, each following its robot, or more overlaid in one side view on a common axle; every
robot drawn is in the top view and the tilt plot, in its own colour, labelled with its
index. GIFs need only matplotlib (Pillow writer); MP4 uses imageio-ffmpeg's ffmpeg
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

__all__ = ["SIDE_BY_SIDE", "AnimationData", "animate", "animate_scenario_run",
           "animation_data_from_result", "animation_data_from_run", "select_robots"]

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
    n_robots : int
        Robots in the run (0: as many as drawn here); a result folder keeps the first
        few.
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
    n_robots: int = 0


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
    """:class:`AnimationData` of a ``twip simulate`` result folder.

    ``trajectory.csv`` gives one robot; a batch's folder also holds ``trajectories.npz``
    (its first robots, :data:`twipkit.sim.output.BATCH_TRAJECTORIES`), which is read
    instead. The robot's geometry and the course come from the scenario recorded in
    ``metrics.json``.
    """
    run_dir = Path(run_dir)
    csv_path = run_dir / "trajectory.csv"
    if not run_dir.is_dir() or not csv_path.is_file():
        raise ConfigError(f"RUN_DIR {str(run_dir)!r}: expected a folder written by twip "
                          f"simulate, with trajectory.csv; not found")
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
    common = {"input_unit": metrics.get("metrics", {}).get("input_unit", ""),
              **dict(zip(("wheel_radius", "half_track", "com_height"), _geometry(robot))),
              "course": None if course is None else np.asarray(course, dtype=float),
              "title": str(scenario.get("name", run_dir.name))}
    batch = run_dir / "trajectories.npz"
    if batch.is_file():
        with np.load(batch) as z:
            return AnimationData(
                t=np.asarray(z["t"], dtype=float), states=np.asarray(z["states"], dtype=float),
                X=np.asarray(z["X"], dtype=float), Y=np.asarray(z["Y"], dtype=float),
                commands=np.asarray(z["commands"], dtype=float),
                end_index=np.asarray(z["end_index"], dtype=int),
                status=tuple(str(v) for v in z["status"]), n_robots=int(z["n_robots"]),
                **common)
    with csv_path.open(encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    need = ("t", "x", "v", "psi", "psi_dot", "phi", "phi_dot", "X", "Y", "u_left", "u_right")
    missing = [c for c in need if c not in header]
    if missing or not body:
        raise ConfigError(f"{csv_path}: expected columns {', '.join(need)} and at least one "
                          f"row; missing {missing or 'rows'}")
    data = np.array([[float(r[header.index(c)]) for c in need] for r in body])
    status = metrics.get("metrics", {}).get("status", "ok")
    T = data.shape[0]
    return AnimationData(
        t=data[:, 0], states=data[None, :, 1:7], X=data[None, :, 7], Y=data[None, :, 8],
        commands=data[None, :, 9:11], end_index=np.array([T - 1]), status=(status,),
        n_robots=int(metrics.get("robots", {}).get("n_robots", 1)), **common)


def select_robots(robots: Any, data: AnimationData) -> list[int]:
    """The robots to draw: an index, a list of them, ``"all"`` or text (``"3"``,
    ``"0,5,7"``, ``"all"``) as ``twip animate --robots`` takes it.

    Raises
    ------
    ConfigError
        An index outside the stored robots, a repeat, or text that is not a list of them.
    """
    n = data.states.shape[0]
    stored = (f"robots 0 to {n - 1}" if n > 1 else "robot 0")
    if data.n_robots > n:
        stored += (f" (the run's first {n} of {data.n_robots}: a result folder keeps "
                   f"{n})")
    if isinstance(robots, str):
        text = robots.strip()
        if text == "all":
            return list(range(n))
        try:
            robots = [int(part) for part in text.split(",")]
        except ValueError:
            raise ConfigError(f"--robots: expected a robot index, a comma-separated list of "
                              f"them (0,5,7) or 'all'; got {text!r}") from None
    if isinstance(robots, (int, np.integer)) and not isinstance(robots, bool):
        robots = [robots]
    picked = [r for r in robots] if isinstance(robots, (list, tuple, np.ndarray)) else None
    if not picked or any(isinstance(r, bool) or not isinstance(r, (int, np.integer))
                         for r in picked):
        raise ConfigError(f"--robots: expected a robot index from 0 to {n - 1}, a list of "
                          f"them or 'all'; got {robots!r}")
    bad = [int(r) for r in picked if not 0 <= r < n]
    if bad:
        raise ConfigError(f"--robots: expected robot indices from 0 to {n - 1} or 'all' "
                          f"({stored} in this run); got {bad[0]}")
    if len(set(picked)) != len(picked):
        raise ConfigError(f"--robots: each robot once; got {list(map(int, picked))}")
    return [int(r) for r in picked]


def _frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    step = speed / fps
    return np.arange(t[0], t[-1] + 1e-12, step)


def animate(data: AnimationData, out: str | Path, *, robots: Any = 0, fps: float = 20.0,
            speed: float = 1.0, dpi: int = 80) -> Path:
    """Write the animation of ``data`` to ``out`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    robots : int, sequence of int, or str
        The robots drawn (:func:`select_robots`: ``3``, ``[0, 5, 7]``, ``"0,5,7"``,
        ``"all"``). Up to :data:`SIDE_BY_SIDE` robots get a side view each, side by side;
        more are overlaid in one side view (each body on a common axle, in its colour and
        labelled). The top view and the tilt plot show every robot drawn, each in its
        colour and labelled with its index (labels up to :data:`LABELLED` robots).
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
    picked = select_robots(robots, data)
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
    fig = _build(data, picked)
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


SIDE_BY_SIDE = 4
"""Most robots drawn in side views of their own; more share one (overlaid)."""
LABELLED = 16
"""Most robots labelled with their index in the top view and the legend."""


def _colour(j: int, single: bool) -> str:
    return "tab:blue" if single else f"C{j % 10}"


class _SideRobot:
    """One robot in a side view: wheel with a spoke, body rod, centre of mass, and the
    command arrow (own view) or an index label (overlaid)."""

    def __init__(self, ax: Any, data: AnimationData, j: int, colour: str, span: float,
                 overlaid: bool, label: bool) -> None:
        from matplotlib.patches import Circle

        R = data.wheel_radius
        self.ax, self.data, self.j, self.span, self.overlaid = ax, data, j, span, overlaid
        self.x = data.states[j, :, STATE_INDEX["x"]]
        self.phi = data.states[j, :, STATE_INDEX["phi"]]
        self.u = data.commands[j]
        self.u_mean = self.u.mean(axis=1)
        end = int(data.end_index[j])
        self.end = end
        self.u_peak = float(np.max(np.abs(self.u[:end + 1]))) or 1.0
        self.wheel = Circle((0, R), R, facecolor="0.85", edgecolor="black", linewidth=1.5,
                            alpha=0.5 if overlaid else 1.0)
        ax.add_patch(self.wheel)
        (self.spoke,) = ax.plot([], [], color="darkorange", linewidth=2,
                                alpha=0.5 if overlaid else 1.0)
        (self.rod,) = ax.plot([], [], color=colour, linewidth=5 if not overlaid else 3,
                              solid_capstyle="round", gid=f"body{j}")
        (self.com,) = ax.plot([], [], "o", color="navy" if not overlaid else colour)
        self.arrow: Any = None
        self.tag = ax.text(0, 0, str(j), color=colour, fontsize=8, ha="center",
                           va="bottom") if (overlaid and label) else None

    def update(self, k: int) -> float:
        """Draw sample ``k`` (clamped to this robot's end); returns the axle's x drawn."""
        from matplotlib.patches import FancyArrow

        k = min(k, self.end)
        R, d, span = self.data.wheel_radius, self.data.com_height, self.span
        x, phi = float(self.x[k]), float(self.phi[k])
        xd = 0.0 if self.overlaid else x      # overlaid: every robot on one axle
        self.wheel.center = (xd, R)
        # absolute wheel angle x / R (rolling without slip); rolling toward +x turns the
        # wheel clockwise in this view (y points into the page)
        c, s_ = R * math.cos(x / R), R * math.sin(x / R)
        self.spoke.set_data([xd - c, xd + c], [R + s_, R - s_])
        top_x, top_z = xd + 2 * d * math.sin(phi), R + 2 * d * math.cos(phi)
        self.rod.set_data([xd, top_x], [R, top_z])
        self.com.set_data([xd + d * math.sin(phi)], [R + d * math.cos(phi)])
        if self.tag is not None:
            self.tag.set_position((top_x, top_z))
        if not self.overlaid:
            if self.arrow is not None:
                self.arrow.remove()
            length = 0.5 * span * float(self.u_mean[k]) / self.u_peak
            self.arrow = self.ax.add_patch(FancyArrow(
                xd, R, length, 0.0, width=0.02 * span, head_width=0.06 * span,
                head_length=0.04 * span if abs(length) > 0.04 * span else abs(length) * 0.5,
                length_includes_head=True, color="tab:red"))
        return xd


def _build(data: AnimationData, robots: list[int]) -> Figure:
    R, L, d = data.wheel_radius, data.half_track, data.com_height
    t = data.t
    k_drawn = len(robots)
    single = k_drawn == 1
    overlaid = k_drawn > SIDE_BY_SIDE
    labelled = k_drawn <= LABELLED
    n_side = 1 if overlaid else k_drawn
    width = 10.0 + 2.5 * max(n_side - 2, 0)
    fig = Figure(figsize=(width, 6.0))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, height_ratios=(3, 2),
                            width_ratios=(max(n_side, 1), min(max(n_side, 2), 2)))
    side_grid = grid[0, 0].subgridspec(1, n_side)
    sides = [fig.add_subplot(side_grid[0, c]) for c in range(n_side)]
    top = fig.add_subplot(grid[0, 1])
    plots = fig.add_subplot(grid[1, :])
    fig.suptitle(data.title or "twipkit run")

    # --- side views: each follows its robot along x (overlaid: one view, a common axle)
    span = max(3.0 * d + 2 * R, 6 * R)
    for c, ax in enumerate(sides):
        ax.set_aspect("equal")
        ax.set_ylim(-0.2 * span, 1.0 * span)
        ax.axhline(0.0, color="saddlebrown", linewidth=2)
        if overlaid:
            ax.set_title(f"side view, {k_drawn} robots overlaid", fontsize=10)
            ax.set_xlabel("along the heading (m, each robot at its own axle)")
            ax.set_xlim(-0.6 * span, 0.6 * span)
        else:
            ax.set_title("side view" if single else f"robot {robots[c]}", fontsize=10,
                         color="black" if single else _colour(robots[c], single))
            ax.set_xlabel("x (m, along the heading)")
    drawn = [_SideRobot(sides[0 if overlaid else c], data, j, _colour(j, single), span,
                        overlaid, labelled) for c, j in enumerate(robots)]
    labels = [ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top",
                      fontsize=9 if n_side <= 2 else 7) for ax in sides]

    # --- top view: whole path extent
    top.set_aspect("equal", adjustable="box")
    top.set_xlabel("X (m)")
    top.set_ylabel("Y (m)")
    top.set_title("top view")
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
    marks = []
    for j in robots:
        colour = "tab:green" if single else _colour(j, single)
        (p,) = top.plot([], [], color=colour, linewidth=1.2, gid=f"path{j}")
        (b,) = top.plot([], [], color="black", linewidth=3)
        (h,) = top.plot([], [], color="red" if single else colour, linewidth=2)
        tag = top.text(0, 0, f" {j}", color=colour, fontsize=8) if (labelled and not single) \
            else None
        marks.append((j, p, b, h, tag))

    # --- time plots, with a cursor
    deg = 180.0 / math.pi
    twin = plots.twinx()
    for j, robot in zip(robots, drawn):
        end = robot.end
        colour = _colour(j, single)
        plots.plot(t[:end + 1], robot.phi[:end + 1] * deg, color=colour,
                   label="tilt phi (deg)" if single else f"robot {j}")
        twin.step(t[:end + 1], robot.u_mean[:end + 1], where="post",
                  color="tab:red" if single else colour, alpha=1.0 if single else 0.35,
                  linestyle="-" if single else ":",
                  label=f"mean command ({data.input_unit})")
    plots.set_xlabel("t (s)")
    plots.set_ylabel("tilt (deg)", color="tab:blue" if single else "black")
    plots.grid(True, alpha=0.3)
    if not single and labelled:
        plots.legend(loc="upper right", fontsize="x-small", ncol=min(k_drawn, 8))
    twin.set_ylabel(f"mean wheel command ({data.input_unit})" + ("" if single else
                    ", dotted"), color="tab:red" if single else "black")
    cursor = plots.axvline(t[0], color="black", linewidth=1, gid="cursor")
    fig.tight_layout()

    def update(tau: float) -> list[Any]:
        k = max(int(np.searchsorted(t, tau + 1e-12) - 1), 0)
        for c, robot in enumerate(drawn):
            xd = robot.update(k)
            if not overlaid:
                sides[c].set_xlim(xd - 0.6 * span, xd + 0.6 * span)
        for c, ax_label in enumerate(labels):
            if overlaid:
                ax_label.set_text(f"t = {t[k]:.2f} s")
                continue
            robot = drawn[c]
            kk = min(k, robot.end)
            ax_label.set_text(f"t = {t[kk]:.2f} s   phi = {robot.phi[kk] * deg:+.1f} deg\n"
                              f"command {robot.u[kk, 0]:+.2f} / {robot.u[kk, 1]:+.2f} "
                              f"{data.input_unit}")
        for j, p, b, h, tag in marks:
            kj = min(k, int(data.end_index[j]))
            p.set_data(data.X[j, :kj + 1], data.Y[j, :kj + 1])
            X, Y = float(data.X[j, kj]), float(data.Y[j, kj])
            psi = float(data.states[j, kj, STATE_INDEX["psi"]])
            # the axle, across the heading: (X, Y) +- L (-sin psi, cos psi)
            b.set_data([X + L * math.sin(psi), X - L * math.sin(psi)],
                       [Y - L * math.cos(psi), Y + L * math.cos(psi)])
            h.set_data([X, X + 2.5 * L * math.cos(psi)], [Y, Y + 2.5 * L * math.sin(psi)])
            if tag is not None:
                tag.set_position((X, Y))
        cursor.set_xdata([t[k], t[k]])
        return [cursor]

    fig._twip_update = update  # type: ignore[attr-defined]
    update(float(t[0]))
    return fig


def animate_scenario_run(scenario: Any, result: Any, out: str | Path, **options: Any) -> Path:
    """Animate a scenario's run (``twip simulate --animate``): the robot's geometry from the
    scenario, its course if it has one; a batch's robots (the first
    :data:`~twipkit.sim.output.BATCH_TRAJECTORIES`) side by side or overlaid."""
    from twipkit.config.assembly import build_model

    course = getattr(scenario, "course", None)
    waypoints = None if course is None else course.vertices
    data = animation_data_from_result(result, robot=build_model(scenario), course=waypoints,
                                      title=scenario.name)
    from twipkit.sim.output import BATCH_TRAJECTORIES

    # a batch: the robots its result folder keeps (twip animate on the folder draws the same)
    robots = list(range(min(result.n_robots, BATCH_TRAJECTORIES)))
    return animate(data, out, robots=options.pop("robots", robots), **options)
