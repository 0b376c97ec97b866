"""The offline-to-online runs over training seeds: each method's start and end on the test scenarios.

Read from the ``offline_to_online@<dataset>-<method>-<seed>`` and ``sac_from_scratch@<seed>`` stages' records
(``benchmark.offline_to_online.record_path``); a run not recorded yet is left out, a cell none of whose seeds
has run is listed as not run. Each cell: the success rate at the start (the validation-selected offline
checkpoint; RLPD's and SAC's untrained actor) and at the end of the online budget, the mean over seeds and
test scenarios, with a percentile interval from a two-level bootstrap (``hierarchical_bootstrap``: the seeds
resampled, then each drawn seed's scenarios; the stratified resampling rliable applies to runs, carried one
level down to the episodes), and the gain end - start with the interval of the same draws, paired by seed and
scenario (both are tested on the same scenarios); per dataset, the methods that gain at least ``GAIN_POINTS``
with the end's interval above the start's. The best method's longer run (``LONG``, the
``offline_to_online_long`` stage) is listed apart, with its curve in a panel of its own, once recorded.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from otofrl_lib.benchmark.offline_to_online import record_path
from otofrl_lib.io import read_json
from otofrl_lib.results import Estimate
from otofrl_lib.sim.crowd import COLLISION, SUCCESS
from otofrl_lib.train.offline_to_online import METHODS, ONLINE_NAMES

DATASETS = ("orca", "orca-mixed", "sarl-expert")  # the datasets of dvc.yaml's offline_to_online stages
SEEDS = (0, 1, 2)
SCRATCH = ("SAC", "orca")  # SAC from scratch reads no data: its runs are filed under orca
LONG = ("orca", "RLPD", 0, 200_000)  # dataset, method, seed, online budget of dvc.yaml's offline_to_online_long
GAIN_POINTS = 0.20  # the question of the runs: does any method gain this much test success over its start?


def hierarchical_bootstrap(
    values: np.ndarray, confidence: float, resamples: int, rng: np.random.Generator
) -> tuple[Estimate, np.ndarray, np.ndarray]:
    """The mean of ``values`` [S seeds, E scenarios] and its percentile interval over ``resamples`` draws of S
    seeds with replacement and, within each drawn seed, E of its scenarios with replacement; also the draws'
    indices ([R, S] seeds, [R, S, E] scenarios) so that a paired quantity is resampled alike."""
    values = np.asarray(values, dtype=np.float64)
    n_seeds, n_episodes = values.shape
    seeds = rng.integers(n_seeds, size=(resamples, n_seeds))  # [R, S]
    episodes = rng.integers(n_episodes, size=(resamples, n_seeds, n_episodes))  # [R, S, E]
    return _estimate(values, seeds, episodes, confidence), seeds, episodes


def _estimate(values: np.ndarray, seeds: np.ndarray, episodes: np.ndarray, confidence: float) -> Estimate:
    means = values[seeds[..., None], episodes].mean(axis=(1, 2))  # [R]
    low, high = np.quantile(means, [0.5 - confidence / 2, 0.5 + confidence / 2])
    return Estimate(float(values.mean()), float(low), float(high))


def _runs(root: Path, dataset: str, method: str) -> list[dict]:
    records = []
    for seed in SEEDS:
        path = record_path(root, dataset, method, seed)
        if path.is_file():
            record = read_json(path)
            if (record.get("dataset"), record.get("method"), record.get("seed")) != (dataset, method, seed):
                raise ValueError(f"{path}: holds another run ({record.get('dataset')}, {record.get('method')}, ...)")
            records.append(record)
    return records


def _outcomes(records: list[dict], phase: str, event: int) -> np.ndarray:  # -> [S, E]
    seeds = {tuple(r[phase]["scenario_seeds"]) for r in records}
    if len(seeds) != 1:
        raise ValueError(f"the runs' {phase} tests played different scenarios: seeds are compared on the same ones")
    return np.array([np.asarray(r[phase]["per_episode"]["event"]) == event for r in records], dtype=np.float64)


def cell(records: list[dict], *, confidence: float, resamples: int, seed: int) -> dict:
    """One method on one dataset over its recorded seeds (module docstring); estimates as [value, low, high]."""
    name = f"{records[0]['dataset']}/{records[0]['method']}"
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    start, end = _outcomes(records, "start", SUCCESS), _outcomes(records, "end", SUCCESS)
    start_estimate, seeds, episodes = hierarchical_bootstrap(start, confidence, resamples, rng)
    return {
        "seeds": [r["seed"] for r in records],
        "start": list(vars(start_estimate).values()),
        "end": list(vars(_estimate(end, seeds, episodes, confidence)).values()),
        "gain": list(vars(_estimate(end - start, seeds, episodes, confidence)).values()),
        "end_collision": float(_outcomes(records, "end", COLLISION).mean()),
        "online_transitions": float(np.mean([r["online"]["transitions"] for r in records])),
        "seconds": float(np.mean([(r["offline"]["seconds"] or 0.0) + r["online"]["seconds"] for r in records])),
        "devices": sorted({r["device"] for r in records}),
        "curves": [r["online"]["validation"] for r in records],
    }


def summary(root: Path, *, confidence: float, resamples: int, seed: int) -> dict:
    """Every recorded cell under ``root`` and the (dataset, method) pairs none of whose seeds has run."""
    cells, missing = {}, []
    pairs = [(d, m) for d in DATASETS for m in METHODS if m != "SAC"] + [SCRATCH[::-1]]
    for dataset, method in pairs:
        records = _runs(root, dataset, method)
        if records:
            cells.setdefault(dataset, {})[method] = cell(records, confidence=confidence, resamples=resamples, seed=seed)
        else:
            missing.append(f"{dataset}/{method}")
    long_path = record_path(root, *LONG)
    longer = None
    if long_path.is_file():
        record = read_json(long_path)
        success = _outcomes([record], "end", SUCCESS)  # [1, E]
        end, _, _ = hierarchical_bootstrap(success, confidence, resamples, np.random.default_rng(seed))
        longer = {
            "dataset": LONG[0],
            "method": LONG[1],
            "seed": LONG[2],
            "online_transitions": record["online"]["transitions"],
            "end": list(vars(end).values()),
            "curve": record["online"]["validation"],
        }
    return {"confidence": confidence, "cells": cells, "not_run": missing, "longer": longer, "gains": gains(cells)}


def gains(cells: dict) -> dict[str, list[str]]:
    """Per dataset run, the methods whose mean gain is at least ``GAIN_POINTS`` and whose end's interval lies
    above their start's (the two apart, not only the gain's interval above zero)."""
    return {
        dataset: [
            method for method, c in methods.items() if c["gain"][0] >= GAIN_POINTS and c["end"][1] > c["start"][2]
        ]
        for dataset, methods in cells.items()
    }


def _pct(estimate: list[float]) -> str:
    value, low, high = (100 * x for x in estimate)
    return f"{value:.1f} [{low:.1f}, {high:.1f}]"


def _count(count: int, noun: str) -> str:
    return f"{count} {noun}{'s' * (count > 1)}"


def markdown(table: dict) -> str:
    """Methods down, datasets across: start -> end success % with intervals, and the gain; – where not run."""
    level = f"{100 * table['confidence']:g} %"
    lines = [
        f"| Success % [{level} CI]: start → end (gain) | " + " | ".join(f"`{d}`" for d in DATASETS) + " |",
        "|---|" + "---:|" * len(DATASETS),
    ]
    for method in METHODS:
        shown = []
        for dataset in DATASETS:
            c = table["cells"].get(dataset, {}).get(method)
            shown.append(
                "–"
                if c is None
                else f"{_pct(c['start'])} → {_pct(c['end'])} ({100 * c['gain'][0]:+.1f} [{100 * c['gain'][1]:+.1f}, "
                f"{100 * c['gain'][2]:+.1f}]), {_count(len(c['seeds']), 'seed')}"
            )
        lines.append(f"| {ONLINE_NAMES[method]} | " + " | ".join(shown) + " |")
    note = (
        "\nStart: the validation-selected offline checkpoint (RLPD, SAC: the untrained actor); end: after the online "
        "budget; both on the 500 test scenarios. Mean over training seeds and scenarios; intervals: bootstrap over "
        "seeds, then scenarios; gain paired by seed and scenario."
    )
    verdicts = []
    for dataset in DATASETS:
        run = table["cells"].get(dataset, {})
        if run:
            named = [f"{ONLINE_NAMES[m]} ({_count(len(run[m]['seeds']), 'seed')})" for m in table["gains"][dataset]]
            none = f"none ({_count(len(run), 'method')} run)"
            verdicts.append(f"`{dataset}`: {', '.join(named) if named else none}")
    if verdicts:
        note += (
            f" A gain of at least {100 * GAIN_POINTS:g} points, end and start intervals apart: {'; '.join(verdicts)}."
        )
    if table["not_run"]:
        note += f" Not run yet: {', '.join(table['not_run'])}."
    dataset, method, seed, budget = LONG
    longer = table.get("longer")
    if longer is None:
        note += f" {ONLINE_NAMES[method]} from `{dataset}` to {budget:,} transitions (seed {seed}): not run yet."
    else:
        note += (
            f" {ONLINE_NAMES[method]} from `{dataset}` to {longer['online_transitions']:,} transitions (seed {seed}): "
            f"{_pct(longer['end'])} at the end (its curve: the figure's last panel)."
        )
    return "\n".join(lines) + "\n" + note + "\n"


def figure(table: dict, path: Path) -> Path:
    """Validation success against online transitions, a panel per dataset, a line per method (the seeds' mean
    on a common grid) with the band between the seeds' lowest and highest."""
    datasets = [d for d in DATASETS if d in table["cells"]] or list(DATASETS[:1])
    longer = table.get("longer")
    panels = len(datasets) + (longer is not None)
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 3.6), squeeze=False, sharey=True)
    if longer is not None:
        ax = axes[0, -1]
        curve = longer["curve"]
        ax.plot(curve["transitions"], 100 * np.asarray(curve["success_rate"]), label=f"seed {longer['seed']}")
        ax.set(
            title=f"{ONLINE_NAMES[longer['method']]} from `{longer['dataset']}`, longer", xlabel="online transitions"
        )
        ax.legend(fontsize=7)
    for ax, dataset in zip(axes[0], datasets):
        for method, c in table["cells"].get(dataset, {}).items():
            top = min(curve["transitions"][-1] for curve in c["curves"])
            grid = np.linspace(0, top, 50)
            lines = np.array([np.interp(grid, curve["transitions"], curve["success_rate"]) for curve in c["curves"]])
            ax.plot(grid, 100 * lines.mean(0), label=f"{ONLINE_NAMES[method]} ({len(c['seeds'])})")
            ax.fill_between(grid, 100 * lines.min(0), 100 * lines.max(0), alpha=0.2)
        ax.set(title=f"from `{dataset}`", xlabel="online transitions", ylim=(0, 100))
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel("validation success %")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
