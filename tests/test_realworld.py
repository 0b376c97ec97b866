"""Recorded pedestrians around the simulated robot, and a robot log replayed through a policy."""

import json
import subprocess
import sys

import numpy as np
import pytest

from otofrl_lib.config import realworld_config, sim_config
from otofrl_lib.paths import repo_root
from otofrl_lib.policies import OrcaPolicy, Policy
from otofrl_lib.realworld import log as robot_log
from otofrl_lib.realworld import rosbag
from otofrl_lib.realworld.ethucy import Recording, read_ethucy
from otofrl_lib.realworld.replay import RecordedCrowd, Windows, choose_windows, evaluate_replay
from otofrl_lib.rollout import rollout
from otofrl_lib.sim.crowd import COLLISION, SUCCESS

SIM = sim_config()
STEPS = SIM.max_steps + 1


class StraightToGoal(Policy):
    name = "straight"

    def act(self, obs):
        return np.tile([SIM.v_max, 0.0], (len(obs), 1))  # full speed along the frame's x axis, at the goal


def walkers(start, velocity, steps=STEPS + 20) -> Recording:
    """Pedestrians walking at constant velocity from ``start`` [P, 2]: ``velocity`` [P, 2]."""
    t = np.arange(steps) * SIM.time_step
    position = np.asarray(start, float)[None] + t[:, None, None] * np.asarray(velocity, float)[None]
    return Recording(t, position, np.arange(len(start)), SIM.time_step, "walkers")


def one_window(recording, start=(0.0, 0.0), goal=(8.0, 0.0)) -> RecordedCrowd:
    return RecordedCrowd(recording, Windows(np.array([0]), np.array([start]), np.array([goal])))


def test_padding_fills_the_observation_and_cannot_cause_a_collision_or_discomfort():
    # Two pedestrians, far off the robot's path: the other three observed slots are padding.
    recording = walkers([[0.0, 6.0], [4.0, -6.0]], [[0.5, 0.0], [-0.5, 0.0]])
    world = one_window(recording)
    episode = rollout(StraightToGoal(), [0], SIM, progress=False, world=world)[0]
    assert episode["infos"]["event"][-1] == SUCCESS
    assert episode["rewards"].sum() == SIM.success_reward  # no discomfort term on the way
    obs = episode["observations"]  # [T+1, 5, 13]: px, py of each slot at 6, 7 (robot frame), d_i at 11
    np.testing.assert_allclose(obs[:, 2:, 6], -world.padding_distance, atol=1e-5)  # behind the robot
    np.testing.assert_allclose(obs[:, 2:, 7], 0.0, atol=1e-5)
    np.testing.assert_allclose(obs[1:, 2:, 8:10], obs[1:, 2:, 4:6], atol=1e-6)  # moving with it
    observed = episode["infos"]["human_positions"]  # [T+1, 5, 2]: the real ones first, nearest first
    for k in range(len(observed)):
        np.testing.assert_array_equal(np.sort(observed[k, :2], axis=0), np.sort(recording.position[k], axis=0))


def test_a_pedestrian_walking_into_the_robot_collides_whatever_the_robot_observes():
    # Six pedestrians: five stand near the start, the sixth walks down the robot's path towards it.
    standing = [[-1.0, 1.5 + 0.3 * i] for i in range(5)]
    recording = walkers(standing + [[6.0, 0.0]], [[0.0, 0.0]] * 5 + [[-1.0, 0.0]])
    episode = rollout(StraightToGoal(), [0], SIM, progress=False, world=one_window(recording))[0]
    assert episode["infos"]["event"][-1] == COLLISION
    assert episode["rewards"][-1] == SIM.collision_penalty
    # The pedestrians never react: the observed ones are the recorded ones, the five nearest to the robot.
    for k, robot in enumerate(episode["infos"]["robot_position"]):
        nearest = np.argsort(np.linalg.norm(recording.position[k] - robot, axis=1), kind="stable")[:5]
        np.testing.assert_array_equal(episode["infos"]["human_positions"][k], recording.position[k][nearest])


def test_windows_follow_their_rule_and_their_seed():
    rng = np.random.default_rng(3)
    recording = walkers(rng.uniform(-5, 5, (12, 2)), rng.uniform(-1, 1, (12, 2)), steps=STEPS + 60)
    windows = choose_windows(recording, 10, SIM, seed=7)
    assert len(set(windows.start.tolist())) == 10 and windows.start.max() <= len(recording.time) - STEPS
    np.testing.assert_allclose(np.linalg.norm(windows.robot_goal - windows.robot_start, axis=1), 8.0)
    for start, robot in zip(windows.start, windows.robot_start):
        gap = np.linalg.norm(recording.position[start] - robot, axis=1) - SIM.robot_radius - SIM.human_radius
        assert gap.min() >= 0.5
        centre = recording.position[start : start + STEPS].reshape(-1, 2).mean(axis=0)
        np.testing.assert_allclose((robot + windows.robot_goal[list(windows.start).index(start)]) / 2, centre)
    again = choose_windows(recording, 10, SIM, seed=7)
    np.testing.assert_array_equal(again.robot_goal, windows.robot_goal)
    with pytest.raises(ValueError, match="only 61 windows meet the rule, 100 asked for"):
        choose_windows(recording, 100, SIM, seed=7)


