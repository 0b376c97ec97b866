"""Evaluation on the fixed test scenarios and every metric of the paper's Table II.

Every method is rolled out on the same scenarios, ``scenario_seed(split, 0 .. n-1)``
(500 test scenarios in the paper), in one batched rollout. Sampling efficiency
eta = r / U (eq. 17) divides the mean reward by the environment transitions the method
consumed in training, offline dataset plus online interaction, in units of
``efficiency_unit`` (10^5; the paper leaves the unit implicit, see README).
"""

from __future__ import annotations

import csv
import io
import json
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


def load_summary(path: str | Path) -> tuple[str, dict]:
    """(method, summary) from a metrics JSON written by ``write_metrics``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"metrics file not found: {path} (run the stage that writes it)")
    try:
        data = json.loads(path.read_text())
        return data["method"], data["summary"]
    except (json.JSONDecodeError, KeyError) as err:
        raise ValueError(f"{path}: not a metrics file written by evaluate.write_metrics ({err})") from err


_COLUMNS = (
    ("Success", "success_rate", "pct"),
    ("Collision", "collision_rate", "pct"),
    ("Time", "navigation_time", "2f"),
    ("Reward", "reward", "4f"),
    ("Efficiency", "efficiency", "3f"),
)


def _fmt(value, kind: str) -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return ""
    return f"{100 * value:.1f}%" if kind == "pct" else format(value, f".{kind}")


def results_table(summaries: dict[str, dict], ablations: tuple[str, ...] = ()) -> tuple[str, str]:
    """Table II layout, ours beside the paper's: (Markdown, CSV).

    Rows in the paper's order, then the ``ablations`` (variants the paper has no row for,
    e.g. the offline DT conditioned on the RTGP) in the order given.
    """
    unknown = sorted(set(summaries) - set(PAPER_METHODS) - set(ablations))
    if unknown:
        raise ValueError(f"unknown method name(s) {unknown}; allowed: {list(PAPER_METHODS)} or declared ablations")
    names = [m for m in PAPER_METHODS if m in summaries] + [m for m in ablations if m in summaries]
    no_paper_row = (None,) * len(_COLUMNS)
    header = ["Method"] + [c for c, _, _ in _COLUMNS] + [f"{c} (paper)" for c, _, _ in _COLUMNS]
    rows = []
    for m in names:
        ours = [_fmt(summaries[m].get(key), kind) for _, key, kind in _COLUMNS]
        paper = [_fmt(v, kind) for v, (_, _, kind) in zip(PAPER_TABLE2.get(m, no_paper_row), _COLUMNS)]
        rows.append([m] + ours + paper)
    md = (
        "\n".join(
            ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]
        )
        + "\n"
    )
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["method"] + [k for _, k, _ in _COLUMNS] + [f"paper_{k}" for _, k, _ in _COLUMNS])
    for m in names:
        writer.writerow([m] + [summaries[m].get(k) for _, k, _ in _COLUMNS] + list(PAPER_TABLE2.get(m, no_paper_row)))
    return md, buf.getvalue()
