"""The online phase's repairs, one run: a variant, a dataset, a seed (issue "OTOFRL's online phase that improves").

``python -m otofrl_lib.benchmark.dt_repairs VARIANT --dataset orca-mixed --seed S [--final]`` fine-tunes a
dataset's validation-selected flat DT and RTGP (the screening's ``data/checkpoints/benchmark/<dataset>/dt_flat``,
``train.offline.load_selected``) under VARIANT (a key of ``VARIANTS``: the ``online`` section with one switch,
or the best combination, overridden), and tests the start and the end. Screening (the default):
``SCREEN_TRANSITIONS`` online transitions, tested on ``SCREEN_SCENARIOS`` validation scenarios; ``--final``:
``online.transitions``, tested on Table II's test scenarios (``evaluation``). ODT's variants pre-train ODT on
the dataset at the screening's budget first, once per dataset and seed (``odt_pretraining_path``: the variants
differ only online, so they share it; its pre-training records no validation curve: its start is its last
state, and the record says so). The learning curve is the ``online`` section's (``eval_every``,
``eval_episodes`` validation scenarios).

Resume points go to ``data/resume/dt_repairs/<dataset>/<run>/`` (each run resumed where it stopped), the start's
and the end's policy weights to ``data/checkpoints/dt_repairs/<dataset>/<run>.pt``, the record to
``data/metrics/dt_repairs/<dataset>/<run>.json``: variant, overrides, the start and the end
(``Evaluation.to_json`` with the avoidance gain against the paper's ORCA robot), the selection, the online
phase's transitions, seconds, seconds per iteration and curve, and the device.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
from pathlib import Path

from otofrl_lib import diagnostics, evaluate
from otofrl_lib.benchmark import datasets, screen
from otofrl_lib.config import ConfigError, EvalConfig, OnlineConfig, Params, from_dict
from otofrl_lib.data import minari_store
from otofrl_lib.io import write_json_atomic
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.policies.sequence import DecisionTransformerPolicy
from otofrl_lib.train import odt as odt_training
from otofrl_lib.train import offline
from otofrl_lib.train import online as online_training
from otofrl_lib.train.common import resolve_device, save_atomic

SCREEN_TRANSITIONS = 20_000  # the screening budget
SCREEN_SCENARIOS = 500  # validation scenarios the screening tests the start and the end on

# Each switch at the value it is screened at (docs/dt_repairs.md says why each), one at a time; ``best`` is
# every OTOFRL switch at once until the screening names the ones that gain (then: those).
_TD3 = {"dt_td3_alpha": 2.5}  # TD3+BC's alpha
_OTOFRL_SWITCHES = {
    **_TD3,
    "dt_exploration_noise": 0.1,  # TD3's exploration std, in units of v_max
    "rtgp_expectile": 0.7,  # IQL's expectile (CORL's iql_tau)
    "priority_rule": "return_first",
    "replay_blend": "union",
}
VARIANTS: dict[str, tuple[str, dict]] = {
    "plain": ("OTOFRL", {}),
    "td3": ("OTOFRL", _TD3),
    "exploration": ("OTOFRL", {"dt_exploration_noise": _OTOFRL_SWITCHES["dt_exploration_noise"]}),
    "expectile": ("OTOFRL", {"rtgp_expectile": _OTOFRL_SWITCHES["rtgp_expectile"]}),
    "return_first": ("OTOFRL", {"priority_rule": "return_first"}),
    "union": ("OTOFRL", {"replay_blend": "union"}),
    "carry_optimizer": ("OTOFRL", {"dt_carry_optimizer": True}),
    "odt": ("ODT", {}),
    "odt_td3": ("ODT", _TD3),
    "odt_lr": ("ODT", {"odt_lr_schedule": "restart"}),
    "best": ("OTOFRL", _OTOFRL_SWITCHES),
}


def variant_config(variant: str, params: Params, seed: int, final: bool) -> OnlineConfig:
    """The ``online`` section under ``variant``'s overrides, the run's ``seed`` and budget."""
    method, overrides = VARIANTS[variant]
    budget = {} if final else {"transitions": SCREEN_TRANSITIONS}
    values = dataclasses.asdict(params.online) | overrides | budget | {"seed": seed}
    return from_dict(OnlineConfig, values, f"dt_repairs.{variant}")


def run_name(variant: str, seed: int, final: bool) -> str:
    """A run's file and folder name: 'td3_seed0' (screening), 'best_final_seed1'."""
    return f"{variant}_final_seed{seed}" if final else f"{variant}_seed{seed}"


def _paths(root: Path, dataset: str, name: str) -> tuple[Path, Path, Path]:
    """(resume folder, policy weights, record) of run ``name`` under the output ``root``."""
    data = root / "data"
    return (
        data / "resume" / "dt_repairs" / dataset / name,
        data / "checkpoints" / "dt_repairs" / dataset / f"{name}.pt",
        data / "metrics" / "dt_repairs" / dataset / f"{name}.json",
    )


def record_path(root: Path, dataset: str, variant: str, seed: int, final: bool = False) -> Path:
    return _paths(root, dataset, run_name(variant, seed, final))[2]


def odt_pretraining_path(root: Path, dataset: str, seed: int) -> Path:
    """ODT's pre-training resume point, shared by ODT's variants of one dataset and seed."""
    return root / "data" / "resume" / "dt_repairs" / dataset / f"odt_pretraining_seed{seed}.pt"


