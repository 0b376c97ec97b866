"""TD3's critic half (Fujimoto et al. 2018), shared by TD3+BC and by the DT's TD3 term online.

- ``smoothed_actions``: target policy smoothing, a' = pi'(s') + clip(N(0, sigma), -c, c) v_max, clipped to
  the action box (sigma and c in units of v_max);
- ``critic_update``: the twin critics regress on r + gamma (1 - terminated) min_i Q'_i(s', a') (the authors'
  sum of the two MSEs);
- ``q_term``: the actor's -lambda E[Q_1(s, pi(s))], lambda = alpha / E|Q_1| held constant for the step
  (TD3+BC's normalisation, which makes alpha independent of the return's scale);
- ``polyak``: the targets' step theta' <- (1 - tau) theta' + tau theta.

``SequenceTD3`` is that half for a sequence policy (the DT, ODT): Yan et al. (NeurIPS 2024, "Reinforcement
learning gradients as vitamin for online finetuning decision transformers") add TD3's actor gradient to
ODT's online loss. Its twin critics read the flattened joint state s_t of a window's last step
(standardised by D_p's statistics, as TD3+BC's) and a_t; the target action a' is the target policy's at
the window ending at t + 1; the actor term scores the policy's prediction at every real step of its windows.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from otofrl_lib.config import OnlineConfig
from otofrl_lib.models.critics import QEnsemble
from otofrl_lib.replay import HybridReplay
from otofrl_lib.train.common import TrainerState, optimizer_step, to_tensors


def smoothed_actions(actions: torch.Tensor, noise: float, clip: float, v_max: float) -> torch.Tensor:  # [B, A]
    """Target policy smoothing of the target policy's ``actions`` (torch's global generator)."""
    smoothing = (torch.randn_like(actions) * noise).clamp(-clip, clip)
    return (actions + smoothing * v_max).clamp(-v_max, v_max)


def critic_update(
    critic: QEnsemble,
    critic_target: QEnsemble,
    opt: torch.optim.Optimizer,
    b: dict[str, torch.Tensor],  # states [B, S], actions [B, A], rewards [B], next_states [B, S], terminated [B]
    next_actions: torch.Tensor,  # [B, A] smoothed target actions at next_states
    gamma: float,
    what: str,
    update: int,
) -> dict[str, float]:
    """One step of the twin critics on the clipped double-Q backup."""
    with torch.no_grad():
        next_q = critic_target(b["next_states"], next_actions).min(0).values  # [B]
        backup = b["rewards"] + gamma * (1.0 - b["terminated"]) * next_q  # [B]
    q_data = critic(b["states"], b["actions"])  # [2, B]
    critic_loss = (q_data - backup).pow(2).mean(1).sum()  # the authors' sum of the two MSEs
    optimizer_step(opt, critic_loss, what, update)
    return {"critic_loss": float(critic_loss.detach()), "q_data": float(q_data.detach().mean())}


def q_term(critic: QEnsemble, states: torch.Tensor, actions: torch.Tensor, alpha: float) -> torch.Tensor:  # []
    """-lambda mean Q_1(s, a), lambda = alpha / mean |Q_1| detached; ``actions`` carry the actor's graph."""
    q = critic(states, actions)[0]  # [B], the first critic (the authors')
    lam = alpha / q.abs().mean().detach()
    return -lam * q.mean()


@torch.no_grad()
def polyak(pairs, tau: float) -> None:
    """theta' <- theta' + tau (theta - theta') for each (network, target) pair."""
    for net, target in pairs:
        for p, p_target in zip(net.parameters(), target.parameters()):
            p_target.lerp_(p, tau)


def last_states(states: torch.Tensor) -> torch.Tensor:  # [B, K, N, F] -> [B, N * F]
    """The flattened joint state of each window's last step, what the critics read."""
    return states[:, -1].reshape(len(states), -1)


