"""Continuous CQL (Kumar et al. 2020) on the offline dataset D_p: the CQL baseline.

SAC (twin critics with soft-updated targets, tanh-Gaussian actor, entropy temperature tuned
towards -|A|) whose critic loss adds the conservative penalty of CQL(H):

    alpha * ( T log sum_a exp(Q(s, a) / T)  -  Q(s, a_data) )

the log-sum-exp estimated by importance sampling over ``cql_samples`` uniform random
actions (density (2 v_max)^-|A|), actions of the current policy at s and at s', each term
corrected by its log-density (the authors' estimator). It pushes Q down on actions the
dataset does not contain and up on those it does. ``lagrange`` replaces the fixed alpha by
a dual variable (its log stepped at ``dual_learning_rate``) that keeps the penalty near
``target_action_gap``. The Bellman target is c r + gamma (1 - terminated) min_i Q'_i(s', a'),
a' ~ pi(s') (the authors' deterministic backup, no entropy term; ``backup_action = 'mean'``
takes pi's squashed mean at s', d3rlpy's; c = ``reward_scale``, 1 but in the benchmark's variant that scales the
sparse rewards so that the penalty weight tuned on locomotion fits, as CORL does on antmaze). The first
``bc_updates`` actor updates clone the dataset actions (the authors' policy_eval_start), the rest maximise
min_i Q - temperature * log pi.

Given a ``checkpoint`` file, training checkpoints every ``checkpoint_every`` updates (networks,
optimisers, temperatures, random states, history) and resumes from there.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch

from otofrl_lib.config import CQLConfig, SimConfig
from otofrl_lib.models.actors import TanhGaussianActor
from otofrl_lib.models.critics import TwinQ
from otofrl_lib.policies.actor import ActorPolicy
from otofrl_lib.train.common import TrainerState, TrainingRun, optimizer_step, train_offline_rl


class CQL(TrainerState):
    """The actor, the twin critics and their targets, the temperatures, their optimisers."""

    def __init__(self, cfg: CQLConfig, state_dim: int, act_dim: int, v_max: float, device: torch.device):
        self.cfg, self.v_max, self.act_dim = cfg, v_max, act_dim
        self.actor = TanhGaussianActor(state_dim, act_dim, cfg.hidden, cfg.layers, v_max).to(device)
        self.critic = TwinQ(state_dim, act_dim, cfg.hidden, cfg.layers).to(device)
        self.target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_temperature = torch.zeros((), device=device, requires_grad=True)  # SAC's alpha = 1 at start
        self.log_alpha = torch.tensor(math.log(max(cfg.cql_alpha, 1e-8)), device=device, requires_grad=True)
        self.target_entropy = -float(act_dim)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_learning_rate)
        self.temperature_opt = torch.optim.Adam([self.log_temperature], lr=cfg.actor_learning_rate)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_learning_rate)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.dual_learning_rate)
        self.updates = 0

    def alpha(self) -> torch.Tensor:
        """The penalty weight: fixed ``cql_alpha``, or the Lagrangian's dual variable."""
        if self.cfg.lagrange:
            return self.log_alpha.exp().clamp(0.0, 1e6)
        return torch.tensor(self.cfg.cql_alpha, device=self.log_alpha.device)

    def _policy_q(self, states: torch.Tensor, actions_from: torch.Tensor) -> torch.Tensor:
        """Q(s, a) - log pi(a | s'') for n draws a ~ pi(. | s''), s'' = ``actions_from``: [2, B, n]."""
        n = self.cfg.cql_samples
        with torch.no_grad():  # the penalty trains the critics only
            actions, log_prob = self.actor(
                actions_from.repeat_interleave(n, 0)
            ).rsample_with_log_prob()  # [Bn, A], [Bn]
        q = self.critic(states.repeat_interleave(n, 0), actions)  # [2, B n]
        return (q - log_prob).view(2, -1, n)

    def penalty(self, b: dict[str, torch.Tensor], q_data: torch.Tensor) -> torch.Tensor:  # -> [2]
        """CQL(H)'s T logsumexp(Q / T) - Q(s, a_data), per critic, averaged over the batch."""
        n, batch = self.cfg.cql_samples, len(b["states"])
        random_actions = (torch.rand(batch * n, self.act_dim, device=q_data.device) * 2 - 1) * self.v_max
        log_uniform = -self.act_dim * math.log(2 * self.v_max)  # density of the uniform proposal
        q_random = self.critic(b["states"].repeat_interleave(n, 0), random_actions).view(2, batch, n) - log_uniform
        q_current = self._policy_q(b["states"], b["states"])  # [2, B, n]
        q_next = self._policy_q(b["states"], b["next_states"])  # [2, B, n]
        stacked = torch.cat((q_random, q_current, q_next), dim=-1) / self.cfg.cql_temperature  # [2, B, 3n]
        soft_max = torch.logsumexp(stacked, dim=-1) * self.cfg.cql_temperature  # [2, B]
        return soft_max.mean(1) - q_data.mean(1)

    @torch.no_grad()
    def bellman_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:  # -> [B]
        """c r + gamma (1 - terminated) min_i Q'_i(s', a'), a' drawn from pi(s') or its squashed mean."""
        cfg = self.cfg
        next_policy = self.actor(b["next_states"])
        if cfg.backup_action == "mean":
            next_actions = next_policy.mode()
        else:
            next_actions, _ = next_policy.rsample_with_log_prob()
        next_q = self.target(b["next_states"], next_actions).min(0).values  # [B]
        return cfg.reward_scale * b["rewards"] + cfg.gamma * (1.0 - b["terminated"]) * next_q

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic step (Bellman + penalty), one actor step, one temperature step, soft targets."""
        cfg = self.cfg
        target = self.bellman_target(b)  # [B]
        q_data = self.critic(b["states"], b["actions"])  # [2, B]
        bellman = (q_data - target).pow(2).mean(1).sum()
        penalty = self.penalty(b, q_data)  # [2]
        gap = cfg.target_action_gap if cfg.lagrange else 0.0
        critic_loss = bellman + (self.alpha().detach() * (penalty - gap)).sum()
        update = self.updates + 1
        optimizer_step(self.critic_opt, critic_loss, "CQL's critic loss", update)
        if cfg.lagrange:  # dual ascent: alpha grows while the penalty exceeds the gap
            alpha_loss = -(self.alpha() * (penalty.detach() - gap)).sum() / 2
            optimizer_step(self.alpha_opt, alpha_loss, "CQL's alpha loss", update)

        dist = self.actor(b["states"])
        actions, log_prob = dist.rsample_with_log_prob()  # [B, A], [B]
        temperature = self.log_temperature.exp().detach()
        if self.updates < cfg.bc_updates:
            objective = dist.log_prob(b["actions"])  # behaviour cloning first
        else:
            objective = self.critic(b["states"], actions).min(0).values
        actor_loss = (temperature * log_prob - objective).mean()
        optimizer_step(self.actor_opt, actor_loss, "CQL's actor loss", update)
        temperature_loss = -(self.log_temperature * (log_prob.detach() + self.target_entropy)).mean()
        optimizer_step(self.temperature_opt, temperature_loss, "CQL's temperature loss", update)

        with torch.no_grad():  # Polyak averaging of the target critics
            for p, p_target in zip(self.critic.parameters(), self.target.parameters()):
                p_target.lerp_(p, cfg.tau)
        self.updates += 1
        return {
            "critic_loss": float(bellman.detach()),
            "penalty": float(penalty.detach().mean()),
            "actor_loss": float(actor_loss.detach()),
            "q_data": float(q_data.detach().mean()),
            "alpha": float(self.alpha().detach()),
            "temperature": float(temperature),
        }

    def policy(self, name: str = "CQL") -> ActorPolicy:
        return ActorPolicy(self.actor, name)

    _MODULES = ("actor", "critic", "target", "actor_opt", "temperature_opt", "critic_opt", "alpha_opt")
    _TENSORS = ("log_temperature", "log_alpha")


def train_cql(data: dict[str, np.ndarray], sim: SimConfig, cfg: CQLConfig, **loop) -> TrainingRun:
    """``cfg.updates`` CQL updates on mini-batches drawn uniformly from ``data``
    (``data.transitions.flat_transitions``); ``loop``: ``common.train_on_transitions``'s ``checkpoint``,
    ``validation``, ``stop_after``, ``progress``."""
    return train_offline_rl(CQL, data, sim, cfg, section="cql", kind="CQL", **loop)
