"""d3rlpy (``requirements-d3rlpy.txt``) on this project's data and policies: the library our learners are checked
against (``benchmark.cql_check``) and timed against (``python -m otofrl_lib.bench online``)."""

from __future__ import annotations

import contextlib
import sys
import warnings

import numpy as np

from otofrl_lib.policies.base import Policy


def import_d3rlpy():
    """d3rlpy, imported quietly (gym 0.26, which it imports, prints a notice), or a SystemExit saying how to get it."""
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(sys.stderr):
            warnings.simplefilter("ignore")
            import d3rlpy
    except ImportError as error:
        raise SystemExit(
            f"d3rlpy is not installed here ({error}): `make setup` installs it from requirements-d3rlpy.txt"
        ) from error
    return d3rlpy


def quiet():
    """d3rlpy's log lines go to stderr (a command's stdout ends with its one JSON line)."""
    return contextlib.redirect_stdout(sys.stderr)


def flat_observations(obs: np.ndarray) -> np.ndarray:
    """Joint states [T, N, 13] as d3rlpy's vector observations [T, N * 13], float32."""
    return obs.reshape(len(obs), -1).astype(np.float32)


def replay_buffer(d3rlpy, episodes: list[dict]):
    """The episodes in a d3rlpy replay buffer without a size limit: observations [T, N * 13], actions [T, 2],
    rewards [T, 1], each episode terminated or not (d3rlpy bootstraps a truncated episode's last step from a
    zero observation: it keeps no final one)."""
    with quiet():
        return d3rlpy.dataset.create_infinite_replay_buffer(
            episodes=[
                d3rlpy.dataset.Episode(
                    observations=flat_observations(ep["observations"][:-1]),
                    actions=ep["actions"].astype(np.float32),
                    rewards=ep["rewards"].astype(np.float32)[:, None],
                    terminated=bool(ep["terminations"][-1]),
                )
                for ep in episodes
            ]
        )


class D3rlpyPolicy(Policy):
    """A d3rlpy algorithm's deterministic action (``predict``) on the flattened joint state, as a batched policy."""

    def __init__(self, algo, name: str):
        self.algo, self.name = algo, name

    def act(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, 2]
        return self.algo.predict(flat_observations(obs))
