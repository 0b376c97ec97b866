"""Offline pre-training of the Decision Transformer and the RTG predictor (Algorithm 1, offline loop).

Each iteration samples a mini-batch of K-step windows from D_p, updates the DT on the
masked action error (eq. 16) with the dataset's true returns-to-go as return tokens, and
updates the RTGP on the Monte Carlo returns G_t (eq. 15). Both use LAMB with a linear
warm-up. A checkpoint after every ``checkpoint_every`` updates holds both models, both
optimizers and schedulers, the update count, the config and every random state, so an
interrupted run resumes exactly where it stopped.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch_optimizer
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, OfflineConfig, SimConfig
from otofrl_lib.data.windows import TrajectoryWindows
from otofrl_lib.evaluate import evaluate
from otofrl_lib.models.dt import DecisionTransformer, DTConfig, masked_action_mse
from otofrl_lib.models.rtgp import RTGP, RTGPConfig, masked_mse
from otofrl_lib.policies.sequence import DecisionTransformerPolicy

CHECKPOINT = "offline.pt"


class CheckpointError(ValueError):
    """A checkpoint is unreadable or belongs to another configuration."""


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("offline.device = 'cuda' but no CUDA device is available")
    return torch.device(name)


def autocast(device: torch.device, precision: str):
    """The forward passes of an update under ``precision``: 'bf16' runs matrix products in bfloat16, 'fp32'
    changes nothing. Weights, gradients and optimiser states stay fp32, and so do the losses: a bf16
    prediction meets an fp32 target, and type promotion makes the error fp32."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=precision == "bf16")


def build_models(cfg: OfflineConfig, sim: SimConfig) -> tuple[DecisionTransformer, RTGP]:
    max_timestep = sim.max_steps + 1
    dt = DecisionTransformer(DTConfig(n_humans=sim.n_humans, hidden=cfg.hidden, n_layers=cfg.dt_layers,
                                      n_heads=cfg.dt_heads, context=cfg.context, max_timestep=max_timestep,
                                      dropout=cfg.dropout, v_max=sim.v_max))  # fmt: skip
    rtgp = RTGP(RTGPConfig(n_humans=sim.n_humans, hidden=cfg.hidden, n_heads=cfg.rtgp_heads,
                           max_timestep=max_timestep, dropout=cfg.dropout, context=cfg.context))  # fmt: skip
    return dt, rtgp


def make_optimizer(parameters, learning_rate: float, weight_decay: float, warmup_updates: int):
    """LAMB with a linear warm-up over ``warmup_updates`` (0: constant step size)."""
    opt = torch_optimizer.Lamb(parameters, lr=learning_rate, weight_decay=weight_decay)
    warmup = max(warmup_updates, 1)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda step: min(1.0, (step + 1) / warmup))
    return opt, sched


def to_tensors(batch: dict[str, np.ndarray], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(v, device=device) for k, v in batch.items()}


def dt_loss(dt: DecisionTransformer, b: dict[str, torch.Tensor]) -> torch.Tensor:
    """Eq. (16): mean squared action error over the real positions of the windows."""
    pred = dt(b["states"], b["actions"], b["returns_to_go"], b["timesteps"], b["mask"])
    return masked_action_mse(pred, b["actions"], b["mask"])


def rtgp_loss(rtgp: RTGP, b: dict[str, torch.Tensor]) -> torch.Tensor:
    """Eq. (15): squared error to the Monte Carlo return G_t at every real step."""
    pred = rtgp(b["states"], b["prev_actions"], b["prev_rewards"], b["timesteps"], b["mask"])
    return masked_mse(pred, b["returns_to_go"], b["mask"])


def apply_update(model, opt, sched, loss: torch.Tensor, clip: float) -> float:
    opt.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
    opt.step()
    sched.step()
    return float(loss.detach())


@dataclass
class OfflineRun:
    """What pre-training produced: the models, the DT baseline's target and the learning curves."""

    dt: DecisionTransformer
    rtgp: RTGP
    target_return: float
    transitions_consumed: int
    history: dict[str, list] = field(default_factory=dict)
    update: int = 0


def target_return(windows: TrajectoryWindows, quantile: float) -> float:
    """The DT baseline's fixed return token: a quantile of the dataset's initial returns-to-go."""
    return float(np.quantile(windows.returns_to_go[:, 0], quantile))


