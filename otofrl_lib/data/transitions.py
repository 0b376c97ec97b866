"""The Markov view of a dataset: every (s, a, r, s', terminated), what CQL, IQL and behaviour cloning read."""

from __future__ import annotations

import numpy as np

TRANSITION_KEYS = ("states", "actions", "rewards", "next_states", "terminated")


def flat_transitions(episodes: list[dict]) -> dict[str, np.ndarray]:
    """Every (s, a, r, s', terminated) of the episodes, states flattened: [T_total, N * 13] etc."""

    def flat(obs):
        return obs.reshape(len(obs), -1)

    return {
        "states": np.concatenate([flat(ep["observations"][:-1]) for ep in episodes]).astype(np.float32),
        "actions": np.concatenate([ep["actions"] for ep in episodes]).astype(np.float32),
        "rewards": np.concatenate([ep["rewards"] for ep in episodes]).astype(np.float32),
        "next_states": np.concatenate([flat(ep["observations"][1:]) for ep in episodes]).astype(np.float32),
        # Truncation at the time limit is not an end of the MDP: only terminations stop the backup.
        "terminated": np.concatenate([ep["terminations"] for ep in episodes]).astype(np.float32),
    }
