"""Play back recorded actions: what rebuilds a stored episode from its scenario and actions."""

from __future__ import annotations

import numpy as np

from otofrl_lib.policies.base import Policy


class RecordedActions(Policy):
    """Environment i takes ``actions[i][t]`` [2] at its step t, and stands still once they run out.

    Each environment plays its own episode once from the start: a rollout must run all of them
    side by side (batch size = number of episodes), so no environment is ever refilled.
    """

    name = "recorded"

    def __init__(self, actions: list[np.ndarray]):
        self.lengths = np.array([len(a) for a in actions], dtype=np.int64)  # [B]
        # [B, T_max + 1, 2]: the extra zero row is the action after an episode's end.
        self.actions = np.zeros((len(actions), self.lengths.max(initial=0) + 1, 2), dtype=np.float32)
        for i, a in enumerate(actions):
            self.actions[i, : len(a)] = a
        self.t = np.zeros(len(actions), dtype=np.int64)  # [B] steps each environment has taken

    def reset(self, env_mask: np.ndarray) -> None:
        if not np.all(env_mask):
            raise ValueError("RecordedActions plays each environment's episode once: an environment was refilled")
        self.t[:] = 0

    def act(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, 2]
        if len(obs) != len(self.t):
            raise ValueError(f"{len(obs)} observations for {len(self.t)} recorded episodes")
        return self.actions[np.arange(len(self.t)), np.minimum(self.t, self.lengths)]

    def record(self, reward: np.ndarray, done: np.ndarray) -> None:
        self.t += 1
