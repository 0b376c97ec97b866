"""LSTM-RL's value network (Everett et al. 2018, as CrowdNav's lstm_rl.py without interaction module).

The robot-human rows of the rotated joint state [B, N, 13] are sorted by decreasing distance
d_i, so the closest human is read last and weighs most on the final hidden state; an LSTM
(hidden 50) runs over them and an MLP (150-100-100-1) reads the robot's self state beside the
LSTM's final hidden state. Sizes are CrowdNav's. The sort makes V independent of the order
the humans are listed in, deliberately through the distance ordering rather than a symmetric
operation.
"""

from __future__ import annotations

import torch
from torch import nn

from otofrl_lib.models.layers import mlp
from otofrl_lib.sim.observe import FEATURES, SELF_STATE

DISTANCE = FEATURES.index("d_i")


class LSTMRLValue(nn.Module):
    def __init__(self, features: int = 13, hidden: int = 50):
        super().__init__()
        self.lstm = nn.LSTM(features, hidden, batch_first=True)
        self.mlp = mlp([SELF_STATE + hidden, 150, 100, 100, 1])

    def forward(self, states: torch.Tensor) -> torch.Tensor:  # [B, N, 13] -> [B]
        order = torch.argsort(states[..., DISTANCE], dim=1, descending=True, stable=True)  # [B, N] far -> near
        ordered = torch.take_along_dim(states, order.unsqueeze(-1), dim=1)  # [B, N, 13]
        _, (h_n, _) = self.lstm(ordered)  # h_n [1, B, hidden]
        return self.mlp(torch.cat((states[:, 0, :SELF_STATE], h_n[0]), dim=-1)).squeeze(-1)
