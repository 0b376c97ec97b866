"""The online phase of the Markov methods: batches from D_p and D_o, the stable start, the decays, the resume."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from otofrl_lib.config import Params, dataset_config, eval_config, sim_config
from otofrl_lib.data import dataset
from otofrl_lib.data.transitions import flat_transitions
from otofrl_lib.paths import repo_root
from otofrl_lib.train import offline_to_online, online_rl
from otofrl_lib.train.common import weights_fingerprint

SIM = sim_config()
SMALL = {"batch_size": 16, "hidden": 16, "layers": 1, "eval_every": 2, "eval_episodes": 2, "device": "cpu"}
TINY = Params.of(
    iql={**SMALL, "updates": 4},
    td3_bc={**SMALL, "updates": 4},
    rlpd={**SMALL, "critics": 3, "updates_per_transition": 2},
    online_rl={
        "transitions": 150,
        "offline_updates": 4,
        "episodes_per_iteration": 2,
        "eval_every": 2,
        "eval_episodes": 2,
        "device": "cpu",
    },
)
VAL = eval_config(split="val", n_episodes=2, batch_size=2)

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


@pytest.fixture(scope="module")
def data():
    return flat_transitions(dataset.collect(SIM, dataset_config(n_episodes=4, batch_size=4), progress=False))


def test_batches_come_from_the_union_or_a_fixed_share_of_each_buffer(data):
    online = online_rl.OnlineTransitions()
    rng = np.random.default_rng(0)
    only = online_rl.draw_batch(rng, data, online, 32, 0.5)  # D_o empty: all from D_p
    assert len(only["states"]) == 32 and np.isin(only["states"][:, 0], data["states"][:, 0]).all()
    online.add(dataset.collect(SIM, dataset_config(n_episodes=1, first_scenario=50, batch_size=1), progress=False))
    marked = {k: v.copy() for k, v in data.items()}
    marked["rewards"][:] = 7.0  # tells the offline rows apart
    half = online_rl.draw_batch(rng, marked, online, 40, 0.25)
    assert (half["rewards"] == 7.0).sum() == 10 and len(half["rewards"]) == 40
    union = online_rl.draw_batch(rng, marked, online, 20_000, None)
    share = len(data["states"]) / (len(data["states"]) + len(online))
    assert abs((union["rewards"] == 7.0).mean() - share) < 0.02
    with pytest.raises(ValueError, match="no transitions to draw from"):
        online_rl.draw_batch(rng, None, online_rl.OnlineTransitions(), 4, None)


@pytest.mark.parametrize("method", offline_to_online.METHODS)
def test_each_method_starts_stable_goes_online_and_resumes_bit_for_bit(method, data, tmp_path):
    params = offline_to_online.run_params(TINY, 3)
    begun = offline_to_online.start(method, data, SIM, params, tmp_path / "a", progress=False)
    if method not in ("RLPD", "SAC"):
        curve = begun.offline_curve
        assert begun.selected["update"] == curve["step"][int(np.argmax(curve["success_rate"]))]
    else:
        assert begun.selected is None and begun.offline_seconds is None
    straight = offline_to_online.finetune(
        begun, method, data, SIM, params, tmp_path / "a", validation=VAL, progress=False
    )
    assert straight.online_transitions >= 150 and straight.history["validation"]["transitions"][0] == 0
    again = offline_to_online.start(method, data, SIM, params, tmp_path / "b", progress=False)
    offline_to_online.finetune(
        again, method, data, SIM, params, tmp_path / "b", validation=VAL, stop_after=1, progress=False
    )
    again = offline_to_online.start(method, data, SIM, params, tmp_path / "b", progress=False)
    resumed = offline_to_online.finetune(
        again, method, data, SIM, params, tmp_path / "b", validation=VAL, progress=False
    )
    assert resumed.history == straight.history
    assert weights_fingerprint(resumed.learner.state_dict()) == weights_fingerprint(straight.learner.state_dict())


def test_td3_decays_its_cloning_or_keeps_it_and_iql_steps_at_a_constant_rate_online(data, tmp_path):
    params = dataclasses.replace(TINY, online_rl=dataclasses.replace(TINY.online_rl, td3_bc_end=0.25))
    td3 = offline_to_online.start("TD3+BC", data, SIM, params, tmp_path / "td3", progress=False)
    td3.method.online_progress(0.5)
    assert td3.method.learner.bc_weight == pytest.approx(0.625)
    kept = offline_to_online.start("TD3+BC kept", data, SIM, params, tmp_path / "kept", progress=False)
    kept.method.online_progress(1.0)
    assert kept.method.learner.bc_weight == 1.0 and kept.method.name == "TD3+BC → TD3+BC"
    iql = offline_to_online.start("IQL", data, SIM, params, tmp_path / "iql", progress=False)
    run = offline_to_online.finetune(iql, "IQL", data, SIM, params, tmp_path / "iql", progress=False)
    assert run.learner.learner.actor_opt.param_groups[0]["lr"] == params.iql.actor_learning_rate


def test_bf16_online_updates_track_fp32(data, tmp_path):
    def run(folder, precision):
        params = dataclasses.replace(TINY, online_rl=dataclasses.replace(TINY.online_rl, precision=precision))
        begun = offline_to_online.start("IQL", data, SIM, params, tmp_path / folder, progress=False)
        return offline_to_online.finetune(begun, "IQL", data, SIM, params, tmp_path / folder, progress=False)

    fp32, bf16 = run("fp32", "fp32"), run("bf16", "bf16")
    for key in ("critic_loss", "value_loss", "actor_loss"):
        assert bf16.history[key] == pytest.approx(fp32.history[key], rel=0.1, abs=1e-3), key
        assert bf16.history[key] != fp32.history[key], f"bf16 left {key} unchanged: not in effect"


def test_sac_from_scratch_reads_no_offline_data_and_unknown_methods_are_refused(data, tmp_path):
    begun = offline_to_online.start("SAC", data, SIM, TINY, tmp_path, progress=False)
    assert begun.method.offline_fraction is None
    run = offline_to_online.finetune(begun, "SAC", data, SIM, TINY, tmp_path, progress=False)
    assert run.online_transitions >= 150
    with pytest.raises(
        ValueError, match="unknown offline-to-online method 'CQL'; known: IQL, TD3\\+BC, TD3\\+BC kept, RLPD, SAC"
    ):
        offline_to_online.start("CQL", data, SIM, TINY, tmp_path)


def test_a_benchmark_run_records_its_start_and_end_and_refuses_bad_arguments(tmp_path, capsys):
    from otofrl_lib.benchmark import offline_to_online as runs
    from otofrl_lib.data.dataset import write
    from otofrl_lib.paths import minari_root

    params = dataclasses.replace(
        TINY, dataset=dataset_config(n_episodes=4, batch_size=4), evaluation=eval_config(n_episodes=3, batch_size=3)
    )
    episodes = dataset.collect(SIM, params.dataset, progress=False)
    write(episodes, SIM, params.dataset, minari_root(tmp_path))
    record = runs.run("orca", "TD3+BC", 2, params, tmp_path, progress=False)
    written = json.loads(runs.record_path(tmp_path, "orca", "TD3+BC", 2).read_text())
    assert written["selected"] == record["selected"]
    assert written["end"]["summary"]["success_rate"] == record["end"]["summary"]["success_rate"]
    assert (record["method"], record["seed"], record["start"]["summary"]["episodes"]) == ("TD3+BC", 2, 3)
    assert (
        record["end"]["transitions_consumed"]
        == len(flat_transitions(episodes)["states"]) + record["online"]["transitions"]
    )
    assert record["selected"]["update"] in record["offline"]["validation"]["step"]
    assert "gain" in record["end"]["avoidance_gain"]
    actors = torch.load(runs.policy_path(tmp_path, "orca", "TD3+BC", 2), weights_only=True)
    assert set(actors) == {"method", "seed", "start", "end"} and (tmp_path / "data" / "resume").is_dir()
    for argv, message in (
        (["orca", "cql"], "unknown method 'cql'; known: IQL (iql), TD3+BC (td3_bc)"),
        (["orca-typo", "iql"], "unknown benchmark dataset 'orca-typo'"),
        (["orca", "iql", "--seed", "-1"], "a seed is >= 0"),
    ):
        with pytest.raises(SystemExit):
            runs.main([*argv, "--params", str(repo_root() / "params.yaml"), "--root", str(tmp_path)])
        assert message in capsys.readouterr().err


def test_a_longer_run_goes_on_from_the_budgets_run_as_if_trained_straight(tmp_path):
    from otofrl_lib.benchmark import offline_to_online as runs
    from otofrl_lib.data.dataset import write
    from otofrl_lib.paths import minari_root

    params = dataclasses.replace(
        TINY, dataset=dataset_config(n_episodes=4, batch_size=4), evaluation=eval_config(n_episodes=2, batch_size=2)
    )
    for root in (tmp_path / "continued", tmp_path / "straight"):
        write(dataset.collect(SIM, params.dataset, progress=False), SIM, params.dataset, minari_root(root))
    short = runs.run("orca", "RLPD", 0, params, tmp_path / "continued", progress=False)
    longer = runs.run("orca", "RLPD", 0, params, tmp_path / "continued", transitions=300, progress=False)
    straight = runs.run("orca", "RLPD", 0, params, tmp_path / "straight", transitions=300, progress=False)
    assert runs.record_path(tmp_path / "continued", "orca", "RLPD", 0, 300).name == "rlpd_seed0_300.json"
    curve, short_curve = longer["online"]["validation"], short["online"]["validation"]
    assert curve["transitions"][: len(short_curve["transitions"])] == short_curve["transitions"]
    assert longer["online"]["transitions"] >= 300 > short["online"]["transitions"]
    assert longer["end"]["per_episode"]["return"] == straight["end"]["per_episode"]["return"]
    ends = [
        torch.load(runs.policy_path(root, "orca", "RLPD", 0, 300), weights_only=True)["end"]
        for root in (tmp_path / "continued", tmp_path / "straight")
    ]
    assert weights_fingerprint(ends[0]) == weights_fingerprint(ends[1])
