"""Static trajectory plots and GIF animations of one crowd-navigation episode.

All functions take world-frame NumPy arrays for a single episode:
robot_positions [T+1, 2], robot_goal [2], human_positions / human_goals
[T+1, N, 2], human_radius scalar or [N], collisions bool [T] or None.
"""

from __future__ import annotations

import pathlib

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from otofrl_lib.config import SimConfig
from otofrl_lib.io import atomic_path
from otofrl_lib.sim.crowd import COLLISION

ROBOT_COLOR = "gold"
ROBOT_EDGE = "darkgoldenrod"


def _validate(robot_positions, robot_goal, robot_radius, human_positions, human_goals, human_radius, dt, collisions):
    """Check shapes agree and return normalised float/bool arrays."""
    rp = np.asarray(robot_positions, dtype=float)
    if rp.ndim != 2 or rp.shape[1] != 2 or rp.shape[0] < 1:
        raise ValueError(f"robot_positions must have shape [T+1, 2], got {rp.shape}")
    steps = rp.shape[0]
    rg = np.asarray(robot_goal, dtype=float)
    if rg.shape != (2,):
        raise ValueError(f"robot_goal must have shape [2], got {rg.shape}")
    if not np.isfinite(robot_radius) or robot_radius <= 0:
        raise ValueError(f"robot_radius must be a positive number, got {robot_radius}")
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be a positive number, got {dt}")
    arrays = {}
    for name, value in (("human_positions", human_positions), ("human_goals", human_goals)):
        a = np.asarray(value, dtype=float)
        if a.size == 0 and a.ndim != 3:  # allow [] for a crowd-free episode
            a = a.reshape(steps, 0, 2)
        if a.ndim != 3 or a.shape[2] != 2:
            raise ValueError(f"{name} must have shape [T+1, N, 2], got {a.shape}")
        if a.shape[0] != steps:
            raise ValueError(f"{name} has {a.shape[0]} steps but robot_positions has {steps}")
        arrays[name] = a
    hp, hg = arrays["human_positions"], arrays["human_goals"]
    if hg.shape != hp.shape:
        raise ValueError(f"human_goals has shape {hg.shape} but human_positions has {hp.shape}")
    n = hp.shape[1]
    hr = np.asarray(human_radius, dtype=float)
    if hr.ndim == 0:
        hr = np.full(n, float(hr))
    if hr.shape != (n,):
        raise ValueError(f"human_radius must be a scalar or have shape [{n}], got {hr.shape}")
    col = None
    if collisions is not None:
        col = np.asarray(collisions, dtype=bool)
        if col.shape != (steps - 1,):
            raise ValueError(f"collisions must have shape [T]=[{steps - 1}] (one per step), got {col.shape}")
    return rp, rg, float(robot_radius), hp, hg, hr, float(dt), col


def episode_arrays(episode: dict, cfg: SimConfig) -> dict:
    """The keyword arguments of ``plot_trajectory`` and ``animate_episode`` for an episode of ``rollout``."""
    info = episode["infos"]
    return dict(
        robot_positions=info["robot_position"],
        robot_goal=info["robot_goal"][0],
        robot_radius=cfg.robot_radius,
        human_positions=info["human_positions"],
        human_goals=info["human_goals"],
        human_radius=cfg.human_radius,
        dt=cfg.time_step,
        collisions=info["event"][1:] == COLLISION,
    )


def _human_colors(n):
    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % cmap.N) for i in range(n)]


