"""The loop every online phase runs: OTOFRL, its ablations and ODT (``online``), and the Markov actor-critic
learners of ``online_rl`` (IQL, TD3, TD3+BC, RLPD, SAC).

Each iteration plays ``episodes_per_iteration`` new training scenarios at once with the phase's exploring
policy (batched; the paper plays one episode at a time), hands the episodes to the phase (its D_o), and lets
the phase train. The budget is counted in environment transitions (``transitions``), so eta = r / U (eq. 17)
is computed from what was consumed. The learning curve gets a point before the first iteration (the start),
every ``eval_every`` iterations and at the end.

Given a ``checkpoint`` file, the loop's whole state (the phase's ``checkpoint_state``: learner with its
optimisers, D_o as scenario seeds and actions; counters, random states, history) is written every
``checkpoint_every`` iterations and at the end; a run that finds it goes on from there, bit for bit (D_o
replayed in the simulator and checked by digest), and one that finds a finished run returns it without
training. A file of another ``identity`` (config, starting weights) is refused, naming the keys.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, SimConfig
from otofrl_lib.policies.base import Policy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.train.common import (
    Checkpointer,
    TrainClock,
    record_validation,
    seeded,
    validation_curve,
    with_validation_curve,
)


class OnlinePhase(Protocol):
    """What the loop asks of a phase: a learner, its D_o, its policies and one iteration of updates."""

    learner: object
    name: str
    device: torch.device

    def explorer(self) -> Policy:
        """The policy that collects online episodes."""

    def evaluator(self) -> Policy:
        """The policy that is validated and tested."""

    def add_episodes(self, episodes: list[dict]) -> None:
        """Append newly collected episodes to D_o."""

    def train(self, rng: np.random.Generator, new_transitions: int, spent: float) -> dict[str, float]:
        """One iteration's updates after ``new_transitions`` new ones, ``spent`` of the budget consumed
        before them; returns the mean of each loss."""

    def checkpoint_state(self) -> dict:
        """The phase's part of the resume file: learner and D_o, under the keys ``restore`` reads."""

    def restore(self, state: dict, sim: SimConfig, path: Path, with_memory: bool) -> None:
        """Continue from ``checkpoint_state()``; D_o only ``with_memory`` (a finished run is tested without it)."""


@dataclass
class OnlineRun:
    """A fine-tuning run: its learner, the transitions it consumed and its learning curves."""

    learner: object
    online_transitions: int
    seconds: float  # wall time of the iterations (rollouts, updates, validation), over every resumed part
    history: dict[str, list]


def run_online(
    phase: OnlinePhase,
    sim: SimConfig,
    cfg,
    *,
    identity: dict,
    kind: str,
    validation: EvalConfig | None = None,
    checkpoint: str | Path | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> OnlineRun:
    """The online loop (module docstring) until ``cfg.transitions`` online transitions are consumed.

    ``cfg``: an ``OnlineConfig`` or ``OnlineRLConfig`` (``transitions``, ``episodes_per_iteration``,
    ``first_scenario``, ``seed``, ``eval_every``, ``checkpoint_every``). ``identity``: what a checkpoint must
    match to be resumed; ``kind`` names the run in its errors. ``validation``: the learning curve's scenarios,
    None skips it. ``stop_after``: end after that many iterations in total, as an interruption would."""
    resume = Checkpointer(checkpoint, identity, kind)
    history = {"iteration": [], "transitions": [], "episode_return": [], "validation": validation_curve("iteration")}
    rng = np.random.default_rng(cfg.seed)
    loop = {"online": 0, "iteration": 0, "next_scenario": cfg.first_scenario, "seconds": 0.0}
    with seeded(cfg.seed, phase.device):  # every torch draw (dropout, exploration), scoped and seeded
        state = resume.load(rng)
        if state is not None:
            history, loop = with_validation_curve(state["history"], "iteration"), state["loop"]
            phase.restore(state, sim, resume.path, with_memory=loop["online"] < cfg.transitions)
        elif validation is not None:
            record_validation(history["validation"], phase.evaluator(), sim, validation, 0, 0)
        clock = TrainClock(loop["seconds"])
        bar = tqdm(
            total=cfg.transitions,
            initial=min(loop["online"], cfg.transitions),
            desc=f"online {phase.name}",
            disable=not progress,
            leave=False,
        )
        while loop["online"] < cfg.transitions and (stop_after is None or loop["iteration"] < stop_after):
            with clock.running():
                seeds = scenarios.scenario_seed("train", loop["next_scenario"] + np.arange(cfg.episodes_per_iteration))
                loop["next_scenario"] += cfg.episodes_per_iteration
                episodes = rollout(phase.explorer(), seeds, sim, batch_size=cfg.episodes_per_iteration, progress=False)
                steps = sum(len(ep["actions"]) for ep in episodes)
                phase.add_episodes(episodes)
                losses = phase.train(rng, steps, loop["online"] / cfg.transitions)
                loop["online"] += steps
                loop["iteration"] += 1
                iteration, online = loop["iteration"], loop["online"]
                bar.update(steps)
                history["iteration"].append(iteration)
                history["transitions"].append(online)
                history["episode_return"].append(float(np.mean([ep["rewards"].sum() for ep in episodes])))
                for key, value in losses.items():
                    history.setdefault(key, []).append(value)
                finished = online >= cfg.transitions
                if validation is not None and (iteration % cfg.eval_every == 0 or finished):
                    summary = record_validation(
                        history["validation"], phase.evaluator(), sim, validation, iteration, online
                    )
                    bar.set_postfix(val_success=summary["success_rate"])
            loop["seconds"] = clock.seconds
            if iteration % cfg.checkpoint_every == 0 or finished or iteration == stop_after:
                resume.save(rng, **phase.checkpoint_state(), history=history, loop=loop, config=dataclasses.asdict(cfg))
        bar.close()
    return OnlineRun(phase.learner, loop["online"], loop["seconds"], history)
