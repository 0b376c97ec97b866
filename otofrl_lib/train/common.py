"""What every trainer shares: device and arithmetic, optimiser, resume file, validation curve, clock.

A trainer keeps only its algorithm; this module gives each of them

- ``resolve_device(name, section)``, ``autocast``, ``make_optimizer``, ``to_tensors``;
- ``seeded(seed, device)``: torch's global generators (CPU, and CUDA's on a CUDA device)
  seeded for the run and restored after it, so a run leaves the caller's draws alone;
- ``Checkpointer``: one run's resume file, written atomically (temporary file, then rename),
  holding the run's ``identity`` (its config but the fields that only say how long, how often
  or with what arithmetic it runs) and every random state (numpy, torch CPU, torch CUDA); a
  file of another identity is refused, naming every key that differs;
- ``validation_curve`` and ``record_validation``: the learning curve, one set of keys for every method;
- ``TrainClock``: the wall seconds of a training loop, summed over every resumed part;
- ``train_on_transitions``: the loop of the Markov offline methods (CQL, IQL, TD3+BC, BC), uniform
  mini-batches of a dataset's transitions, validated, checkpointed and resumed; ``train_offline_rl``: that
  loop for an offline RL learner (CQL, IQL, TD3+BC) built on the dataset's widths and statistics;
- ``compact_episodes`` and ``expand_episodes``: a replay memory's episodes kept in a checkpoint as
  what rebuilds them (scenario seed and actions), so resume files are small enough for git.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import inspect
import pickle
import time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
import torch_optimizer
from tqdm.auto import tqdm

from otofrl_lib.config import ONLINE_REPAIRS, EvalConfig, OnlineConfig, SimConfig
from otofrl_lib.data.transitions import TRANSITION_KEYS
from otofrl_lib.evaluate import evaluate
from otofrl_lib.io import atomic_path
from otofrl_lib.models.standardize import feature_statistics
from otofrl_lib.policies.base import Policy
from otofrl_lib.rollout import replay_actions


class CheckpointError(ValueError):
    """A checkpoint is unreadable or belongs to another configuration."""


def resolve_device(name: str, section: str) -> torch.device:
    """``section``.device ('auto', 'cpu' or 'cuda') as a torch device; 'auto' takes CUDA when present."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"{section}.device = 'cuda' but no CUDA device is available")
    if name not in ("cpu", "cuda"):
        raise ValueError(f"{section}.device = {name!r}: allowed 'auto', 'cpu', 'cuda'")
    return torch.device(name)


@functools.cache  # the CPU does not change within a process; autocast asks at every update
def cpu_multiplies_bf16() -> bool:
    """Whether torch sends this CPU's bfloat16 matrix products to oneDNN (AVX-512 or AMX). Elsewhere (an AVX2
    CPU, say) it falls back to a scalar loop, much slower than fp32 (``bf16_native`` in the record of
    ``python -m otofrl_lib.bench train``)."""
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def resolve_precision(precision: str, device: torch.device) -> str:
    """``offline.precision`` on ``device``: 'auto' is 'bf16' where the device multiplies bfloat16 matrices
    natively (a CPU with AVX-512 or AMX for oneDNN, a CUDA GPU that supports bf16), 'fp32' elsewhere."""
    if precision != "auto":
        return precision
    native = cpu_multiplies_bf16() if device.type == "cpu" else torch.cuda.is_bf16_supported()
    return "bf16" if native else "fp32"


def autocast(device: torch.device, precision: str, key: str = "offline.precision"):
    """The forward passes of an update under ``precision`` (``resolve_precision``): 'bf16' runs matrix products
    in bfloat16, 'fp32' changes nothing. Weights, gradients and optimiser states stay fp32, and so do the losses:
    a bf16 prediction meets an fp32 target, and type promotion makes the error fp32. On a CPU without bfloat16
    matrix instructions, 'bf16' is correct but slow, and a warning naming the parameter ``key`` says so (once
    per caller)."""
    precision = resolve_precision(precision, device)
    if precision == "bf16" and device.type == "cpu" and not cpu_multiplies_bf16():
        warnings.warn(
            f"{key} = 'bf16' on a CPU without bfloat16 matrix instructions: torch multiplies "
            "bf16 matrices in a scalar loop here, much slower than 'fp32' (python -m otofrl_lib.bench "
            "train). A run resumes across precisions, so 'fp32' can take over an interrupted run.",
            RuntimeWarning,
            stacklevel=2,
        )
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=precision == "bf16")


