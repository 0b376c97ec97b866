"""SARL's value network (Chen et al. 2019, "Crowd-Robot Interaction"; CrowdNav's sarl.py).

V(s) for the rotated joint state [B, N, 13]: each robot-human row is embedded by mlp1
(150-100), an attention score per human is computed by an MLP (100-100-1) from the embedding
beside the crowd's mean embedding (the "global state"), a softmax over the humans weights the
mlp2 features (100-50) of the rows, and mlp3 (150-100-100-1) reads the robot's self state
(the first 6 features of a row) beside that weighted sum. Sizes are CrowdNav's. The value is
invariant to the order of the humans: means, softmax and sums over them commute with it.
"""

from __future__ import annotations

import torch
from torch import nn

from otofrl_lib.models.layers import mlp
from otofrl_lib.sim.observe import SELF_STATE


class SARLValue(nn.Module):
    def __init__(self, features: int = 13):
        super().__init__()
        self.mlp1 = mlp([features, 150, 100], last_relu=True)
        self.mlp2 = mlp([100, 100, 50])
        self.attention = mlp([200, 100, 100, 1])
        self.mlp3 = mlp([SELF_STATE + 50, 150, 100, 100, 1])

    def forward(self, states: torch.Tensor) -> torch.Tensor:  # [B, N, 13] -> [B]
        embedding = self.mlp1(states)  # [B, N, 100]
        crowd = embedding.mean(1, keepdim=True).expand_as(embedding)  # [B, N, 100] global state
        scores = self.attention(torch.cat((embedding, crowd), dim=-1)).squeeze(-1)  # [B, N]
        weights = torch.softmax(scores, dim=1).unsqueeze(-1)  # [B, N, 1]
        crowd_feature = (weights * self.mlp2(embedding)).sum(1)  # [B, 50]
        return self.mlp3(torch.cat((states[:, 0, :SELF_STATE], crowd_feature), dim=-1)).squeeze(-1)

    @torch.no_grad()
    def attention_weights(self, states: torch.Tensor) -> torch.Tensor:  # [B, N, 13] -> [B, N]
        """The softmax weight of each human (CrowdNav draws them beside the trajectories)."""
        embedding = self.mlp1(states)
        crowd = embedding.mean(1, keepdim=True).expand_as(embedding)
        return torch.softmax(self.attention(torch.cat((embedding, crowd), dim=-1)).squeeze(-1), dim=1)
