"""Networks of Implicit Q-learning (Kostrikov et al. 2022): a value V(s), twin critics Q(s, a), a Gaussian actor.

All read the flattened joint state s_t (N x 13 features), as CQL's networks do, each standardising
it by the dataset's statistics first (``Standardize``, the identity until they are set). The critics
are ``models.critics.TwinQ``, as CQL's. The actor is CORL's IQL ``GaussianPolicy`` (algorithms/offline/iql.py): a
Gaussian over the action, not squashed, whose mean is an MLP ending in tanh and whose log-std is one
learned vector, independent of the state, initialised at 0 and clamped to CORL's [-20, 2] (the IQL
authors' PyTorch port, which CORL's file cites, clamps to [-5, 2]). CORL scales the tanh mean by the
action bound only when acting, its D4RL actions lying in [-1, 1]; here the mean is v_max tanh(.)
itself, so the likelihood of the dataset's actions (m/s) is scored on their own scale. Acting takes
the mean, which lies in [-v_max, v_max].
"""

from __future__ import annotations

import torch
from torch import nn
from torch.distributions import Normal

from otofrl_lib.models.layers import mlp
from otofrl_lib.models.standardize import Standardize

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # CORL's IQL GaussianPolicy


class ValueNet(nn.Module):
    """V(s): state [B, S] -> [B]."""

    def __init__(self, state_dim: int, hidden: int, layers: int):
        super().__init__()
        self.standardize = Standardize(state_dim)
        self.net = mlp([state_dim, *[hidden] * layers, 1])

    def forward(self, states: torch.Tensor) -> torch.Tensor:  # [B, S] -> [B]
        return self.net(self.standardize(states)).squeeze(-1)


class GaussianActor(nn.Module):
    """pi(a | s) = N(v_max tanh(f(s)), diag(exp(log_std))^2): state [B, S] -> a Normal over [B, A]."""

    def __init__(self, state_dim: int, act_dim: int, hidden: int, layers: int, v_max: float):
        super().__init__()
        self.standardize = Standardize(state_dim)
        self.net = mlp([state_dim, *[hidden] * layers, act_dim])
        self.log_std = nn.Parameter(torch.zeros(act_dim))  # [A], shared by every state
        self.v_max = v_max

    def forward(self, states: torch.Tensor) -> Normal:  # [B, S] -> over [B, A]
        mean = torch.tanh(self.net(self.standardize(states))) * self.v_max  # [B, A]
        std = self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()  # [A], broadcast over the batch
        return Normal(mean, std.expand_as(mean))