def make_optimizer(parameters, learning_rate: float, weight_decay: float, warmup_updates: int):
    """LAMB with a linear warm-up over ``warmup_updates`` (0: constant step size)."""
    opt = torch_optimizer.Lamb(parameters, lr=learning_rate, weight_decay=weight_decay)
    return opt, warmup_schedule(opt, warmup_updates)


def warmup_schedule(opt: torch.optim.Optimizer, warmup_updates: int) -> torch.optim.lr_scheduler.LambdaLR:
    """Each group's step size: its ``initial_lr`` times min(1, (update + 1) / ``warmup_updates``) (0: constant)."""
    warmup = max(warmup_updates, 1)
    return torch.optim.lr_scheduler.LambdaLR(opt, lambda step: min(1.0, (step + 1) / warmup))


def to_tensors(batch: dict[str, np.ndarray], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(v, device=device) for k, v in batch.items()}


@contextmanager
def seeded(seed: int, device: torch.device):
    """torch's global generators seeded with ``seed`` inside the block and restored on exit: the CPU one,
    and on a CUDA device CUDA's too (initialisation and dropout draw from them)."""
    cuda = [device.index or 0] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=cuda):
        torch.manual_seed(seed)
        yield


def random_state(rng: np.random.Generator) -> dict:
    """Every generator a run draws from: ``rng``, torch's CPU generator, and CUDA's once CUDA is in use."""
    state = {"numpy": rng.bit_generator.state, "torch_cpu": torch.get_rng_state()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["torch_cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_random_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state["numpy"]
    torch.set_rng_state(state["torch_cpu"])
    if "torch_cuda" in state:
        if not torch.cuda.is_available():
            raise CheckpointError(
                "the checkpoint holds CUDA generator states but no CUDA device is available: "
                "resume it on a CUDA machine, or set the section's device to 'cuda' there"
            )
        torch.cuda.set_rng_state_all(state["torch_cuda"])


class NonFiniteError(FloatingPointError):
    """A loss or a gradient turned NaN or infinite: the run stops before its weights do."""


def optimizer_step(
    opt: torch.optim.Optimizer, loss: torch.Tensor, what: str, update, *, clip: float | None = None, parameters=None
) -> None:
    """One step of ``opt`` on ``loss`` (its gradient clipped to norm ``clip`` over ``parameters``, default the
    optimiser's), refused with a NonFiniteError naming ``what`` and ``update`` if the loss or the gradient
    is not finite: one NaN step would make every weight NaN, and every later action."""
    opt.zero_grad(set_to_none=True)
    if not torch.isfinite(loss.detach()).all():
        raise NonFiniteError(
            f"{what} = {loss.detach().float().mean().item()} at update {update}: the run diverged "
            "(a learning rate too high?); stopping before the weights turn non-finite"
        )
    loss.backward()
    parameters = [p for g in opt.param_groups for p in g["params"]] if parameters is None else list(parameters)
    if clip is not None:
        norm = torch.nn.utils.clip_grad_norm_(parameters, clip)
    else:
        norm = torch.nn.utils.get_total_norm([p.grad for p in parameters if p.grad is not None])
    if not torch.isfinite(norm):
        raise NonFiniteError(
            f"the gradient of {what} at update {update} is not finite (norm {norm.item()}); "
            "stopping before the weights turn non-finite"
        )
    opt.step()


class TrainerState:
    """``state_dict`` and ``load_state_dict`` for a trainer: everything an update reads or changes, named by
    the class in ``_MODULES`` (networks, optimisers, schedules: their own state dicts), ``_TENSORS`` (bare
    learnable tensors, copied back in place because the optimisers hold these very tensors) and ``_VALUES``
    (plain numbers such as the update count)."""

    _MODULES: tuple[str, ...] = ()
    _TENSORS: tuple[str, ...] = ()
    _VALUES: tuple[str, ...] = ("updates",)

    def state_dict(self) -> dict:
        state = {name: getattr(self, name).state_dict() for name in self._MODULES}
        state |= {name: getattr(self, name).detach().clone() for name in self._TENSORS}
        return state | {name: getattr(self, name) for name in self._VALUES}

    def load_state_dict(self, state: dict) -> None:
        for name in self._MODULES:
            getattr(self, name).load_state_dict(state[name])
        with torch.no_grad():
            for name in self._TENSORS:
                getattr(self, name).copy_(state[name])
        for name in self._VALUES:
            setattr(self, name, state[name])

    def set_state_statistics(self, mean, std) -> None:
        """Standardise the states by ``mean`` and ``std`` ([S] each) in every network of ``_MODULES`` that
        reads them through a ``standardize`` layer (``models.standardize``): actors, critics, targets."""
        for name in self._MODULES:
            layer = getattr(getattr(self, name), "standardize", None)
            if layer is not None:
                layer.set_statistics(mean, std)


def non_finite_entries(state, prefix: str = "") -> list[str]:
    """The keys (dotted) of the floating-point tensors in a nested ``state`` holding NaN or inf."""
    if isinstance(state, torch.Tensor):
        return [prefix] if state.is_floating_point() and not torch.isfinite(state).all() else []
    if isinstance(state, dict):
        return [k for key, value in state.items() for k in non_finite_entries(value, f"{prefix}.{key}".strip("."))]
    if isinstance(state, (list, tuple)):
        return [k for i, value in enumerate(state) for k in non_finite_entries(value, f"{prefix}[{i}]")]
    return []


# What a checkpoint of ours holds besides tensors, containers and numbers: numpy arrays (replay memories,
# seeds) and their dtypes. ``torch.load(weights_only=True)`` refuses every other global, so a file cannot
# run code when it is read (checkpoints travel through git).
_NUMPY_GLOBALS = [np._core.multiarray._reconstruct, np.ndarray, np.dtype] + [
    cls for _, cls in inspect.getmembers(np.dtypes, inspect.isclass) if issubclass(cls, np.dtype)
]


def load_state(path: Path, device: torch.device) -> dict:
    """A checkpoint's content, unpickled with ``weights_only=True`` (tensors, containers, numbers, numpy arrays)."""
    with torch.serialization.safe_globals(_NUMPY_GLOBALS):
        return torch.load(path, map_location=device, weights_only=True)


def save_atomic(path: Path, state: dict) -> None:
    """torch.save through a temporary file and a rename: a crash never leaves half a checkpoint. A state
    holding a non-finite tensor is refused: a diverged run must not leave weights a later stage loads."""
    bad = non_finite_entries(state)
    if bad:
        raise NonFiniteError(f"not saving {path}: non-finite values in {', '.join(bad[:5])}")
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def weights_fingerprint(state: dict) -> str:
    """sha256 over a nested state dict's tensors and values: which weights a run started from."""
    digest = hashlib.sha256()

    def visit(value):
        if isinstance(value, dict):
            for key in sorted(value, key=str):
                digest.update(str(key).encode())
                visit(value[key])
        elif isinstance(value, torch.Tensor):
            digest.update(value.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
        else:
            digest.update(repr(value).encode())

    visit(state)
    return digest.hexdigest()


# Fields that say how long, how often or with what arithmetic a run goes, not what it trains.
NOT_IDENTITY = (
    "updates",
    "transitions",
    "total_steps",
    "rl_episodes",
    "eval_every",
    "eval_episodes",
    "checkpoint_every",
    "device",
    "precision",
    "implementation",
)
# Config fields added after checkpoints were written, each with the value that reproduces what those
# files were trained with: a stored identity without the key reads as holding this value.
IDENTITY_DEFAULTS = {
    "state_encoder": "flat",
    "reward_scale": 1.0,
    "dual_learning_rate": 3e-4,
    "backup_action": "sampled",
} | {key: getattr(OnlineConfig(), key) for key in ONLINE_REPAIRS}


def resume_identity(cfg, **context) -> dict:
    """What must match for a checkpoint to be resumed: the config but ``NOT_IDENTITY``, and the
    ``context`` it was trained in (data size, simulator fields, starting weights...)."""
    ident = dataclasses.asdict(cfg)
    for key in NOT_IDENTITY:
        ident.pop(key, None)
    return ident | context


def read_checkpoint(path: Path, wanted: dict, device: torch.device, kind: str, ignore: tuple[str, ...] = ()) -> dict:
    """A checkpoint whose stored ``identity`` equals ``wanted`` but the keys ``ignore``, or a CheckpointError
    naming the path and every key that differs (a key of ``IDENTITY_DEFAULTS`` the file lacks reads as its value)."""
    try:
        state = load_state(path, device)
        stored = {k: v for k, v in state["identity"].items() if k not in ignore}
        stored |= {k: v for k, v in IDENTITY_DEFAULTS.items() if k in wanted and k not in stored and k not in ignore}
        wanted = {k: v for k, v in wanted.items() if k not in ignore}
    except pickle.UnpicklingError as err:
        lines = [line.strip() for line in str(err).splitlines() if line.strip()]
        refused = [line for line in lines if "GLOBAL" in line]  # torch names the global it would have called
        if refused:
            raise CheckpointError(
                f"{path}: not a {kind} checkpoint of this project; it holds objects other than "
                f"tensors and arrays, which are not unpickled ({refused[0][:200]})"
            ) from err
        after = [i + 1 for i, line in enumerate(lines) if "WeightsUnpickler error" in line and i + 1 < len(lines)]
        reason = lines[after[0]] if after else lines[-1] if lines else type(err).__name__  # e.g. not a pickle at all
        raise CheckpointError(f"{path}: not a readable {kind} checkpoint ({reason[:200]})") from err
    except Exception as err:  # torch raises many kinds for a truncated or foreign file
        raise CheckpointError(f"{path}: not a readable {kind} checkpoint ({type(err).__name__}: {err})") from err
    bad = non_finite_entries(state)
    if bad:
        raise CheckpointError(
            f"{path}: non-finite values in {', '.join(bad[:5])}; a diverged run's weights are not loaded"
        )
    if stored != wanted:
        diff = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
        details = ", ".join(f"{k}: checkpoint {stored.get(k)!r} vs config {wanted.get(k)!r}" for k in diff)
        raise CheckpointError(
            f"{path} was written by another configuration ({details}); delete it or restore that configuration"
        )
    return state


class Checkpointer:
    """One run's resume file at ``path`` (None: the run neither saves nor resumes).

    ``save`` writes the trainer's state with the run's identity and every random state;
    ``load`` returns that state (None when there is no file yet) after restoring the random
    states, or refuses a file of another identity. Files written before this class kept the
    numpy and torch CPU states at the top level (``numpy_rng``, ``torch_rng``); they load alike.
    """

    def __init__(self, path: str | Path | None, identity: dict, kind: str, device: torch.device | None = None):
        self.path = None if path is None else Path(path)
        self.identity, self.kind = identity, kind
        self.device = device or torch.device("cpu")

    def exists(self) -> bool:
        return self.path is not None and self.path.exists()

    def read(self) -> dict:
        """The stored state, random states untouched (loading a finished run's models)."""
        return read_checkpoint(self.path, self.identity, self.device, self.kind)

    def load(self, rng: np.random.Generator) -> dict | None:
        if not self.exists():
            return None
        state = self.read()
        restore_random_state(rng, state.get("random") or {"numpy": state["numpy_rng"], "torch_cpu": state["torch_rng"]})
        return state

    def save(self, rng: np.random.Generator, **state) -> None:
        if self.path is not None:
            save_atomic(self.path, state | {"identity": self.identity, "random": random_state(rng)})


@dataclasses.dataclass
class TrainingRun:
    """What a baseline's trainer returns."""

    model: object  # the trained networks' owner: a value network, DS-RNN, the CQL learner
    history: dict  # the curves; the learning curve under "validation" (``validation_curve``)
    seconds: float | None  # wall time of the training loop over every resumed part
    transitions: int  # environment transitions consumed (U of eq. 17)
    # The learner's state at its best validation point, with that point's update and success rate (the
    # earliest of equals; ``train_on_transitions`` records it, None where no curve was measured): the start
    # an online phase takes.
    selected: dict | None = None


class TrainClock:
    """Wall seconds of a training loop, summed over every resumed part (the checkpoint keeps ``seconds``).

    ``seconds`` None: a part of the run was not timed (a checkpoint written before this clock), and
    the total stays unknown rather than counting only the parts that were."""

    def __init__(self, seconds: float | None = 0.0):
        self.seconds = None if seconds is None else float(seconds)

    @contextmanager
    def running(self):
        start = time.perf_counter()
        try:
            yield
        finally:
            if self.seconds is not None:
                self.seconds += time.perf_counter() - start


# The summary values a learning-curve point records, named as in every metrics JSON.
CURVE_METRICS = ("success_rate", "collision_rate", "reward")


CURVE_KEYS = ("step", "transitions", *CURVE_METRICS)
# The curve's keys in histories written before ``validation_curve`` (the offline and online stages'
# tracked checkpoints): offline pre-training recorded neither transitions nor collisions.
_LEGACY_CURVE_KEYS = {
    "step": ("val_update", "val_iteration"),
    "transitions": ("val_transitions",),
    "success_rate": ("val_success", "val_success_rate"),
    "collision_rate": ("val_collision_rate",),
    "reward": ("val_reward",),
}


def validation_curve(unit: str) -> dict[str, list]:
    """An empty learning curve, the same keys for every method (a run's ``history["validation"]``).

    ``step`` counts in the trainer's own ``unit`` ('update', 'iteration' or 'RL episode'),
    ``transitions`` the environment transitions consumed by then (an offline method's: its
    dataset), and ``success_rate``, ``collision_rate``, ``reward`` are the validation summary's."""
    return {"unit": unit} | {key: [] for key in CURVE_KEYS}


def record_validation(
    curve: dict, policy: Policy, sim: SimConfig, validation: EvalConfig, step: int, transitions: int
) -> dict:
    """Evaluate ``policy`` on the validation scenarios, append the point to ``curve``, return the summary."""
    summary = evaluate(policy, sim, validation, progress=False).summary
    for key, value in zip(CURVE_KEYS, (step, transitions, *(summary[k] for k in CURVE_METRICS))):
        curve[key].append(value)
    return summary


def with_validation_curve(history: dict, unit: str) -> dict:
    """``history`` as stored in a checkpoint, its curve under ``validation``: a legacy history's flat
    ``val_*`` lists are moved there, None for what it did not record."""
    if "validation" in history:
        return history
    rest = {k: v for k, v in history.items() if not k.startswith("val_")}
    steps = next(history[k] for k in _LEGACY_CURVE_KEYS["step"] if k in history)
    curve = {"unit": unit}
    for key, legacy in _LEGACY_CURVE_KEYS.items():
        curve[key] = next((list(history[k]) for k in legacy if k in history), [None] * len(steps))
    return rest | {"validation": curve}


def episode_digest(episode: dict) -> str:
    """sha256 over what an update reads of an episode: observations, actions, rewards, end flags."""
    digest = hashlib.sha256()
    for key in ("observations", "actions", "rewards", "terminations", "truncations"):
        digest.update(np.ascontiguousarray(episode[key]).tobytes())
    return digest.hexdigest()


def compact_episodes(episodes: list[dict]) -> dict[str, list]:
    """Recorded episodes as what rebuilds them: each one's scenario seed and actions, and a digest that
    proves the rebuild. About 1 MB for 10^5 transitions instead of ~30 MB."""
    return {
        "seeds": [int(ep["seed"]) for ep in episodes],
        "actions": [ep["actions"] for ep in episodes],
        "digests": [episode_digest(ep) for ep in episodes],
    }


def expand_episodes(compact: dict[str, list], sim: SimConfig, path: Path) -> list[dict]:
    """The inverse of ``compact_episodes``: the episodes replayed in the simulator, checked by digest."""
    seeds, digests = compact["seeds"], compact["digests"]
    episodes = replay_actions(seeds, compact["actions"], sim)
    differ = [seed for seed, ep, digest in zip(seeds, episodes, digests) if episode_digest(ep) != digest]
    if differ:
        raise CheckpointError(
            f"{path}: the replay memory cannot be rebuilt: {len(differ)} of {len(seeds)} episodes "
            f"(scenario seeds {differ[:3]}) play differently than when the checkpoint was written, "
            "so the simulator or the sim config changed, or the checkpoint was written with "
            "numpy's SVML kernels on an AVX-512 CPU, before the simulator took its sin, cos, "
            "arctan2 and exp from the C library (otofrl_lib.sim.libm, docs/pipeline.md). Delete "
            "the checkpoint to start the run over"
        )
    return episodes


def train_on_transitions(
    build: Callable[[torch.device], object],
    data: dict[str, np.ndarray],
    keys: tuple[str, ...],
    sim: SimConfig,
    cfg,
    *,
    section: str,
    kind: str,
    identity: Callable[[], dict],
    checkpoint: str | Path | None = None,
    validation: EvalConfig | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> TrainingRun:
    """``cfg.updates`` updates of the learner ``build(device)`` makes, on mini-batches of ``cfg.batch_size``
    drawn uniformly from ``data``'s ``keys`` (``data.transitions.flat_transitions``): the loop of CQL, IQL, TD3+BC
    and BC.

    The learner has ``updates``, ``update(batch) -> dict of floats`` (appended to the history),
    ``policy()``, ``state_dict()`` and ``load_state_dict()``. Initialisation and every draw happen
    under ``seeded(cfg.seed)``; the validation curve gets a point every ``cfg.eval_every`` updates and
    at the end; given a ``checkpoint`` file of the run's ``identity()`` (asked once ``data`` is known to
    hold ``keys``), the run is checkpointed every
    ``cfg.checkpoint_every`` updates and resumed from there, bit for bit. ``stop_after`` ends it after
    that many updates in total, as an interruption would. Returns the learner, the history, the loop's
    wall seconds over every resumed part, U = every transition of ``data`` and the state at the best
    validation point (``TrainingRun.selected``).
    """
    missing = [k for k in keys if k not in data]
    if missing:
        raise KeyError(f"{kind} data lacks {missing}; build it with data.transitions.flat_transitions(episodes)")
    device = resolve_device(cfg.device, section)
    resume = Checkpointer(checkpoint, identity(), kind)
    n_data = len(data[keys[0]])
    history: dict = {"validation": validation_curve("update")}
    selected = None
    with seeded(cfg.seed, device):  # initialisation and every draw, scoped and seeded
        learner = build(device)
        rng = np.random.default_rng(cfg.seed)
        state = resume.load(rng)
        clock = TrainClock()
        if state is not None:
            learner.load_state_dict(state["learner"])
            history, clock = state["history"], TrainClock(state["seconds"])
            selected = state.get("selected")  # None in checkpoints written before the selection

        end = cfg.updates if stop_after is None else min(cfg.updates, stop_after)
        for _ in tqdm(
            range(learner.updates, end),
            initial=learner.updates,
            total=end,
            desc=kind,
            disable=not progress,
            leave=False,
        ):
            with clock.running():
                pick = rng.integers(n_data, size=cfg.batch_size)
                for key, value in learner.update(to_tensors({k: data[k][pick] for k in keys}, device)).items():
                    history.setdefault(key, []).append(value)
                if validation is not None and (learner.updates % cfg.eval_every == 0 or learner.updates == cfg.updates):
                    summary = record_validation(
                        history["validation"], learner.policy(), sim, validation, learner.updates, n_data
                    )
                    if selected is None or summary["success_rate"] > selected["success_rate"]:
                        snapshot = copy.deepcopy(learner.state_dict())
                        selected = {
                            "update": learner.updates,
                            "success_rate": summary["success_rate"],
                            "learner": snapshot,
                        }
            if learner.updates % cfg.checkpoint_every == 0 or learner.updates == end:
                resume.save(
                    rng,
                    learner=learner.state_dict(),
                    selected=selected,
                    history=history,
                    seconds=clock.seconds,
                    config=dataclasses.asdict(cfg),
                )
    return TrainingRun(learner, history, clock.seconds, n_data, selected)


def transitions_identity(cfg, data: dict[str, np.ndarray], **context) -> dict:
    """The config a resumed run on the transitions ``data`` must share, with the data's size and widths."""
    return resume_identity(
        cfg,
        transitions=len(data["states"]),
        state_dim=data["states"].shape[1],
        act_dim=data["actions"].shape[1],
        **context,
    )


def train_offline_rl(
    learner_class: type,
    data: dict[str, np.ndarray],
    sim: SimConfig,
    cfg,
    *,
    section: str,
    kind: str,
    identity: Callable[..., dict] = transitions_identity,
    **loop,
) -> TrainingRun:
    """``cfg.updates`` updates of ``learner_class(cfg, state_dim, act_dim, v_max, device)`` (CQL, IQL, TD3+BC) on
    the transitions ``data``, its states standardised by the data's statistics where ``cfg.standardize_states``,
    in ``train_on_transitions``'s loop; ``identity(cfg, data)`` is what a resumed run must share, ``loop`` that
    loop's ``checkpoint``, ``validation``, ``stop_after`` and ``progress``."""

    def build(device: torch.device):
        learner = learner_class(cfg, data["states"].shape[1], data["actions"].shape[1], sim.v_max, device)
        if cfg.standardize_states:
            learner.set_state_statistics(*feature_statistics(data["states"]))
        return learner

    return train_on_transitions(
        build, data, TRANSITION_KEYS, sim, cfg, section=section, kind=kind, identity=lambda: identity(cfg, data), **loop
    )
