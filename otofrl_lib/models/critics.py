"""Critics Q(s, a) on the flattened joint state: the twin critics of CQL and IQL, and the batched ensemble of
TD3, SAC and RLPD. Both exist because the tracked CQL and IQL checkpoints hold ``TwinQ``'s parameter layout
(one MLP per critic); new learners take ``QEnsemble``, whose E critics run as one batched product."""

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


class EnsembleLinear(nn.Module):
    """E independent linear layers applied at once: [E, B, in] -> [E, B, out] (one batched matrix product).

    Each member is initialised as ``nn.Linear`` initialises one: weights and biases uniform in +-1/sqrt(in)."""

    def __init__(self, members: int, fan_in: int, fan_out: int):
        super().__init__()
        bound = fan_in**-0.5
        self.weight = nn.Parameter(torch.empty(members, fan_in, fan_out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, fan_out).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # [E, B, in] -> [E, B, out]
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleLayerNorm(nn.Module):
    """Layer normalisation of each member's features with that member's own gain and bias: [E, B, F]."""

    def __init__(self, members: int, features: int):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(members, 1, features))
        self.bias = nn.Parameter(torch.zeros(members, 1, features))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.layer_norm(x, x.shape[-1:]) * self.weight + self.bias


class QEnsemble(nn.Module):
    """E critics Q_1..Q_E(s, a): ([B, S], [B, A]) -> [E, B], each ``layers`` hidden layers of ``hidden``, ReLU, and
    with ``layer_norm`` a LayerNorm before each ReLU (RLPD's critics, Ball et al. 2023). TD3 takes E = 2; RLPD 10."""

    def __init__(self, state_dim: int, act_dim: int, hidden: int, layers: int, members: int, layer_norm: bool = False):
        super().__init__()
        self.standardize = Standardize(state_dim)  # shared by every member
        sizes = [state_dim + act_dim, *[hidden] * layers]
        blocks: list[nn.Module] = []
        for fan_in, fan_out in zip(sizes, sizes[1:]):
            blocks.append(EnsembleLinear(members, fan_in, fan_out))
            if layer_norm:
                blocks.append(EnsembleLayerNorm(members, fan_out))
            blocks.append(nn.ReLU())
        blocks.append(EnsembleLinear(members, sizes[-1], 1))
        self.net = nn.Sequential(*blocks)
        self.members = members

    def forward(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:  # -> [E, B]
        x = torch.cat((self.standardize(states), actions), dim=-1)  # [B, S + A]
        return self.net(x.expand(self.members, *x.shape)).squeeze(-1)
