import matplotlib

matplotlib.use("Agg")  # tests must run headless

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.patches import Circle
from PIL import Image

from otofrl_lib.sim import render


def make_episode(T=8, N=3, collide=False, dt=0.25):
    """Straight-line episode: robot goes up the y axis, humans cross along x."""
    s = np.linspace(0.0, 1.0, T + 1)[:, None]
    robot = np.hstack([np.zeros_like(s), -4 + 8 * s])
    ys = np.linspace(-2, 2, N) if N else np.zeros(0)
    start = np.stack([np.full(N, -4.0), ys], axis=1)
    goal = np.stack([np.full(N, 4.0), ys], axis=1)
    humans = start[None] + s[:, :, None] * (goal - start)[None]
    goals = np.broadcast_to(goal, (T + 1, N, 2)).copy()
    collisions = np.zeros(T, dtype=bool)
    if collide and T:
        collisions[-1] = True
    return dict(
        robot_positions=robot,
        robot_goal=np.array([0.0, 4.0]),
        robot_radius=0.3,
        human_positions=humans,
        human_goals=goals,
        human_radius=0.3,
        dt=dt,
        collisions=collisions,
    )


def n_circles(ax):
    return sum(isinstance(p, Circle) for p in ax.patches)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.mark.parametrize("T,N", [(8, 3), (8, 0), (0, 2), (0, 0), (12, 10)])
def test_plot_trajectory_shapes(T, N):
    ax = render.plot_trajectory(**make_episode(T, N), title="test")
    assert isinstance(ax, Axes)
    assert n_circles(ax) >= N + 1
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
    assert "robot" in [t.get_text() for t in ax.get_legend().get_texts()]
    ax.figure.canvas.draw()


def test_plot_trajectory_given_axes_and_collision():
    fig, ax = plt.subplots()
    ep = make_episode(8, 2, collide=True)
    ep["human_radius"] = np.array([0.2, 0.4])
    ep["human_goals"][5:, 0] = [4.0, 4.0]  # goal reassigned mid-episode
    out = render.plot_trajectory(ax, **ep)
    assert out is ax
    assert "collision" in ax.get_title()
    assert "collision" in [t.get_text() for t in ax.get_legend().get_texts()]


@pytest.mark.parametrize("T,N", [(6, 2), (0, 0)])
def test_animate_episode_writes_gif(tmp_path, T, N):
    before = plt.get_fignums()
    target = tmp_path / "sub" / "ep.gif"
    out = render.animate_episode(target, **make_episode(T, N, collide=True), fps=8, dpi=30)
    assert out == target and target.exists()
    with Image.open(target) as im:
        assert im.format == "GIF"
        assert getattr(im, "n_frames", 1) == T + 1
    assert sorted(p.name for p in target.parent.iterdir()) == ["ep.gif"]
    assert plt.get_fignums() == before


@pytest.mark.parametrize(
    "key,value,needle",
    [
        ("human_positions", np.zeros((8, 3, 2)), "human_positions has 8 steps but robot_positions has 9"),
        ("human_goals", np.zeros((9, 2, 2)), "human_goals"),
        ("human_radius", np.array([0.3, 0.3]), "human_radius"),
        ("collisions", np.zeros(9, dtype=bool), "collisions"),
        ("robot_goal", np.zeros(3), "robot_goal"),
    ],
)
def test_mismatched_shapes_raise(tmp_path, key, value, needle):
    ep = make_episode(8, 3)
    ep[key] = value
    with pytest.raises(ValueError, match=needle):
        render.plot_trajectory(**ep)
    with pytest.raises(ValueError, match=needle):
        render.animate_episode(tmp_path / "bad.gif", **ep)
    assert list(tmp_path.iterdir()) == []


