"""ORCA robot policy: the paper's dataset behaviour policy and its ORCA baseline.

The robot runs ORCA towards its goal against the humans it observes, with safety space
0.02 m (paper, "Creating Datasets" and "Training Settings"), assuming, as ORCA does, that
the humans share the avoidance effort; they cannot see it, so they do not, which is why
it collides. It works from the observation alone: in the robot frame the robot sits at
the origin and its goal at (d_g, 0), and ORCA is invariant to the rotation, so the
velocity it returns is the action in the robot frame. Parameters as CrowdNav's
``ORCA`` policy (neighbour distance 10, max neighbours 10, time horizon 5, radii + 0.01 m
+ safety space, max speed v_pref).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from otofrl_lib.config import SimConfig
from otofrl_lib.policies.base import Policy
from otofrl_lib.sim import orca
from otofrl_lib.sim.crowd import ORCA_RADIUS_MARGIN, preferred_velocity


@dataclass
class OrcaPolicy(Policy):
    safety_space: float = 0.02  # m, added to every radius (paper: 0.02 for dataset and baseline)
    time_step: float = 0.25  # s, RVO2's time step (the collision branch uses it)
    neighbor_dist: float = 10.0
    max_neighbors: int = 10
    time_horizon: float = 5.0
    # Scales ORCA's deviation from the preferred velocity: 1 is ORCA itself, below 1 avoids
    # less (as a regressor that shrinks the manoeuvres would), above 1 more. Diagnostics only.
    avoidance_gain: float = 1.0
    name: str = "ORCA"

    @classmethod
    def from_sim(cls, sim: SimConfig, safety_space: float, **options) -> OrcaPolicy:
        """The ORCA robot with the simulator's ORCA parameters (``sim.orca_*``) and time step: how every
        stage builds it. ``options``: ``avoidance_gain``, ``name``."""
        return cls(
            safety_space=safety_space,
            time_step=sim.time_step,
            neighbor_dist=sim.orca_neighbor_dist,
            max_neighbors=sim.orca_max_neighbors,
            time_horizon=sim.orca_time_horizon,
            **options,
        )

    def __post_init__(self):
        if self.safety_space < 0:
            raise ValueError(f"OrcaPolicy.safety_space = {self.safety_space}: must be >= 0")
        if self.avoidance_gain < 0:
            raise ValueError(f"OrcaPolicy.avoidance_gain = {self.avoidance_gain}: must be >= 0")
        self.params = orca.OrcaParams(self.time_step, self.neighbor_dist, self.max_neighbors, self.time_horizon)

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)  # [B, N, 13]
        d_goal, v_pref, radius, vel_x, vel_y = np.asarray(obs[:, 0, [0, 1, 3, 4, 5]].T, dtype=np.float64)  # [B] each
        # The humans' features slot-major, [N, B] each (one slot per human).
        px, py, hvx, hvy, h_radius = np.ascontiguousarray(obs[:, :, 6:11].transpose(2, 1, 0), dtype=np.float64)
        margin = ORCA_RADIUS_MARGIN + self.safety_space
        pref_x, pref_y = preferred_velocity(d_goal, np.zeros_like(d_goal))
        # The robot sits at the origin, so relative positions are the humans' own.
        new_x, new_y, _ = orca.solve(
            px,
            py,
            vel_x - hvx,
            vel_y - hvy,
            (radius + margin) + (h_radius + margin),
            vel_x,
            vel_y,
            v_pref,
            pref_x,
            pref_y,
            self.params,
        )
        if self.avoidance_gain != 1.0:
            new_x = pref_x + self.avoidance_gain * (new_x - pref_x)
            new_y = pref_y + self.avoidance_gain * (new_y - pref_y)
        return np.stack([new_x, new_y], axis=-1).astype(np.float32)
