"""The benchmark's datasets: a behaviour policy, its noise and a size in transitions (``datasets`` in params.yaml).

Besides the paper's dataset (``orca``, the ``dataset`` stage's), each dataset is collected here on
its own range of training scenarios: the ORCA robot with Gaussian action noise (``orca-noisy``), the
ORCA robot at several safety spaces in equal shares of the transitions (``orca-mixed``: one state
comes with other actions and other returns, what return conditioning needs), the trained SARL
policy exploring epsilon-greedily over its 81 actions (``sarl-expert``). A share plays whole
episodes on consecutive scenarios until it holds its transitions; the next share starts after it.

Determinism: the scenarios are pure functions of their seeds and the noise comes from one
generator seeded by ``seed``, drawn in the order the batched rollout asks, so the same parameters
(``batch_size`` included) give the same episodes and the same dataset bytes.

``python -m otofrl_lib.benchmark.datasets NAME`` collects and stores one dataset, with its card
beside it (``<dataset_id>.card.json``): the DVC stage ``benchmark_dataset@NAME``, so that rebuilding
a dataset leaves its screening alone when the bytes come out the same. ``build`` reads a stored
dataset whose card has the asked settings, and collects the others.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from otofrl_lib import methods
from otofrl_lib.config import ConfigError, DatasetVariantConfig, Params, SimConfig, value_rl_config
from otofrl_lib.data import dataset as paper_dataset
from otofrl_lib.data import minari_store, stats
from otofrl_lib.io import read_json, write_json_atomic
from otofrl_lib.paths import minari_root
from otofrl_lib.policies import OrcaPolicy, Policy
from otofrl_lib.policies.noisy import GaussianNoise
from otofrl_lib.policies.value import ValuePolicy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.sim.env import CircleCrossingEnv

PAPER = "orca"  # the paper's dataset (params.yaml's ``dataset`` section) as the benchmark names it


def names(params: Params) -> list[str]:
    """Every dataset of the benchmark: the paper's, then ``params.datasets`` in their order."""
    return [PAPER, *params.datasets]


def behaviour(
    variant: DatasetVariantConfig,
    sim: SimConfig,
    safety_space: float,
    rng: np.random.Generator,
    sarl: Policy | None = None,
) -> Policy:
    """The policy that collects one share: ORCA at ``safety_space``, or ``sarl`` (the trained SARL policy,
    ``methods.load_policy("SARL")``) acting epsilon-greedily; with the variant's action noise on top."""
    if variant.behaviour == "sarl":
        if not isinstance(sarl, ValuePolicy):
            raise ValueError("the SARL behaviour needs the trained SARL policy (methods.load_policy('SARL'))")
        gamma = value_rl_config().gamma
        policy: Policy = ValuePolicy(sarl.value, sim, gamma, epsilon=variant.epsilon, rng=rng, name="SARL")
    else:
        policy = OrcaPolicy.from_sim(sim, safety_space=safety_space, name=f"ORCA (safety {safety_space:g} m)")
    if variant.action_noise > 0:
        policy = GaussianNoise(policy, variant.action_noise, sim.v_max, rng)
    return policy


def share_sizes(variant: DatasetVariantConfig) -> list[tuple[float, int]]:
    """(safety space, transitions) of each share: equal shares, the remainder to the first ones."""
    spaces = variant.safety_spaces
    base, extra = divmod(variant.transitions, len(spaces))
    return [(space, base + (i < extra)) for i, space in enumerate(spaces)]


def collect_transitions(
    policy: Policy, first_scenario: int, transitions: int, sim: SimConfig, batch_size: int, progress: bool = True
) -> list[dict]:
    """Whole episodes of ``policy`` on training scenarios ``first_scenario``, ``first_scenario + 1``, ... until
    they hold at least ``transitions`` steps; played ``batch_size`` scenarios at a time (the episodes of a
    batch past the target are dropped)."""
    episodes: list[dict] = []
    steps, index = 0, first_scenario
    while steps < transitions:
        seeds = scenarios.scenario_seed("train", index + np.arange(batch_size))
        for episode in rollout(policy, seeds, sim, batch_size=batch_size, progress=progress):
            episodes.append(episode)
            steps += len(episode["actions"])
            if steps >= transitions:
                break
        index += batch_size
    return episodes


def collect(
    variant: DatasetVariantConfig, sim: SimConfig, *, sarl: Policy | None = None, progress: bool = True
) -> tuple[list[dict], list[dict]]:
    """Every episode of the dataset, share after share, and each share's card entry (behaviour, episodes)."""
    rng = np.random.default_rng(variant.seed)
    episodes: list[dict] = []
    shares = []
    for safety_space, size in share_sizes(variant):
        policy = behaviour(variant, sim, safety_space, rng, sarl)
        part = collect_transitions(
            policy, variant.first_scenario + len(episodes), size, sim, variant.batch_size, progress
        )
        shares.append(
            {
                "behaviour": policy.name,
                "safety_space": safety_space if variant.behaviour == "orca" else None,
                "first_episode": len(episodes),
                "episodes": len(part),
            }
        )
        episodes += part
    return episodes, shares


def card(config, episodes: list[dict], shares: list[dict], sim: SimConfig) -> dict:
    """The dataset's card: its ``config`` (behaviour, noise, size), and Table I's metrics, whole and per share."""
    metrics = stats.episode_metrics(episodes, sim)
    entries = []
    for share in shares:
        part = slice(share["first_episode"], share["first_episode"] + share["episodes"])
        entries.append(share | {"table1": stats.summarize({k: v[part] for k, v in metrics.items()})})
    return {"config": config, "table1": stats.summarize(metrics), "shares": entries}


