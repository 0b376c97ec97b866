"""Online fine-tuning of the sequence models: Algorithm 1's online phase for OTOFRL, and ODT's beside it.

``finetune`` runs a ``Learner`` in the online loop (``online_loop``: episodes collected in batches, the budget
counted in transitions, the learning curve, checkpoint and resume), D_o the online buffer of its hybrid
replay D_h.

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

The repairs of issue "OTOFRL's online phase that improves" (docs/dt_repairs.md), each an ``OnlineConfig``
switch whose default is the phase above:
- ``rtgp_expectile`` tau: the RTGP's squared error becomes 2 L_2^tau(G - R̂) (IQL's expectile loss, doubled
  so that tau = 0.5 is eq. 15's squared error exactly); tau > 0.5 fits an upper expectile, an optimistic
  return token that asks for better than the average return;
- ``dt_exploration_noise``: N(0, sigma v_max) on the DT's actions while collecting, never while evaluating;
- ``dt_td3_alpha`` > 0: twin critics trained by TD3 on the hybrid batches, and the DT's loss gains
  -lambda Q(s_t, a_hat_t) (``train.td3.SequenceTD3``; Yan et al. 2024's ODT + TD3);
- ``replay_blend`` and ``priority_rule``: D_h's blend and the priority p_i (``replay``).
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np
import torch

from otofrl_lib.config import EvalConfig, OfflineConfig, OnlineConfig, SimConfig
from otofrl_lib.data.windows import TrajectoryWindows
from otofrl_lib.models.dt import DecisionTransformer, masked_action_mse
from otofrl_lib.models.rtgp import RTGP
from otofrl_lib.policies.base import Policy
from otofrl_lib.policies.sequence import DecisionTransformerPolicy
from otofrl_lib.replay import EpisodeSource, HybridReplay, OnlineBuffer, PriorityWeights
from otofrl_lib.train.common import (
    autocast,
    compact_episodes,
    expand_episodes,
    make_optimizer,
    resume_identity,
    seeded,
    to_tensors,
    weights_fingerprint,
)
from otofrl_lib.train.losses import expectile_loss
from otofrl_lib.train.offline import apply_update, dt_loss
from otofrl_lib.train.online_loop import OnlineRun, run_online
from otofrl_lib.train.td3 import SequenceTD3


class Learner(ABC):
    """What the online loop needs from a method: its two policies and one iteration of updates."""

    name: str
    device: torch.device  # where its models live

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
    return PriorityWeights(cfg.priority_return, cfg.priority_risk, cfg.priority_error, cfg.priority_rule)


def hybrid_replay(offline: EpisodeSource, cfg: OnlineConfig, context: int, gamma: float, horizon: int) -> HybridReplay:
    """OTOFRL's D_h: the offline source beside an empty D_o of ``replay_capacity`` transitions."""
    online = OnlineBuffer(cfg.replay_capacity, context, gamma, horizon)
    return HybridReplay(offline, online, cfg.online_fraction, priority_weights(cfg), cfg.replay_blend)


def sequence_td3(
    policy: torch.nn.Module, cfg: OnlineConfig, gamma: float, state_statistics: tuple | None, device: torch.device
) -> SequenceTD3 | None:
    """The TD3 term's critics for ``policy`` when ``cfg.dt_td3_alpha`` > 0 (None otherwise), initialised from
    ``cfg.seed`` under a scoped generator, so the caller's draws are left alone."""
    if cfg.dt_td3_alpha == 0:
        return None
    if state_statistics is None:
        raise ValueError("online.dt_td3_alpha > 0 needs D_p's state statistics to standardise the critics' states")
    with seeded(cfg.seed, device):
        return SequenceTD3(policy, cfg, gamma, state_statistics, device)


def last_step_error(rtgp: RTGP, b: dict[str, torch.Tensor]) -> torch.Tensor:
    """R̂ - G [B] at the transition each window ends at: eq. (15) on individual transitions, the
    window being the RTGP's input. fp32 even under bf16 autocast (an fp32 target promotes it)."""
    pred = rtgp(b["states"], b["prev_actions"], b["prev_rewards"], b["timesteps"], b["mask"], last_only=True)
    return pred[:, 0] - b["returns_to_go"][:, -1]  # [B]


