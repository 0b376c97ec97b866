"""Notebook 04's other baselines: nbval runs it with its default (CQL), these with each of the rest."""

import json
from pathlib import Path

import papermill
import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "04_baselines.ipynb"


@pytest.mark.parametrize("baseline", ["LSTM-RL", "SARL", "DS-RNN"])
def test_notebook_04_trains_and_evaluates_each_online_baseline(baseline, tmp_path):
    papermill.execute_notebook(
        str(NOTEBOOK),
        str(tmp_path / "out.ipynb"),
        kernel_name="python3",
        parameters={"baseline": baseline, "output_root": str(tmp_path)},
        progress_bar=False,
        cwd=str(NOTEBOOK.parent),
    )
    slug = baseline.lower().replace("-", "_")
    metrics = json.loads((tmp_path / "data" / "metrics" / f"{slug}.json").read_text())
    training = json.loads((tmp_path / "data" / "metrics" / f"{slug}_training.json").read_text())
    assert metrics["method"] == baseline and metrics["summary"]["episodes"] == 20
    assert metrics["transitions_consumed"] == training["transitions_consumed"] > 0
    assert (tmp_path / "figures" / f"baseline_curves_{slug}.png").is_file()
    assert (tmp_path / "data" / "checkpoints" / "baselines" / f"{slug}.pt").is_file()
