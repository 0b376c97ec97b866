"""DS-RNN (Liu et al. 2021, "Decentralized Structural-RNN for Robot Crowd Navigation with Deep RL").

A spatio-temporal graph around the robot, unrolled one step at a time:

- temporal edge (robot -> itself): its velocity, embedded (2 -> 64, ReLU), into a GRU (hidden 256);
- spatial edges (robot -> human i): the human's relative position, embedded by one shared layer
  (2 -> 64, ReLU) into one shared GRU (hidden 256);
- attention: both hidden states projected to 64 dimensions, dot products scaled by
  N / sqrt(64) (the authors' factor), softmax over the humans, weighted sum of the spatial states;
- node RNN: the robot node (embedded 4 -> 64, ReLU) beside the embedded edge features
  ([temporal, attended] 512 -> 64, ReLU) into a GRU (hidden 128), then a linear layer to 256;
- actor and critic: two Tanh layers of 256 each; a Gaussian policy (linear mean, state-free
  log-std) and a linear value.

Sizes and initialisation are the authors'. Inputs come from our robot-centric
joint state [B, N, 13] (the state every method sees, eqs. 1-3): the robot node is
[d_g, v_pref, theta, r] (the goal lies at (d_g, 0) in this frame), the temporal edge the robot's
velocity, a spatial edge the human's position relative to the robot. The authors use world
coordinates; here the frame turns with the goal direction. Hidden states are reset where
``masks`` is 0 (the first step of an episode). Everything over the humans is shared or
symmetric, so outputs do not depend on the order of the humans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from otofrl_lib.sim.observe import FEATURES

F = {name: i for i, name in enumerate(FEATURES)}
ROBOT_NODE = [F["d_g"], F["v_pref"], F["theta"], F["r"]]
TEMPORAL_EDGE = [F["v_x"], F["v_y"]]
SPATIAL_EDGE = [F["px_i"], F["py_i"]]


@dataclass(frozen=True)
class DSRNNConfig:
    edge_embedding: int = 64
    edge_hidden: int = 256
    node_embedding: int = 64
    node_hidden: int = 128
    node_output: int = 256
    attention: int = 64
    head_hidden: int = 256
    act_dim: int = 2


def _orthogonal(layer: nn.Module, gain: float = 1.0) -> nn.Module:
    for name, p in layer.named_parameters():
        if "weight" in name:
            nn.init.orthogonal_(p, gain)
        else:
            nn.init.zeros_(p)
    return layer


class DSRNN(nn.Module):
    """One step of the recurrent actor-critic: (obs, hidden, masks) -> (mean, value, hidden)."""

    def __init__(self, cfg: DSRNNConfig = DSRNNConfig()):
        super().__init__()
        self.cfg = cfg
        # The authors' initialisation: PyTorch's default for the embeddings, the attention and the
        # node read-out; orthogonal weights and zero biases for the GRUs, gain sqrt(2) for the
        # actor-critic layers, gain 1 for the value and the Gaussian mean (a2c-ppo-acktr).
        self.temporal_embed = nn.Linear(2, cfg.edge_embedding)
        self.temporal_gru = _orthogonal(nn.GRUCell(cfg.edge_embedding, cfg.edge_hidden))
        self.spatial_embed = nn.Linear(2, cfg.edge_embedding)
        self.spatial_gru = _orthogonal(nn.GRUCell(cfg.edge_embedding, cfg.edge_hidden))
        self.attention_temporal = nn.Linear(cfg.edge_hidden, cfg.attention)
        self.attention_spatial = nn.Linear(cfg.edge_hidden, cfg.attention)
        self.node_embed = nn.Linear(len(ROBOT_NODE), cfg.node_embedding)
        self.edges_embed = nn.Linear(2 * cfg.edge_hidden, cfg.node_embedding)
        self.node_gru = _orthogonal(nn.GRUCell(2 * cfg.node_embedding, cfg.node_hidden))
        self.node_out = nn.Linear(cfg.node_hidden, cfg.node_output)

        def head():
            gain = math.sqrt(2)
            return nn.Sequential(_orthogonal(nn.Linear(cfg.node_output, cfg.head_hidden), gain), nn.Tanh(),
                                 _orthogonal(nn.Linear(cfg.head_hidden, cfg.head_hidden), gain), nn.Tanh())

        self.actor, self.critic = head(), head()
        self.value_out = _orthogonal(nn.Linear(cfg.head_hidden, 1))
        self.mean_out = _orthogonal(nn.Linear(cfg.head_hidden, cfg.act_dim))
        self.log_std = nn.Parameter(torch.zeros(cfg.act_dim))  # state-independent, starts at std 1

    def initial_hidden(self, batch: int, n_humans: int, device=None) -> dict[str, torch.Tensor]:
        c = self.cfg
        return {"temporal": torch.zeros(batch, c.edge_hidden, device=device),
                "spatial": torch.zeros(batch, n_humans, c.edge_hidden, device=device),
                "node": torch.zeros(batch, c.node_hidden, device=device)}  # fmt: skip

    def forward(
        self,
        obs: torch.Tensor,  # [B, N, 13] joint state
        hidden: dict[str, torch.Tensor],  # temporal [B, 256], spatial [B, N, 256], node [B, 128]
        masks: torch.Tensor,  # [B] float: 0 where an episode starts (hidden states reset)
    ) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:  # mean [B, A], value [B], hidden
        b, n, _ = obs.shape
        keep = masks.view(b, 1)
        relu = torch.relu
        h_t = self.temporal_gru(relu(self.temporal_embed(obs[:, 0, TEMPORAL_EDGE])), hidden["temporal"] * keep)
        spatial_in = relu(self.spatial_embed(obs[..., SPATIAL_EDGE])).reshape(b * n, -1)  # [B N, 64]
        h_s = self.spatial_gru(spatial_in, (hidden["spatial"] * keep.unsqueeze(-1)).reshape(b * n, -1)).view(b, n, -1)
        query = self.attention_temporal(h_t).unsqueeze(1)  # [B, 1, 64]
        keys = self.attention_spatial(h_s)  # [B, N, 64]
        scores = (query * keys).sum(-1) * (n / math.sqrt(self.cfg.attention))  # [B, N]
        attended = (torch.softmax(scores, dim=1).unsqueeze(-1) * h_s).sum(1)  # [B, 256]
        node_in = torch.cat((relu(self.node_embed(obs[:, 0, ROBOT_NODE])),
                             relu(self.edges_embed(torch.cat((h_t, attended), dim=-1)))), dim=-1)  # fmt: skip
        h_n = self.node_gru(node_in, hidden["node"] * keep)
        features = self.node_out(h_n)  # [B, 256]
        mean = self.mean_out(self.actor(features))
        value = self.value_out(self.critic(features)).squeeze(-1)
        return mean, value, {"temporal": h_t, "spatial": h_s, "node": h_n}

    def distribution(self, mean: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))
