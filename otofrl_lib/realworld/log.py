"""A robot's log replayed through a policy: what it would command at every logged state (the paper's
real-world experiment, Fig. "Testing of robots in real situations", without a robot to drive).

A log is a ROS 2 bag with the people detections and the chassis odometry (``rosbag``); the
detections are aligned to the odometry's stamps, the joint state is built as in the replay of
recorded pedestrians (``replay.observed_people``: the nearest ``n_humans``, padded behind the
robot), and the policy is asked for its command at each state in turn, open loop: the log's robot
goes where it went, whatever the policy says. ``from_replay`` writes the content of such a log from
a replay episode, for a log made of recorded pedestrians and a simulated robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from otofrl_lib.config import SimConfig
from otofrl_lib.policies.base import Policy
from otofrl_lib.realworld import rosbag
from otofrl_lib.realworld.replay import RecordedCrowd, nearest_gap, observed_people
from otofrl_lib.sim import crowd, observe


@dataclass(frozen=True)
class RobotLog:
    """The robot and the people it detected, on the odometry's clock."""

    time: np.ndarray  # [K] s, the odometry stamps
    robot_position: np.ndarray  # [K, 2]
    robot_velocity: np.ndarray  # [K, 2] world frame
    robot_yaw: np.ndarray  # [K]
    people_position: np.ndarray  # [K, P, 2], NaN beyond the people detected at that stamp
    people_velocity: np.ndarray  # [K, P, 2]


def read_log(path, people_topic: str, odometry_topic: str, *, max_speed: float = 2.5) -> RobotLog:
    """The log in the bag at ``path``: each odometry stamp with the detections nearest in time, which
    must lie within half the odometry's median period (else an error naming both topics)."""
    frames = rosbag.read_people(path, people_topic)
    odometry = rosbag.read_odometry(path, odometry_topic)
    if not frames or not len(odometry.time):
        raise rosbag.BagError(
            f"{path}: {people_topic} has {len(frames)} messages, {odometry_topic} "
            f"{len(odometry.time)}; a log needs both"
        )
    velocities = rosbag.people_velocities(frames, max_speed)  # [P_k, 2] per frame
    people_time = np.array([f.time for f in frames])
    nearest = np.abs(people_time[None] - odometry.time[:, None]).argmin(axis=1)  # [K]
    period = np.median(np.diff(odometry.time)) if len(odometry.time) > 1 else np.inf
    late = np.abs(people_time[nearest] - odometry.time) > period / 2
    if late.any():
        k = int(np.flatnonzero(late)[0])
        raise rosbag.BagError(
            f"{path}: no {people_topic} message within {period / 2:.3f} s of the {odometry_topic} "
            f"stamp {odometry.time[k]:.3f} s"
        )
    width = max(len(f.ids) for f in frames)
    position = np.full((len(nearest), width, 2), np.nan)
    velocity = np.full((len(nearest), width, 2), np.nan)
    for k, j in enumerate(nearest):
        position[k, : len(frames[j].ids)] = frames[j].position
        velocity[k, : len(frames[j].ids)] = velocities[j]
    return RobotLog(odometry.time, odometry.position, odometry.velocity, odometry.yaw, position, velocity)


def from_replay(episode: dict, world: RecordedCrowd, time_offset: float = 0.0) -> tuple[list, rosbag.Odometry]:
    """The detections and odometry a robot would have logged in a replay ``episode`` of ``world`` (a
    rollout episode, its seed the window): every recorded pedestrian present at each state, by id,
    and the simulated robot's states."""
    info, steps = episode["infos"], len(episode["actions"]) + 1
    clock = world.windows.start[int(episode["seed"])] + np.arange(steps)  # [K]
    time = time_offset + clock * world.recording.dt
    frames = []
    for k, t in enumerate(clock):
        present = world.recording.present[t]
        ids = [str(i) for i in world.recording.ids[present]]
        frames.append(rosbag.PeopleFrame(float(time[k]), ids, world.recording.position[t][present]))
    heading = observe.frame_angle(info["robot_position"][0], info["robot_goal"][0])  # fixed: start to goal
    yaw = np.full(steps, heading)
    return frames, rosbag.Odometry(time, info["robot_position"].copy(), yaw, info["robot_velocity"].copy())


def joint_states(log: RobotLog, goal: np.ndarray, cfg: SimConfig, padding_distance: float) -> np.ndarray:
    """The policy's observation [K, n_humans, 13] at each logged state, the robot heading for ``goal`` [2]."""
    goals = np.broadcast_to(goal, log.robot_position.shape).astype(np.float64)
    people, velocity = observed_people(
        log.robot_position,
        log.robot_velocity,
        goals,
        log.people_position,
        log.people_velocity,
        cfg.n_humans,
        padding_distance,
    )
    return observe.joint_state(
        log.robot_position,
        log.robot_velocity,
        goals,
        log.robot_yaw,
        cfg.robot_radius,
        cfg.robot_v_pref,
        people,
        velocity,
        cfg.human_radius,
    )


def commands(policy: Policy, log: RobotLog, goal: np.ndarray, cfg: SimConfig, padding_distance: float) -> np.ndarray:
    """The velocity [K, 2] (robot frame, clipped to v_max) ``policy`` commands at each logged state, in
    order, as one episode; after each it records the reward of eq. (5) at the next logged state."""
    obs = joint_states(log, goal, cfg, padding_distance)
    policy.reset(np.ones(1, dtype=bool))
    actions = np.zeros((len(obs), 2))
    for k in range(len(obs)):
        actions[k] = crowd.clip_norm(np.asarray(policy.act(obs[k : k + 1]), dtype=np.float64), cfg.v_max)[0]
        after = log.robot_position[min(k + 1, len(obs) - 1)][None]
        reached = np.linalg.norm(after - goal, axis=1) <= cfg.robot_radius
        gap = nearest_gap(log.people_position[min(k + 1, len(obs) - 1)][None], after, cfg)
        outcome = crowd.reward_and_outcome(gap, reached, np.array([k + 1 >= cfg.max_steps]), cfg)
        policy.record(outcome.reward, outcome.terminated | outcome.truncated)
    return actions


def radar_view(log: RobotLog, goal: np.ndarray, radar_range: float) -> tuple[list[np.ndarray], np.ndarray]:
    """What the radar map shows at each logged state, in the robot frame (x towards ``goal`` [2]): the
    people within ``radar_range`` (a list of [P_k, 2]) and the goal [K, 2]."""
    angle = observe.frame_angle(log.robot_position, np.broadcast_to(goal, log.robot_position.shape))  # [K]
    relative = observe.to_frame(log.people_position - log.robot_position[:, None], angle)  # [K, P, 2]
    inside = np.abs(relative).max(axis=-1) <= radar_range  # NaN compares False: absent people drop out
    return [relative[k][inside[k]] for k in range(len(relative))], observe.to_frame(goal - log.robot_position, angle)
