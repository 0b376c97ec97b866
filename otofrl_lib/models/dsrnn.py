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

``forward_sequence`` runs T steps at once, as PPO's update re-runs each rollout: the edge
RNNs and the node RNN read nothing from one another's hidden states (the attention reads the
edge states, the node RNN only its inputs), so each runs as one multi-step GRU over every
stretch between episode starts, and everything else is batched over T (a2c-ppo-acktr's
segmentation). ``forward``, one step, is the case T = 1.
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
        self.temporal_gru = _orthogonal(nn.GRU(cfg.edge_embedding, cfg.edge_hidden))
        self.spatial_embed = nn.Linear(2, cfg.edge_embedding)
        self.spatial_gru = _orthogonal(nn.GRU(cfg.edge_embedding, cfg.edge_hidden))
        self.attention_temporal = nn.Linear(cfg.edge_hidden, cfg.attention)
        self.attention_spatial = nn.Linear(cfg.edge_hidden, cfg.attention)
        self.node_embed = nn.Linear(len(ROBOT_NODE), cfg.node_embedding)
        self.edges_embed = nn.Linear(2 * cfg.edge_hidden, cfg.node_embedding)
        self.node_gru = _orthogonal(nn.GRU(2 * cfg.node_embedding, cfg.node_hidden))
        self.node_out = nn.Linear(cfg.node_hidden, cfg.node_output)

        def head():
            gain = math.sqrt(2)
            return nn.Sequential(
                _orthogonal(nn.Linear(cfg.node_output, cfg.head_hidden), gain),
                nn.Tanh(),
                _orthogonal(nn.Linear(cfg.head_hidden, cfg.head_hidden), gain),
                nn.Tanh(),
            )

        self.actor, self.critic = head(), head()
        self.value_out = _orthogonal(nn.Linear(cfg.head_hidden, 1))
        self.mean_out = _orthogonal(nn.Linear(cfg.head_hidden, cfg.act_dim))
        self.log_std = nn.Parameter(torch.zeros(cfg.act_dim))  # state-independent, starts at std 1

    def initial_hidden(self, batch: int, n_humans: int, device=None) -> dict[str, torch.Tensor]:
        c = self.cfg
        return {
            "temporal": torch.zeros(batch, c.edge_hidden, device=device),
            "spatial": torch.zeros(batch, n_humans, c.edge_hidden, device=device),
            "node": torch.zeros(batch, c.node_hidden, device=device),
        }

    def forward(
        self,
        obs: torch.Tensor,  # [B, N, 13] joint state
        hidden: dict[str, torch.Tensor],  # temporal [B, 256], spatial [B, N, 256], node [B, 128]
        masks: torch.Tensor,  # [B] float: 0 where an episode starts (hidden states reset)
    ) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:  # mean [B, A], value [B], hidden
        mean, value, hidden = self.forward_sequence(obs.unsqueeze(0), hidden, masks.unsqueeze(0))
        return mean[0], value[0], hidden

    def forward_sequence(
        self,
        obs: torch.Tensor,  # [T, B, N, 13]
        hidden: dict[str, torch.Tensor],  # at the first step, as ``forward``
        masks: torch.Tensor,  # [T, B]
    ) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:  # mean [T, B, A], value [T, B], hidden after T
        steps, b, n, _ = obs.shape
        relu = torch.relu
        # Stretches [start, end) within which no episode starts after the first step.
        resets = (masks[1:] == 0).any(dim=1).nonzero().flatten().add(1).tolist()
        bounds = list(zip([0, *resets], [*resets, steps]))

        def run(gru: nn.GRU, x: torch.Tensor, h: torch.Tensor, rows_per_env: int) -> tuple[torch.Tensor, torch.Tensor]:
            """x [T, R, D], h [R, H] with R = B * rows_per_env: outputs [T, R, H], last state [R, H]."""
            outs = []
            for start, end in bounds:
                keep = masks[start].repeat_interleave(rows_per_env).unsqueeze(-1)  # [R, 1]
                out, h = gru(x[start:end], (h * keep).unsqueeze(0))
                outs.append(out)
                h = h[0]
            return torch.cat(outs), h

        h_t, h_t_last = run(
            self.temporal_gru, relu(self.temporal_embed(obs[:, :, 0, TEMPORAL_EDGE])), hidden["temporal"], 1
        )  # [T, B, 256]
        spatial_in = relu(self.spatial_embed(obs[..., SPATIAL_EDGE])).reshape(steps, b * n, -1)  # [T, B N, 64]
        h_s, h_s_last = run(self.spatial_gru, spatial_in, hidden["spatial"].reshape(b * n, -1), n)
        h_s = h_s.view(steps, b, n, -1)  # [T, B, N, 256]
        query = self.attention_temporal(h_t).unsqueeze(2)  # [T, B, 1, 64]
        keys = self.attention_spatial(h_s)  # [T, B, N, 64]
        scores = (query * keys).sum(-1) * (n / math.sqrt(self.cfg.attention))  # [T, B, N]
        attended = (torch.softmax(scores, dim=2).unsqueeze(-1) * h_s).sum(2)  # [T, B, 256]
        node_in = torch.cat(
            (
                relu(self.node_embed(obs[:, :, 0, ROBOT_NODE])),
                relu(self.edges_embed(torch.cat((h_t, attended), dim=-1))),
            ),
            dim=-1,
        )
        h_n, h_n_last = run(self.node_gru, node_in, hidden["node"], 1)  # [T, B, 128]
        features = self.node_out(h_n)  # [T, B, 256]
        mean = self.mean_out(self.actor(features))
        value = self.value_out(self.critic(features)).squeeze(-1)
        return mean, value, {"temporal": h_t_last, "spatial": h_s_last.view(b, n, -1), "node": h_n_last}

    def distribution(self, mean: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))