def test_orca_among_recorded_pedestrians_is_measured_like_table_ii():
    rng = np.random.default_rng(0)
    recording = walkers(rng.uniform(-4, 4, (8, 2)), rng.uniform(-1, 1, (8, 2)), steps=STEPS + 30)
    world = RecordedCrowd(recording, choose_windows(recording, 6, SIM, seed=1))
    result = evaluate_replay(OrcaPolicy.from_sim(SIM, 0.02), world, SIM, progress=False)
    assert result.summary["episodes"] == 6
    assert result.summary["success_rate"] + result.summary["collision_rate"] + result.summary["timeout_rate"] == 1.0
    assert result.scenario_seeds.tolist() == list(range(6))


def test_a_log_of_a_replay_reads_back_and_gives_the_replays_commands(tmp_path):
    recording = walkers([[2.0, 1.0], [5.0, -1.5], [3.0, 3.0]], [[0.3, -0.4], [-0.6, 0.5], [0.0, -0.8]])
    world = one_window(recording)
    policy = OrcaPolicy.from_sim(SIM, 0.02)
    episode = rollout(policy, [0], SIM, progress=False, world=world)[0]
    frames, odometry = robot_log.from_replay(episode, world)
    rosbag.write_bag(tmp_path / "log", people=frames, odometry=odometry)
    logged = robot_log.read_log(tmp_path / "log", "/people_tracker_measurements", "/odom")
    np.testing.assert_allclose(logged.robot_position, episode["infos"]["robot_position"], atol=1e-9)
    np.testing.assert_allclose(logged.people_position, recording.position[: len(logged.time)], atol=1e-9)
    # ORCA is a function of the observation, and the log gives the replay's observations: the same commands.
    commands = robot_log.commands(policy, logged, world.windows.robot_goal[0], SIM, world.padding_distance)
    np.testing.assert_allclose(commands[:-1], episode["actions"], atol=1e-5)
    people, goal = robot_log.radar_view(logged, world.windows.robot_goal[0], radar_range=5.0)
    assert len(people) == len(logged.time) and goal.shape == (len(logged.time), 2)
    np.testing.assert_allclose(goal[:, 1], 0.0, atol=1e-9)  # the goal lies on the robot frame's x axis


def test_a_log_without_detections_near_an_odometry_stamp_is_refused(tmp_path):
    recording = walkers([[2.0, 1.0]], [[0.3, -0.4]])
    world = one_window(recording)
    episode = rollout(StraightToGoal(), [0], SIM, progress=False, world=world)[0]
    frames, odometry = robot_log.from_replay(episode, world)
    rosbag.write_bag(tmp_path / "log", people=frames[:3], odometry=odometry)
    with pytest.raises(rosbag.BagError, match="no /people_tracker_measurements message within 0.125 s"):
        robot_log.read_log(tmp_path / "log", "/people_tracker_measurements", "/odom")


def test_the_command_line_evaluates_a_method_on_any_ethucy_file(tmp_path):
    rng = np.random.default_rng(5)
    lines = [
        f"{10 * k:.1f}\t{p + 1:.1f}\t{-4 + 0.4 * k + p:.3f}\t{rng.uniform(-3, 3):.3f}"
        for p in range(4)
        for k in range(80)
    ]
    path = tmp_path / "scene.txt"
    path.write_text("\n".join(lines) + "\n")
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "otofrl_lib.realworld",
            "evaluate",
            "--trajectories",
            str(path),
            "--method",
            "ORCA",
            "--windows",
            "3",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["method"] == "ORCA" and result["windows"] == 3 and result["summary"]["episodes"] == 3
    bad = tmp_path / "bad.txt"
    bad.write_text("0\t1\t0.0\n")
    run = subprocess.run(
        [sys.executable, "-m", "otofrl_lib.realworld", "evaluate", "--trajectories", str(bad), "--method", "ORCA"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2 and "bad.txt, line 1: found 3 columns, expected 4" in run.stderr


def test_zara_windows_at_the_notebooks_settings():
    rw = realworld_config()
    recording = read_ethucy(repo_root() / rw.trajectories, frame_rate=rw.frame_rate)
    windows = choose_windows(recording, rw.windows, SIM, seed=rw.seed)
    assert len(windows) == rw.windows >= 100
