"""The benchmark's online phase: OTOFRL, its ablations and ODT fine-tuned from a benchmark dataset.

Each run starts from what the dataset's screening pre-trained (``screen``: the flat DT and the RTGP
at the screening budget, in ``data/checkpoints/benchmark/<dataset>/dt_flat/``) with that dataset as
D_p, and spends the ``online`` section's budget as Table II's online rows do (notebook 03, the same
library functions); ODT is pre-trained on the dataset at the same budget first. Every run checkpoints
in a folder of its own (``dataset_dir_of``: one DVC stage per run, each with its own output) and resumes
there. Each is tested on Table II's scenarios, U = the dataset plus its online transitions, with its
avoidance gain against the paper's ORCA robot and its validation curve.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from otofrl_lib import diagnostics, evaluate
from otofrl_lib.benchmark import screen
from otofrl_lib.benchmark.table import ONLINE_RUNS
from otofrl_lib.config import EvalConfig, OfflineConfig, Params
from otofrl_lib.data import minari_store
from otofrl_lib.data.windows import TrajectoryWindows
from otofrl_lib.methods import slug
from otofrl_lib.models.dt import DecisionTransformer
from otofrl_lib.models.rtgp import RTGP
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.train import odt as odt_training
from otofrl_lib.train import offline
from otofrl_lib.train import online as online_training


@dataclass
class Pretrained:
    """A dataset's screening pre-training, as the online runs start from it."""

    dt: DecisionTransformer
    rtgp: RTGP
    target_return: float
    windows: TrajectoryWindows  # D_p: the dataset but the RTGP's held-out episodes
    episodes: list[dict]  # D_p's episodes, for ODT's replay
    config: OfflineConfig
    transitions: int  # the whole dataset: U of the offline phase


def pretrained(episodes: list[dict], params: Params, screen_dir: Path) -> Pretrained:
    """The flat DT, its RTGP and fixed target from the finished screening run in ``screen_dir`` (refused, naming
    the keys, if it ran under other settings or did not finish), with the windows it trained on."""
    sim, cfg = params.sim, screen.dt_config(params, "flat")
    padded = minari_store.pad_episodes(episodes, max_len=sim.max_steps + 1)
    windows, _ = offline.split_holdout(padded, cfg)
    dt, rtgp, target = offline.load_pretrained(screen.dt_run_dir(screen_dir, "flat"), cfg, sim)
    return Pretrained(dt, rtgp, target, windows, episodes[: len(windows.lengths)], cfg, int(padded["mask"].sum()))


def finetune(
    start: Pretrained,
    params: Params,
    dataset_dir: str | Path,
    test: EvalConfig,
    reference: OrcaPolicy,
    *,
    runs: tuple[str, ...] = ONLINE_RUNS,
    progress: bool = True,
) -> dict[str, dict]:
    """Train (or resume, or find finished) each of ``runs`` from ``start``, each in its folder under ``dataset_dir``
    (``dataset_dir_of``), test it on ``test``: name -> its metrics (``Evaluation.to_json``), ``avoidance_gain`` and
    ``training`` record (seconds, transitions, validation curve)."""
    unknown = sorted(set(runs) - set(ONLINE_RUNS))
    if unknown:
        raise ValueError(f"unknown online run(s) {unknown}; known: {', '.join(ONLINE_RUNS)}")
    sim, variants, on = params.sim, params.online_variants, params.online
    validation = on.validation
    records = {}
    for name in runs:
        extra, run_dir = {}, Path(dataset_dir) / slug(name)
        if name == "ODT":
            run, _, pretrain_seconds = odt_training.pretrain_and_finetune_odt(
                start.windows,
                start.episodes,
                sim,
                start.config,
                on,
                eval_target=start.target_return,
                pretrain_checkpoint=run_dir / "pretraining.resume.pt",
                checkpoint=run_dir / "online.resume.pt",
                validation=validation,
                progress=progress,
            )
            extra = {"pretrain_seconds": pretrain_seconds}
        else:
            run = online_training.finetune_otofrl(
                start.dt,
                start.rtgp,
                start.windows,
                sim,
                start.config,
                variants[name],
                target_return=start.target_return,
                name=name,
                validation=validation,
                checkpoint=run_dir / "online.resume.pt",
                progress=progress,
            )
        evaluation = evaluate.evaluate(
            run.learner.evaluator(),
            sim,
            test,
            keep_episodes=True,
            progress=progress,
            transitions_consumed=start.transitions + run.online_transitions,
        )
        training = {
            "seconds": run.seconds,
            "online_transitions": run.online_transitions,
            "validation": run.history["validation"],
        } | extra
        gain = diagnostics.avoidance_gain(evaluation.episodes, reference)
        records[name] = evaluation.to_json() | {"avoidance_gain": gain, "training": training}
    return records


def dataset_dir_of(root: Path, dataset: str) -> Path:
    """Where the online runs from ``dataset`` checkpoint, each in its ``slug(run)`` folder, under the output root."""
    return root / "data" / "checkpoints" / "benchmark_online" / slug(dataset)
