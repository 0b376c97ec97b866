"""A Markov actor network as a batched policy (CQL's, IQL's)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from otofrl_lib.policies.base import Policy


class ActorPolicy(Policy):
    """The mode of pi(. | s_t), s_t the flattened joint state; ``actor`` maps states [B, S] to a distribution
    with a ``mode()`` (``models.distributions.SquashedGaussian``)."""

    def __init__(self, actor: nn.Module, name: str = "CQL"):
        self.actor, self.name = actor, name
        self.device = next(actor.parameters()).device

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, 2]
        states = torch.as_tensor(obs.reshape(len(obs), -1), dtype=torch.float32, device=self.device)
        return self.actor(states).mode().cpu().numpy()


class SampledActionPolicy(ActorPolicy):
    """Actions drawn from pi(. | s_t), clipped to [-v_max, v_max]: a stochastic actor exploring (IQL's and SAC's
    online). Draws come from torch's global generator, which every run seeds and checkpoints."""

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, 2]
        states = torch.as_tensor(obs.reshape(len(obs), -1), dtype=torch.float32, device=self.device)
        actions = self.actor(states).rsample()  # [B, A]
        return actions.clamp(-self.actor.v_max, self.actor.v_max).cpu().numpy()
