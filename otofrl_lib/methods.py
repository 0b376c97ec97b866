"""The methods of Table II by name: where each is trained, its tracked checkpoint and metrics, its policy.

``load_policy(name)`` rebuilds any method's policy from its tracked checkpoint (or a file
given), with the architecture and settings of ``params.yaml``; the checkpoint must have been
written under those settings (its stored identity is checked, as on resume). A notebook or a
later stage (trajectory figures, real-world replay) needs nothing else to play a method.

``train_baseline(name, params, root)`` trains (or resumes, or finds finished) one of the four
baselines of notebook 04, each from its own section of ``params.yaml``; the DT family is
trained by notebooks 02 and 03 (stages ``offline`` and ``online``).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from otofrl_lib import config
from otofrl_lib.config import Params
from otofrl_lib.data import dataset as offline_dataset
from otofrl_lib.data.transitions import flat_transitions
from otofrl_lib.models.dsrnn import DSRNN
from otofrl_lib.paths import minari_root, repo_root
from otofrl_lib.policies import OrcaPolicy, Policy
from otofrl_lib.policies.sequence import DecisionTransformerPolicy
from otofrl_lib.policies.value import ValuePolicy
from otofrl_lib.train import cql, odt, offline, online, ppo, value_rl
from otofrl_lib.train.common import TrainingRun, read_checkpoint, resume_identity

OFFLINE_CHECKPOINT = "data/checkpoints/offline/offline.pt"


def slug(name: str) -> str:
    """A method's name as file names spell it: 'OTOFRL (fixed RTG)' -> 'otofrl_fixed_rtg'."""
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


@dataclass(frozen=True)
class Method:
    """One row of Table II."""

    name: str
    stage: str  # the DVC stage that trains it and tests it on the test scenarios
    checkpoint: str | None  # its tracked checkpoint, relative to the repository root (None: nothing trained)
    build: Callable[[dict | None, Params, Path], Policy]  # (checkpoint state or None, params, output root) -> policy
    train: Callable[[Params, Path, bool], TrainingRun] | None = None  # notebook 04's: (params, root, progress)
    losses: tuple[str, ...] = ()  # the training losses its history records, as notebook 04 draws them

    @property
    def metrics(self) -> str:
        """Its tracked metrics JSON on the test scenarios, relative to the repository root."""
        return f"data/metrics/{slug(self.name)}.json"


# --- policies from checkpoints -------------------------------------------------------------------


def _orca(_, params: Params, root: Path) -> Policy:
    return OrcaPolicy.from_sim(params.sim, safety_space=params.dataset.safety_space)


def _offline_models(state: dict, params: Params):
    sim, off = params.sim, params.offline
    dt, rtgp = offline.build_models(off, sim)
    dt.load_state_dict(state["dt"]), rtgp.load_state_dict(state["rtgp"])
    return dt.eval(), rtgp.eval(), float(state["target_return"]), sim, off


def _dt(state: dict, params: Params, root: Path) -> Policy:
    dt, _, target, sim, off = _offline_models(state, params)
    return DecisionTransformerPolicy(dt, max_steps=sim.max_steps, gamma=off.gamma, target_return=target, name="DT")


def _dt_rtgp(state: dict, params: Params, root: Path) -> Policy:
    dt, rtgp, _, sim, off = _offline_models(state, params)
    return DecisionTransformerPolicy(dt, max_steps=sim.max_steps, gamma=off.gamma, rtg_predictor=rtgp, name="DT+RTGP")


def _offline_state(params: Params, root: Path) -> dict:
    """The finished pre-training run under ``root`` the online methods started from (its target return)."""
    run_dir = (root / OFFLINE_CHECKPOINT).parent
    return offline.checkpointer(run_dir, params.offline, params.sim, torch.device("cpu")).read()


def _otofrl(name: str) -> Callable[[dict, Params, Path], Policy]:
    def build(state: dict, params: Params, root: Path) -> Policy:
        dt, rtgp, target, sim, off = _offline_models(_offline_state(params, root), params)
        cfg = params.online_variants[name]
        learner = online.OtofrlLearner(dt, rtgp, cfg, off, target_return=target, max_steps=sim.max_steps, name=name)
        learner.load_training_state(state["learner"])
        return learner.evaluator()

    return build


def _odt(state: dict, params: Params, root: Path) -> Policy:
    sim, off, on = params.sim, params.offline, params.online
    model = odt.build_odt(off, on, sim)
    model.load_state_dict(state["learner"]["odt"])
    learner = odt.OdtLearner(
        model.eval(),
        off,
        on,
        learning_rate=on.dt_learning_rate,
        warmup_updates=0,
        eval_target=float(_offline_state(params, root)["target_return"]),
        max_steps=sim.max_steps,
    )
    return learner.evaluator()


def _value(name: str) -> Callable[[dict, Params, Path], Policy]:
    def build(state: dict, params: Params, root: Path) -> Policy:
        network = value_rl.build_value(name)
        network.load_state_dict(state["value"])
        return ValuePolicy(network.eval(), params.sim, params.value_rl.gamma, name=name)

    return build


def _ds_rnn(state: dict, params: Params, root: Path) -> Policy:
    model = DSRNN()
    model.load_state_dict(ppo.selected_weights(state["model"], state["best"]))
    return ppo.RecurrentPolicy(model.eval(), params.sim.n_humans)


def _cql(state: dict, params: Params, root: Path) -> Policy:
    sim, cfg = params.sim, params.cql
    learner = cql.CQL(cfg, state["identity"]["state_dim"], state["identity"]["act_dim"], sim.v_max, torch.device("cpu"))
    learner.load_state_dict(state["learner"])
    return learner.policy()


