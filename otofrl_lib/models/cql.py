"""The actor of continuous CQL (Kumar et al. 2020): a tanh-Gaussian policy (its twin critics: ``models.critics``).

Both read the flattened joint state s_t (N x 13 = 65 features, the DT's state input): CQL
is a Markov method, with no history. Each standardises it by the dataset's statistics first
(``Standardize``; CORL's ``normalize``), the identity until they are set. Sizes are the CQL
authors' (3 hidden layers of 256, ReLU). The actor's log-std is clamped to [-20, 2] as in
their SAC; its distribution is the same squashed Gaussian as ODT's
(``models.distributions.SquashedGaussian``), scaled to v_max.
"""

from __future__ import annotations

import torch
from torch import nn

from otofrl_lib.models.distributions import SquashedGaussian
from otofrl_lib.models.layers import mlp
from otofrl_lib.models.standardize import Standardize

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # the CQL authors' SAC actor


class TanhGaussianActor(nn.Module):
    """pi(a | s): state [B, S] -> squashed Gaussian over [B, A], bounded by v_max."""

    def __init__(self, state_dim: int, act_dim: int, hidden: int, layers: int, v_max: float):
        super().__init__()
        self.standardize = Standardize(state_dim)
        self.net = mlp([state_dim, *[hidden] * layers, 2 * act_dim])
        self.act_dim, self.v_max = act_dim, v_max

    def forward(self, states: torch.Tensor) -> SquashedGaussian:  # [B, S] -> over [B, A]
        mean, log_std = self.net(self.standardize(states)).split(self.act_dim, dim=-1)  # each [B, A]
        return SquashedGaussian(mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX), self.v_max)
