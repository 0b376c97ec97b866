"""The benchmark's screening: every row trained, tested on the same scenarios, and found again once finished."""

import json

import pytest

from otofrl_lib.benchmark import datasets, screen
from otofrl_lib.config import DatasetVariantConfig, Params, eval_config, sim_config
from otofrl_lib.policies import OrcaPolicy

SIM = sim_config()
TINY = Params.of(
    benchmark={"updates": 4, "batch_size": 8},
    offline={
        "context": 4,
        "hidden": 16,
        "dt_layers": 1,
        "rtgp_heads": 2,
        "warmup_updates": 2,
        "eval_every": 4,
        "eval_episodes": 2,
        "checkpoint_every": 2,
    },
    bc={"hidden": 16, "layers": 1, "human_hidden": 8, "eval_every": 4, "eval_episodes": 2},
    cql={"hidden": 16, "layers": 1, "cql_samples": 2, "bc_updates": 2, "eval_every": 4, "eval_episodes": 2},
    iql={"hidden": 16, "layers": 1, "eval_every": 4, "eval_episodes": 2},
)
TEST = eval_config(n_episodes=4, batch_size=4)


@pytest.fixture(scope="module")
def episodes():
    variant = DatasetVariantConfig(safety_spaces=(0.02, 0.2), transitions=200, batch_size=8)
    return datasets.collect(variant, SIM, progress=False)[0]


def test_every_row_is_tested_on_the_same_scenarios_and_a_finished_run_is_found_again(episodes, tmp_path):
    reference = OrcaPolicy.from_sim(SIM, safety_space=0.02)
    rows = ("BC (set)", "DT+RTGP (set)", "CQL (rewards x10)", "IQL")
    first = screen.screen(episodes, TINY, tmp_path, TEST, reference, methods=rows, progress=False)
    assert list(first) == list(rows)
    seeds = {tuple(m["scenario_seeds"]) for m in first.values()}
    assert len(seeds) == 1 and len(next(iter(seeds))) == 4
    transitions = sum(len(ep["actions"]) for ep in episodes)
    assert all(m["transitions_consumed"] == transitions for m in first.values())
    assert first["DT+RTGP (set)"]["training"]["run"] == "dt_set"
    assert first["IQL"]["training"]["validation"]["step"] == [4]
    again = screen.screen(episodes, TINY, tmp_path, TEST, reference, methods=rows, progress=False)
    # The checkpoints hold finished runs: nothing trains, the same policies play (JSON: NaN times compare equal).
    assert json.dumps(again, sort_keys=True) == json.dumps(first, sort_keys=True)


def test_unknown_rows_are_refused_by_name(episodes, tmp_path):
    with pytest.raises(ValueError, match=r"unknown benchmark method\(s\) \['BC'\]; known: BC \(MLP\)"):
        screen.screen(episodes, TINY, tmp_path, TEST, OrcaPolicy(), methods=("BC",))