def _expected_identity(name: str, params: Params) -> tuple[dict, tuple[str, ...]]:
    """What ``name``'s checkpoint must hold as identity under ``params``, and the keys not compared (the
    starting weights and data sizes a run recorded, which only the runs before it could recompute)."""
    if name in ("DT", "DT+RTGP"):
        return offline.run_identity(params.offline, params.sim), ()
    if name in ("OTOFRL", "ODT") or name.startswith("OTOFRL ("):
        cfg = params.online_variants["OTOFRL" if name == "ODT" else name]
        return resume_identity(cfg, method=name, start=None, n_offline_episodes=None), ("start", "n_offline_episodes")
    if name in ("LSTM-RL", "SARL"):
        return value_rl.run_identity(name, params.value_rl, params.sim), ()
    if name == "DS-RNN":
        return ppo.run_identity(params.ppo, params.sim), ()
    sizes = ("transitions", "state_dim", "act_dim")  # of the dataset it trained on
    return resume_identity(params.cql, **dict.fromkeys(sizes)), sizes


# --- the four baselines of notebook 04 ------------------------------------------------------------


def _train_cql(params: Params, root: Path, progress: bool) -> TrainingRun:
    cfg = params.cql
    episodes = offline_dataset.load(params.dataset.dataset_id, minari_root(root))
    return cql.train_cql(
        flat_transitions(episodes),
        params.sim,
        cfg,
        checkpoint=root / METHODS["CQL"].checkpoint,
        validation=cfg.validation,
        progress=progress,
    )


def _train_value(name: str) -> Callable[[Params, Path, bool], TrainingRun]:
    def train(params: Params, root: Path, progress: bool) -> TrainingRun:
        cfg = params.value_rl
        return value_rl.train_value_rl(
            name,
            params.sim,
            cfg,
            validation=cfg.validation,
            checkpoint=root / METHODS[name].checkpoint,
            progress=progress,
        )

    return train


def _train_ds_rnn(params: Params, root: Path, progress: bool) -> TrainingRun:
    cfg = params.ppo
    return ppo.train_ppo(
        params.sim,
        cfg,
        validation=cfg.validation,
        checkpoint=root / METHODS["DS-RNN"].checkpoint,
        progress=progress,
    )


def _baseline_checkpoint(name: str) -> str:
    return f"data/checkpoints/baselines/{slug(name)}.pt"


def _online_checkpoint(name: str) -> str:
    return f"data/checkpoints/online/{slug(name)}.resume.pt"


ABLATIONS = tuple(config.ABLATIONS)  # the paper's ablations of OTOFRL, in notebook 03's order

# The paper's order (Table II), then DT+RTGP and OTOFRL's ablations.
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("ORCA", "offline", None, _orca),
        Method(
            "LSTM-RL",
            "lstm_rl",
            _baseline_checkpoint("LSTM-RL"),
            _value("LSTM-RL"),
            _train_value("LSTM-RL"),
            ("rl_loss",),
        ),
        Method("SARL", "sarl", _baseline_checkpoint("SARL"), _value("SARL"), _train_value("SARL"), ("rl_loss",)),
        Method("DS-RNN", "ds_rnn", _baseline_checkpoint("DS-RNN"), _ds_rnn, _train_ds_rnn, ("value", "policy")),
        Method("CQL", "cql", _baseline_checkpoint("CQL"), _cql, _train_cql, ("critic_loss", "penalty")),
        Method("DT", "offline", OFFLINE_CHECKPOINT, _dt),
        Method("ODT", "online", _online_checkpoint("ODT"), _odt),
        Method("OTOFRL", "online", _online_checkpoint("OTOFRL"), _otofrl("OTOFRL")),
        Method("DT+RTGP", "offline", OFFLINE_CHECKPOINT, _dt_rtgp),
        *(Method(name, "online", _online_checkpoint(name), _otofrl(name)) for name in ABLATIONS),
    )
}
BASELINES = tuple(name for name, m in METHODS.items() if m.train is not None)


def method(name: str) -> Method:
    """The registry's entry for ``name``, or an error listing the known names."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; known: {', '.join(METHODS)}")
    return METHODS[name]


def load_policy(
    name: str, checkpoint: str | Path | None = None, *, params: Params | None = None, root: str | Path | None = None
) -> Policy:
    """The policy of method ``name`` from ``checkpoint``, built with ``params`` (default: the
    repository's params.yaml). ``root``: where the pipeline's outputs are (default: the
    repository root); ``checkpoint`` defaults to the method's under it, and the online methods read
    their pre-training's target return there. The checkpoint is refused, naming the keys, if it was
    trained under other settings."""
    entry = method(name)
    root = repo_root() if root is None else Path(root)
    params = Params.load(repo_root() / "params.yaml") if params is None else params
    if entry.checkpoint is None:
        return entry.build(None, params, root)
    path = Path(checkpoint) if checkpoint is not None else root / entry.checkpoint
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint of {name} at {path}: run `dvc repro {entry.stage}` first")
    wanted, ignore = _expected_identity(name, params)
    return entry.build(read_checkpoint(path, wanted, torch.device("cpu"), name, ignore=ignore), params, root)


def train_baseline(name: str, params: Params, root: str | Path, *, progress: bool = True) -> TrainingRun:
    """Train baseline ``name`` (one of ``BASELINES``) under ``params``, its checkpoint under ``root``:
    resumed if a run was interrupted, returned as it is if it finished."""
    entry = method(name)
    if entry.train is None:
        raise ValueError(
            f"{name} is trained by the {entry.stage!r} stage, not by train_baseline; baselines: {', '.join(BASELINES)}"
        )
    return entry.train(params, Path(root), progress)
