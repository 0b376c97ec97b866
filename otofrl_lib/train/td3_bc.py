"""TD3+BC (Fujimoto and Gu 2021) on a dataset's transitions, and the TD3 it continues as online.

TD3 (Fujimoto et al. 2018; its critic half is ``train.td3``) with one change to the actor's loss, behaviour
cloning beside the critic:

    L_pi = -lambda E[ Q_1(s, pi(s)) ] + E[ |pi(s) - a|^2 ],   lambda = alpha / E|Q_1(s, pi(s))|,

lambda a constant of the step (the mean over the batch, detached), which makes the cloning term's weight
independent of the return's scale. The twin critics regress on r + gamma (1 - terminated) min_i Q'_i(s', a'),
a' = pi'(s') + clip(N(0, sigma), -c, c) clipped to the action box (target policy smoothing; sigma and c in
units of v_max), the actor and the targets update every ``policy_delay`` critic updates, the targets by
Polyak averaging at ``tau``. States are standardised by the dataset's statistics. The policy acts with pi(s).

Online (``online_rl``), the cloning term's weight ``bc_weight`` decays linearly from 1 to ``td3_bc_end`` over
the online budget (0: plain TD3 at the end), and the exploring policy adds N(0, ``td3_exploration_noise``
v_max) to each action (TD3's exploration).
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from otofrl_lib.config import SimConfig, TD3BCConfig
from otofrl_lib.models.actors import DeterministicActor
from otofrl_lib.models.critics import QEnsemble
from otofrl_lib.policies.base import Policy
from otofrl_lib.train import td3
from otofrl_lib.train.common import TrainerState, TrainingRun, optimizer_step, train_offline_rl


class DeterministicPolicy(Policy):
    """mu(s_t) (+ Gaussian noise of std ``noise`` m/s, clipped to the action box, when exploring)."""

    def __init__(self, actor: DeterministicActor, name: str, noise: float = 0.0):
        self.actor, self.name, self.noise = actor, name, noise
        self.device = next(actor.parameters()).device

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, 2]
        states = torch.as_tensor(obs.reshape(len(obs), -1), dtype=torch.float32, device=self.device)
        actions = self.actor(states)  # [B, A]
        if self.noise > 0:
            actions = (actions + self.noise * torch.randn_like(actions)).clamp(-self.actor.v_max, self.actor.v_max)
        return actions.cpu().numpy()


class TD3BC(TrainerState):
    """The deterministic actor, the twin critics, their targets and optimisers; ``bc_weight`` 1 offline."""

    def __init__(self, cfg: TD3BCConfig, state_dim: int, act_dim: int, v_max: float, device: torch.device):
        self.cfg, self.v_max, self.device = cfg, v_max, device
        self.actor = DeterministicActor(state_dim, act_dim, cfg.hidden, cfg.layers, v_max).to(device)
        self.critic = QEnsemble(state_dim, act_dim, cfg.hidden, cfg.layers, members=2).to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_learning_rate)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_learning_rate)
        self.updates, self.bc_weight = 0, 1.0

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic step; every ``policy_delay``-th, one actor step and the targets' Polyak step."""
        cfg, update = self.cfg, self.updates + 1
        with torch.no_grad():
            next_actions = td3.smoothed_actions(
                self.actor_target(b["next_states"]), cfg.policy_noise, cfg.noise_clip, self.v_max
            )
        losses = td3.critic_update(
            self.critic, self.critic_target, self.critic_opt, b, next_actions, cfg.gamma, "TD3+BC's critic loss", update
        )
        if update % cfg.policy_delay == 0:
            actions = self.actor(b["states"])  # [B, A]
            cloning = (actions - b["actions"]).pow(2).mean()
            actor_loss = td3.q_term(self.critic, b["states"], actions, cfg.alpha) + self.bc_weight * cloning
            optimizer_step(self.actor_opt, actor_loss, "TD3+BC's actor loss", update)
            td3.polyak(((self.actor, self.actor_target), (self.critic, self.critic_target)), cfg.tau)
            losses |= {"actor_loss": float(actor_loss.detach()), "bc_loss": float(cloning.detach())}
        self.updates += 1
        return losses

    def policy(self, name: str = "TD3+BC") -> DeterministicPolicy:
        return DeterministicPolicy(self.actor, name)

    def explorer(self, noise: float, name: str = "TD3") -> DeterministicPolicy:
        """pi(s) + N(0, ``noise`` v_max), clipped: TD3's exploration while collecting (torch's global generator)."""
        return DeterministicPolicy(self.actor, name, noise * self.v_max)

    _MODULES = ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt")
    _VALUES = ("updates", "bc_weight")


def train_td3_bc(data: dict[str, np.ndarray], sim: SimConfig, cfg: TD3BCConfig, **loop) -> TrainingRun:
    """``cfg.updates`` TD3+BC updates on mini-batches drawn uniformly from ``data``
    (``data.transitions.flat_transitions``); ``loop``: ``common.train_on_transitions``'s ``checkpoint``,
    ``validation``, ``stop_after``, ``progress``."""
    return train_offline_rl(TD3BC, data, sim, cfg, section="td3_bc", kind="TD3+BC", **loop)