def write(episodes: list[dict], variant: DatasetVariantConfig, shares: list[dict], sim: SimConfig, root: Path) -> Path:
    """Store the episodes as the local Minari dataset ``variant.dataset_id`` under ``root`` (atomic)."""
    env = CircleCrossingEnv(sim)
    behaviours = "; ".join(
        f"{s['behaviour']}: episodes {s['first_episode']}-{s['first_episode'] + s['episodes'] - 1}" for s in shares
    )
    return minari_store.write_dataset(
        episodes,
        dataset_id=variant.dataset_id,
        root=root,
        observation_space=env.observation_space,
        action_space=env.action_space,
        algorithm_name=behaviours,
        author="OTOFRL reproduction",
        description=(
            "The OTOFRL benchmark's circle crossing (humans moved by ORCA, blind to the robot); robot-frame joint "
            f"states [N, 13]; {variant.transitions} transitions or more, behaviour '{variant.behaviour}', action "
            f"noise {variant.action_noise}, epsilon {variant.epsilon}; scenario seed per episode."
        ),
    )


def card_markdown(card: dict) -> str:
    """The card's Table I metrics, one row per share and one for the whole dataset."""
    lines = [
        "| Behaviour | Episodes | Transitions | Success % | Collision % | Timeout % | Time (s) | Reward |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    rows = [(s["behaviour"], s["table1"]) for s in card["shares"]]
    for label, t in rows + ([("whole dataset", card["table1"])] if len(rows) > 1 else []):
        lines.append(
            f"| {label} | {t['episodes']:,} | {t['transitions']:,} | {100 * t['success_rate']:.1f} | "
            f"{100 * t['collision_rate']:.1f} | {100 * t['timeout_rate']:.1f} | {t['navigation_time']:.2f} | "
            f"{t['reward']:.4f} |"
        )
    return "\n".join(lines) + "\n"


def settings(name: str, params: Params) -> DatasetVariantConfig:
    """The settings of benchmark dataset ``name`` (one of ``params.datasets``), or an error naming the known ones."""
    if name not in params.datasets:
        raise ValueError(f"unknown benchmark dataset {name!r}; known: {', '.join(names(params))}")
    return params.datasets[name]


def card_path(variant: DatasetVariantConfig, root: Path) -> Path:
    """Where the card of the stored dataset ``variant.dataset_id`` lies under the output ``root``: beside it."""
    return minari_root(root) / f"{variant.dataset_id}.card.json"


def _settings_json(variant: DatasetVariantConfig, sim: SimConfig) -> dict:
    """What the bytes of a dataset depend on, as JSON reads it back: compared with a stored card's."""
    return json.loads(json.dumps({"dataset": variant, "sim": sim}, default=vars))


def store(name: str, params: Params, root: Path, *, progress: bool = True) -> dict:
    """Collect benchmark dataset ``name`` (one of ``params.datasets``), store it under the output ``root``
    as a Minari dataset with its card beside it (each written atomically), and return the card. The SARL
    behaviour is the tracked SARL policy (``methods.load_policy``)."""
    variant, sim = settings(name, params), params.sim
    sarl = methods.load_policy("SARL") if variant.behaviour == "sarl" else None
    collected, shares = collect(variant, sim, sarl=sarl, progress=progress)
    write(collected, variant, shares, sim, minari_root(root))
    stored = card(variant, load(name, params, root), shares, sim)  # Table I of the episodes as stored
    write_json_atomic(card_path(variant, root), {"settings": _settings_json(variant, sim), "card": stored})
    return stored


def build(name: str, params: Params, root: Path, *, progress: bool = True) -> tuple[list[dict], dict]:
    """The episodes of benchmark dataset ``name`` and its card, under the output ``root``: the paper's
    (``PAPER``), read as the dataset stage wrote it, or one of ``params.datasets``: read as ``store``
    wrote it when its card has these settings (the ``benchmark_dataset`` stage's), else collected and
    stored first."""
    sim = params.sim
    if name == PAPER:
        ds = params.dataset
        episodes = load(name, params, root)
        shares = [
            {
                "behaviour": f"ORCA (safety {ds.safety_space:g} m)",
                "safety_space": ds.safety_space,
                "first_episode": 0,
                "episodes": len(episodes),
            }
        ]
        return episodes, card(ds, episodes, shares, sim)
    variant = settings(name, params)
    path = card_path(variant, root)
    stored = read_json(path) if path.is_file() else None
    if stored is None or stored["settings"] != _settings_json(variant, sim):
        stored = {"card": store(name, params, root, progress=progress)}
    return load(name, params, root), stored["card"]


def load(name: str, params: Params, root: Path) -> list[dict]:
    """The stored episodes of benchmark dataset ``name`` under the output ``root``, as ``build`` wrote them
    (the paper's as the dataset stage did): what a later stage reads."""
    if name == PAPER:
        return paper_dataset.load(params.dataset.dataset_id, minari_root(root))
    return minari_store.load_episodes(settings(name, params).dataset_id, root=minari_root(root))


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        prog="python -m otofrl_lib.benchmark.datasets",
        description="Collect and store one benchmark dataset with its card.",
    )
    parser.add_argument("name", metavar="NAME", help="a key of params.yaml's datasets section")
    parser.add_argument("--params", type=Path, default=Path("params.yaml"), help="the parameters (params.yaml)")
    parser.add_argument(
        "--root", type=Path, default=Path("."), help="output root: the dataset goes to ROOT/data/minari"
    )
    args = parser.parse_args(argv)
    try:
        params = Params.load(args.params)
        settings(args.name, params)
    except (ConfigError, ValueError, OSError) as error:
        parser.error(str(error))
    stored = store(args.name, params, args.root)
    print(card_markdown(stored), end="")
    return stored


if __name__ == "__main__":
    main()
