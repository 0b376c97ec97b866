"""The online phase of a Markov actor-critic learner: collect in the batched simulator, update on D_p and D_o.

Each iteration plays ``episodes_per_iteration`` fresh training scenarios at once with the learner's exploring
policy, appends every transition to D_o (``OnlineTransitions``), then takes ``updates_per_transition`` updates
per new transition, each on a batch that ``draw_batch`` takes from D_p and D_o: uniformly over their union
(``offline_fraction`` None: CORL's finetune loop, the online data appended to the offline buffer), or a fixed
share from each (RLPD's symmetric sampling). The learner's ``online_progress`` hears how much of the budget is
spent before each iteration's updates (TD3+BC's decaying cloning term). The updates run at ``cfg.precision``;
collection and validation stay fp32.

The learning curve gets a point before the first iteration (the start), every ``eval_every`` iterations and at
the end. Given a ``checkpoint`` file, the whole state (learner, D_o as scenario seeds and actions, replayed and
checked by digest on resume, counters, random states, history) is written every ``checkpoint_every``
iterations and at the end, and a run that finds it goes on from there, bit for bit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, OnlineRLConfig, SimConfig
from otofrl_lib.data.transitions import TRANSITION_KEYS, flat_transitions
from otofrl_lib.policies.base import Policy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.train.common import (
    Checkpointer,
    TrainClock,
    autocast,
    compact_episodes,
    expand_episodes,
    record_validation,
    seeded,
    to_tensors,
    validation_curve,
)


class OnlineLearner(Protocol):
    """What the loop asks of a learner (``offline_to_online`` adapts IQL, TD3+BC and RLPD to it)."""

    name: str
    device: torch.device
    updates_per_transition: int
    offline_fraction: float | None  # None: uniform over D_p and D_o together

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]: ...
    def policy(self) -> Policy: ...
    def explorer(self) -> Policy: ...
    def online_progress(self, fraction: float) -> None: ...
    def state_dict(self) -> dict: ...
    def load_state_dict(self, state: dict) -> None: ...


class OnlineTransitions:
    """D_o: the online episodes (for the checkpoint) and their transitions, in arrays grown by whole episodes."""

    def __init__(self):
        self.episodes: list[dict] = []
        self.arrays: dict[str, np.ndarray] | None = None

    def __len__(self) -> int:
        return 0 if self.arrays is None else len(self.arrays["states"])

    def add(self, episodes: list[dict]) -> None:
        new = flat_transitions(episodes)
        self.episodes += episodes
        self.arrays = new if self.arrays is None else {k: np.concatenate((self.arrays[k], new[k])) for k in new}


def draw_batch(
    rng: np.random.Generator,
    offline: dict[str, np.ndarray] | None,
    online: OnlineTransitions,
    size: int,
    offline_fraction: float | None,
) -> dict[str, np.ndarray]:
    """``size`` transitions: uniform over D_p and D_o together (``offline_fraction`` None), or round(f size)
    from D_p and the rest from D_o (all from the one that holds data while the other is empty)."""
    n_off = 0 if offline is None else len(offline["states"])
    n_on = len(online)
    if n_off + n_on == 0:
        raise ValueError("no transitions to draw from: neither offline data nor online episodes yet")
    if offline_fraction is None or n_on == 0 or n_off == 0:
        pick = rng.integers(n_off + n_on, size=size)
        from_offline = pick < n_off
    else:
        k = int(round(offline_fraction * size))
        pick = np.concatenate((rng.integers(n_off, size=k), n_off + rng.integers(n_on, size=size - k)))
        from_offline = np.arange(size) < k
    batch = {}
    for key in TRANSITION_KEYS:
        parts = []
        if from_offline.any():
            parts.append(offline[key][pick[from_offline]])
        if (~from_offline).any():
            parts.append(online.arrays[key][pick[~from_offline] - n_off])
        batch[key] = np.concatenate(parts)
    return batch


@dataclass
class OnlineRLRun:
    """What ``finetune`` returns."""

    learner: OnlineLearner
    online_transitions: int
    seconds: float
    history: dict


def finetune(
    learner: OnlineLearner,
    offline: dict[str, np.ndarray] | None,
    sim: SimConfig,
    cfg: OnlineRLConfig,
    batch_size: int,
    *,
    identity: dict,
    validation: EvalConfig | None = None,
    checkpoint: str | Path | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> OnlineRLRun:
    """The online phase until ``cfg.transitions`` online transitions are consumed (module docstring).

    ``offline``: D_p as ``data.transitions.flat_transitions`` gives it, or None (SAC from scratch). ``identity``:
    what a checkpoint must match to be resumed (the method's configs, its start). ``stop_after``: end after that
    many iterations in total, as an interruption would."""
    resume = Checkpointer(checkpoint, identity, "online RL")
    history = {"iteration": [], "transitions": [], "episode_return": [], "validation": validation_curve("iteration")}
    rng = np.random.default_rng(cfg.seed)
    loop = {"online": 0, "iteration": 0, "updates": 0, "next_scenario": cfg.first_scenario, "seconds": 0.0}
    online = OnlineTransitions()
    with seeded(cfg.seed, learner.device):
        state = resume.load(rng)
        if state is not None:
            learner.load_state_dict(state["learner"])
            history, loop = state["history"], state["loop"]
            if loop["online"] < cfg.transitions:  # only training reads D_o: a finished run is tested without it
                online.add(expand_episodes(state["online"], sim, resume.path))
        elif validation is not None:
            record_validation(history["validation"], learner.policy(), sim, validation, 0, 0)
        clock = TrainClock(loop["seconds"])
        bar = tqdm(
            total=cfg.transitions,
            initial=min(loop["online"], cfg.transitions),
            desc=f"online {learner.name}",
            disable=not progress,
            leave=False,
        )
        while loop["online"] < cfg.transitions and (stop_after is None or loop["iteration"] < stop_after):
            with clock.running():
                seeds = scenarios.scenario_seed("train", loop["next_scenario"] + np.arange(cfg.episodes_per_iteration))
                loop["next_scenario"] += cfg.episodes_per_iteration
                episodes = rollout(
                    learner.explorer(), seeds, sim, batch_size=cfg.episodes_per_iteration, progress=False
                )
                online.add(episodes)
                steps = sum(len(ep["actions"]) for ep in episodes)
                learner.online_progress(loop["online"] / cfg.transitions)
                losses: dict[str, list[float]] = {}
                for _ in range(learner.updates_per_transition * steps):
                    batch = to_tensors(
                        draw_batch(rng, offline, online, batch_size, learner.offline_fraction), learner.device
                    )
                    with autocast(learner.device, cfg.precision, "online_rl.precision"):
                        step = learner.update(batch)
                    for key, value in step.items():
                        losses.setdefault(key, []).append(value)
                loop["online"] += steps
                loop["iteration"] += 1
                loop["updates"] += learner.updates_per_transition * steps
                iteration, done = loop["iteration"], loop["online"]
                bar.update(steps)
                history["iteration"].append(iteration)
                history["transitions"].append(done)
                history["episode_return"].append(float(np.mean([ep["rewards"].sum() for ep in episodes])))
                for key, values in losses.items():
                    history.setdefault(key, []).append(float(np.mean(values)))
                finished = done >= cfg.transitions
                if validation is not None and (iteration % cfg.eval_every == 0 or finished):
                    summary = record_validation(
                        history["validation"], learner.policy(), sim, validation, iteration, done
                    )
                    bar.set_postfix(val_success=summary["success_rate"])
            loop["seconds"] = clock.seconds
            if iteration % cfg.checkpoint_every == 0 or finished or iteration == stop_after:
                resume.save(
                    rng,
                    learner=learner.state_dict(),
                    online=compact_episodes(online.episodes),
                    history=history,
                    loop=loop,
                    config=dataclasses.asdict(cfg),
                )
        bar.close()
    return OnlineRLRun(learner, loop["online"], loop["seconds"], history)
