"""Twin Q critics Q_1, Q_2(s, a) on the flattened joint state: CQL's and IQL's (and any TD3-style learner's)."""

from __future__ import annotations

import torch
from torch import nn

from otofrl_lib.models.layers import mlp
from otofrl_lib.models.standardize import Standardize


class TwinQ(nn.Module):
    """Two independent critics Q_1, Q_2(s, a): ([B, S], [B, A]) -> [2, B]; ``layers`` hidden layers of ``hidden``."""

    def __init__(self, state_dim: int, act_dim: int, hidden: int, layers: int):
        super().__init__()
        self.standardize = Standardize(state_dim)  # shared by both critics
        self.critics = nn.ModuleList(mlp([state_dim + act_dim, *[hidden] * layers, 1]) for _ in range(2))

    def forward(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:  # -> [2, B]
        x = torch.cat((self.standardize(states), actions), dim=-1)  # [B, S + A]
        return torch.stack([q(x).squeeze(-1) for q in self.critics])