class SequenceTD3(TrainerState):
    """Twin critics, their target and the sequence policy's Polyak target (module docstring).

    ``policy`` is the DT (or ODT) being fine-tuned; ``state_statistics`` (mean, std) [N * F] each standardise
    the critics' states. Built under the caller's torch generator (seed it for a reproducible start).
    """

    def __init__(
        self,
        policy: torch.nn.Module,
        cfg: OnlineConfig,
        gamma: float,
        state_statistics: tuple[np.ndarray, np.ndarray],
        device: torch.device,
    ):
        self.cfg, self.gamma, self.device = cfg, gamma, device
        self.v_max = policy.cfg.v_max
        self.critic = QEnsemble(
            policy.cfg.state_dim, policy.cfg.act_dim, cfg.dt_td3_hidden, cfg.dt_td3_layers, members=2
        ).to(device)
        self.critic.standardize.set_statistics(*state_statistics)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.policy_target = copy.deepcopy(policy).requires_grad_(False).eval()  # no dropout in the backup
        self.opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.dt_td3_critic_learning_rate)
        self.updates = 0

    def _update(self, b: dict[str, torch.Tensor], successors: dict) -> dict[str, float]:
        """One critic step on the transitions the windows ``b`` end at (``HybridReplay.successors``)."""
        cfg, keep = self.cfg, torch.as_tensor(successors["keep"], device=self.device)
        nxt = to_tensors(successors["next"], self.device)
        with torch.no_grad():
            target_next = self.policy_target(
                nxt["states"], nxt["actions"], nxt["returns_to_go"], nxt["timesteps"], nxt["mask"]
            )[:, -1].float()  # [B, A] pi'(s_t+1 | its history)
            next_actions = smoothed_actions(target_next, cfg.dt_td3_policy_noise, cfg.dt_td3_noise_clip, self.v_max)
        transitions = {
            "states": last_states(b["states"]),
            "actions": b["actions"][:, -1],
            "rewards": torch.as_tensor(successors["rewards"], device=self.device),
            "next_states": last_states(nxt["states"]),
            "terminated": torch.as_tensor(successors["terminated"], device=self.device),
        }
        transitions = {k: v[keep] for k, v in transitions.items()}  # no s_T at a truncated episode's end
        self.updates += 1
        return critic_update(
            self.critic,
            self.critic_target,
            self.opt,
            transitions,
            next_actions[keep],
            self.gamma,
            "the DT's TD3 critic loss",
            self.updates,
        )

    def critic_round(
        self, replay: HybridReplay, batch_size: int, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, float]]:
        """``dt_td3_policy_delay`` critic steps, each on a batch of its own from ``replay``: TD3's delay before
        the policy's step, which takes the last batch. Returns that batch and the steps' mean losses."""
        steps = []
        for _ in range(self.cfg.dt_td3_policy_delay):
            windows, picks = replay.sample(batch_size, rng)
            steps.append(self._update(to_tensors(windows, self.device), replay.successors(picks)))
        return windows, {key: float(np.mean([s[key] for s in steps])) for key in steps[0]}

    def actor_term(self, b: dict[str, torch.Tensor], predicted: torch.Tensor) -> torch.Tensor:  # []
        """-lambda Q_1(s_t, a_hat_t) over every real step of the windows ``b``, ``predicted`` [B, K, A] the
        policy's actions (with their graph), lambda = dt_td3_alpha / mean |Q_1| (``q_term``)."""
        mask = b["mask"]  # [B, K]
        states = b["states"][mask].reshape(int(mask.sum()), -1)  # [n, N * F]
        return q_term(self.critic, states, predicted[mask].float(), self.cfg.dt_td3_alpha)

    def update_targets(self, policy: torch.nn.Module) -> None:
        """The critics' and the policy's targets, after each policy step (TD3's delayed target update)."""
        polyak(((self.critic, self.critic_target), (policy, self.policy_target)), self.cfg.dt_td3_tau)

    _MODULES = ("critic", "critic_target", "policy_target", "opt")
