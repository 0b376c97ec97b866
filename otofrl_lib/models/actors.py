"""Markov actors on the flattened joint state: SAC's squashed Gaussian (CQL, SAC, RLPD) and TD3's deterministic one.

Both read s_t, the N x 13 = 65 features of the DT's state input, with no history, standardised by the
dataset's statistics first (``Standardize``; CORL's ``normalize``), the identity until they are set.
Their actions lie in [-v_max, v_max] per component; the simulator clips the norm to v_max.
"""

from __future__ import annotations

import torch
from torch import nn

from otofrl_lib.models.distributions import SquashedGaussian
from otofrl_lib.models.layers import mlp
from otofrl_lib.models.standardize import Standardize

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # the CQL authors' SAC actor (and CORL's)


class TanhGaussianActor(nn.Module):
    """pi(a | s): state [B, S] -> squashed Gaussian over [B, A], bounded by v_max (the CQL authors' SAC actor:
    3 hidden layers of 256, ReLU, log-std clamped to [-20, 2]; ODT's distribution)."""

    def __init__(self, state_dim: int, act_dim: int, hidden: int, layers: int, v_max: float):
        super().__init__()
        self.standardize = Standardize(state_dim)
        self.net = mlp([state_dim, *[hidden] * layers, 2 * act_dim])
        self.act_dim, self.v_max = act_dim, v_max

    def forward(self, states: torch.Tensor) -> SquashedGaussian:  # [B, S] -> over [B, A]
        mean, log_std = self.net(self.standardize(states)).split(self.act_dim, dim=-1)  # each [B, A]
        return SquashedGaussian(mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX), self.v_max)


class DeterministicActor(nn.Module):
    """mu(s) = v_max tanh(f(s)): state [B, S] -> action [B, A] (TD3's actor, Fujimoto et al. 2018)."""

    def __init__(self, state_dim: int, act_dim: int, hidden: int, layers: int, v_max: float):
        super().__init__()
        self.standardize = Standardize(state_dim)
        self.net = mlp([state_dim, *[hidden] * layers, act_dim])
        self.v_max = v_max

    def forward(self, states: torch.Tensor) -> torch.Tensor:  # [B, S] -> [B, A]
        return torch.tanh(self.net(self.standardize(states))) * self.v_max
