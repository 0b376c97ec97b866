"""The robot-centric rotated joint state (paper, eqs. (1)-(3); CrowdNav's ``rotate``).

The frame has its origin at the robot and its x axis pointing at the robot's goal
(Chen et al., 2017). Each human contributes one row of 13 features,

    [d_g, v_pref, theta, r, v_x, v_y, px_i, py_i, vx_i, vy_i, r_i, d_i, r + r_i]

(the robot's self state s^r repeated on every row, then s^i), shape ``[B, N, 13]``:
65 values for N = 5, the paper's input width. Robot actions are given in this frame too.
"""

from __future__ import annotations

import numpy as np

from otofrl_lib.sim import libm

FEATURES = ("d_g", "v_pref", "theta", "r", "v_x", "v_y", "px_i", "py_i", "vx_i", "vy_i", "r_i", "d_i", "r_sum")
N_FEATURES = len(FEATURES)
SELF_STATE = 6  # d_g, v_pref, theta, r, v_x, v_y lead every row of the joint state


def frame_angle(robot_position: np.ndarray, robot_goal: np.ndarray) -> np.ndarray:
    """Angle [B] of the robot frame's x axis (towards the goal) in the world frame."""
    to_goal = robot_goal - robot_position
    return libm.arctan2(to_goal[..., 1], to_goal[..., 0])


def to_frame(vectors: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """World vectors [B, ..., 2] into the frame rotated by ``angle`` [B]."""
    c, s = libm.cos(angle), libm.sin(angle)
    shape = (-1,) + (1,) * (vectors.ndim - 2)
    c, s = c.reshape(shape), s.reshape(shape)
    x, y = vectors[..., 0], vectors[..., 1]
    return np.stack([x * c + y * s, y * c - x * s], axis=-1)


def to_world(vectors: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Inverse of ``to_frame``."""
    return to_frame(vectors, -angle)


def joint_state(
    robot_position: np.ndarray,  # [B, 2]
    robot_velocity: np.ndarray,  # [B, 2]
    robot_goal: np.ndarray,  # [B, 2]
    robot_heading: np.ndarray,  # [B]
    robot_radius: float,
    robot_v_pref: float,
    human_position: np.ndarray,  # [B, N, 2]
    human_velocity: np.ndarray,  # [B, N, 2]
    human_radius: float,
) -> np.ndarray:
    """Observation [B, N, 13] float32 (feature order in ``FEATURES``).

    Written column by column, components apart, with one cos and sin of the frame angle.
    """
    n_env, n_h = human_position.shape[:2]
    to_goal = robot_goal - robot_position
    angle = libm.arctan2(to_goal[:, 1], to_goal[:, 0])  # frame_angle
    cos, sin = libm.cos(angle)[:, None], libm.sin(angle)[:, None]  # [B, 1]
    # Heading relative to the frame, wrapped to [-pi, pi).
    theta = np.mod(robot_heading - angle + np.pi, 2.0 * np.pi) - np.pi
    vx, vy = robot_velocity[:, :1], robot_velocity[:, 1:]
    rel = human_position - robot_position[:, None, :]
    rel_x, rel_y = rel[..., 0], rel[..., 1]
    hvx, hvy = human_velocity[..., 0], human_velocity[..., 1]
    obs = np.empty((n_env, n_h, N_FEATURES), dtype=np.float32)
    obs[..., 0] = np.sqrt(to_goal[:, :1] * to_goal[:, :1] + to_goal[:, 1:] * to_goal[:, 1:])
    obs[..., 1] = robot_v_pref
    obs[..., 2] = theta[:, None]
    obs[..., 3] = robot_radius
    obs[..., 4] = vx * cos + vy * sin  # as to_frame
    obs[..., 5] = vy * cos - vx * sin
    obs[..., 6] = rel_x * cos + rel_y * sin
    obs[..., 7] = rel_y * cos - rel_x * sin
    obs[..., 8] = hvx * cos + hvy * sin
    obs[..., 9] = hvy * cos - hvx * sin
    obs[..., 10] = human_radius
    obs[..., 11] = np.sqrt(rel_x * rel_x + rel_y * rel_y)
    obs[..., 12] = robot_radius + human_radius
    return obs
