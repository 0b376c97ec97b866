"""The behaviour-cloning policy network: the flattened joint state -> the dataset's action.

A Markov policy, as CQL's actor (``models.actors``): it reads the flattened joint state s_t
[B, N * 13] of the CQL data (``data.transitions.flat_transitions``), standardised by the dataset's
statistics (``Standardize``), and ends in an MLP of ReLU layers and tanh x v_max. The state
reaches that head in one of two ways (``config.STATE_ENCODERS``):

- "flat" ('BC (MLP)'): the 65 standardised features as they are;
- "set" ('BC (set)'): through ``models.set_encoder.SetEncoder``, one network over every human,
  pooled by mean and max, with the robot's own features, to ``hidden`` features. Its states are
  standardised by statistics pooled over the humans (``pooled_statistics``), so the policy does
  not depend on the humans' order.
"""

from __future__ import annotations

import torch
from torch import nn

from otofrl_lib.config import STATE_ENCODERS
from otofrl_lib.models.layers import mlp
from otofrl_lib.models.set_encoder import SetEncoder, pooled_statistics
from otofrl_lib.models.standardize import Standardize
from otofrl_lib.sim.observe import N_FEATURES

NAMES = {"flat": "BC (MLP)", "set": "BC (set)"}  # the method each encoder makes, as results name it


class BCNetwork(nn.Module):
    """pi(s) = tanh(head(encoder(standardise(s)))) * v_max: state [B, S] -> action [B, A], S = N * 13."""

    def __init__(
        self, state_dim: int, act_dim: int, hidden: int, layers: int, human_hidden: int, encoder: str, v_max: float
    ):
        super().__init__()
        if encoder not in STATE_ENCODERS:
            raise ValueError(f"encoder = {encoder!r}: expected one of {STATE_ENCODERS}")
        if encoder == "set" and state_dim % N_FEATURES:
            raise ValueError(f"a state of {state_dim} features is no set of {N_FEATURES}-feature rows")
        self.encoder, self.n_humans, self.v_max = encoder, state_dim // N_FEATURES, v_max
        self.standardize = Standardize(state_dim)
        if encoder == "set":
            self.encode = nn.Sequential(
                nn.Unflatten(-1, (self.n_humans, N_FEATURES)),  # [B, N, 13]
                SetEncoder(N_FEATURES, hidden, human_hidden),
            )
        else:
            self.encode = nn.Identity()
        self.head = mlp([hidden if encoder == "set" else state_dim, *[hidden] * layers, act_dim])

    def set_state_statistics(self, mean, std) -> None:
        """Standardise states by ``mean`` and ``std`` ([S] each, ``feature_statistics`` of the data); the set
        encoder's pooled over the humans."""
        if self.encoder == "set":
            mean, std = pooled_statistics(mean, std, self.n_humans)
        self.standardize.set_statistics(mean, std)

    def forward(self, states: torch.Tensor) -> torch.Tensor:  # [B, S] -> [B, A]
        features = self.encode(self.standardize(states))  # [B, hidden] (set) or [B, S] (flat)
        return torch.tanh(self.head(features)) * self.v_max