def run(
    variant: str, dataset: str, seed: int, params: Params, root: Path, *, final: bool = False, progress: bool = True
) -> dict:
    """Fine-tune and test one run (module docstring); returns its record, also written to ``record_path``."""
    method, overrides = VARIANTS[variant]
    sim, cfg = params.sim, variant_config(variant, params, seed, final)
    tests = params.evaluation if final else EvalConfig(n_episodes=SCREEN_SCENARIOS, split="val", batch_size=500)
    folder, weights_path, path = _paths(root, dataset, run_name(variant, seed, final))
    off = screen.dt_config(params, "flat")
    episodes = datasets.load(dataset, params, root)
    padded = minari_store.pad_episodes(episodes, max_len=sim.max_steps + 1)
    windows, _ = offline.split_holdout(padded, off)  # D_p: the dataset but the RTGP's held-out episodes
    dataset_transitions = int(padded["mask"].sum())
    reference = OrcaPolicy.from_sim(sim, safety_space=params.dataset.safety_space)

    def tested(policy, transitions: int) -> dict:
        result = evaluate.evaluate(
            policy, sim, tests, transitions_consumed=transitions, keep_episodes=True, progress=progress
        )
        return result.to_json() | {"avoidance_gain": diagnostics.avoidance_gain(result.episodes, reference)}

    dt, rtgp, target, selection, optimizers = offline.load_selected(
        screen.dt_run_dir(screen.run_dir_of(root, dataset), "flat"), off, sim
    )
    if method == "ODT":
        learner, _, pretrain_seconds = odt_training.pretrain_odt(
            windows,
            sim,
            off,
            cfg,
            eval_target=target,
            checkpoint=odt_pretraining_path(root, dataset, seed),
            progress=progress,
        )
        selection = {"rule": "last: ODT's pre-training records no validation curve"}
        start, start_weights = tested(learner.evaluator(), dataset_transitions), copy.deepcopy(learner.state_dict())
        replay = odt_training.odt_replay(
            episodes[: len(windows.lengths)], cfg, off.context, off.gamma, sim.max_steps + 1
        )
        learner.begin_online(windows.state_statistics())
        done = online_training.finetune(
            learner,
            replay,
            sim,
            cfg,
            validation=cfg.validation,
            checkpoint=folder / "online.resume.pt",
            progress=progress,
        )
    else:
        pretrain_seconds = None
        start_policy = DecisionTransformerPolicy(dt, max_steps=sim.max_steps, gamma=off.gamma, rtg_predictor=rtgp)
        start = tested(start_policy, dataset_transitions)
        start_weights = {"dt": dt.state_dict(), "rtgp": rtgp.state_dict(), "target_return": target}
        done = online_training.finetune_otofrl(
            dt,
            rtgp,
            windows,
            sim,
            off,
            cfg,
            target_return=target,
            validation=cfg.validation,
            checkpoint=folder / "online.resume.pt",
            optimizer_states=optimizers,
            progress=progress,
        )
    end = tested(done.learner.evaluator(), dataset_transitions + done.online_transitions)
    save_atomic(
        weights_path, {"variant": variant, "seed": seed, "start": start_weights, "end": done.learner.state_dict()}
    )
    iterations = done.history["iteration"][-1] if done.history["iteration"] else 0
    record = {
        "variant": variant,
        "method": method,
        "overrides": overrides,
        "dataset": dataset,
        "seed": seed,
        "phase": "final" if final else "screen",
        "tested_on": {"split": tests.split, "scenarios": tests.n_episodes},
        "device": str(done.learner.device),
        "selected": selection,
        "start": start,
        "online": {
            "transitions": done.online_transitions,
            "iterations": iterations,
            "seconds": done.seconds,
            "seconds_per_iteration": done.seconds / iterations if done.seconds is not None and iterations else None,
            "pretrain_seconds": pretrain_seconds,
            "validation": done.history["validation"],
        },
        "end": end,
    }
    write_json_atomic(path, record)
    return record


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        prog="python -m otofrl_lib.benchmark.dt_repairs", description=__doc__.splitlines()[0]
    )
    parser.add_argument("variant", metavar="VARIANT", help=f"one of {', '.join(VARIANTS)}")
    parser.add_argument("--dataset", default="orca-mixed", help="orca, or a key of params.yaml's datasets section")
    parser.add_argument("--seed", type=int, default=0, help="the online phase's seed (online.seed)")
    parser.add_argument(
        "--final", action="store_true", help="online.transitions, tested on the test scenarios (default: screening)"
    )
    parser.add_argument("--params", type=Path, default=Path("params.yaml"), help="the parameters (params.yaml)")
    parser.add_argument("--root", type=Path, default=Path("."), help="output root (data/ under it)")
    args = parser.parse_args(argv)
    try:
        if args.variant not in VARIANTS:
            raise ValueError(f"unknown variant {args.variant!r}; known: {', '.join(VARIANTS)}")
        if args.seed < 0:
            raise ValueError(f"--seed {args.seed}: a seed is >= 0")
        params = Params.load(args.params)
        if args.dataset != datasets.PAPER:
            datasets.settings(args.dataset, params)
        resolve_device(params.offline.device, "offline")
    except (ConfigError, ValueError, OSError) as error:
        parser.error(str(error))
    return run(args.variant, args.dataset, args.seed, params, args.root, final=args.final)


if __name__ == "__main__":
    main()
