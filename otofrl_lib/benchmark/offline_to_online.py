"""One offline-to-online run of the benchmark: a method, a dataset, a training seed (issue "Online data that helps").

``python -m otofrl_lib.benchmark.offline_to_online DATASET METHOD --seed S`` trains METHOD (a key of
``train.offline_to_online.METHODS``) on the benchmark dataset DATASET (``orca``, the paper's, or a key of
``datasets``), tests its validation-selected start on Table II's test scenarios, fine-tunes it online for
``online_rl.transitions`` transitions, and tests the result on the same scenarios. Its checkpoints go to
``data/checkpoints/benchmark_online/<dataset>/<method>_seed<S>/`` (each resumed where it stopped), its
record to ``data/metrics/offline_to_online/<dataset>/<method>_seed<S>.json``: the start and the end
(``Evaluation.to_json`` with the avoidance gain against the paper's ORCA robot), the selected checkpoint,
both phases' curves and wall times, the device and the online updates' precision. The resume points (13-16
MB each) stay in ``data/resume/``, outside git but for a run still going when a session ends (docs/benchmark.md);
the start's and the end's actor weights, what plays the policies again, go to
``data/checkpoints/offline_to_online/<dataset>/<run>.pt``.
SAC reads no offline data; its runs are filed under ``orca``, whose state layout they share.

``--transitions N`` runs to N online transitions instead, filed as ``<method>_seed<S>_<N>``: a run longer than
the budget (the best method's learning curve to 2e5). Where its folder does not exist yet and the budget's run has
left its resume points, it starts from copies of them and goes on, since the budget is not part of a run's
identity: for RLPD, SAC and IQL, whose updates do not read the budget, that is the longer run itself (its curve also
holds the point the shorter run ended at); TD3's cloning weight decays over the new budget from where it stands.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
from pathlib import Path

from otofrl_lib import diagnostics, evaluate
from otofrl_lib.benchmark import datasets
from otofrl_lib.config import ConfigError, Params, validate
from otofrl_lib.data.transitions import flat_transitions
from otofrl_lib.io import write_json_atomic
from otofrl_lib.methods import slug
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.train import offline_to_online
from otofrl_lib.train.common import resolve_device, save_atomic


def run_name(method: str, seed: int, transitions: int | None = None) -> str:
    """A run's file and folder name: 'td3_bc_seed1', or 'rlpd_seed0_200000' for a run of another budget."""
    return f"{slug(method)}_seed{seed}" + ("" if transitions is None else f"_{transitions}")


def run_dir(root: Path, dataset: str, method: str, seed: int, transitions: int | None = None) -> Path:
    """Where the run keeps its resume points, under the output ``root`` (not tracked by git)."""
    return root / "data" / "resume" / "offline_to_online" / dataset / run_name(method, seed, transitions)


def policy_path(root: Path, dataset: str, method: str, seed: int, transitions: int | None = None) -> Path:
    """Where the run's start and end actors go, under the output ``root`` (tracked by git)."""
    return root / "data" / "checkpoints" / "offline_to_online" / dataset / f"{run_name(method, seed, transitions)}.pt"


def record_path(root: Path, dataset: str, method: str, seed: int, transitions: int | None = None) -> Path:
    """Where the run's record goes, under the output ``root``."""
    name = run_name(method, seed, transitions)
    return root / "data" / "metrics" / "offline_to_online" / dataset / f"{name}.json"


