"""The ODT baseline (Zheng et al. 2022): offline pre-training and online fine-tuning.

Same offline data, pre-training budget (``offline.updates`` at ``offline.batch_size``, LAMB,
warm-up, clip) and online transition budget as OTOFRL; what differs is ODT's own recipe:

- a stochastic policy (``models.odt``) trained by NLL minus a temperature-weighted entropy,
  the temperature tuned by its Lagrangian towards -|A| (Adam, its own step size);
- one replay of whole trajectories, initialised with the offline trajectories of highest
  return (as many as fit ``replay_capacity`` transitions, the replay size OTOFRL uses) and
  replaced first-in-first-out by online ones; sampled uniformly over transitions (ODT draws
  a trajectory with probability proportional to its length, then a window in it);
- returns-to-go relabelled in hindsight from the rewards obtained (``OnlineBuffer``);
- exploration by sampling the policy conditioned on ``odt_online_target_scale`` times the
  evaluation target (online-dt explores with twice its evaluation return); evaluation with
  the mode, conditioned on the DT baseline's fixed target (the best initial return of D_p).

Online (``OdtLearner.begin_online``), two repairs (docs/dt_repairs.md), off by default:
- ``odt_lr_schedule`` 'restart': the pre-training's LAMB goes on with its moments (the optimiser is the
  same), its step size restarted at ``odt_online_learning_rate`` with a linear warm-up over
  ``odt_online_warmup_updates`` (online-dt: 1e-4; its one LambdaLR warm-up of 1e4 updates, created before
  pre-training, runs on into the online phase). 'carried' (default): pre-training's step size goes on;
- ``dt_td3_alpha`` > 0: ODT + TD3 (Yan et al. 2024), the mode's -lambda Q(s_t, a_hat_t) added to the policy
  loss (``train.td3.SequenceTD3``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, OfflineConfig, OnlineConfig, SimConfig
from otofrl_lib.data.windows import TrajectoryWindows
from otofrl_lib.models.dt import DTConfig
from otofrl_lib.models.odt import OnlineDecisionTransformer, odt_losses, temperature_loss
from otofrl_lib.policies.base import Policy
from otofrl_lib.policies.sequence import DecisionTransformerPolicy
from otofrl_lib.replay import HybridReplay, OnlineBuffer, PriorityWeights
from otofrl_lib.train.common import (
    Checkpointer,
    TrainClock,
    autocast,
    make_optimizer,
    optimizer_step,
    resolve_device,
    resume_identity,
    seeded,
    to_tensors,
    warmup_schedule,
)
from otofrl_lib.train.online import Learner, finetune, sequence_td3
from otofrl_lib.train.online_loop import OnlineRun

# The online settings ODT's pre-training reads: the temperature's start and step size, the exploration seed.
ODT_PRETRAINING_KEYS = ("odt_init_temperature", "odt_temperature_learning_rate", "seed")


def build_odt(off: OfflineConfig, on: OnlineConfig, sim: SimConfig) -> OnlineDecisionTransformer:
    """The ODT with the DT baseline's trunk sizes."""
    return OnlineDecisionTransformer(
        DTConfig(
            n_humans=sim.n_humans,
            hidden=off.hidden,
            n_layers=off.dt_layers,
            n_heads=off.dt_heads,
            context=off.context,
            max_timestep=sim.max_steps + 1,
            dropout=off.dropout,
            v_max=sim.v_max,
            implementation=off.implementation,
        ),
        init_temperature=on.odt_init_temperature,
    )


