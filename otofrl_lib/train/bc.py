"""Behaviour cloning on the offline dataset D_p: the 'BC (set)' and 'BC (MLP)' baselines.

The policy network (``models.bc``) regresses the dataset's actions from the states by mean
squared error, with Adam on mini-batches drawn uniformly from every (s, a) pair of the dataset's
transitions (``data.transitions.flat_transitions``); the encoder ("set" or "flat", ``config.STATE_ENCODERS``)
picks the method. The loop is CQL's and IQL's (``train.common.train_on_transitions``): seeded, validated
every ``eval_every`` updates and at the end, and, given a ``checkpoint`` file, checkpointed every ``checkpoint_every``
updates (network, optimiser, random states, history) and resumed from there bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from otofrl_lib.config import BCConfig, EvalConfig, SimConfig
from otofrl_lib.models.bc import NAMES, BCNetwork
from otofrl_lib.models.standardize import feature_statistics
from otofrl_lib.policies.base import Policy
from otofrl_lib.train.common import TrainingRun, optimizer_step, resume_identity, train_on_transitions

KEYS = ("states", "actions")  # what cloning reads of ``data.transitions.flat_transitions``


class BCPolicy(Policy):
    """The cloned policy as a batched policy: a_t = pi(s_t), s_t the flattened joint state."""

    def __init__(self, network: BCNetwork, name: str):
        self.network, self.name = network, name
        self.device = next(network.parameters()).device

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:  # [B, N, 13] -> [B, 2]
        states = torch.as_tensor(obs.reshape(len(obs), -1), dtype=torch.float32, device=self.device)
        return self.network(states).cpu().numpy()


class BC:
    """The policy network, its Adam optimiser and the update count."""

    def __init__(self, cfg: BCConfig, encoder: str, state_dim: int, act_dim: int, v_max: float, device: torch.device):
        network = BCNetwork(state_dim, act_dim, cfg.hidden, cfg.layers, cfg.human_hidden, encoder, v_max)
        self.network = network.to(device)
        self.cfg, self.name = cfg, NAMES[encoder]  # the network refuses an unknown encoder
        self.opt = torch.optim.Adam(self.network.parameters(), lr=cfg.learning_rate)
        self.updates = 0

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """One Adam step on the mean squared error to the dataset actions."""
        loss = F.mse_loss(self.network(b["states"]), b["actions"])
        optimizer_step(self.opt, loss, f"{self.name}'s loss", self.updates + 1)
        self.updates += 1
        return {"loss": float(loss.detach())}

    def policy(self) -> BCPolicy:
        return BCPolicy(self.network, self.name)

    def state_dict(self) -> dict:
        return {"network": self.network.state_dict(), "opt": self.opt.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.network.load_state_dict(state["network"])
        self.opt.load_state_dict(state["opt"])
        self.updates = state["updates"]


def run_identity(cfg: BCConfig, encoder: str, data: dict[str, np.ndarray]) -> dict:
    """The config a resumed run must share, with the encoder, the data's size and widths."""
    return resume_identity(
        cfg,
        state_encoder=encoder,
        transitions=len(data["states"]),
        state_dim=data["states"].shape[1],
        act_dim=data["actions"].shape[1],
    )


def train_bc(
    data: dict[str, np.ndarray],
    sim: SimConfig,
    cfg: BCConfig,
    encoder: str,
    *,
    checkpoint: str | Path | None = None,
    validation: EvalConfig | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> TrainingRun:
    """``cfg.updates`` cloning updates on mini-batches drawn uniformly from ``data``
    (``data.transitions.flat_transitions``), in ``common.train_on_transitions``'s loop; ``encoder``: "set"
    ('BC (set)') or "flat" ('BC (MLP)')."""

    def build(device: torch.device) -> BC:
        learner = BC(cfg, encoder, data["states"].shape[1], data["actions"].shape[1], sim.v_max, device)
        if cfg.standardize_states:
            learner.network.set_state_statistics(*feature_statistics(data["states"]))
        return learner

    return train_on_transitions(
        build,
        data,
        KEYS,
        sim,
        cfg,
        section="bc",
        kind="BC",
        identity=lambda: run_identity(cfg, encoder, data),
        checkpoint=checkpoint,
        validation=validation,
        stop_after=stop_after,
        progress=progress,
    )