def run(
    dataset: str,
    method: str,
    seed: int,
    params: Params,
    root: Path,
    *,
    transitions: int | None = None,
    progress: bool = True,
) -> dict:
    """Train, test and fine-tune one run (module docstring); returns its record, also written to ``record_path``.
    ``transitions``: the online budget instead of ``online_rl.transitions`` (module docstring)."""
    params = offline_to_online.run_params(params, seed)
    folder = run_dir(root, dataset, method, seed, transitions)
    if transitions is not None:
        online_cfg = dataclasses.replace(params.online_rl, transitions=transitions)
        params = dataclasses.replace(params, online_rl=validate(online_cfg, "online_rl"))
        budget_run = run_dir(root, dataset, method, seed)
        if budget_run.is_dir() and not folder.exists():  # go on from where the budget's run ended
            shutil.copytree(budget_run, folder)
    sim, test = params.sim, params.evaluation
    data = flat_transitions(datasets.load(dataset, params, root))
    reference = OrcaPolicy.from_sim(sim, safety_space=params.dataset.safety_space)

    def tested(policy, transitions: int | None) -> dict:
        result = evaluate.evaluate(
            policy, sim, test, transitions_consumed=transitions, keep_episodes=True, progress=progress
        )
        return result.to_json() | {"avoidance_gain": diagnostics.avoidance_gain(result.episodes, reference)}

    begun = offline_to_online.start(method, data, sim, params, folder, progress=progress)
    offline_transitions = 0 if method == "SAC" else len(data["states"])
    start_actor = {k: v.clone() for k, v in begun.method.learner.actor.state_dict().items()}
    start = tested(begun.method.policy(), offline_transitions or None)  # SAC's start consumed nothing
    online = offline_to_online.finetune(
        begun, method, data, sim, params, folder, validation=params.online_rl.validation, progress=progress
    )
    end = tested(online.learner.policy(), offline_transitions + online.online_transitions)
    actors = {"method": method, "seed": seed, "start": start_actor, "end": online.learner.learner.actor.state_dict()}
    save_atomic(policy_path(root, dataset, method, seed, transitions), actors)
    record = {
        "dataset": dataset,
        "method": method,
        "seed": seed,
        "device": str(begun.method.device),
        "precision": params.online_rl.precision,
        "start": start,
        "selected": begun.selected,
        "offline": {"seconds": begun.offline_seconds, "validation": begun.offline_curve},
        "online": {
            "transitions": online.online_transitions,
            "seconds": online.seconds,
            "validation": online.history["validation"],
        },
        "end": end,
    }
    write_json_atomic(record_path(root, dataset, method, seed, transitions), record)
    return record


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        prog="python -m otofrl_lib.benchmark.offline_to_online", description=__doc__.splitlines()[0]
    )
    parser.add_argument("dataset", metavar="DATASET", help="orca, or a key of params.yaml's datasets section")
    parser.add_argument(
        "method", metavar="METHOD", help=f"one of {', '.join(offline_to_online.METHODS)}, or its slug (td3_bc)"
    )
    parser.add_argument("--seed", type=int, default=0, help="the training seed (every section it reads)")
    parser.add_argument(
        "--transitions", type=int, help="online budget instead of online_rl.transitions (filed apart; module doc)"
    )
    parser.add_argument("--params", type=Path, default=Path("params.yaml"), help="the parameters (params.yaml)")
    parser.add_argument("--root", type=Path, default=Path("."), help="output root (data/ and figures/ under it)")
    args = parser.parse_args(argv)
    try:
        params = Params.load(args.params)
        if args.dataset != datasets.PAPER:
            datasets.settings(args.dataset, params)
        by_slug = {slug(m): m for m in offline_to_online.METHODS}
        method = by_slug.get(args.method, args.method)
        if method not in offline_to_online.METHODS:
            known = ", ".join(f"{m} ({slug(m)})" for m in offline_to_online.METHODS)
            raise ValueError(f"unknown method {args.method!r}; known: {known}")
        if args.seed < 0:
            raise ValueError(f"--seed {args.seed}: a seed is >= 0")
        if args.transitions is not None and args.transitions <= 0:
            raise ValueError(f"--transitions {args.transitions}: a budget is > 0")
        resolve_device(params.online_rl.device, "online_rl")
    except (ConfigError, ValueError, OSError) as error:
        parser.error(str(error))
    return run(args.dataset, method, args.seed, params, args.root, transitions=args.transitions)


if __name__ == "__main__":
    main()
