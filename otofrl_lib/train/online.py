"""Online fine-tuning: Algorithm 1's online loop for OTOFRL, and the loop ODT shares with it.

Each iteration plays ``episodes_per_iteration`` new training scenarios with the learner's
exploration policy (batched; the paper plays one episode at a time), adds the episodes to
the online buffer D_o, and lets the learner update from the replay. The budget is counted
in environment transitions, so eta = r / U (eq. 17) is computed from what was consumed.
Validation rollouts every ``eval_every`` iterations give the learning curves.

OTOFRL's learner (``OtofrlLearner``):
- acts with the DT, the RTGP's R̂_t as return token at every step (``use_rtgp``; False is the
  fixed-target ablation);
- fast timescale: ``rtgp_updates_per_iteration`` RTGP updates with step size
  ``rtgp_learning_rate``, each on individual transitions of D_h (eq. 15's error at the last
  step of each window only: the window is the RTGP's input, the transition its target);
  their errors refresh the priorities;
- slow timescale: ``dt_updates_per_iteration`` DT updates with ``dt_learning_rate`` on
  K-step trajectory segments of D_h (eq. 16 over every real step), return tokens the
  Monte Carlo returns G_t of the stored rewards (Algorithm 1: "Compute Monte Carlo return
  G_t, update theta").
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, OfflineConfig, OnlineConfig, SimConfig
from otofrl_lib.evaluate import evaluate
from otofrl_lib.models.dt import DecisionTransformer
from otofrl_lib.models.rtgp import RTGP
from otofrl_lib.policies.base import Policy
from otofrl_lib.policies.sequence import DecisionTransformerPolicy
from otofrl_lib.replay import EpisodeSource, HybridReplay, OnlineBuffer, PriorityWeights
from otofrl_lib.rollout import replay_actions, rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.train.offline import (CheckpointError, apply_update, autocast, dt_loss, make_optimizer,
                                     read_checkpoint, resume_identity, save_atomic, to_tensors)


class Learner(ABC):
    """What the online loop needs from a method: its two policies and one iteration of updates."""

    name: str

    @abstractmethod
    def explorer(self) -> Policy:
        """The policy that collects online episodes."""

    @abstractmethod
    def evaluator(self) -> Policy:
        """The policy that is validated and tested."""

    @abstractmethod
    def train_iteration(self, replay: HybridReplay, rng: np.random.Generator) -> dict[str, float]:
        """The updates of one iteration; returns the mean of each loss."""

    @abstractmethod
    def state_dict(self) -> dict:
        """Everything needed to rebuild the fine-tuned policy."""

    @abstractmethod
    def training_state(self) -> dict:
        """Everything an interrupted run needs to go on: models, optimisers, schedules, generators."""

    @abstractmethod
    def load_training_state(self, state: dict) -> None:
        """Continue from ``training_state()`` of a learner built alike."""


def priority_weights(cfg: OnlineConfig) -> PriorityWeights:
    return PriorityWeights(cfg.priority_return, cfg.priority_risk, cfg.priority_error)


def hybrid_replay(offline: EpisodeSource, cfg: OnlineConfig, context: int, gamma: float, horizon: int) -> HybridReplay:
    """OTOFRL's D_h: the offline source beside an empty D_o of ``replay_capacity`` transitions."""
    online = OnlineBuffer(cfg.replay_capacity, context, gamma, horizon)
    return HybridReplay(offline, online, cfg.online_fraction, priority_weights(cfg))


def last_step_error(rtgp: RTGP, b: dict[str, torch.Tensor]) -> torch.Tensor:
    """R̂ - G [B] at the transition each window ends at: eq. (15) on individual transitions, the
    window being the RTGP's input. fp32 even under bf16 autocast (an fp32 target promotes it)."""
    pred = rtgp(b["states"], b["prev_actions"], b["prev_rewards"], b["timesteps"], b["mask"], last_only=True)
    return pred[:, 0] - b["returns_to_go"][:, -1]  # [B]


