"""Table II's CQL against d3rlpy's on the same data: both trained and tested alike, the settings compared stated."""

import dataclasses
import json

import pytest
import torch

from otofrl_lib.benchmark import cql_check
from otofrl_lib.config import Params, sim_config
from otofrl_lib.d3rlpy_bridge import D3rlpyPolicy, import_d3rlpy, replay_buffer
from otofrl_lib.data import dataset
from otofrl_lib.data.dataset import write
from otofrl_lib.data.transitions import flat_transitions
from otofrl_lib.io import write_json_atomic
from otofrl_lib.paths import minari_root

SIM = sim_config()
TINY = Params.of(
    cql={"updates": 4, "batch_size": 8, "hidden": 16, "cql_samples": 2, "eval_every": 4, "eval_episodes": 2},
    dataset={"n_episodes": 4, "batch_size": 4},
    evaluation={"n_episodes": 3, "batch_size": 3},
)

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def test_the_check_compares_with_d3rlpys_stated_defaults():
    defaults = import_d3rlpy().algos.CQLConfig()
    assert (defaults.conservative_weight, defaults.initial_alpha, defaults.alpha_threshold) == (5.0, 1.0, 10.0)
    assert (defaults.n_action_samples, defaults.n_critics, defaults.batch_size) == (10, 2, 256)
    assert (defaults.actor_learning_rate, defaults.critic_learning_rate, defaults.alpha_learning_rate) == (
        1e-4,
        3e-4,
        1e-4,
    )
    assert not defaults.soft_q_backup and not defaults.max_q_backup  # the squashed mean in the backup
    assert cql_check.D3RLPY_SETTINGS["backup_action"] == "mean"
    assert cql_check.D3RLPY_SETTINGS["dual_learning_rate"] == defaults.alpha_learning_rate
    assert cql_check.D3RLPY_SETTINGS["target_action_gap"] == defaults.alpha_threshold
    for factory in (defaults.actor_encoder_factory, defaults.critic_encoder_factory):  # 2 x 256 on a vector
        widths = [m.out_features for m in factory.create((65,)).modules() if isinstance(m, torch.nn.Linear)]
        assert widths == [256] * cql_check.D3RLPY_SETTINGS["layers"]
    ours = Params.of().cql
    assert (ours.actor_learning_rate, ours.critic_learning_rate, ours.cql_samples) == (1e-4, 3e-4, 10)


def test_d3rlpy_sees_our_transitions_and_acts_through_our_evaluator(episodes):
    d3rlpy = import_d3rlpy()
    buffer = replay_buffer(d3rlpy, episodes)
    data = flat_transitions(episodes)
    assert buffer.transition_count == len(data["states"])
    first = buffer.episodes[0]
    assert (first.observations == data["states"][: len(first.observations)]).all()
    algo = cql_check.d3rlpy_cql(d3rlpy, data["states"], TINY.cql, seed=0)
    algo.build_with_dataset(buffer)
    actions = D3rlpyPolicy(algo, "CQL (d3rlpy)").act(episodes[0]["observations"][:5])
    assert actions.shape == (5, 2) and (abs(actions) <= SIM.v_max).all()


def test_the_check_trains_both_and_records_them_beside_table_two(tmp_path):
    write(dataset.collect(SIM, TINY.dataset, progress=False), SIM, TINY.dataset, minari_root(tmp_path))
    table2 = {"summary": {"success_rate": 0.002}}
    write_json_atomic(tmp_path / "data" / "metrics" / "cql.json", table2)
    record = cql_check.run(TINY, tmp_path, progress=False)
    written = json.loads(cql_check.record_path(tmp_path).read_text())
    for run in ("d3rlpy_cql", "ours_d3rlpy_settings"):
        assert written[run]["test"]["summary"]["success_rate"] == record[run]["test"]["summary"]["success_rate"]
    theirs, ours = record["d3rlpy_cql"], record["ours_d3rlpy_settings"]
    assert (
        theirs["test"]["scenario_seeds"] == ours["test"]["scenario_seeds"] and len(ours["test"]["scenario_seeds"]) == 3
    )
    assert theirs["settings"]["batch_size"] == ours["settings"]["batch_size"] == 8
    assert ours["settings"] == dataclasses.asdict(dataclasses.replace(TINY.cql, **cql_check.D3RLPY_SETTINGS))
    assert record["table2"]["summary"] == table2["summary"] and record["remaining_differences"]