def test_render_error_leaves_nothing(tmp_path, monkeypatch):
    calls = {"n": 0}
    original = render.PillowWriter.grab_frame

    def flaky_grab(self, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("boom")
        return original(self, **kwargs)

    monkeypatch.setattr(render.PillowWriter, "grab_frame", flaky_grab)
    target = tmp_path / "ep.gif"
    with pytest.raises(RuntimeError, match="boom"):
        render.animate_episode(target, **make_episode(6, 2), dpi=30)
    assert list(tmp_path.iterdir()) == []


def test_render_error_keeps_previous_file(tmp_path, monkeypatch):
    target = tmp_path / "ep.gif"
    target.write_bytes(b"old")

    def broken_finish(self):
        raise OSError("disk full")

    monkeypatch.setattr(render.PillowWriter, "finish", broken_finish)
    with pytest.raises(OSError, match="disk full"):
        render.animate_episode(target, **make_episode(4, 1), dpi=30)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["ep.gif"]


def test_animate_episode_writes_weights_beside_the_humans(tmp_path):
    ep = make_episode(6, 2)
    weights = np.tile([0.25, 0.75], (7, 1))  # [T+1, N]
    out = render.animate_episode(tmp_path / "w.gif", **ep, dpi=30, human_weights=weights)
    with Image.open(out) as im:
        assert getattr(im, "n_frames", 1) == 7
    with pytest.raises(ValueError, match=r"human_weights must have shape \[T\+1, N\]=\[7, 2\], got \[6, 2\]"):
        render.animate_episode(tmp_path / "bad.gif", **ep, human_weights=weights[:6])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.gif"]


def test_comparison_figure_puts_every_panel_on_the_same_axes():
    near, far = make_episode(8, 2), make_episode(8, 2)
    far["robot_positions"] = far["robot_positions"] + [3.0, 0.0]  # this robot detours to the right
    fig = render.comparison_figure({"near": near, "far": far, "third": make_episode(4, 1, collide=True)}, columns=2)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in panels] == ["near", "far", "third (collision)"]
    assert len({ax.get_xlim() for ax in panels}) == 1 and len({ax.get_ylim() for ax in panels}) == 1
    assert panels[0].get_xlim()[1] > 3.0  # the common axes hold the detour
    assert all(ax.get_legend() is None for ax in panels) and len(fig.legends) == 1
    with pytest.raises(ValueError, match="at least one panel"):
        render.comparison_figure({})


def test_episode_arrays_of_a_rollout_episode_plot():
    from otofrl_lib.config import sim_config
    from otofrl_lib.policies import OrcaPolicy
    from otofrl_lib.rollout import rollout
    from otofrl_lib.sim import scenarios

    sim = sim_config()
    episode = rollout(OrcaPolicy(), scenarios.scenario_seed("test", np.arange(1)), sim, progress=False)[0]
    arrays = render.episode_arrays(episode, sim)
    assert arrays["robot_positions"].shape == (len(episode["actions"]) + 1, 2)
    assert arrays["collisions"].shape == (len(episode["actions"]),)
    render.plot_trajectory(**arrays)


def test_radar_map_draws_people_command_and_goal_and_refuses_bad_shapes(tmp_path):
    ax = render.radar_map(
        people=np.array([[1.0, 0.5], [-2.0, 1.0]]),
        command=np.array([0.8, 0.1]),
        goal=np.array([12.0, 0.0]),
        radar_range=5.0,
        title="t = 0",
    )
    assert ax.get_xlim() == (-5.0, 5.0) and ax.get_title() == "t = 0"
    assert n_circles(ax) == 2  # one disc per person
    goal_marker = [line for line in ax.lines if line.get_marker() == "*"][0]
    assert goal_marker.get_xdata()[0] == pytest.approx(4.75)  # out of range: drawn on the rim
    with pytest.raises(ValueError, match="radar_map needs people"):
        render.radar_map(people=np.zeros(2), command=np.zeros(2), goal=np.zeros(2))
    out = render.animate_radar(
        tmp_path / "radar.gif",
        people=[np.zeros((0, 2)), np.array([[1.0, 1.0]])],
        commands=np.zeros((2, 2)),
        goals=np.ones((2, 2)),
        times=np.array([0.0, 0.25]),
        dpi=30,
    )
    with Image.open(out) as im:
        assert getattr(im, "n_frames", 1) == 2
    with pytest.raises(ValueError, match="one entry per state"):
        render.animate_radar(
            tmp_path / "bad.gif",
            people=[np.zeros((0, 2))],
            commands=np.zeros((2, 2)),
            goals=np.ones((2, 2)),
            times=np.zeros(2),
        )


def test_plot_recorded_window_draws_each_present_track():
    people = np.full((5, 3, 2), np.nan)
    people[:, 0] = np.linspace([0, 0], [1, 1], 5)  # present throughout
    people[2:, 1] = np.linspace([3, 0], [3, 2], 3)  # enters at step 2; pedestrian 2 never appears
    ax = render.plot_recorded_window(
        people=people,
        robot_positions=np.linspace([0, -2], [0, 2], 5),
        robot_goal=[0, 2],
        robot_radius=0.3,
        dt=0.25,
        title="w",
    )
    tracks = [line for line in ax.lines if line.get_color() == "tab:blue" and line.get_marker() in ("None", "")]
    assert len(tracks) == 2 and ax.get_title() == "w"
    with pytest.raises(ValueError, match="needs people"):
        render.plot_recorded_window(
            people=people, robot_positions=np.zeros((4, 2)), robot_goal=[0, 2], robot_radius=0.3, dt=0.25
        )