class OdtLearner(Learner):
    """One ODT: its policy optimiser (LAMB) and temperature optimiser (Adam), and its two policies."""

    def __init__(
        self,
        model: OnlineDecisionTransformer,
        off: OfflineConfig,
        on: OnlineConfig,
        *,
        learning_rate: float,
        warmup_updates: int,
        eval_target: float,
        max_steps: int,
        name: str = "ODT",
    ):
        self.model, self.off, self.on, self.name = model, off, on, name
        self.eval_target, self.max_steps = eval_target, max_steps
        self.opt, self.sched = make_optimizer(
            model.policy_parameters(), learning_rate, off.weight_decay, warmup_updates
        )
        self.temperature_opt = torch.optim.Adam(
            [model.log_temperature], lr=on.odt_temperature_learning_rate, betas=(0.9, 0.999)
        )
        self.device = next(model.parameters()).device
        # Exploration draws from its own generator, so they do not shift dropout's stream.
        self.generator = torch.Generator(device=self.device).manual_seed(on.seed)
        self.td3 = None  # online only (``begin_online``)

    def begin_online(self, state_statistics: tuple[np.ndarray, np.ndarray]) -> None:
        """What changes from pre-training to the online phase (module docstring): the step size under
        ``odt_lr_schedule`` 'restart' and, with ``dt_td3_alpha`` > 0, the TD3 term's critics, their states
        standardised by ``state_statistics`` (D_p's mean and std of the flattened states)."""
        if self.on.odt_lr_schedule == "restart":
            for group in self.opt.param_groups:  # LAMB's moments stay; the schedule's base is the new step size
                group["lr"] = group["initial_lr"] = self.on.odt_online_learning_rate
            self.sched = warmup_schedule(self.opt, self.on.odt_online_warmup_updates)
        self.td3 = sequence_td3(self.model, self.on, self.off.gamma, state_statistics, self.device)

    def update(self, windows: dict[str, np.ndarray]) -> dict[str, float]:
        """One policy step and one temperature step on a mini-batch of windows (with the TD3 term online,
        -lambda Q(s_t, mode_t) added to the policy loss and the targets stepped after it)."""
        self.model.train()
        b = to_tensors(windows, self.device)
        with autocast(self.device, self.off.precision):
            losses = odt_losses(self.model, b)
        policy_loss = losses["loss"] if self.td3 is None else losses["loss"] + self.td3.actor_term(b, losses["actions"])
        update = self.sched.last_epoch + 1
        optimizer_step(
            self.opt,
            policy_loss,
            "ODT's policy loss",
            update,
            clip=self.off.grad_clip,
            parameters=self.model.policy_parameters(),
        )
        self.sched.step()
        optimizer_step(
            self.temperature_opt, temperature_loss(self.model, losses["entropy"]), "ODT's temperature loss", update
        )
        out = {
            "odt_nll": float(losses["nll"].detach()),
            "odt_entropy": float(losses["entropy"].detach()),
            "odt_temperature": float(self.model.temperature().detach()),
        }
        if self.td3 is not None:
            self.td3.update_targets(self.model)
            out["odt_td3_loss"] = float(policy_loss.detach())
        return out

    def explorer(self) -> Policy:
        return DecisionTransformerPolicy(
            self.model,
            max_steps=self.max_steps,
            gamma=self.off.gamma,
            target_return=self.on.odt_online_target_scale * self.eval_target,
            generator=self.generator,
            name=self.name,
        )

    def evaluator(self) -> Policy:
        return DecisionTransformerPolicy(
            self.model, max_steps=self.max_steps, gamma=self.off.gamma, target_return=self.eval_target, name=self.name
        )

    def _step(self, replay: HybridReplay, rng: np.random.Generator) -> dict[str, float]:
        if self.td3 is None:
            return self.update(replay.sample(self.on.batch_size, rng)[0])
        windows, critic_losses = self.td3.critic_round(replay, self.on.batch_size, rng)  # TD3's delay
        return self.update(windows) | critic_losses

    def train_iteration(self, replay: HybridReplay, rng: np.random.Generator) -> dict[str, float]:
        steps = [self._step(replay, rng) for _ in range(self.on.dt_updates_per_iteration)]
        return {key: float(np.mean([s[key] for s in steps])) for key in steps[0]}

    def state_dict(self) -> dict:
        return {"odt": self.model.state_dict(), "eval_target": self.eval_target}

    def training_state(self) -> dict:
        state = {
            "odt": self.model.state_dict(),
            "opt": self.opt.state_dict(),
            "sched": self.sched.state_dict(),
            "temperature_opt": self.temperature_opt.state_dict(),
            "generator": self.generator.get_state(),
        }
        return state if self.td3 is None else state | {"td3": self.td3.state_dict()}

    def load_training_state(self, state: dict) -> None:
        self.model.load_state_dict(state["odt"])  # in place: the optimisers hold these very tensors
        self.opt.load_state_dict(state["opt"])
        self.sched.load_state_dict(state["sched"])
        self.temperature_opt.load_state_dict(state["temperature_opt"])
        self.generator.set_state(state["generator"])
        if self.td3 is not None:
            self.td3.load_state_dict(state["td3"])