def _set_limits(ax, rp, rg, rr, hp, hg, hr):
    # Limits cover every point the episode visits so animation frames never rescale.
    pts = np.concatenate([rp, rg[None], hp.reshape(-1, 2), hg.reshape(-1, 2)])
    margin = max(rr, float(hr.max()) if hr.size else 0.0) + 0.5
    lo, hi = pts.min(0) - margin, pts.max(0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_trajectory(
    ax=None,
    *,
    robot_positions,
    robot_goal,
    robot_radius,
    human_positions,
    human_goals,
    human_radius,
    dt,
    collisions=None,
    title=None,
    time_marks_every=1.0,
    legend=True,
):
    """Draw a CrowdNav-style trajectory plot of one episode and return the Axes.

    Paths are lines; discs with the elapsed time written inside are drawn every
    ``time_marks_every`` seconds (and at the final step). With ``ax=None`` a new
    pyplot figure is created so notebooks display it; close it when scripting.
    ``legend=False`` leaves the legend out (panels of one figure share one).
    """
    rp, rg, rr, hp, hg, hr, dt, col = _validate(
        robot_positions, robot_goal, robot_radius, human_positions, human_goals, human_radius, dt, collisions
    )
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 7))
    last = rp.shape[0] - 1
    stride = max(1, int(round(time_marks_every / dt)))
    marks = sorted(set(range(0, last + 1, stride)) | {last})
    colors = _human_colors(hp.shape[1])

    def discs(path, radius, face, edge):
        for k in marks:
            ax.add_patch(Circle(path[k], radius, facecolor=face, edgecolor=edge, alpha=0.35, lw=1, zorder=2))
            ax.text(*path[k], f"{k * dt:.1f}", fontsize=6, ha="center", va="center", zorder=3)

    for i, c in enumerate(colors):
        ax.plot(hp[:, i, 0], hp[:, i, 1], color=c, lw=1.2, zorder=1, label=f"human {i}")
        discs(hp[:, i], hr[i], c, c)
        ax.plot(*hp[0, i], "o", color=c, ms=3, zorder=4)
        ax.plot(*hg[0, i], "x", color=c, ms=7, mew=2, zorder=4)
        # Humans that reach their goal get a new one; show later goals faintly.
        later = np.unique(hg[1:, i], axis=0)
        later = later[np.any(later != hg[0, i], axis=1)]
        if len(later):
            ax.plot(later[:, 0], later[:, 1], "x", color=c, ms=5, alpha=0.45, zorder=4)

    ax.plot(rp[:, 0], rp[:, 1], color=ROBOT_EDGE, lw=2, zorder=1, label="robot")
    discs(rp, rr, ROBOT_COLOR, ROBOT_EDGE)
    ax.plot(*rp[0], "o", color="black", ms=5, zorder=4, label="start")
    ax.plot(*rg, "*", color="red", ms=15, mec="darkred", zorder=4, label="goal")

    collided = col is not None and bool(col.any())
    if collided:
        ax.add_patch(Circle(rp[-1], rr, fill=False, edgecolor="red", lw=2, zorder=5))
        ax.plot(*rp[-1], "X", color="red", ms=12, zorder=6, label="collision")

    _set_limits(ax, rp, rg, rr, hp, hg, hr)
    heading = title or ""
    if collided:
        heading = f"{heading} (collision)" if heading else "collision"
    if heading:
        ax.set_title(heading)
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    return ax


