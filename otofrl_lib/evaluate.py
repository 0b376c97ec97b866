"""Evaluation on the fixed test scenarios and every metric of the paper's Table II.

Every method is rolled out on the same scenarios, ``scenario_seed(split, 0 .. n-1)``
(500 test scenarios in the paper), in one batched rollout. Sampling efficiency
eta = r / U (eq. 17) divides the mean reward by the environment transitions the method
consumed in training, offline dataset plus online interaction, in units of
``efficiency_unit`` (10^5; the paper leaves the unit implicit, see README).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from otofrl_lib.config import EvalConfig, SimConfig
from otofrl_lib.data import stats
from otofrl_lib.io import write_json_atomic
from otofrl_lib.policies.base import Policy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import crowd, scenarios

PAPER_METHODS = ("ORCA", "LSTM-RL", "SARL", "DS-RNN", "CQL", "DT", "ODT", "OTOFRL")

# Table II of the paper: success, collision, time (s), reward, efficiency.
PAPER_TABLE2 = {
    "ORCA": (0.612, 0.388, 11.75, 0.3405, None),
    "LSTM-RL": (0.970, 0.030, 11.94, 0.7157, 0.110),
    "SARL": (0.990, 0.010, 10.13, 0.8771, 0.136),
    "DS-RNN": (0.960, 0.040, 12.00, 0.8018, 0.101),
    "CQL": (0.630, 0.360, 13.39, 0.5181, 0.104),
    "DT": (0.810, 0.190, 11.55, 0.6647, 0.133),
    "ODT": (0.950, 0.050, 10.43, 0.8309, 0.156),
    "OTOFRL": (0.996, 0.004, 11.29, 0.9811, 0.178),
}


def sampling_efficiency(mean_reward: float, transitions: int, unit: float = 1e5) -> float:
    """eta = r / U (eq. 17), U the transitions consumed in units of ``unit``."""
    if transitions <= 0:
        raise ValueError(f"transitions consumed = {transitions}: must be > 0 to compute eta")
    return mean_reward / (transitions / unit)


@dataclass
class Evaluation:
    """One method on the evaluation scenarios: aggregates, per-episode metrics, seeds."""

    method: str
    summary: dict[str, float]
    per_episode: dict[str, np.ndarray]
    scenario_seeds: np.ndarray
    transitions_consumed: int | None = None
    episodes: list[dict] = field(default_factory=list, repr=False)

    def to_json(self) -> dict:
        return {
            "method": self.method,
            "summary": self.summary,
            "transitions_consumed": self.transitions_consumed,
            "scenario_seeds": self.scenario_seeds.tolist(),
            "per_episode": {k: v.tolist() for k, v in self.per_episode.items()},
        }


def evaluate(
    policy: Policy,
    sim: SimConfig,
    ev: EvalConfig = EvalConfig(),
    *,
    transitions_consumed: int | None = None,
    keep_episodes: bool = False,
    progress: bool = True,
) -> Evaluation:
    """Roll ``policy`` out on the n scenarios of ``ev.split`` and measure everything."""
    seeds = scenarios.scenario_seed(ev.split, np.arange(ev.n_episodes))
    return measure(
        policy,
        seeds,
        sim,
        batch_size=ev.batch_size,
        efficiency_unit=ev.efficiency_unit,
        transitions_consumed=transitions_consumed,
        keep_episodes=keep_episodes,
        progress=progress,
    )


def measure(
    policy: Policy,
    scenario_seeds: np.ndarray,
    sim: SimConfig,
    *,
    batch_size: int,
    efficiency_unit: float,
    transitions_consumed: int | None = None,
    keep_episodes: bool = False,
    progress: bool = True,
    world=crowd,
) -> Evaluation:
    """Every Table II metric of ``policy`` on the episodes ``scenario_seeds`` [E] of ``world`` (the
    simulated crowd, or a replay of recorded pedestrians whose seeds are its windows)."""
    episodes = rollout(policy, scenario_seeds, sim, batch_size=batch_size, progress=progress, world=world)
    per_episode = stats.episode_metrics(episodes, sim)
    summary = stats.summarize(per_episode)
    summary["efficiency"] = (
        sampling_efficiency(summary["reward"], transitions_consumed, efficiency_unit)
        if transitions_consumed is not None
        else None
    )
    return Evaluation(
        policy.name,
        summary,
        per_episode,
        np.asarray(scenario_seeds),
        transitions_consumed,
        episodes if keep_episodes else [],
    )


def write_metrics(path: str | Path, evaluation: Evaluation) -> Path:
    """The method's metrics JSON (atomic)."""
    return write_json_atomic(path, evaluation.to_json())