def split_holdout(padded: dict, cfg: OfflineConfig) -> tuple[TrajectoryWindows, TrajectoryWindows | None]:
    """Train windows and held-out windows (the last ``holdout_fraction`` of the episodes)."""
    n = len(padded["lengths"])
    n_hold = int(round(n * cfg.holdout_fraction))
    train = TrajectoryWindows({k: v[: n - n_hold] for k, v in padded.items()}, cfg.context, cfg.gamma)
    if n_hold == 0:
        return train, None
    return train, TrajectoryWindows({k: v[n - n_hold :] for k, v in padded.items()}, cfg.context, cfg.gamma)


@torch.no_grad()
def holdout_errors(rtgp: RTGP, train: TrajectoryWindows, held: TrajectoryWindows, batch: int = 1024) -> dict:
    """RTGP mean squared error on every held-out step, beside the best constant (the train mean)."""
    device = next(rtgp.parameters()).device
    rtgp.eval()
    errors, targets = [], []
    for start in range(0, held.n_transitions, batch):
        sl = slice(start, start + batch)
        b = to_tensors(held.windows_at(held.episode_of[sl], held.step_of[sl]), device)
        pred = rtgp.predict(b["states"], b["prev_actions"], b["prev_rewards"], b["timesteps"], b["mask"])
        target = b["returns_to_go"][:, -1]
        errors.append((pred - target).pow(2).cpu().numpy())
        targets.append(target.cpu().numpy())
    err, tgt = np.concatenate(errors), np.concatenate(targets)
    constant = float(train.returns_to_go[train.mask].mean())
    return {"rtgp_mse": float(err.mean()), "constant_mse": float(np.mean((tgt - constant) ** 2))}