def comparison_figure(panels: dict[str, dict], columns: int = 4, panel_size: float = 3.6):
    """One ``plot_trajectory`` panel per title -> keyword arguments (the same scenario played by several
    methods), on common axes so the paths compare at a glance; returns the pyplot figure."""
    if not panels:
        raise ValueError("comparison_figure needs at least one panel")
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(panel_size * columns, panel_size * rows), squeeze=False)
    for ax, (title, arrays) in zip(axes.flat, panels.items()):
        plot_trajectory(ax, **arrays, title=title, legend=False)
        ax.title.set_fontsize("small")
    used = axes.flat[: len(panels)]
    low = np.min([[ax.get_xlim()[0], ax.get_ylim()[0]] for ax in used], axis=0)
    high = np.max([[ax.get_xlim()[1], ax.get_ylim()[1]] for ax in used], axis=0)
    for ax in used:
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    handles = [
        Line2D([], [], color=ROBOT_EDGE, lw=2, label="robot"),
        Line2D([], [], marker="*", ls="", color="red", ms=10, label="robot goal"),
        Line2D([], [], marker="X", ls="", color="red", ms=8, label="collision"),
        Line2D([], [], marker="x", ls="", color="gray", label="human goal"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize="small")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


def plot_recorded_window(
    ax=None, *, people, robot_positions, robot_goal, robot_radius, dt, collisions=None, title=None, time_marks_every=2.0
):
    """A robot episode among recorded pedestrians, on the scene's coordinates: every pedestrian's track
    over the episode (``people`` [T+1, P, 2], NaN where absent) as a thin line with its end marked,
    the robot's path with its time every ``time_marks_every`` s, its goal, and a collision."""
    people, rp = np.asarray(people, dtype=float), np.asarray(robot_positions, dtype=float)
    if people.ndim != 3 or people.shape[2] != 2 or rp.shape != (people.shape[0], 2):
        raise ValueError(
            f"plot_recorded_window needs people [T+1, P, 2] and robot_positions [T+1, 2]; got "
            f"{people.shape} and {rp.shape}"
        )
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 6))
    seen = ~np.isnan(people[..., 0]).all(axis=0)  # [P] pedestrians present at some step
    for track in people[:, seen].transpose(1, 0, 2):  # [T+1, 2] each
        ax.plot(track[:, 0], track[:, 1], color="tab:blue", lw=0.8, alpha=0.6, zorder=1)
        last = track[~np.isnan(track[:, 0])][-1]
        ax.plot(*last, "o", color="tab:blue", ms=3, zorder=2)
    ax.plot(rp[:, 0], rp[:, 1], color=ROBOT_EDGE, lw=2, zorder=3)
    stride = max(1, int(round(time_marks_every / dt)))
    for k in range(0, len(rp), stride):
        ax.add_patch(Circle(rp[k], robot_radius, facecolor=ROBOT_COLOR, edgecolor=ROBOT_EDGE, alpha=0.5, zorder=3))
        ax.text(*rp[k], f"{k * dt:.0f}", fontsize=6, ha="center", va="center", zorder=4)
    ax.plot(*rp[0], "o", color="black", ms=5, zorder=4)
    ax.plot(*np.asarray(robot_goal, dtype=float), "*", color="red", ms=15, mec="darkred", zorder=4)
    if collisions is not None and np.asarray(collisions).any():
        ax.plot(*rp[-1], "X", color="red", ms=12, zorder=5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    return ax


def animate_episode(
    path,
    *,
    robot_positions,
    robot_goal,
    robot_radius,
    human_positions,
    human_goals,
    human_radius,
    dt,
    collisions=None,
    title=None,
    fps=8,
    dpi=80,
    human_weights=None,
):
    """Write a GIF (one frame per state) of the episode to ``path`` atomically.

    ``human_weights`` [T+1, N] (e.g. SARL's attention over the humans at each state) are written
    beside each human, as CrowdNav draws them.

    Returns the resolved output path. Parent directories are created; on any
    error no file is left at ``path`` and the temporary file is removed.
    """
    rp, rg, rr, hp, hg, hr, dt, col = _validate(
        robot_positions, robot_goal, robot_radius, human_positions, human_goals, human_radius, dt, collisions
    )
    weights = None
    if human_weights is not None:
        weights = np.asarray(human_weights, dtype=float)
        if weights.shape != hp.shape[:2]:
            raise ValueError(f"human_weights must have shape [T+1, N]={list(hp.shape[:2])}, got {list(weights.shape)}")
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    collided = col is not None and bool(col.any())

    # A bare Figure (not pyplot) is never registered with a GUI backend, so
    # nothing leaks and the user's interactive backend is left untouched.
    fig = Figure(figsize=(6, 6), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _set_limits(ax, rp, rg, rr, hp, hg, hr)
    if title:
        ax.set_title(title)
    colors = _human_colors(hp.shape[1])
    ax.plot(*rg, "*", color="red", ms=15, mec="darkred", zorder=4)
    (robot_trail,) = ax.plot([], [], color=ROBOT_EDGE, lw=1.5, zorder=1)
    robot_disc = ax.add_patch(Circle(rp[0], rr, facecolor=ROBOT_COLOR, edgecolor=ROBOT_EDGE, zorder=3))
    trails, human_discs, goal_marks = [], [], []
    for i, c in enumerate(colors):
        trails.append(ax.plot([], [], color=c, lw=1, zorder=1)[0])
        human_discs.append(ax.add_patch(Circle(hp[0, i], hr[i], facecolor=c, alpha=0.6, zorder=2)))
        goal_marks.append(ax.plot([], [], "x", color=c, ms=7, mew=2, zorder=4)[0])
    labels = [ax.text(0, 0, "", fontsize=8, zorder=5) for _ in colors] if weights is not None else []
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=10)
    ax.legend(
        handles=[
            Line2D([], [], marker="o", ls="", color=ROBOT_COLOR, label="robot"),
            Line2D([], [], marker="*", ls="", color="red", label="goal"),
        ],
        loc="upper right",
        fontsize="small",
    )

    def draw_step(k):
        robot_trail.set_data(rp[: k + 1, 0], rp[: k + 1, 1])
        robot_disc.center = rp[k]
        for i in range(len(colors)):
            trails[i].set_data(hp[: k + 1, i, 0], hp[: k + 1, i, 1])
            human_discs[i].center = hp[k, i]
            goal_marks[i].set_data([hg[k, i, 0]], [hg[k, i, 1]])
        for i, label in enumerate(labels):
            label.set_position(hp[k, i] + hr[i])
            label.set_text(f"{weights[k, i]:.2f}")
        hit = collided and k == rp.shape[0] - 1
        robot_disc.set_edgecolor("red" if hit else ROBOT_EDGE)
        robot_disc.set_linewidth(3 if hit else 1)
        clock.set_text(f"t = {k * dt:.2f} s" + ("  collision" if hit else ""))
        clock.set_color("red" if hit else "black")

    try:
        return _write_gif(path, fig, draw_step, rp.shape[0], fps, dpi)
    finally:
        fig.clear()


def _write_gif(path: pathlib.Path, fig: Figure, draw_step, frames: int, fps: int, dpi: int) -> pathlib.Path:
    """Draw ``frames`` frames with ``draw_step(k)`` into a GIF at ``path``, atomically: on any error no
    file is left at ``path`` (an earlier one stays) and the temporary file is removed."""
    writer = PillowWriter(fps=fps)
    # setup/grab/finish instead of writer.saving(): its finally-clause would
    # write a partial GIF (or raise anew) and mask the original error.
    with atomic_path(path, suffix=".tmp.gif") as tmp, matplotlib.rc_context({"savefig.bbox": None}):
        writer.setup(fig, tmp, dpi=dpi)
        for k in range(frames):
            draw_step(k)
            writer.grab_frame()
        writer.finish()
    return path


def _radar_axes(ax, radar_range: float) -> None:
    ax.set_xlim(-radar_range, radar_range)
    ax.set_ylim(-radar_range, radar_range)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(-np.floor(radar_range), np.floor(radar_range) + 1))
    ax.set_yticks(np.arange(-np.floor(radar_range), np.floor(radar_range) + 1))
    ax.grid(True, color="0.85")
    ax.set_xlabel("towards the goal (m)")
    ax.set_ylabel("left (m)")


