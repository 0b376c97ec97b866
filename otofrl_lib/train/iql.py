"""Implicit Q-learning (Kostrikov et al. 2022) on the offline dataset D_p: the IQL baseline.

IQL never queries Q on an action the dataset does not hold. Each update takes three steps on a
mini-batch of dataset transitions (s, a, r, s', terminated), in CORL's order
(algorithms/offline/iql.py, ``ImplicitQLearning.train``):

* value, the paper's eq. 5: expectile regression of V(s) on the target critics' min_i Q'_i(s, a),

      L_V = E[ L_2^tau(min_i Q'_i(s, a) - V(s)) ],   L_2^tau(u) = |tau - 1(u < 0)| u^2,

  an upper expectile (the paper's tau is ``expectile`` here, > 0.5; ``tau`` is the Polyak rate) of Q over
  the dataset's actions at s, which approaches the best of them as tau -> 1 (an in-distribution max);
* critics, eq. 6: both Q_i regressed on r + gamma (1 - terminated) V(s'), V(s') read before this
  update's value step (CORL); truncation at the time limit is not an end, so it backs up;
* actor, eq. 7: advantage-weighted regression, the dataset action's log-likelihood weighted by
  exp(beta (min_i Q'_i(s, a) - V(s))) clipped at ``max_weight``,

      L_pi = -E[ min(exp(beta A(s, a)), max_weight) log pi(a | s) ],   A = min_i Q'_i(s, a) - V(s),

  A taken with the V of before this update's value step (CORL); the weights are constants of L_pi.

The target critics follow the critics by Polyak averaging at rate ``tau`` after each critic step;
the actor's step size decays to 0 over ``updates`` by a cosine (CORL's ``CosineAnnealingLR``), the
critics' and the value's stay constant. The policy acts with the mean of pi(. | s).

Given a ``checkpoint`` file, training checkpoints every ``checkpoint_every`` updates (networks,
optimisers, the step-size schedule, random states, history) and resumes from there.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from otofrl_lib.config import IQLConfig, SimConfig
from otofrl_lib.models.critics import TwinQ
from otofrl_lib.models.iql import GaussianActor, ValueNet
from otofrl_lib.policies.actor import ActorPolicy
from otofrl_lib.train.common import TrainerState, TrainingRun, optimizer_step, train_offline_rl, transitions_identity
from otofrl_lib.train.losses import expectile_loss


def advantage_weights(advantage: torch.Tensor, beta: float, max_weight: float) -> torch.Tensor:  # [B] -> [B]
    """exp(beta A) clipped at ``max_weight`` (eq. 7; CORL's EXP_ADV_MAX), constants of the actor's loss."""
    return torch.exp(beta * advantage.detach()).clamp(max=max_weight)


class MeanPolicy(ActorPolicy):
    """The IQL actor as a batched policy: the mean of pi(. | s_t), s_t the flattened joint state."""

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, 2]
        states = torch.as_tensor(obs.reshape(len(obs), -1), dtype=torch.float32, device=self.device)
        return self.actor(states).mean.cpu().numpy()


class IQL(TrainerState):
    """The actor, the twin critics and their targets, the value, their optimisers, the actor's schedule."""

    def __init__(self, cfg: IQLConfig, state_dim: int, act_dim: int, v_max: float, device: torch.device):
        self.cfg = cfg
        self.actor = GaussianActor(state_dim, act_dim, cfg.hidden, cfg.layers, v_max).to(device)
        self.critic = TwinQ(state_dim, act_dim, cfg.hidden, cfg.layers).to(device)
        self.target = copy.deepcopy(self.critic).requires_grad_(False)
        self.value = ValueNet(state_dim, cfg.hidden, cfg.layers).to(device)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_learning_rate)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_learning_rate)
        self.value_opt = torch.optim.Adam(self.value.parameters(), lr=cfg.value_learning_rate)
        self.actor_schedule = torch.optim.lr_scheduler.CosineAnnealingLR(self.actor_opt, T_max=cfg.updates)
        self.updates = 0

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """One value step (eq. 5), one critic step (eq. 6) with soft targets, one actor step (eq. 7)."""
        cfg, update = self.cfg, self.updates + 1
        with torch.no_grad():
            next_value = self.value(b["next_states"])  # [B]
            target_q = self.target(b["states"], b["actions"]).min(0).values  # [B]
        value = self.value(b["states"])  # [B]
        advantage = target_q - value  # [B]
        value_loss = expectile_loss(advantage, cfg.expectile)
        optimizer_step(self.value_opt, value_loss, "IQL's value loss", update)

        backup = b["rewards"] + cfg.gamma * (1.0 - b["terminated"]) * next_value  # [B]
        q_data = self.critic(b["states"], b["actions"])  # [2, B]
        critic_loss = (q_data - backup).pow(2).mean()  # the two critics' MSEs, averaged (CORL)
        optimizer_step(self.critic_opt, critic_loss, "IQL's critic loss", update)
        with torch.no_grad():  # Polyak averaging of the target critics
            for p, p_target in zip(self.critic.parameters(), self.target.parameters()):
                p_target.lerp_(p, cfg.tau)

        weights = advantage_weights(advantage, cfg.beta, cfg.max_weight)  # [B]
        log_prob = self.actor(b["states"]).log_prob(b["actions"]).sum(-1)  # [B]
        actor_loss = -(weights * log_prob).mean()
        actor_lr = self.actor_opt.param_groups[0]["lr"]  # the step this update takes
        optimizer_step(self.actor_opt, actor_loss, "IQL's actor loss", update)
        self.actor_schedule.step()
        self.updates += 1
        return {
            "value_loss": float(value_loss.detach()),
            "critic_loss": float(critic_loss.detach()),
            "actor_loss": float(actor_loss.detach()),
            "advantage": float(advantage.detach().mean()),
            "weight": float(weights.mean()),
            "value": float(value.detach().mean()),
            "q_data": float(q_data.detach().mean()),
            "actor_lr": float(actor_lr),
        }

    def policy(self, name: str = "IQL") -> MeanPolicy:
        return MeanPolicy(self.actor, name)

    _MODULES = ("actor", "critic", "target", "value", "actor_opt", "critic_opt", "value_opt", "actor_schedule")


def run_identity(cfg: IQLConfig, data: dict[str, np.ndarray]) -> dict:
    """The config a resumed run must share, with the data's size and widths. Unlike CQL's, it holds
    ``updates``: the actor's cosine schedule spans them, so a run of another length takes other steps."""
    return transitions_identity(cfg, data, updates=cfg.updates)


def train_iql(data: dict[str, np.ndarray], sim: SimConfig, cfg: IQLConfig, **loop) -> TrainingRun:
    """``cfg.updates`` IQL updates on mini-batches drawn uniformly from ``data``
    (``data.transitions.flat_transitions``); ``loop``: ``common.train_on_transitions``'s ``checkpoint``,
    ``validation``, ``stop_after``, ``progress``."""
    return train_offline_rl(IQL, data, sim, cfg, section="iql", kind="IQL", identity=run_identity, **loop)