def pretrain_odt(
    windows: TrajectoryWindows,
    sim: SimConfig,
    off: OfflineConfig,
    on: OnlineConfig,
    *,
    eval_target: float,
    checkpoint: str | Path | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> tuple[OdtLearner, dict[str, list], float | None]:
    """ODT on D_p with the DT's offline budget; returns the learner (its optimisers carry on online),
    the curves (a value per update: losses and temperature) and the loop's wall seconds over every
    resumed part.

    ``checkpoint``: a file holding the learner, the random states, the update count and the
    curves, written every ``off.checkpoint_every`` updates and at the end; a run that finds it
    goes on from there (a checkpoint of another config is refused, naming the keys).
    ``stop_after``: end after that many updates in total, as an interruption would.
    """
    identity = resume_identity(
        off,
        method="ODT",
        eval_target=eval_target,
        n_episodes=len(windows.lengths),
        n_humans=sim.n_humans,
        max_steps=sim.max_steps,
        v_max=sim.v_max,
        **{f"online.{key}": getattr(on, key) for key in ODT_PRETRAINING_KEYS},
    )
    resume = Checkpointer(checkpoint, identity, "ODT pre-training")
    device = resolve_device(off.device, "offline")
    with seeded(off.seed, device):
        model = build_odt(off, on, sim)
        model.set_state_statistics(*windows.state_statistics())
        model.to(device)
        learner = OdtLearner(
            model,
            off,
            on,
            learning_rate=off.learning_rate,
            warmup_updates=off.warmup_updates,
            eval_target=eval_target,
            max_steps=sim.max_steps,
        )
        rng = np.random.default_rng(off.seed)
        history: dict[str, list] = {}
        done, clock = 0, TrainClock()
        state = resume.load(rng)
        if state is not None:
            learner.load_training_state(state["learner"])
            history, done = state["history"], state["update"]
            # Files written before the clock timed each update alone, in "update_seconds".
            clock = TrainClock(state["seconds"] if "seconds" in state else sum(history.pop("update_seconds")))
        end = off.updates if stop_after is None else min(off.updates, stop_after)
        for update in tqdm(
            range(done + 1, end + 1),
            initial=done,
            total=end,
            desc="ODT pre-training",
            disable=not progress,
            leave=False,
        ):
            with clock.running():
                for key, value in learner.update(windows.sample(off.batch_size, rng)).items():
                    history.setdefault(key, []).append(value)
            if update % off.checkpoint_every == 0 or update == end:
                resume.save(
                    rng, learner=learner.training_state(), history=history, update=update, seconds=clock.seconds
                )
    model.eval()
    return learner, history, clock.seconds


def odt_replay(episodes: list[dict], on: OnlineConfig, context: int, gamma: float, horizon: int) -> HybridReplay:
    """ODT's trajectory replay, filled with the highest-return offline episodes that fit.

    Ranked by the undiscounted return, as online-dt ranks its trajectories (``rewards.sum()``)."""
    returns = np.array([ep["rewards"].sum() for ep in episodes])
    buffer = OnlineBuffer(on.replay_capacity, context, gamma, horizon)
    best_first = np.argsort(-returns, kind="stable")
    lengths = np.array([len(episodes[i]["actions"]) for i in best_first])
    fits = best_first[np.cumsum(lengths) <= on.replay_capacity]
    # Added worst first, so FIFO replaces the lowest-return offline episodes first.
    buffer.add([episodes[i] for i in fits[::-1]], np.ones(len(fits)))
    return HybridReplay(None, buffer, 1.0, PriorityWeights(0.0, 0.0, 0.0))


def pretrain_and_finetune_odt(
    windows: TrajectoryWindows,
    episodes: list[dict],
    sim: SimConfig,
    off: OfflineConfig,
    on: OnlineConfig,
    *,
    eval_target: float,
    pretrain_checkpoint: str | Path | None = None,
    checkpoint: str | Path | None = None,
    validation: EvalConfig | None = None,
    progress: bool = True,
) -> tuple[OnlineRun, dict[str, list], float | None]:
    """The ODT baseline whole: ``pretrain_odt`` on ``windows``, then ``finetune`` on its replay of the best
    of ``episodes`` (D_p's, the windows' episodes); returns the online run, the pre-training's curves and
    its seconds. Each phase checkpoints to and resumes from its own file."""
    learner, pretrain_history, pretrain_seconds = pretrain_odt(
        windows, sim, off, on, eval_target=eval_target, checkpoint=pretrain_checkpoint, progress=progress
    )
    replay = odt_replay(episodes, on, off.context, off.gamma, sim.max_steps + 1)
    learner.begin_online(windows.state_statistics())
    run = finetune(learner, replay, sim, on, validation=validation, checkpoint=checkpoint, progress=progress)
    return run, pretrain_history, pretrain_seconds