class OtofrlLearner(Learner):
    """The pre-trained DT and RTGP, fine-tuned on two timescales (module docstring)."""

    def __init__(self, dt: DecisionTransformer, rtgp: RTGP, cfg: OnlineConfig, offline: OfflineConfig,
                 *, target_return: float, max_steps: int, name: str = "OTOFRL"):  # fmt: skip
        self.dt, self.rtgp, self.cfg, self.name = dt, rtgp, cfg, name
        self.gamma, self.clip, self.precision = offline.gamma, offline.grad_clip, offline.precision
        self.target_return, self.max_steps = target_return, max_steps
        # No warm-up online: the models arrive trained, at the step sizes of their timescales.
        self.dt_opt, self.dt_sched = make_optimizer(dt.parameters(), cfg.dt_learning_rate, offline.weight_decay, 0)
        self.rtgp_opt, self.rtgp_sched = make_optimizer(rtgp.parameters(), cfg.rtgp_learning_rate,
                                                        offline.weight_decay, 0)  # fmt: skip

    def _policy(self) -> DecisionTransformerPolicy:
        if self.cfg.use_rtgp:
            return DecisionTransformerPolicy(self.dt, max_steps=self.max_steps, gamma=self.gamma,
                                             rtg_predictor=self.rtgp, name=self.name)  # fmt: skip
        return DecisionTransformerPolicy(self.dt, max_steps=self.max_steps, gamma=self.gamma,
                                         target_return=self.target_return, name=self.name)  # fmt: skip

    def explorer(self) -> Policy:
        return self._policy()

    def evaluator(self) -> Policy:
        return self._policy()

    def rtgp_update(self, replay: HybridReplay, rng: np.random.Generator) -> float:
        """One fast-timescale step on individual transitions; refreshes their priorities."""
        windows, picks = replay.sample(self.cfg.batch_size, rng)
        device = next(self.rtgp.parameters()).device
        b = to_tensors(windows, device)
        self.rtgp.train()
        with autocast(device, self.precision):
            error = last_step_error(self.rtgp, b)  # [B]
        loss = apply_update(self.rtgp, self.rtgp_opt, self.rtgp_sched, error.pow(2).mean(), self.clip)
        replay.update_errors(picks, error.abs().detach().cpu().numpy())
        return loss

    def dt_update(self, replay: HybridReplay, rng: np.random.Generator) -> float:
        """One slow-timescale step on K-step trajectory segments (eq. 16)."""
        windows, _ = replay.sample(self.cfg.batch_size, rng)
        self.dt.train()
        device = next(self.dt.parameters()).device
        b = to_tensors(windows, device)
        with autocast(device, self.precision):
            loss = dt_loss(self.dt, b)
        return apply_update(self.dt, self.dt_opt, self.dt_sched, loss, self.clip)

    def train_iteration(self, replay: HybridReplay, rng: np.random.Generator) -> dict[str, float]:
        losses = {}
        if self.cfg.use_rtgp:  # the fixed-target ablation never reads the RTGP
            losses["rtgp_loss"] = float(np.mean([self.rtgp_update(replay, rng)
                                                 for _ in range(self.cfg.rtgp_updates_per_iteration)]))  # fmt: skip
        dt_losses = [self.dt_update(replay, rng) for _ in range(self.cfg.dt_updates_per_iteration)]
        losses["dt_loss"] = float(np.mean(dt_losses))
        return losses

    def state_dict(self) -> dict:
        return {"dt": self.dt.state_dict(), "rtgp": self.rtgp.state_dict(), "target_return": self.target_return}

    _TRAINING_PARTS = ("dt", "rtgp", "dt_opt", "dt_sched", "rtgp_opt", "rtgp_sched")

    def training_state(self) -> dict:
        return {name: getattr(self, name).state_dict() for name in self._TRAINING_PARTS}

    def load_training_state(self, state: dict) -> None:
        for name in self._TRAINING_PARTS:
            getattr(self, name).load_state_dict(state[name])


@dataclass
class OnlineRun:
    """A fine-tuning run: its learner, the transitions it consumed and its learning curves."""

    learner: Learner
    online_transitions: int
    seconds: float  # wall time of the iterations (rollouts, updates, validation), over every resumed part
    history: dict[str, list] = field(default_factory=dict)


def _curve_point(history: dict, learner: Learner, sim: SimConfig, validation: EvalConfig, iteration: int, online: int):
    result = evaluate(learner.evaluator(), sim, validation, progress=False)
    history["val_iteration"].append(iteration)
    history["val_transitions"].append(online)
    for key in ("success_rate", "collision_rate", "reward"):
        history[f"val_{key}"].append(result.summary[key])