def save_atomic(path: Path, state: dict) -> None:
    """torch.save through a temporary file and a rename: a crash never leaves half a checkpoint."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def resume_identity(cfg, **context) -> dict:
    """What must match for a checkpoint to be resumed: the config but its length, cadence, device
    and arithmetic (the fields ``updates``, ``transitions``, ``eval_every``, ``eval_episodes``,
    ``checkpoint_every``, ``device``, ``precision``), and the ``context`` it was trained in."""
    ident = dataclasses.asdict(cfg)
    for key in ("updates", "transitions", "eval_every", "eval_episodes", "checkpoint_every", "device", "precision"):
        ident.pop(key, None)
    return ident | context


def _identity(cfg: OfflineConfig, sim: SimConfig) -> dict:
    return resume_identity(cfg, n_humans=sim.n_humans, max_steps=sim.max_steps, v_max=sim.v_max)


def load_checkpoint(path: Path, cfg: OfflineConfig, sim: SimConfig, device: torch.device) -> dict:
    """A checkpoint written by ``pretrain`` for this configuration, or a clear error."""
    return read_checkpoint(path, _identity(cfg, sim), device, "offline")


def read_checkpoint(path: Path, wanted: dict, device: torch.device, kind: str) -> dict:
    """A resumable checkpoint whose stored ``identity`` equals ``wanted``, or a CheckpointError naming the path
    and every key that differs."""
    try:
        state = torch.load(path, map_location=device, weights_only=False)
        stored = state["identity"]
    except Exception as err:  # torch raises many kinds for a truncated or foreign file
        raise CheckpointError(f"{path}: not a readable {kind} checkpoint ({type(err).__name__}: {err})") from err
    if stored != wanted:
        diff = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
        details = ", ".join(f"{k}: checkpoint {stored.get(k)!r} vs config {wanted.get(k)!r}" for k in diff)
        raise CheckpointError(f"{path} was written by another configuration ({details}); "
                              "delete it or restore that configuration")  # fmt: skip
    return state


def pretrain(
    windows: TrajectoryWindows,
    sim: SimConfig,
    cfg: OfflineConfig,
    run_dir: str | Path,
    *,
    validation: EvalConfig | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> OfflineRun:
    """Run (or resume) the offline loop to ``cfg.updates`` updates, checkpointing in ``run_dir``.

    ``validation``: scenarios for the DT's learning curve (success every ``eval_every``
    updates); None skips it. ``stop_after`` ends the run early after that many updates
    in total, as an interruption would (the checkpoint is written first).
    """
    device = resolve_device(cfg.device)
    path = Path(run_dir) / CHECKPOINT
    # Scoped seeding: dropout draws from torch's global generator, restored on exit.
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        dt, rtgp = build_models(cfg, sim)
        dt.set_state_statistics(*windows.state_statistics())
        dt.to(device), rtgp.to(device)
        dt_opt, dt_sched = make_optimizer(dt.parameters(), cfg.learning_rate, cfg.weight_decay, cfg.warmup_updates)
        rtgp_opt, rtgp_sched = make_optimizer(rtgp.parameters(), cfg.learning_rate, cfg.weight_decay, cfg.warmup_updates)
        rng = np.random.default_rng(cfg.seed)
        run = OfflineRun(dt, rtgp, target_return(windows, cfg.target_return_quantile), windows.n_transitions,
                         {"update": [], "dt_loss": [], "rtgp_loss": [], "val_update": [], "val_success": [],
                          "val_reward": []})  # fmt: skip
        if path.exists():
            state = load_checkpoint(path, cfg, sim, device)
            dt.load_state_dict(state["dt"]), rtgp.load_state_dict(state["rtgp"])
            dt_opt.load_state_dict(state["dt_opt"]), rtgp_opt.load_state_dict(state["rtgp_opt"])
            dt_sched.load_state_dict(state["dt_sched"]), rtgp_sched.load_state_dict(state["rtgp_sched"])
            rng.bit_generator.state = state["numpy_rng"]
            torch.set_rng_state(state["torch_rng"])
            run.history, run.update = state["history"], state["update"]

        def checkpoint():
            save_atomic(path, {"dt": dt.state_dict(), "rtgp": rtgp.state_dict(), "dt_opt": dt_opt.state_dict(),
                         "rtgp_opt": rtgp_opt.state_dict(), "dt_sched": dt_sched.state_dict(),
                         "rtgp_sched": rtgp_sched.state_dict(), "numpy_rng": rng.bit_generator.state,
                         "torch_rng": torch.get_rng_state(), "history": run.history, "update": run.update,
                         "identity": _identity(cfg, sim), "config": dataclasses.asdict(cfg),
                         "target_return": run.target_return})  # fmt: skip

        end = cfg.updates if stop_after is None else min(cfg.updates, stop_after)
        bar = tqdm(total=end, initial=run.update, desc="offline pre-training", disable=not progress, leave=False)
        while run.update < end:
            dt.train(), rtgp.train()
            batch = to_tensors(windows.sample(cfg.batch_size, rng), device)
            with autocast(device, cfg.precision):
                losses = dt_loss(dt, batch), rtgp_loss(rtgp, batch)
            dt_value = apply_update(dt, dt_opt, dt_sched, losses[0], cfg.grad_clip)
            rtgp_value = apply_update(rtgp, rtgp_opt, rtgp_sched, losses[1], cfg.grad_clip)
            run.update += 1
            run.history["update"].append(run.update)
            run.history["dt_loss"].append(dt_value)
            run.history["rtgp_loss"].append(rtgp_value)
            bar.update(1)
            if validation is not None and (run.update % cfg.eval_every == 0 or run.update == cfg.updates):
                policy = DecisionTransformerPolicy(dt, max_steps=sim.max_steps, gamma=cfg.gamma,
                                                   target_return=run.target_return)  # fmt: skip
                result = evaluate(policy, sim, validation, progress=False)
                run.history["val_update"].append(run.update)
                run.history["val_success"].append(result.summary["success_rate"])
                run.history["val_reward"].append(result.summary["reward"])
                bar.set_postfix(val_success=result.summary["success_rate"])
            if run.update % cfg.checkpoint_every == 0 or run.update == end:
                checkpoint()
        bar.close()
    dt.eval(), rtgp.eval()
    return run


def load_pretrained(run_dir: str | Path, cfg: OfflineConfig, sim: SimConfig) -> tuple[DecisionTransformer, RTGP, float]:
    """The DT, the RTGP and the DT's fixed target from a finished pre-training run (stage 02).

    Fails with the path if the checkpoint is missing, foreign (another configuration) or
    from a run that stopped before ``cfg.updates`` updates.
    """
    path = Path(run_dir) / CHECKPOINT
    if not path.is_file():
        raise CheckpointError(f"no offline checkpoint at {path}: run the offline stage (notebook 02) first")
    device = resolve_device(cfg.device)
    state = load_checkpoint(path, cfg, sim, device)
    if state["update"] != cfg.updates:
        raise CheckpointError(f"{path} holds {state['update']} of offline.updates = {cfg.updates} updates: "
                              "pre-training did not finish; rerun the offline stage to resume it")  # fmt: skip
    dt, rtgp = build_models(cfg, sim)
    dt.load_state_dict(state["dt"]), rtgp.load_state_dict(state["rtgp"])
    return dt.to(device).eval(), rtgp.to(device).eval(), float(state["target_return"])
