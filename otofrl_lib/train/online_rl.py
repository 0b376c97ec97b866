"""The online phase of a Markov actor-critic learner: collect in the batched simulator, update on D_p and D_o.

Each iteration plays ``episodes_per_iteration`` fresh training scenarios at once with the learner's exploring
policy, appends every transition to D_o (``OnlineTransitions``), then takes ``updates_per_transition`` updates
per new transition, each on a batch that ``draw_batch`` takes from D_p and D_o: uniformly over their union
(``offline_fraction`` None: CORL's finetune loop, the online data appended to the offline buffer), or a fixed
share from each (RLPD's symmetric sampling). The learner's ``online_progress`` hears how much of the budget is
spent before each iteration's updates (TD3+BC's decaying cloning term). The updates run at ``cfg.precision``;
collection and validation stay fp32.

The loop itself (learning curve, checkpoint and bit-for-bit resume, D_o kept as scenario seeds and actions)
is ``online_loop``'s, shared with OTOFRL's online phase.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from otofrl_lib.config import EvalConfig, OnlineRLConfig, SimConfig
from otofrl_lib.data.transitions import TRANSITION_KEYS, flat_transitions
from otofrl_lib.policies.base import Policy
from otofrl_lib.train.common import autocast, compact_episodes, expand_episodes, to_tensors
from otofrl_lib.train.online_loop import OnlineRun, run_online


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


class _TransitionsPhase:
    """An ``OnlineLearner``, D_p and D_o as the online loop's phase (``online_loop.OnlinePhase``)."""

    def __init__(self, learner: OnlineLearner, offline: dict[str, np.ndarray] | None, batch_size: int, precision: str):
        self.learner, self.offline, self.batch_size, self.precision = learner, offline, batch_size, precision
        self.name, self.device = learner.name, learner.device
        self.online = OnlineTransitions()

    def explorer(self) -> Policy:
        return self.learner.explorer()

    def evaluator(self) -> Policy:
        return self.learner.policy()

    def add_episodes(self, episodes: list[dict]) -> None:
        self.online.add(episodes)

    def train(self, rng: np.random.Generator, new_transitions: int, spent: float) -> dict[str, float]:
        """``updates_per_transition`` updates per new transition, each on a batch of D_p and D_o."""
        learner = self.learner
        learner.online_progress(spent)
        losses: dict[str, list[float]] = {}
        for _ in range(learner.updates_per_transition * new_transitions):
            batch = draw_batch(rng, self.offline, self.online, self.batch_size, learner.offline_fraction)
            batch = to_tensors(batch, learner.device)
            with autocast(learner.device, self.precision, "online_rl.precision"):
                step = learner.update(batch)
            for key, value in step.items():
                losses.setdefault(key, []).append(value)
        return {key: float(np.mean(values)) for key, values in losses.items()}

    def checkpoint_state(self) -> dict:
        return {"learner": self.learner.state_dict(), "online": compact_episodes(self.online.episodes)}

    def restore(self, state: dict, sim: SimConfig, path: Path, with_memory: bool) -> None:
        self.learner.load_state_dict(state["learner"])
        if with_memory:
            self.online.add(expand_episodes(state["online"], sim, path))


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
) -> OnlineRun:
    """The online phase (module docstring) in ``online_loop.run_online`` until ``cfg.transitions`` online
    transitions are consumed. ``offline``: D_p as ``data.transitions.flat_transitions`` gives it, or None (SAC
    from scratch). ``identity``: what a checkpoint must match to be resumed (the method's configs, its start)."""
    return run_online(
        _TransitionsPhase(learner, offline, batch_size, cfg.precision),
        sim,
        cfg,
        identity=identity,
        kind="online RL",
        validation=validation,
        checkpoint=checkpoint,
        stop_after=stop_after,
        progress=progress,
    )
