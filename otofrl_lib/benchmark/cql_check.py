"""Table II's CQL row against a well-kept library's CQL on the same data (issue "Online data that helps").

``python -m otofrl_lib.benchmark.cql_check`` trains on the ``dataset`` stage's ORCA transitions, for
``cql.updates`` (10^4) updates each:

- **d3rlpy**: d3rlpy's CQL (``requirements-d3rlpy.txt``) at its default settings, states standardised
  (``d3rlpy_cql``): 2 x 256 networks, batch 256, 10 action samples, the penalty weighted by 5 x a Lagrangian
  dual that starts at 1 (threshold 10), the squashed mean of pi(s') in the backup, no cloning warm-up;
- **ours at d3rlpy's settings** (``train.cql`` with ``D3RLPY_SETTINGS``): the same sizes and step sizes, no
  warm-up, our Lagrangian dual from alpha = 5 with gap 10 stepped at 1e-4, the squashed mean in the backup
  (``REMAINING`` says what still differs);

and tests both through our evaluator on Table II's test scenarios, beside the tracked row
(``data/metrics/cql.json``: ours at the authors' settings, ``params.yaml``'s ``cql``). The record,
``data/metrics/cql_check.json``, holds the three results, each run's settings and wall time, and
``REMAINING``. Our run checkpoints in ``data/resume/cql_check/`` and resumes there.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from otofrl_lib import evaluate
from otofrl_lib.benchmark import datasets
from otofrl_lib.config import CQLConfig, Params, validate
from otofrl_lib.d3rlpy_bridge import D3rlpyPolicy, import_d3rlpy, quiet, replay_buffer
from otofrl_lib.data.transitions import flat_transitions
from otofrl_lib.io import read_json, write_json_atomic
from otofrl_lib.models.standardize import feature_statistics
from otofrl_lib.train import cql

# Our cql section moved to d3rlpy 2.8.1's CQLConfig defaults where our config has the knob.
# d3rlpy's penalty weight, 5 x a dual alpha' from 1, is our alpha from 5: alpha = 5 alpha', the same gradient on
# log alpha and log alpha', so the same Adam steps at the same rate.
D3RLPY_SETTINGS = {
    "layers": 2,
    "bc_updates": 0,
    "lagrange": True,
    "target_action_gap": 10.0,
    "dual_learning_rate": 1e-4,
    "backup_action": "mean",
}
# What still differs between d3rlpy's defaults and ours at D3RLPY_SETTINGS.
REMAINING = (
    "the dual's step: d3rlpy steps alpha before the critic's loss reads it, ours after",
    "entropy temperature: d3rlpy's loss on exp(log T), ours on log T (SAC's), both at 1e-4 towards -|A|",
    "a truncated episode's last step: d3rlpy bootstraps from a zero observation (d3rlpy_bridge.replay_buffer), "
    "ours from the next one",
)


def d3rlpy_cql(d3rlpy, states: np.ndarray, cfg: CQLConfig, seed: int):
    """d3rlpy's CQL at its defaults, states standardised by the data's statistics, batch ``cfg.batch_size``."""
    mean, std = feature_statistics(states)
    d3rlpy.seed(seed)
    with quiet():
        return d3rlpy.algos.CQLConfig(
            batch_size=cfg.batch_size, observation_scaler=d3rlpy.preprocessing.StandardObservationScaler(mean, std)
        ).create(device="cpu:0")


def run(params: Params, root: Path, *, progress: bool = True) -> dict:
    """Train and test both (module docstring); returns the record, also written to ``record_path(root)``."""
    d3rlpy = import_d3rlpy()
    sim, test, cfg = params.sim, params.evaluation, params.cql
    episodes = datasets.load(datasets.PAPER, params, root)
    data = flat_transitions(episodes)

    algo = d3rlpy_cql(d3rlpy, data["states"], cfg, cfg.seed)
    begun = time.perf_counter()
    with quiet():
        algo.fit(
            replay_buffer(d3rlpy, episodes),
            n_steps=cfg.updates,
            n_steps_per_epoch=cfg.updates,
            logger_adapter=d3rlpy.logging.NoopAdapterFactory(),
            show_progress=progress,
            save_interval=cfg.updates + 1,
        )
    d3rlpy_seconds = time.perf_counter() - begun
    theirs = evaluate.evaluate(D3rlpyPolicy(algo, "CQL (d3rlpy)"), sim, test, progress=progress)

    ours_cfg = validate(dataclasses.replace(cfg, **D3RLPY_SETTINGS), "cql")
    trained = cql.train_cql(
        data, sim, ours_cfg, checkpoint=root / "data" / "resume" / "cql_check" / "ours.pt", progress=progress
    )
    ours = evaluate.evaluate(trained.model.policy("CQL (ours, d3rlpy's settings)"), sim, test, progress=progress)

    table2 = read_json(root / "data" / "metrics" / "cql.json")
    record = {
        "updates": cfg.updates,
        "d3rlpy": d3rlpy.__version__,
        "d3rlpy_cql": {
            "settings": algo.config.serialize_to_dict() | {"observation_scaler": "standard"},
            "seconds": d3rlpy_seconds,
            "test": theirs.to_json(),
        },
        "ours_d3rlpy_settings": {
            "settings": dataclasses.asdict(ours_cfg),
            "seconds": trained.seconds,
            "test": ours.to_json(),
        },
        "table2": {"settings": dataclasses.asdict(cfg), "summary": table2["summary"]},
        "remaining_differences": list(REMAINING),
    }
    write_json_atomic(record_path(root), record)
    return record


def record_path(root: Path) -> Path:
    return root / "data" / "metrics" / "cql_check.json"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        prog="python -m otofrl_lib.benchmark.cql_check", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--params", type=Path, default=Path("params.yaml"), help="the parameters (params.yaml)")
    parser.add_argument("--root", type=Path, default=Path("."), help="output root (data/ under it)")
    args = parser.parse_args(argv)
    return run(Params.load(args.params), args.root)


if __name__ == "__main__":
    main()
