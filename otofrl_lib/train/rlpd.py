"""RLPD (Ball et al. 2023): SAC on batches half offline, half online, with an ensemble of LayerNorm critics.

Each critic update regresses all E critics (``critics``) on one target,

    y = r + gamma (1 - terminated) min_{i in M} Q'_i(s', a'),   a' ~ pi(. | s'),   M: ``target_critics`` of the E
    drawn at random for each update (REDQ's subset minimum; RLPD's num_min_qs),

less temperature * log pi(a' | s') inside the minimum's term when ``backup_entropy`` (RLPD leaves it out on
sparse rewards), and moves the targets by Polyak averaging at ``tau``. After every ``updates_per_transition``
critic updates, one actor update minimises E[temperature log pi(a | s) - mean_i Q_i(s, a)], a ~ pi(. | s)
reparameterised, and one temperature update drives the policy's entropy towards -|A| (SAC). The critics'
LayerNorm (``layer_norm``) is what RLPD finds keeps Q bounded on actions the offline data lacks. The
policy acts with the squashed Gaussian's mode and explores by sampling it. With ``offline_fraction`` 0 and no
offline data this is SAC from scratch with the same networks and update-to-data ratio: the control.
"""

from __future__ import annotations

import copy
import math

import torch

from otofrl_lib.config import RLPDConfig
from otofrl_lib.models.actors import TanhGaussianActor
from otofrl_lib.models.critics import QEnsemble
from otofrl_lib.policies.actor import ActorPolicy, SampledActionPolicy
from otofrl_lib.train.common import TrainerState, optimizer_step


class RLPD(TrainerState):
    """The squashed-Gaussian actor, the critic ensemble and its target, the temperature, their optimisers."""

    def __init__(self, cfg: RLPDConfig, state_dim: int, act_dim: int, v_max: float, device: torch.device):
        self.cfg, self.device = cfg, device
        self.actor = TanhGaussianActor(state_dim, act_dim, cfg.hidden, cfg.layers, v_max).to(device)
        self.critic = QEnsemble(state_dim, act_dim, cfg.hidden, cfg.layers, cfg.critics, cfg.layer_norm).to(device)
        self.target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_temperature = torch.tensor(math.log(cfg.init_temperature), device=device, requires_grad=True)
        self.target_entropy = -float(act_dim)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_learning_rate)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_learning_rate)
        self.temperature_opt = torch.optim.Adam([self.log_temperature], lr=cfg.temperature_learning_rate)
        self.updates = 0
        self.updates_per_transition = cfg.updates_per_transition

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic step on the ensemble; every ``updates_per_transition``-th, an actor and a temperature step."""
        cfg, update = self.cfg, self.updates + 1
        temperature = self.log_temperature.detach().exp()
        with torch.no_grad():
            next_actions, next_log_prob = self.actor(b["next_states"]).rsample_with_log_prob()  # [B, A], [B]
            subset = torch.randperm(cfg.critics, device=self.device)[: cfg.target_critics]
            next_q = self.target(b["next_states"], next_actions)[subset].min(0).values  # [B]
            if cfg.backup_entropy:
                next_q = next_q - temperature * next_log_prob
            backup = b["rewards"] + cfg.gamma * (1.0 - b["terminated"]) * next_q  # [B]
        q_data = self.critic(b["states"], b["actions"])  # [E, B]
        critic_loss = (q_data - backup).pow(2).mean()
        optimizer_step(self.critic_opt, critic_loss, "RLPD's critic loss", update)
        with torch.no_grad():
            for p, p_target in zip(self.critic.parameters(), self.target.parameters()):
                p_target.lerp_(p, cfg.tau)
        losses = {"critic_loss": float(critic_loss.detach()), "q_data": float(q_data.detach().mean())}
        if update % cfg.updates_per_transition == 0:
            actions, log_prob = self.actor(b["states"]).rsample_with_log_prob()  # [B, A], [B]
            q = self.critic(b["states"], actions).mean(0)  # [B], the ensemble's mean (RLPD)
            actor_loss = (temperature * log_prob - q).mean()
            optimizer_step(self.actor_opt, actor_loss, "RLPD's actor loss", update)
            temperature_loss = self.log_temperature.exp() * (-log_prob.detach() - self.target_entropy).mean()
            optimizer_step(self.temperature_opt, temperature_loss, "RLPD's temperature loss", update)
            losses |= {"actor_loss": float(actor_loss.detach()), "temperature": float(temperature)}
        self.updates += 1
        return losses

    def policy(self, name: str = "RLPD") -> ActorPolicy:
        return ActorPolicy(self.actor, name)

    def explorer(self, name: str = "RLPD") -> SampledActionPolicy:
        """Actions drawn from pi(. | s): SAC's exploration."""
        return SampledActionPolicy(self.actor, name)

    _MODULES = ("actor", "critic", "target", "actor_opt", "critic_opt", "temperature_opt")
    _TENSORS = ("log_temperature",)
