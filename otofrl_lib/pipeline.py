"""The pipeline as a table: each DVC stage, its notebook, what it writes and the training time it recorded.

Read from ``dvc.yaml`` (stages, notebooks, outputs) and from the tracked records the stages write
(``data/metrics/*.json``), so the README's pipeline table cannot drift from what runs. The time is
the training loop's wall-clock time summed over resumed parts, on the machine that ran it; the
final evaluations, a few minutes per stage, are not in it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Callable

import yaml

from otofrl_lib import methods


def _read(root: Path, path: str) -> dict:
    file = root / path
    if not file.is_file():
        raise FileNotFoundError(f"{file}: not found (run `dvc repro` for the stage that writes it)")
    return json.loads(file.read_text())


def _online_seconds(root: Path) -> float:
    record = _read(root, "data/metrics/online_training.json")
    runs = [v["seconds"] for v in record.values() if isinstance(v, dict) and "seconds" in v]
    return sum(runs) + record["odt_pretrain_seconds"]


def _baseline_seconds(name: str) -> Callable[[Path], float | None]:
    return lambda root: _read(root, f"data/metrics/{methods.slug(name)}_training.json")["train_seconds"]


# Each training stage and how its training time is read from what it wrote; the other stages train nothing
# (the dataset stage collects in seconds, and its record of them changes at every rerun, a fresh clone's).
TRAINING_RECORDS: dict[str, Callable[[Path], float | None]] = {
    "offline": lambda root: _read(root, "data/metrics/offline_training.json")["train_seconds"],
    "online": _online_seconds,
    **{methods.method(name).stage: _baseline_seconds(name) for name in methods.BASELINES},
}


def training_seconds(stage: str, root: Path) -> float | None:
    """The training time ``stage`` recorded (None: none recorded, for a run resumed from a checkpoint
    written before the clock existed); 0 for a stage that trains nothing."""
    return TRAINING_RECORDS[stage](root) if stage in TRAINING_RECORDS else 0.0


def _outputs(stage: dict) -> list[str]:
    """The stage's declared outputs, executed notebooks left out."""
    names = []
    for kind in ("outs", "metrics", "plots"):
        for entry in stage.get(kind, []):
            path = entry if isinstance(entry, str) else next(iter(entry))
            if not path.startswith("data/executed/"):
                folder = not Path(path).suffix  # named with its parent: data/real_world and figures/real_world
                names.append(f"{Path(path).parent.name}/{Path(path).name}/" if folder else Path(path).name)
    return names


def _hours(seconds: float | None) -> str:
    if seconds is None:
        return "not recorded"
    if seconds == 0:
        return "–"
    return f"{seconds / 3600:.2f}" if seconds >= 36 else f"{seconds:.0f} s"


def markdown(root: Path) -> str:
    """The pipeline table in Markdown, stage by stage in dvc.yaml's order."""
    stages = yaml.safe_load((root / "dvc.yaml").read_text())["stages"]
    lines = ["| Stage | Notebook | Writes | Training (h) |", "|---|---|---|---:|"]
    total = 0.0
    for name, stage in stages.items():
        notebook = re.search(r"notebooks/(\S+\.ipynb)", stage["cmd"])
        seconds = training_seconds(name, root)
        total += seconds or 0.0
        options = re.search(r"-p baseline (\S+)", stage["cmd"])
        label = notebook.group(1) + (f" (`{options.group(1)}`)" if options else "") if notebook else "–"
        lines.append(f"| `{name}` | {label} | {', '.join(_outputs(stage))} | {_hours(seconds)} |")
    lines.append(f"| **all recorded** | | | **{total / 3600:.1f}** |")
    return "\n".join(lines) + "\n"
