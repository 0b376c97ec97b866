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
from otofrl_lib.config import (
    cql_config,
    dataset_config,
    eval_config,
    load_params,
    offline_config,
    online_variants,
    ppo_config,
    sim_config,
    value_rl_config,
)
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
    build: Callable[[dict | None, dict, Path], Policy]  # (checkpoint state or None, params, output root) -> policy
    train: Callable[[dict, Path, bool], TrainingRun] | None = None  # notebook 04's baselines: (params, root, progress)
    losses: tuple[str, ...] = ()  # the training losses its history records, as notebook 04 draws them

    @property
    def metrics(self) -> str:
        """Its tracked metrics JSON on the test scenarios, relative to the repository root."""
        return f"data/metrics/{slug(self.name)}.json"


# --- policies from checkpoints -------------------------------------------------------------------


def _orca(_, params: dict, root: Path) -> Policy:
    return OrcaPolicy.from_sim(
        sim_config(params.get("sim")), safety_space=dataset_config(params.get("dataset")).safety_space
    )


def _offline_models(state: dict, params: dict):
    sim, off = sim_config(params.get("sim")), offline_config(params.get("offline"))
    dt, rtgp = offline.build_models(off, sim)
    dt.load_state_dict(state["dt"]), rtgp.load_state_dict(state["rtgp"])
    return dt.eval(), rtgp.eval(), float(state["target_return"]), sim, off


def _dt(state: dict, params: dict, root: Path) -> Policy:
    dt, _, target, sim, off = _offline_models(state, params)
    return DecisionTransformerPolicy(dt, max_steps=sim.max_steps, gamma=off.gamma, target_return=target, name="DT")


def _dt_rtgp(state: dict, params: dict, root: Path) -> Policy:
    dt, rtgp, _, sim, off = _offline_models(state, params)
    return DecisionTransformerPolicy(dt, max_steps=sim.max_steps, gamma=off.gamma, rtg_predictor=rtgp, name="DT+RTGP")


def _offline_state(params: dict, root: Path) -> dict:
    """The finished pre-training run under ``root`` the online methods started from (its target return)."""
    sim, off = sim_config(params.get("sim")), offline_config(params.get("offline"))
    return offline.checkpointer((root / OFFLINE_CHECKPOINT).parent, off, sim, torch.device("cpu")).read()


def _otofrl(name: str) -> Callable[[dict, dict, Path], Policy]:
    def build(state: dict, params: dict, root: Path) -> Policy:
        dt, rtgp, target, sim, off = _offline_models(_offline_state(params, root), params)
        cfg = online_variants(params.get("online"), params.get("ablations"))[name]
        learner = online.OtofrlLearner(dt, rtgp, cfg, off, target_return=target, max_steps=sim.max_steps, name=name)
        learner.load_training_state(state["learner"])
        return learner.evaluator()

    return build


def _odt(state: dict, params: dict, root: Path) -> Policy:
    sim, off = sim_config(params.get("sim")), offline_config(params.get("offline"))
    on = online_variants(params.get("online"), params.get("ablations"))["OTOFRL"]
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


def _value(name: str) -> Callable[[dict, dict, Path], Policy]:
    def build(state: dict, params: dict, root: Path) -> Policy:
        network = value_rl.build_value(name)
        network.load_state_dict(state["value"])
        return ValuePolicy(
            network.eval(), sim_config(params.get("sim")), value_rl_config(params.get("value_rl")).gamma, name=name
        )

    return build


def _ds_rnn(state: dict, params: dict, root: Path) -> Policy:
    model = DSRNN()
    model.load_state_dict(ppo.selected_weights(state["model"], state["best"]))
    return ppo.RecurrentPolicy(model.eval(), sim_config(params.get("sim")).n_humans)


def _cql(state: dict, params: dict, root: Path) -> Policy:
    sim, cfg = sim_config(params.get("sim")), cql_config(params.get("cql"))
    learner = cql.CQL(cfg, state["identity"]["state_dim"], state["identity"]["act_dim"], sim.v_max, torch.device("cpu"))
    learner.load_state_dict(state["learner"])
    return learner.policy()


