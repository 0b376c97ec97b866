"""The offline dataset D_p: collected by the ORCA robot the humans cannot see, stored in Minari."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from otofrl_lib.config import DatasetConfig, SimConfig
from otofrl_lib.data import minari_store
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.sim.env import CircleCrossingEnv


def collect(sim: SimConfig, ds: DatasetConfig, progress: bool = True) -> list[dict]:
    """Play the ORCA robot on training scenarios first_scenario ... first_scenario + n - 1."""
    seeds = scenarios.scenario_seed("train", ds.first_scenario + np.arange(ds.n_episodes))
    policy = OrcaPolicy.from_sim(sim, safety_space=ds.safety_space)
    return rollout(policy, seeds, sim, batch_size=ds.batch_size, progress=progress)


def write(episodes: list[dict], sim: SimConfig, ds: DatasetConfig, root: Path) -> Path:
    """Store the episodes as the local Minari dataset ``ds.dataset_id`` under ``root`` (atomic)."""
    env = CircleCrossingEnv(sim)
    return minari_store.write_dataset(
        episodes,
        dataset_id=ds.dataset_id,
        root=root,
        observation_space=env.observation_space,
        action_space=env.action_space,
        algorithm_name=f"ORCA robot, safety space {ds.safety_space} m, invisible to the humans",
        author="OTOFRL reproduction",
        description=(
            "Circle crossing with humans moved by ORCA that do not see the robot; robot-frame joint "
            "states [N, 13]; world-frame positions in the step infos; scenario seed per episode."
        ),
    )


def load(dataset_id: str, root: Path) -> list[dict]:
    """All episodes of a stored dataset (clear errors for a missing or corrupt one)."""
    return minari_store.load_episodes(dataset_id, root=root)