class OtofrlLearner(Learner):
    """The pre-trained DT and RTGP, fine-tuned on two timescales (module docstring)."""

    def __init__(
        self,
        dt: DecisionTransformer,
        rtgp: RTGP,
        cfg: OnlineConfig,
        offline: OfflineConfig,
        *,
        target_return: float,
        max_steps: int,
        name: str = "OTOFRL",
        state_statistics: tuple[np.ndarray, np.ndarray] | None = None,
        optimizer_states: dict | None = None,
    ):
        """``state_statistics``: D_p's (mean, std) of the flattened states, read by the TD3 term's critics
        (needed only when ``cfg.dt_td3_alpha`` > 0); ``optimizer_states``: pre-training's LAMB states at the
        start (``dt_opt``, ``rtgp_opt``; needed only under ``cfg.dt_carry_optimizer``)."""
        self.dt, self.rtgp, self.cfg, self.name = dt, rtgp, cfg, name
        self.gamma, self.clip, self.precision = offline.gamma, offline.grad_clip, offline.precision
        self.target_return, self.max_steps = target_return, max_steps
        self.device = next(dt.parameters()).device
        # No warm-up online: the models arrive trained, at the step sizes of their timescales.
        self.dt_opt, self.dt_sched = make_optimizer(dt.parameters(), cfg.dt_learning_rate, offline.weight_decay, 0)
        self.rtgp_opt, self.rtgp_sched = make_optimizer(
            rtgp.parameters(), cfg.rtgp_learning_rate, offline.weight_decay, 0
        )
        if cfg.dt_carry_optimizer:  # the same LAMB as pre-training's: its moments go on, at the online step sizes
            if optimizer_states is None:
                raise ValueError("online.dt_carry_optimizer needs pre-training's LAMB states (offline.load_selected)")
            for opt, name, lr in (
                (self.dt_opt, "dt_opt", cfg.dt_learning_rate),
                (self.rtgp_opt, "rtgp_opt", cfg.rtgp_learning_rate),
            ):
                opt.load_state_dict(optimizer_states[name])
                for group in opt.param_groups:
                    group["lr"] = group["initial_lr"] = lr
        self.td3 = sequence_td3(dt, cfg, self.gamma, state_statistics, self.device)

    def _policy(self, noise: float = 0.0) -> DecisionTransformerPolicy:
        token = {"rtg_predictor": self.rtgp} if self.cfg.use_rtgp else {"target_return": self.target_return}
        return DecisionTransformerPolicy(
            self.dt, max_steps=self.max_steps, gamma=self.gamma, noise=noise, name=self.name, **token
        )

    def explorer(self) -> Policy:
        return self._policy(self.cfg.dt_exploration_noise * self.dt.cfg.v_max)

    def evaluator(self) -> Policy:
        return self._policy()

    def rtgp_update(self, replay: HybridReplay, rng: np.random.Generator) -> float:
        """One fast-timescale step on individual transitions; refreshes their priorities."""
        windows, picks = replay.sample(self.cfg.batch_size, rng)
        b = to_tensors(windows, self.device)
        self.rtgp.train()
        with autocast(self.device, self.precision):
            error = last_step_error(self.rtgp, b)  # [B]
        # 2 L_2^tau(G - R̂): at tau = 0.5 eq. 15's mean squared error, bit for bit (a weight of 0.5, then 2: exact
        # scalings); tau > 0.5 an upper expectile of the return (module docstring).
        regression = 2.0 * expectile_loss(-error, self.cfg.rtgp_expectile)
        loss = apply_update(
            self.rtgp, self.rtgp_opt, self.rtgp_sched, regression, self.clip, "the RTGP's online loss (eq. 15)"
        )
        replay.update_errors(picks, error.abs().detach().cpu().numpy())
        return loss

    def dt_update(self, replay: HybridReplay, rng: np.random.Generator) -> dict[str, float]:
        """One slow-timescale step on K-step trajectory segments (eq. 16); with the TD3 term, after
        ``dt_td3_policy_delay`` critic steps, on their last batch, with -lambda Q(s_t, a_hat_t) added."""
        if self.td3 is None:
            windows, _ = replay.sample(self.cfg.batch_size, rng)
            critic_losses = {}
        else:
            windows, critic_losses = self.td3.critic_round(replay, self.cfg.batch_size, rng)
        self.dt.train()
        b = to_tensors(windows, self.device)
        with autocast(self.device, self.precision):
            if self.td3 is None:
                loss = dt_loss(self.dt, b)
            else:
                predicted = self.dt(b["states"], b["actions"], b["returns_to_go"], b["timesteps"], b["mask"])
                cloning = masked_action_mse(predicted, b["actions"], b["mask"])  # eq. 16
        if self.td3 is not None:  # the critics in fp32, as they are trained
            loss = cloning + self.td3.actor_term(b, predicted)
        value = apply_update(self.dt, self.dt_opt, self.dt_sched, loss, self.clip, "the DT's online loss (eq. 16)")
        if self.td3 is None:
            return {"dt_loss": value}
        self.td3.update_targets(self.dt)
        # dt_loss stays eq. 16's term, comparable with the runs without critics; dt_td3_loss is the whole loss.
        return {"dt_loss": float(cloning.detach()), "dt_td3_loss": value} | critic_losses

    def train_iteration(self, replay: HybridReplay, rng: np.random.Generator) -> dict[str, float]:
        losses = {}
        if self.cfg.use_rtgp:  # the fixed-target ablation never reads the RTGP
            losses["rtgp_loss"] = float(
                np.mean([self.rtgp_update(replay, rng) for _ in range(self.cfg.rtgp_updates_per_iteration)])
            )
        steps = [self.dt_update(replay, rng) for _ in range(self.cfg.dt_updates_per_iteration)]
        return losses | {key: float(np.mean([s[key] for s in steps])) for key in steps[0]}

    def state_dict(self) -> dict:
        return {"dt": self.dt.state_dict(), "rtgp": self.rtgp.state_dict(), "target_return": self.target_return}

    _TRAINING_PARTS = ("dt", "rtgp", "dt_opt", "dt_sched", "rtgp_opt", "rtgp_sched")

    def training_state(self) -> dict:
        state = {name: getattr(self, name).state_dict() for name in self._TRAINING_PARTS}
        return state if self.td3 is None else state | {"td3": self.td3.state_dict()}

    def load_training_state(self, state: dict) -> None:
        for name in self._TRAINING_PARTS:
            getattr(self, name).load_state_dict(state[name])
        if self.td3 is not None:
            self.td3.load_state_dict(state["td3"])