def _expected_identity(name: str, params: dict) -> tuple[dict, tuple[str, ...]]:
    """What ``name``'s checkpoint must hold as identity under ``params``, and the keys not compared (the
    starting weights and data sizes a run recorded, which only the runs before it could recompute)."""
    sim, off = sim_config(params.get("sim")), offline_config(params.get("offline"))
    if name in ("DT", "DT+RTGP"):
        return offline.run_identity(off, sim), ()
    if name in ("OTOFRL", "ODT") or name.startswith("OTOFRL ("):
        cfg = online_variants(params.get("online"), params.get("ablations"))["OTOFRL" if name == "ODT" else name]
        return resume_identity(cfg, method=name, start=None, n_offline_episodes=None), ("start", "n_offline_episodes")
    if name in ("LSTM-RL", "SARL"):
        return value_rl.run_identity(name, value_rl_config(params.get("value_rl")), sim), ()
    if name == "DS-RNN":
        return ppo.run_identity(ppo_config(params.get("ppo")), sim), ()
    sizes = ("transitions", "state_dim", "act_dim")  # of the dataset it trained on
    return resume_identity(cql_config(params.get("cql")), **dict.fromkeys(sizes)), sizes


# --- the four baselines of notebook 04 ------------------------------------------------------------


def _validation(cfg):
    return eval_config(split="val", n_episodes=cfg.eval_episodes, batch_size=cfg.eval_episodes)


def _train_cql(params: dict, root: Path, progress: bool) -> TrainingRun:
    cfg = cql_config(params.get("cql"))
    episodes = offline_dataset.load(dataset_config(params.get("dataset")).dataset_id, minari_root(root))
    return cql.train_cql(
        flat_transitions(episodes),
        sim_config(params.get("sim")),
        cfg,
        checkpoint=root / METHODS["CQL"].checkpoint,
        validation=_validation(cfg),
        progress=progress,
    )


def _train_value(name: str) -> Callable[[dict, Path, bool], TrainingRun]:
    def train(params: dict, root: Path, progress: bool) -> TrainingRun:
        cfg = value_rl_config(params.get("value_rl"))
        return value_rl.train_value_rl(
            name,
            sim_config(params.get("sim")),
            cfg,
            validation=_validation(cfg),
            checkpoint=root / METHODS[name].checkpoint,
            progress=progress,
        )

    return train


def _train_ds_rnn(params: dict, root: Path, progress: bool) -> TrainingRun:
    cfg = ppo_config(params.get("ppo"))
    return ppo.train_ppo(
        sim_config(params.get("sim")),
        cfg,
        validation=_validation(cfg),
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
    name: str, checkpoint: str | Path | None = None, *, params: dict | None = None, root: str | Path | None = None
) -> Policy:
    """The policy of method ``name`` from ``checkpoint``, built with ``params`` (the sections of
    params.yaml; default: the repository's). ``root``: where the pipeline's outputs are (default: the
    repository root); ``checkpoint`` defaults to the method's under it, and the online methods read
    their pre-training's target return there. The checkpoint is refused, naming the keys, if it was
    trained under other settings."""
    entry = method(name)
    root = repo_root() if root is None else Path(root)
    params = load_params(repo_root() / "params.yaml") if params is None else params
    if entry.checkpoint is None:
        return entry.build(None, params, root)
    path = Path(checkpoint) if checkpoint is not None else root / entry.checkpoint
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint of {name} at {path}: run `dvc repro {entry.stage}` first")
    wanted, ignore = _expected_identity(name, params)
    return entry.build(read_checkpoint(path, wanted, torch.device("cpu"), name, ignore=ignore), params, root)


def train_baseline(name: str, params: dict, root: str | Path, *, progress: bool = True) -> TrainingRun:
    """Train baseline ``name`` (one of ``BASELINES``) under ``params``, its checkpoint under ``root``:
    resumed if a run was interrupted, returned as it is if it finished."""
    entry = method(name)
    if entry.train is None:
        raise ValueError(
            f"{name} is trained by the {entry.stage!r} stage, not by train_baseline; baselines: {', '.join(BASELINES)}"
        )
    return entry.train(params, Path(root), progress)
