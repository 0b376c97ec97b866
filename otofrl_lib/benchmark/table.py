"""The benchmark's table: every dataset × method cell on the test scenarios, with its confidence intervals.

Read from the stages' records (``data/metrics/benchmark/<dataset>.json``, one per ``benchmark@<dataset>``
stage, and ``data/metrics/benchmark_online/<dataset>/<run>.json``, one per ``benchmark_online@<dataset>-<run>``
stage); a dataset whose stage has not run yet is listed as such, and the online runs recorded so far are
rows below the offline ones. ``summary`` gives the cells as
``data/metrics/benchmark.json`` holds them (each estimate as [value, low, high], Wilson intervals for
rates, percentile bootstrap for time and reward, as Table II); ``markdown`` the README's matrix of
success rates, methods down and datasets across, the behaviour policy's own success on top.
"""

from __future__ import annotations

from pathlib import Path

from otofrl_lib import results
from otofrl_lib.io import read_json
from otofrl_lib.methods import ABLATIONS, slug

ONLINE_RUNS = ("OTOFRL", "ODT", *ABLATIONS)  # the benchmark's online runs (notebook 08), in notebook 03's order


def record_path(root: Path, dataset: str) -> Path:
    """Where the ``benchmark@<dataset>`` stage writes its record, under ``root``."""
    return root / "data" / "metrics" / "benchmark" / f"{slug(dataset)}.json"


def online_record_path(root: Path, dataset: str, run: str) -> Path:
    """Where the ``benchmark_online@<dataset>-<run>`` stage writes its record, under ``root``."""
    return root / "data" / "metrics" / "benchmark_online" / slug(dataset) / f"{slug(run)}.json"


def _estimate(e: results.Estimate) -> list[float]:
    return [e.value, e.low, e.high]


def summary(root: Path, datasets: list[str], *, confidence: float, resamples: int, seed: int) -> dict:
    """Every cell of the datasets whose records exist under ``root``, and the names of those not run yet."""
    cells, missing = {}, []
    for name in datasets:
        path = record_path(root, name)
        if not path.is_file():
            missing.append(name)
            continue
        record = read_json(path)
        if record.get("dataset") != name:
            raise ValueError(f"{path}: holds the benchmark of {record.get('dataset')!r}, expected {name!r}")
        methods = {method: _cell(metrics, confidence, resamples, seed) for method, metrics in record["methods"].items()}
        shares = [s["behaviour"] for s in record["card"]["shares"]]
        cells[name] = {
            "behaviour": record["card"]["table1"],
            "shares": shares,
            "methods": methods,
            "online": _online_cells(root, name, confidence, resamples, seed),
        }
    return {"confidence": confidence, "datasets": cells, "not_run": missing}


def _cell(metrics: dict, confidence: float, resamples: int, seed: int) -> dict:
    """One method's estimates on the test scenarios, as ``data/metrics/benchmark.json`` holds them."""
    row = results.method_row(metrics, confidence=confidence, resamples=resamples, seed=seed)
    return {
        "episodes": row.episodes,
        "success": _estimate(row.success),
        "collision": _estimate(row.collision),
        "timeout": _estimate(row.timeout),
        "time": _estimate(row.time),
        "reward": _estimate(row.reward),
        "efficiency": row.efficiency,
        "transitions": row.transitions,
        "avoidance_gain": metrics["avoidance_gain"]["gain"],
    }


def _online_records(root: Path, dataset: str):
    """(run, record) of each online run from ``dataset`` whose stage has recorded it, in ``ONLINE_RUNS``' order."""
    for run in ONLINE_RUNS:
        path = online_record_path(root, dataset, run)
        if not path.is_file():
            continue
        record = read_json(path)
        if (record.get("dataset"), record.get("run")) != (dataset, run):
            raise ValueError(
                f"{path}: holds the online run {record.get('run')!r} from {record.get('dataset')!r}, "
                f"expected {run!r} from {dataset!r}"
            )
        yield run, record


def _online_cells(root: Path, dataset: str, confidence: float, resamples: int, seed: int) -> dict:
    return {run: _cell(record["result"], confidence, resamples, seed) for run, record in _online_records(root, dataset)}


def online_curves(root: Path, datasets: list[str]) -> dict[str, dict[str, dict]]:
    """Each dataset's recorded online runs -> its validation curve (``transitions``: the online ones, from 0
    where pre-training on the dataset ended; ``success_rate`` on the validation scenarios), for the figure
    of the online phase."""
    return {
        name: {run: record["result"]["training"]["validation"] for run, record in _online_records(root, name)}
        for name in datasets
    }


def _shown(cell: dict | None) -> str:
    """A matrix cell: success % [CI], avoidance gain; – where the method was not run on the dataset."""
    if cell is None:
        return "–"
    return f"{results.percent(results.Estimate(*cell['success']))}, {cell['avoidance_gain']:.2f}"


def markdown(table: dict) -> str:
    """Success % [CI] of every method (rows) on every dataset that has run (columns); avoidance gain g below."""
    names = list(table["datasets"])
    level = f"{100 * table['confidence']:g} %"
    if not names:
        return f"No benchmark stage has run yet ({', '.join(f'`{n}`' for n in table['not_run'])}).\n"
    lines = [
        "| Success % [" + level + " CI], g | " + " | ".join(f"`{n}`" for n in names) + " |",
        "|---|" + "---:|" * len(names),
        "| *behaviour policy (its dataset)* | "
        + " | ".join(f"*{100 * table['datasets'][n]['behaviour']['success_rate']:.1f}*" for n in names)
        + " |",
    ]
    methods = list(dict.fromkeys(m for n in names for m in table["datasets"][n]["methods"]))
    for method in methods:
        cells = [table["datasets"][n]["methods"].get(method) for n in names]
        lines.append(f"| {method} | " + " | ".join(map(_shown, cells)) + " |")
    online = [r for r in ONLINE_RUNS if any(r in table["datasets"][n]["online"] for n in names)]
    for run in online:
        cells = [table["datasets"][n]["online"].get(run) for n in names]
        lines.append(f"| {run} *(online)* | " + " | ".join(map(_shown, cells)) + " |")
    note = (
        f"\nEach method trained on each dataset at the screening budget, then tested on the "
        f"{table['datasets'][names[0]]['methods'][methods[0]]['episodes']} test scenarios of Table II; g: its "
        "avoidance gain against ORCA (0.02 m). Behaviour: the dataset's own success on its training scenarios."
    )
    if online:
        note += (
            " *(online)*: fine-tuned from the dataset's flat DT and RTGP (ODT: pre-trained on it) with "
            "Table II's online budget (notebook 08; validation curves in figures/benchmark_online.png); "
            "– not run."
        )
    if table["not_run"]:
        note += f" Not run yet: {', '.join(f'`{n}`' for n in table['not_run'])}."
    return "\n".join(lines) + "\n" + note + "\n"
