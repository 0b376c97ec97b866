"""The method registry: every method by name, rebuilt from its tracked checkpoint, plays as it was tested."""

import json

import numpy as np
import pytest

from otofrl_lib import methods
from otofrl_lib.config import Params, eval_config, load_params
from otofrl_lib.evaluate import evaluate
from otofrl_lib.paths import repo_root
from otofrl_lib.train.common import CheckpointError

ROOT = repo_root()
PARAMS = Params.load(ROOT / "params.yaml")
SCENARIOS = 4  # the first test scenarios, replayed against the tracked per-episode results


def test_the_registry_holds_the_papers_methods_in_its_order_then_ours():
    assert list(methods.METHODS)[:8] == ["ORCA", "LSTM-RL", "SARL", "DS-RNN", "CQL", "DT", "ODT", "OTOFRL"]
    assert methods.BASELINES == ("LSTM-RL", "SARL", "DS-RNN", "CQL")
    assert methods.method("OTOFRL (fixed RTG)").checkpoint == "data/checkpoints/online/otofrl_fixed_rtg.resume.pt"


def test_an_unknown_name_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match="unknown method 'DQN'; known: ORCA, LSTM-RL, SARL"):
        methods.load_policy("DQN")
    with pytest.raises(ValueError, match="trained by the 'online' stage"):
        methods.train_baseline("OTOFRL", PARAMS, ROOT)


# Exact: what each episode came to. Continuous metrics agree to float rounding: a batched matrix product's
# last bits depend on the batch size (the stage played 500 scenarios at once, this test plays 4), and the
# RTGP's return tokens carry that difference into the actions (~1e-7 m/s).
DISCRETE = ("event", "length", "time", "discomfort_steps")


@pytest.mark.parametrize("name", list(methods.METHODS))
def test_a_tracked_checkpoint_replays_its_tracked_test_results(name):
    entry = methods.method(name)
    if not (ROOT / entry.metrics).is_file():
        pytest.skip(f"{entry.metrics} is not tracked yet: `dvc repro {entry.stage}` writes it")
    tracked = json.loads((ROOT / entry.metrics).read_text())
    policy = methods.load_policy(name)
    assert policy.name == tracked["method"] == name
    result = evaluate(policy, PARAMS.sim, eval_config(n_episodes=SCENARIOS, batch_size=SCENARIOS), progress=False)
    assert result.scenario_seeds.tolist() == tracked["scenario_seeds"][:SCENARIOS]
    for key, values in result.per_episode.items():
        expected = tracked["per_episode"][key][:SCENARIOS]
        if key in DISCRETE:
            np.testing.assert_array_equal(values, expected, err_msg=key)
        else:
            np.testing.assert_allclose(values, expected, rtol=0, atol=1e-5, err_msg=key)


def test_a_checkpoint_of_other_settings_is_refused():
    sections = load_params(ROOT / "params.yaml")
    other = Params.of(sections, offline={**sections["offline"], "hidden": 64})
    with pytest.raises(CheckpointError, match="hidden: checkpoint 128 vs config 64"):
        methods.load_policy("DT", params=other)
    with pytest.raises(FileNotFoundError, match="run `dvc repro sarl` first"):
        methods.load_policy("SARL", ROOT / "data" / "no-such.pt")