def weights_fingerprint(state: dict) -> str:
    """sha256 over a nested state dict's tensors and values: which weights a run started from."""
    digest = hashlib.sha256()

    def visit(value):
        if isinstance(value, dict):
            for key in sorted(value, key=str):
                digest.update(str(key).encode())
                visit(value[key])
        elif isinstance(value, torch.Tensor):
            digest.update(value.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
        else:
            digest.update(repr(value).encode())

    visit(state)
    return digest.hexdigest()


def episode_digest(episode: dict) -> str:
    """sha256 over what an update reads of an episode: observations, actions, rewards, end flags."""
    digest = hashlib.sha256()
    for key in ("observations", "actions", "rewards", "terminations", "truncations"):
        digest.update(np.ascontiguousarray(episode[key]).tobytes())
    return digest.hexdigest()


def _compact_replay(state: dict) -> dict:
    """``HybridReplay.state_dict()`` with D_o kept as what rebuilds it: each episode's scenario seed
    and actions, and a digest that proves the rebuild. About 1 MB instead of ~30 MB for a full D_o
    of 10^5 transitions, so a run's checkpoint is small enough to keep in git."""
    episodes = state["online_episodes"]
    return {**{k: v for k, v in state.items() if k != "online_episodes"},
            "online_seeds": [int(ep["seed"]) for ep in episodes], "online_actions": [ep["actions"] for ep in episodes],
            "online_digests": [episode_digest(ep) for ep in episodes]}  # fmt: skip


def _expand_replay(state: dict, sim: SimConfig, path: Path) -> dict:
    """The inverse of ``_compact_replay``: D_o's episodes replayed in the simulator, checked by digest."""
    seeds, digests = state["online_seeds"], state["online_digests"]
    episodes = replay_actions(seeds, state["online_actions"], sim)
    differ = [seed for seed, ep, digest in zip(seeds, episodes, digests) if episode_digest(ep) != digest]
    if differ:
        raise CheckpointError(f"{path}: D_o cannot be rebuilt: {len(differ)} of {len(seeds)} episodes (scenario "
                              f"seeds {differ[:3]}) play differently than when the checkpoint was written, so the "
                              "simulator or the sim config changed; delete the checkpoint to start the run over")  # fmt: skip
    rest = {k: v for k, v in state.items() if k not in ("online_seeds", "online_actions", "online_digests")}
    return {**rest, "online_episodes": episodes}


def finetune(
    learner: Learner,
    replay: HybridReplay,
    sim: SimConfig,
    cfg: OnlineConfig,
    *,
    validation: EvalConfig | None = None,
    checkpoint: str | Path | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> OnlineRun:
    """Algorithm 1's online loop until ``cfg.transitions`` online transitions are consumed.

    ``validation``: scenarios of the learning curve, measured before the first iteration,
    every ``eval_every`` iterations and at the end; None skips it.
    ``checkpoint``: a file that holds the loop's whole state (learner with its optimisers,
    D_o as seeds and actions, replayed on resume, every priority error, counters, random
    states, curves), written every
    ``checkpoint_every`` iterations and at the end; a run that finds it goes on from there,
    and one that finds a finished run returns it without training. It is refused, naming
    the keys, if it comes from another config or from other starting weights.
    ``stop_after``: end after that many iterations in total, as an interruption would.
    """
    identity = resume_identity(cfg, method=learner.name, start=weights_fingerprint(learner.state_dict()),
                               n_offline_episodes=0 if replay.offline is None else replay.offline.n_episodes)  # fmt: skip
    path = None if checkpoint is None else Path(checkpoint)
    history = {k: [] for k in ("iteration", "transitions", "episode_return", "val_iteration", "val_transitions",
                               "val_success_rate", "val_collision_rate", "val_reward")}  # fmt: skip
    rng = np.random.default_rng(cfg.seed)
    loop = {"online": 0, "iteration": 0, "next_scenario": cfg.first_scenario, "seconds": 0.0}
    with torch.random.fork_rng(devices=[]):  # dropout's draws, scoped as in offline pre-training
        torch.manual_seed(cfg.seed)
        if path is not None and path.exists():
            state = read_checkpoint(path, identity, torch.device("cpu"), "online")
            learner.load_training_state(state["learner"])
            replay.load_state_dict(_expand_replay(state["replay"], sim, path))
            rng.bit_generator.state = state["numpy_rng"]
            torch.set_rng_state(state["torch_rng"])
            history, loop = state["history"], state["loop"]
        elif validation is not None:
            _curve_point(history, learner, sim, validation, 0, 0)

        def save():
            save_atomic(path, {"learner": learner.training_state(), "replay": _compact_replay(replay.state_dict()),
                               "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                               "history": history, "loop": loop, "identity": identity,
                               "config": dataclasses.asdict(cfg)})  # fmt: skip

        bar = tqdm(total=cfg.transitions, initial=min(loop["online"], cfg.transitions), desc=f"online {learner.name}",
                   disable=not progress, leave=False)  # fmt: skip
        while loop["online"] < cfg.transitions and (stop_after is None or loop["iteration"] < stop_after):
            start = time.perf_counter()
            seeds = scenarios.scenario_seed("train", loop["next_scenario"] + np.arange(cfg.episodes_per_iteration))
            loop["next_scenario"] += cfg.episodes_per_iteration
            episodes = rollout(learner.explorer(), seeds, sim, batch_size=cfg.episodes_per_iteration, progress=False)
            steps = sum(len(ep["actions"]) for ep in episodes)
            replay.online.add(episodes, np.full(len(episodes), replay.largest_error()))
            losses = learner.train_iteration(replay, rng)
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
                _curve_point(history, learner, sim, validation, iteration, online)
                bar.set_postfix(val_success=history["val_success_rate"][-1])
            loop["seconds"] += time.perf_counter() - start
            if path is not None and (iteration % cfg.checkpoint_every == 0 or finished or iteration == stop_after):
                save()
        bar.close()
    return OnlineRun(learner, loop["online"], loop["seconds"], history)


def save_run(path: str | Path, run: OnlineRun, cfg: OnlineConfig) -> Path:
    """The fine-tuned models with their config, curves and budget (atomic)."""
    path = Path(path)
    save_atomic(path, {"method": run.learner.name, "models": run.learner.state_dict(),
                       "config": dataclasses.asdict(cfg), "online_transitions": run.online_transitions,
                       "history": run.history})  # fmt: skip
    return path
