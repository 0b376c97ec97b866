"""One offline-to-online run of the benchmark: a method, a dataset, a training seed (issue "Online data that helps").

``python -m otofrl_lib.benchmark.offline_to_online DATASET METHOD --seed S`` trains METHOD (a key of
``train.offline_to_online.METHODS``) on the benchmark dataset DATASET (``orca``, the paper's, or a key of
``datasets``), tests its validation-selected start on Table II's test scenarios, fine-tunes it online for
``online_rl.transitions`` transitions, and tests the result on the same scenarios. Its checkpoints go to
``data/checkpoints/benchmark_online/<dataset>/<method>_seed<S>/`` (each resumed where it stopped), its
record to ``data/metrics/benchmark_online/<dataset>/<method>_seed<S>.json``: the start and the end
(``Evaluation.to_json``), the selected checkpoint, both phases' curves and wall times, and the device.
SAC reads no offline data; its runs are filed under the dataset whose state layout they share.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from otofrl_lib import evaluate
from otofrl_lib.benchmark import datasets
from otofrl_lib.config import ConfigError, Params
from otofrl_lib.data.transitions import flat_transitions
from otofrl_lib.io import write_json_atomic
from otofrl_lib.methods import slug
from otofrl_lib.train import offline_to_online
from otofrl_lib.train.common import resolve_device


def run_name(method: str, seed: int) -> str:
    """A run's file and folder name: 'td3_bc_seed1'."""
    return f"{slug(method)}_seed{seed}"


def run_dir(root: Path, dataset: str, method: str, seed: int) -> Path:
    """Where the run checkpoints, under the output ``root``."""
    return root / "data" / "checkpoints" / "benchmark_online" / slug(dataset) / run_name(method, seed)


def record_path(root: Path, dataset: str, method: str, seed: int) -> Path:
    """Where the run's record goes, under the output ``root``."""
    return root / "data" / "metrics" / "benchmark_online" / slug(dataset) / f"{run_name(method, seed)}.json"


def run(dataset: str, method: str, seed: int, params: Params, root: Path, *, progress: bool = True) -> dict:
    """Train, test and fine-tune one run (module docstring); returns its record, also written to ``record_path``."""
    params = offline_to_online.run_params(params, seed)
    sim, test = params.sim, params.evaluation
    data = flat_transitions(datasets.load(dataset, params, root))
    folder = run_dir(root, dataset, method, seed)
    begun = offline_to_online.start(method, data, sim, params, folder, progress=progress)
    start = evaluate.evaluate(begun.method.policy(), sim, test, progress=progress)
    online = offline_to_online.finetune(
        begun, method, data, sim, params, folder, validation=params.online_rl.validation, progress=progress
    )
    offline_transitions = 0 if method == "SAC" else len(data["states"])
    end = evaluate.evaluate(
        online.learner.policy(),
        sim,
        test,
        transitions_consumed=offline_transitions + online.online_transitions,
        progress=progress,
    )
    record = {
        "dataset": dataset,
        "method": method,
        "seed": seed,
        "device": str(begun.method.device),
        "start": start.to_json(),
        "selected": begun.selected,
        "offline": {"seconds": begun.offline_seconds, "validation": begun.offline_curve},
        "online": {
            "transitions": online.online_transitions,
            "seconds": online.seconds,
            "validation": online.history["validation"],
        },
        "end": end.to_json(),
    }
    write_json_atomic(record_path(root, dataset, method, seed), record)
    return record


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        prog="python -m otofrl_lib.benchmark.offline_to_online", description=__doc__.splitlines()[0]
    )
    parser.add_argument("dataset", metavar="DATASET", help="orca, or a key of params.yaml's datasets section")
    parser.add_argument("method", metavar="METHOD", help=f"one of {', '.join(offline_to_online.METHODS)}")
    parser.add_argument("--seed", type=int, default=0, help="the training seed (every section it reads)")
    parser.add_argument("--params", type=Path, default=Path("params.yaml"), help="the parameters (params.yaml)")
    parser.add_argument("--root", type=Path, default=Path("."), help="output root (data/ and figures/ under it)")
    args = parser.parse_args(argv)
    try:
        params = Params.load(args.params)
        if args.dataset != datasets.PAPER:
            datasets.settings(args.dataset, params)
        if args.method not in offline_to_online.METHODS:
            raise ValueError(f"unknown method {args.method!r}; known: {', '.join(offline_to_online.METHODS)}")
        if args.seed < 0:
            raise ValueError(f"--seed {args.seed}: a seed is >= 0")
        resolve_device(params.online_rl.device, "online_rl")
    except (ConfigError, ValueError, OSError) as error:
        parser.error(str(error))
    return run(args.dataset, args.method, args.seed, params, args.root)


if __name__ == "__main__":
    main()
