"""Offline-to-online methods: trained on a dataset D_p, started from their validation-selected checkpoint,
then fine-tuned online (``online_rl``) with D_p kept in the replay.

* ``IQL``: IQL pre-trained on D_p (``iql``), then the same three losses on D_p and D_o together, exploring by
  sampling its Gaussian (CORL's finetune/iql.py); its actor's step size online is ``online_rl.iql_actor_schedule``.
* ``TD3+BC``: TD3+BC pre-trained on D_p (``td3_bc``), then TD3 with the cloning term decayed linearly to
  ``online_rl.td3_bc_end`` and Gaussian exploration noise (Fujimoto and Gu 2021; the decay: ours,
  docs/benchmark.md).
* ``TD3+BC kept``: the same pre-training, then TD3+BC's own loss online, the cloning term kept at weight 1
  (the issue's other reading: the anchor to the data that the decayed one loses as its weight falls).
* ``RLPD``: no pre-training; SAC with RLPD's critics and symmetric sampling from the first step (``rlpd``).
* ``SAC``: RLPD's learner with no offline data at all: the control (the same networks, settings and budget).

The stable start: a pre-trained method goes online from the checkpoint with the best validation success
among those its learning curve evaluated (``TrainingRun.selected``; the earliest of equals), never from
an unselected last one. A selection over evaluated checkpoints rather than an average of weights: it
needs no new hyper-parameter, and what it starts from is a policy the curve has measured.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from otofrl_lib.config import EvalConfig, OnlineRLConfig, Params, SimConfig, validate
from otofrl_lib.policies.actor import SampledActionPolicy
from otofrl_lib.policies.base import Policy
from otofrl_lib.train import iql, online_rl, rlpd, td3_bc
from otofrl_lib.train.common import resolve_device, resume_identity, seeded, weights_fingerprint
from otofrl_lib.train.online_loop import OnlineRun

METHODS = ("IQL", "TD3+BC", "TD3+BC kept", "RLPD", "SAC")
# How each method's rows are named (its start's test result too, in the run's record).
ONLINE_NAMES = {
    "IQL": "IQL → online",
    "TD3+BC": "TD3+BC → TD3",
    "TD3+BC kept": "TD3+BC → TD3+BC",
    "RLPD": "RLPD",
    "SAC": "SAC (from scratch)",
}
# The params section each method's learner reads.
SECTIONS = {"IQL": "iql", "TD3+BC": "td3_bc", "TD3+BC kept": "td3_bc", "RLPD": "rlpd", "SAC": "rlpd"}


@dataclass
class OnlineMethod:
    """A learner as ``online_rl.finetune`` drives it: how it explores, how many updates per transition, from
    which buffers its batches come, and what it does as the budget is spent."""

    learner: object  # iql.IQL, td3_bc.TD3BC or rlpd.RLPD
    name: str
    explore: Callable[[], Policy]
    updates_per_transition: int = 1
    offline_fraction: float | None = None
    progress: Callable[[float], None] = lambda fraction: None

    @property
    def device(self) -> torch.device:
        return next(self.learner.actor.parameters()).device

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        return self.learner.update(batch)

    def policy(self) -> Policy:
        return self.learner.policy(self.name)

    def explorer(self) -> Policy:
        return self.explore()

    def online_progress(self, fraction: float) -> None:
        self.progress(fraction)

    def state_dict(self) -> dict:
        return self.learner.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.learner.load_state_dict(state)


@dataclass
class Start:
    """Where a method goes online from: its learner and, for a pre-trained one, the checkpoint selected."""

    method: OnlineMethod
    offline_seconds: float | None  # the pre-training's loop time (None: no pre-training)
    selected: dict | None  # {"update", "success_rate"} of the validation-selected checkpoint
    offline_curve: dict | None  # the pre-training's validation curve


def run_params(params: Params, seed: int) -> Params:
    """``params`` as one run reads them: training ``seed`` in every section it reads, and IQL's and TD3+BC's
    pre-training at ``online_rl.offline_updates``."""
    updates = {"updates": params.online_rl.offline_updates}
    sections = {
        "iql": (params.iql, updates),
        "td3_bc": (params.td3_bc, updates),
        "rlpd": (params.rlpd, {}),
        "online_rl": (params.online_rl, {}),
    }
    return dataclasses.replace(
        params,
        **{name: validate(dataclasses.replace(cfg, seed=seed, **more), name) for name, (cfg, more) in sections.items()},
    )


def adapt_iql(learner: iql.IQL, cfg: OnlineRLConfig, method: str) -> OnlineMethod:
    """IQL as the online loop drives it: exploring by sampling its Gaussian, its actor stepping at a constant rate
    online or along the offline cosine continued (``cfg.iql_actor_schedule``)."""
    if cfg.iql_actor_schedule == "constant":  # the offline cosine ended at 0: online steps at the offline start's
        for group in learner.actor_opt.param_groups:
            group["lr"] = learner.cfg.actor_learning_rate
        learner.actor_schedule = torch.optim.lr_scheduler.ConstantLR(learner.actor_opt, factor=1.0, total_iters=0)
    name = ONLINE_NAMES[method]
    return OnlineMethod(learner, name, lambda: SampledActionPolicy(learner.actor, name))


def adapt_td3(learner: td3_bc.TD3BC, cfg: OnlineRLConfig, method: str) -> OnlineMethod:
    """TD3+BC as the online loop drives it: Gaussian exploration noise, its cloning weight decayed linearly to
    ``cfg.td3_bc_end`` over the budget (held at 1 for TD3+BC kept)."""
    end = 1.0 if method == "TD3+BC kept" else cfg.td3_bc_end

    def decay(fraction: float) -> None:
        learner.bc_weight = 1.0 + (end - 1.0) * fraction

    name = ONLINE_NAMES[method]
    return OnlineMethod(learner, name, lambda: learner.explorer(cfg.td3_exploration_noise, name), progress=decay)


def start(
    method: str,
    data: dict[str, np.ndarray],
    sim: SimConfig,
    params: Params,
    run_dir: Path,
    *,
    progress: bool = True,
) -> Start:
    """``method`` (one of ``METHODS``) ready to go online: pre-trained on ``data`` (D_p's flat transitions) in
    ``run_dir/offline.pt`` (resumed, or found finished) and set to its validation-selected checkpoint, or, for
    RLPD and SAC, built fresh."""
    if method not in METHODS:
        raise ValueError(f"unknown offline-to-online method {method!r}; known: {', '.join(METHODS)}")
    state_dim, act_dim = data["states"].shape[1], data["actions"].shape[1]
    if method in ("RLPD", "SAC"):
        cfg = params.rlpd
        device = resolve_device(cfg.device, "rlpd")
        with seeded(cfg.seed, device):
            learner = rlpd.RLPD(cfg, state_dim, act_dim, sim.v_max, device)
        online = OnlineMethod(
            learner,
            ONLINE_NAMES[method],
            lambda: learner.explorer(ONLINE_NAMES[method]),
            cfg.updates_per_transition,
            cfg.offline_fraction if method == "RLPD" else None,
        )
        return Start(online, None, None, None)
    train, adapt = (iql.train_iql, adapt_iql) if method == "IQL" else (td3_bc.train_td3_bc, adapt_td3)
    cfg = getattr(params, SECTIONS[method])
    run = train(data, sim, cfg, checkpoint=run_dir / "offline.pt", validation=cfg.validation, progress=progress)
    if run.selected is None:
        raise ValueError(f"{method}'s pre-training recorded no validation point to select a start from")
    run.model.load_state_dict(run.selected["learner"])
    selected = {k: run.selected[k] for k in ("update", "success_rate")}
    return Start(adapt(run.model, params.online_rl, method), run.seconds, selected, run.history["validation"])


def finetune(
    begun: Start,
    method: str,
    data: dict[str, np.ndarray],
    sim: SimConfig,
    params: Params,
    run_dir: Path,
    *,
    validation: EvalConfig | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> OnlineRun:
    """The online phase of ``begun`` (``start``'s), checkpointed in ``run_dir/online.pt``; SAC gets no offline
    data. Resuming needs the same configs and the same starting weights."""
    offline = None if method == "SAC" else data
    section = getattr(params, SECTIONS[method])
    identity = resume_identity(
        params.online_rl,
        method=method,
        method_config=resume_identity(section),
        start=weights_fingerprint(begun.method.state_dict()),
        offline_transitions=0 if offline is None else len(offline["states"]),
    )
    batch = section.batch_size
    return online_rl.finetune(
        begun.method,
        offline,
        sim,
        params.online_rl,
        batch,
        identity=identity,
        validation=validation,
        checkpoint=run_dir / "online.pt",
        stop_after=stop_after,
        progress=progress,
    )