def _compact_replay(state: dict) -> dict:
    """``HybridReplay.state_dict()`` with D_o kept as seeds and actions (``compact_episodes``), so a run's
    checkpoint is small enough to keep in git (~1 MB instead of ~30 MB for a full D_o)."""
    compact = compact_episodes(state["online_episodes"])
    return {
        **{k: v for k, v in state.items() if k != "online_episodes"},
        **{f"online_{key}": value for key, value in compact.items()},
    }


def _expand_replay(state: dict, sim: SimConfig, path: Path) -> dict:
    """The inverse of ``_compact_replay``: D_o's episodes replayed in the simulator, checked by digest."""
    compact = {key: state[f"online_{key}"] for key in ("seeds", "actions", "digests")}
    rest = {k: v for k, v in state.items() if k not in ("online_seeds", "online_actions", "online_digests")}
    return {**rest, "online_episodes": expand_episodes(compact, sim, path)}


class _ReplayPhase:
    """A ``Learner`` and its hybrid replay as the online loop's phase (``online_loop.OnlinePhase``)."""

    def __init__(self, learner: Learner, replay: HybridReplay):
        self.learner, self.replay = learner, replay
        self.name, self.device = learner.name, learner.device

    def explorer(self) -> Policy:
        return self.learner.explorer()

    def evaluator(self) -> Policy:
        return self.learner.evaluator()

    def add_episodes(self, episodes: list[dict]) -> None:
        """New episodes start with the largest error seen: novel counts as uncertain."""
        self.replay.online.add(episodes, np.full(len(episodes), self.replay.largest_error()))

    def train(self, rng: np.random.Generator, new_transitions: int, spent: float) -> dict[str, float]:
        return self.learner.train_iteration(self.replay, rng)

    def checkpoint_state(self) -> dict:
        return {"learner": self.learner.training_state(), "replay": _compact_replay(self.replay.state_dict())}

    def restore(self, state: dict, sim: SimConfig, path: Path, with_memory: bool) -> None:
        self.learner.load_training_state(state["learner"])
        if with_memory:
            self.replay.load_state_dict(_expand_replay(state["replay"], sim, path))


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
    """Algorithm 1's online loop (``online_loop.run_online``) until ``cfg.transitions`` online transitions are
    consumed, D_o in ``replay``'s online buffer. A ``checkpoint`` holds the learner with its optimisers, D_o as
    seeds and actions, every priority error, counters, random states and curves; it is refused, naming the keys,
    if it comes from another config or from other starting weights."""
    identity = resume_identity(
        cfg,
        method=learner.name,
        start=weights_fingerprint(learner.state_dict()),
        n_offline_episodes=0 if replay.offline is None else replay.offline.n_episodes,
    )
    return run_online(
        _ReplayPhase(learner, replay),
        sim,
        cfg,
        identity=identity,
        kind="online",
        validation=validation,
        checkpoint=checkpoint,
        stop_after=stop_after,
        progress=progress,
    )


def finetune_otofrl(
    dt: DecisionTransformer,
    rtgp: RTGP,
    windows: TrajectoryWindows,
    sim: SimConfig,
    off: OfflineConfig,
    cfg: OnlineConfig,
    *,
    target_return: float,
    name: str = "OTOFRL",
    validation: EvalConfig | None = None,
    checkpoint: str | Path | None = None,
    optimizer_states: dict | None = None,
    progress: bool = True,
) -> OnlineRun:
    """OTOFRL (or the ablation ``name``) under ``cfg``, from fresh copies of the pre-trained ``dt`` and ``rtgp``,
    with D_p the pre-training's ``windows``: its episodes start with the same error term, new online ones
    with the largest error seen (novel counts as uncertain). ``finetune`` runs, checkpoints and resumes it.
    ``optimizer_states``: pre-training's LAMB states at the start, carried on under ``cfg.dt_carry_optimizer``."""
    offline_source = EpisodeSource(windows, np.ones(len(windows.lengths)))
    replay = hybrid_replay(offline_source, cfg, off.context, off.gamma, sim.max_steps + 1)
    learner = OtofrlLearner(
        copy.deepcopy(dt),
        copy.deepcopy(rtgp),
        cfg,
        off,
        target_return=target_return,
        max_steps=sim.max_steps,
        name=name,
        state_statistics=windows.state_statistics(),
        optimizer_states=optimizer_states,
    )
    return finetune(learner, replay, sim, cfg, validation=validation, checkpoint=checkpoint, progress=progress)