def radar_map(ax=None, *, people, command, goal, radar_range=5.0, human_radius=0.3, title=None):
    """The paper's radar map of one logged state, in the robot frame (origin at the robot, x towards its
    goal): a grid, the robot as a black dot, the people as red dots ([P, 2]), the commanded velocity
    ([2], m/s, drawn as an arrow of its length in metres per second) and the goal ([2]; on the rim
    when out of range)."""
    people, command, goal = np.asarray(people, dtype=float), np.asarray(command, dtype=float), np.asarray(goal, float)
    if people.ndim != 2 or people.shape[1] != 2 or command.shape != (2,) or goal.shape != (2,):
        raise ValueError(
            f"radar_map needs people [P, 2], command [2], goal [2]; got {people.shape}, {command.shape}, {goal.shape}"
        )
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    _radar_axes(ax, radar_range)
    rim = goal * min(1.0, 0.95 * radar_range / max(float(np.linalg.norm(goal)), 1e-9))
    ax.plot(*rim, "*", color="red", ms=12, mec="darkred", zorder=3)
    for p in people:
        ax.add_patch(Circle(p, human_radius, facecolor="red", edgecolor="darkred", alpha=0.8, zorder=2))
    ax.plot(0, 0, "o", color="black", ms=9, zorder=4)
    ax.arrow(0, 0, *command, width=0.04, color="black", length_includes_head=True, zorder=5)
    if title:
        ax.set_title(title)
    return ax


def animate_radar(path, *, people, commands, goals, times, radar_range=5.0, human_radius=0.3, title="", fps=4, dpi=80):
    """A GIF of the radar map, one frame per logged state: ``people`` a list of [P_k, 2], ``commands`` and
    ``goals`` [K, 2], ``times`` [K] s, all in the robot frame of each state. Written atomically."""
    commands, goals, times = np.asarray(commands, float), np.asarray(goals, float), np.asarray(times, float)
    if not (len(people) == len(commands) == len(goals) == len(times)):
        raise ValueError(
            f"animate_radar needs one entry per state: {len(people)} people frames, {len(commands)} "
            f"commands, {len(goals)} goals, {len(times)} times"
        )
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(5, 5), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()

    def draw_step(k):
        ax.clear()
        radar_map(
            ax,
            people=people[k],
            command=commands[k],
            goal=goals[k],
            radar_range=radar_range,
            human_radius=human_radius,
            title=f"{title}  t = {times[k]:.2f} s",
        )

    try:
        return _write_gif(path, fig, draw_step, len(times), fps, dpi)
    finally:
        fig.clear()
