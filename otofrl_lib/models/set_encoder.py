"""A permutation-invariant encoder of the joint state: the humans read as a set, not as a list.

The joint state [N, 13] holds one row per human (``sim.observe.FEATURES``): the robot's own
features (d_g, v_pref, theta, r, v_x, v_y) in columns 0..5 of every row, the human's in 6..12.
Flattened, the rows' order is arbitrary, yet a network must learn every ordering apart. Here one
network, shared by every human, reads each row; the rows are pooled by their mean (the crowd as
a whole) and their max (the most pressing human, feature by feature); the pooled vectors and the
robot's own features, once, go through one linear layer. Means and maxima over the humans commute
with their order, so the output does not depend on it (Deep Sets, Zaheer et al. 2017; SARL pools
the same rows by attention, ``models.sarl``).

A measurement on this project's data found behaviour cloning through this encoder ('BC (set)')
clones the behaviour policy far better than flat MLPs ('BC (MLP)'); the DT can embed its states
with it too (``DTConfig.state_encoder``).
"""

from __future__ import annotations

import torch
from torch import nn

from otofrl_lib.models.layers import mlp
from otofrl_lib.sim.observe import SELF_STATE


class SetEncoder(nn.Module):
    """Joint states [..., N, F] (standardised by the caller) -> [..., out_features].

    ``human_hidden`` is the width of the per-human network (2 ReLU layers) and so of each pooled
    vector; the output layer reads [mean, max, robot] = 2 * human_hidden + 6 features.
    """

    def __init__(self, human_features: int, out_features: int, human_hidden: int):
        super().__init__()
        self.human = mlp([human_features, human_hidden, human_hidden], last_relu=True)
        self.out = nn.Linear(2 * human_hidden + SELF_STATE, out_features)

    def forward(self, states: torch.Tensor) -> torch.Tensor:  # [..., N, F] -> [..., out_features]
        per_human = self.human(states)  # [..., N, human_hidden], the same weights on every row
        pooled = (per_human.mean(-2), per_human.amax(-2))  # each [..., human_hidden]
        robot = states[..., 0, :SELF_STATE]  # [..., 6], row 0's copy of the robot's own features
        return self.out(torch.cat((*pooled, robot), dim=-1))  # [..., out_features]


def pooled_statistics(mean, std, n_humans: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-feature statistics of flattened joint states ([N * F] each) pooled over the N humans' rows.

    Standardising each row by its own slot's statistics would make the encoder's input depend on
    which slot a human sits in, and the encoder with it; with one mean and std per feature, shared
    by every row, it does not. Every slot holds as many samples, so the pooled mean is the slots'
    mean and the pooled variance the slots' mean variance plus the variance of their means."""
    mean = torch.as_tensor(mean, dtype=torch.float64).reshape(n_humans, -1)  # [N, F]
    std = torch.as_tensor(std, dtype=torch.float64).reshape(n_humans, -1)  # [N, F]
    pooled_mean = mean.mean(0)  # [F]
    pooled_var = (std**2 + (mean - pooled_mean) ** 2).mean(0)  # [F]
    return pooled_mean.repeat(n_humans), pooled_var.sqrt().repeat(n_humans)  # [N * F] each
