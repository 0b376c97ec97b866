"""Value-based navigation (CrowdNav's LSTM-RL and SARL): one-step lookahead over a discrete action set.

For every environment and every action a of the holonomic set, the next joint state is
predicted with the humans moving on at their current velocity (CrowdNav's ``propagate``),
the reward of eq. (5) is computed on the predicted step, and the action maximising

    r(s, a) + gamma^(dt * v_pref) * V(s')        (V(s') taken as 0 when s' is terminal)

is taken. All B x 81 candidate next states go through the value network in one forward pass.

The joint state is robot-centric (x axis towards the goal), so the prediction is made in the
current frame and re-expressed in the next one: the robot moves to p = a * dt, the frame turns
by the angle of the goal seen from p, and every vector is rotated into it.
"""

from __future__ import annotations

import numpy as np
import torch

from otofrl_lib.config import SimConfig
from otofrl_lib.policies.base import Policy
from otofrl_lib.sim import crowd, libm
from otofrl_lib.sim.observe import FEATURES

F = {name: i for i, name in enumerate(FEATURES)}


def holonomic_actions(v_pref: float, speeds: int = 5, headings: int = 16) -> np.ndarray:
    """CrowdNav's holonomic set [1 + speeds * headings, 2]: stop, then exponentially spaced speeds
    (e^((i+1)/speeds) - 1) / (e - 1) * v_pref at evenly spaced headings, in the robot frame
    (heading 0 points at the goal)."""
    speed = (libm.exp((np.arange(speeds) + 1) / speeds) - 1) / (np.e - 1) * v_pref  # [speeds]
    angle = np.arange(headings) * 2 * np.pi / headings  # [headings]
    grid = np.stack(np.meshgrid(speed, angle, indexing="ij"), axis=-1).reshape(-1, 2)  # [speeds * headings, 2]
    moves = np.column_stack((grid[:, 0] * libm.cos(grid[:, 1]), grid[:, 0] * libm.sin(grid[:, 1])))
    return np.vstack((np.zeros((1, 2)), moves))


def _rotate(x: np.ndarray, y: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vector (x, y) into a frame turned by the angle with this cos and sin."""
    return x * cos + y * sin, y * cos - x * sin


def propagate(obs: np.ndarray, actions: np.ndarray, cfg: SimConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Predicted next joint states [B, M, N, 13], rewards [B, M] and terminal flags [B, M].

    ``obs`` [B, N, 13] joint states, ``actions`` [M, 2] robot-frame velocities. Humans keep
    their velocities; d_min is the closest approach over the step's relative motion, as the
    simulator measures it; reward and termination follow eq. (5) (``crowd.reward_and_outcome``).
    """
    dt = cfg.time_step
    o = obs.astype(np.float64)[:, None]  # [B, 1, N, 13]
    ax, ay = actions[None, :, None, 0], actions[None, :, None, 1]  # [1, M, 1]
    hx, hy, hvx, hvy = o[..., F["px_i"]], o[..., F["py_i"]], o[..., F["vx_i"]], o[..., F["vy_i"]]  # [B, 1, N]
    start = np.stack(np.broadcast_arrays(hx, hy), axis=-1)  # [B, 1, N, 2] human relative to robot
    end = np.stack(((hx + (hvx - ax) * dt), (hy + (hvy - ay) * dt)), axis=-1)  # [B, M, N, 2]
    gap = crowd.segment_distance(np.broadcast_to(start, end.shape), end) - o[..., F["r_sum"]]  # [B, M, N]
    d_min = gap.min(axis=-1)  # [B, M]

    goal = o[:, :, 0, F["d_g"]]  # [B, 1]: the goal sits at (d_g, 0) in the current frame
    px, py = ax[..., 0] * dt, ay[..., 0] * dt  # [1, M] robot position after the step
    to_goal_x, to_goal_y = goal - px, -py  # [B, M]
    d_g = np.sqrt(to_goal_x**2 + to_goal_y**2)
    reached = d_g <= o[:, :, 0, F["r"]]
    outcome = crowd.reward_and_outcome(d_min.ravel(), reached.ravel(), np.zeros(d_min.size, bool), cfg)

    turn = libm.arctan2(to_goal_y, to_goal_x)  # [B, M] new frame angle in the current frame
    cos, sin = libm.cos(turn)[..., None], libm.sin(turn)[..., None]  # [B, M, 1]
    nxt = np.broadcast_to(o, (len(obs), len(actions)) + obs.shape[1:]).copy()  # [B, M, N, 13]
    nxt[..., F["d_g"]] = d_g[..., None]
    nxt[..., F["theta"]] = np.mod(o[..., F["theta"]] - turn[..., None] + np.pi, 2 * np.pi) - np.pi
    nxt[..., F["v_x"]], nxt[..., F["v_y"]] = _rotate(ax, ay, cos, sin)
    rel_x, rel_y = hx + hvx * dt - px[..., None], hy + hvy * dt - py[..., None]  # [B, M, N]
    nxt[..., F["px_i"]], nxt[..., F["py_i"]] = _rotate(rel_x, rel_y, cos, sin)
    nxt[..., F["vx_i"]], nxt[..., F["vy_i"]] = _rotate(hvx, hvy, cos, sin)
    nxt[..., F["d_i"]] = np.sqrt(rel_x**2 + rel_y**2)
    shape = d_min.shape
    return nxt.astype(np.float32), outcome.reward.reshape(shape), outcome.terminated.reshape(shape)


class ValuePolicy(Policy):
    """Greedy one-step lookahead on a value network, with epsilon-greedy exploration."""

    def __init__(
        self,
        value: torch.nn.Module,
        cfg: SimConfig,
        gamma: float,
        *,
        epsilon: float = 0.0,
        rng: np.random.Generator | None = None,
        name: str = "value",
    ):
        if epsilon > 0 and rng is None:
            raise ValueError("epsilon-greedy exploration needs an rng")
        self.value, self.cfg, self.name = value, cfg, name
        self.discount = gamma ** (cfg.time_step * cfg.robot_v_pref)  # CrowdNav's gamma_bar
        self.epsilon, self.rng = epsilon, rng
        self.actions = holonomic_actions(cfg.robot_v_pref)
        self.device = next(value.parameters()).device

    @torch.no_grad()
    def scores(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, M]
        """r(s, a) + gamma_bar * V(s') for every action, V(s') = 0 at terminal s'."""
        nxt, reward, terminal = propagate(obs, self.actions, self.cfg)
        flat = torch.as_tensor(nxt.reshape((-1,) + obs.shape[1:]), device=self.device)  # [B M, N, 13]
        value = self.value(flat).cpu().numpy().reshape(reward.shape)  # one pass for all B x M
        return reward + self.discount * np.where(terminal, 0.0, value)

    def act(self, obs: np.ndarray) -> np.ndarray:
        choice = self.scores(obs).argmax(axis=1)  # [B]
        if self.epsilon > 0:
            explore = self.rng.random(len(obs)) < self.epsilon
            choice = np.where(explore, self.rng.integers(len(self.actions), size=len(obs)), choice)
        return self.actions[choice].astype(np.float32)
