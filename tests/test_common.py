"""What every trainer shares: devices, the resume file, the clock, the validation curve, compact episodes."""

import numpy as np
import pytest
import torch

from otofrl_lib.config import sim_config
from otofrl_lib.paths import repo_root
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.train import common

SIM = sim_config()


def test_a_wrong_device_names_the_callers_section():
    with pytest.raises(ValueError, match="ppo.device = 'tpu': allowed"):
        common.resolve_device("tpu", "ppo")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="value_rl.device = 'cuda' but no CUDA device"):
            common.resolve_device("cuda", "value_rl")


def test_the_checkpointer_restores_every_random_state_and_refuses_another_run(tmp_path):
    rng = np.random.default_rng(3)
    saver = common.Checkpointer(tmp_path / "run.pt", {"lr": 0.1}, "test")
    assert saver.load(rng) is None  # no file yet
    with common.seeded(5, torch.device("cpu")):
        saver.save(rng, weights=torch.ones(2))
        expected = rng.random(3), torch.rand(3)
    other_rng = np.random.default_rng(99)
    with common.seeded(7, torch.device("cpu")):
        state = saver.load(other_rng)
        np.testing.assert_array_equal(other_rng.random(3), expected[0])
        assert torch.equal(torch.rand(3), expected[1])
    assert torch.equal(state["weights"], torch.ones(2)) and state["identity"] == {"lr": 0.1}
    with pytest.raises(
        common.CheckpointError,
        match=r"run.pt was written by another configuration \(lr: checkpoint 0.1 "
        r"vs config 0.2\)",
    ):
        common.Checkpointer(tmp_path / "run.pt", {"lr": 0.2}, "test").load(rng)
    assert list(tmp_path.iterdir()) == [tmp_path / "run.pt"]  # no temporary file left behind


def test_files_written_before_the_checkpointer_load_alike(tmp_path):
    """Their numpy and torch states sat at the top level (the offline and online stages' tracked files)."""
    rng = np.random.default_rng(0)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(1)
        legacy = {"numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(), "identity": {}}
        expected = rng.random(), torch.rand(1)
    common.save_atomic(tmp_path / "old.pt", legacy)
    with torch.random.fork_rng(devices=[]):
        common.Checkpointer(tmp_path / "old.pt", {}, "test").load(rng)
        assert (rng.random(), torch.rand(1)) == expected


def test_the_clock_sums_its_parts_and_an_untimed_part_leaves_the_total_unknown():
    clock = common.TrainClock(2.0)
    with clock.running():
        pass
    assert clock.seconds > 2.0
    unknown = common.TrainClock(None)
    with unknown.running():
        pass
    assert unknown.seconds is None


def test_legacy_learning_curves_move_under_one_set_of_keys():
    offline = {"update": [1], "val_update": [1000, 2000], "val_success": [0.1, 0.2], "val_reward": [0.0, 0.1]}
    curve = common.with_validation_curve(offline, "update")["validation"]
    assert curve == {
        "unit": "update",
        "step": [1000, 2000],
        "transitions": [None, None],
        "success_rate": [0.1, 0.2],
        "collision_rate": [None, None],
        "reward": [0.0, 0.1],
    }
    online = {
        "iteration": [1],
        "val_iteration": [0],
        "val_transitions": [0],
        "val_success_rate": [0.5],
        "val_collision_rate": [0.5],
        "val_reward": [0.2],
    }
    converted = common.with_validation_curve(online, "iteration")
    assert converted["iteration"] == [1] and not any(k.startswith("val_") for k in converted)
    assert converted["validation"]["collision_rate"] == [0.5]
    assert common.with_validation_curve(converted, "iteration") == converted


def test_the_tracked_offline_checkpoint_reads_as_a_validation_curve():
    state = torch.load(repo_root() / "data/checkpoints/offline/offline.pt", weights_only=False, map_location="cpu")
    curve = common.with_validation_curve(state["history"], "update")["validation"]
    assert curve["step"] == list(range(1000, 10001, 1000)) and len(curve["success_rate"]) == 10


def test_compact_episodes_rebuild_the_same_episodes_or_say_the_simulator_changed(tmp_path):
    episodes = rollout(
        OrcaPolicy.from_sim(SIM, safety_space=0.02), scenarios.scenario_seed("train", np.arange(3)), SIM, progress=False
    )
    compact = common.compact_episodes(episodes)
    for a, b in zip(common.expand_episodes(compact, SIM, tmp_path / "x.pt"), episodes):
        assert common.episode_digest(a) == common.episode_digest(b)
        np.testing.assert_array_equal(a["observations"], b["observations"])
    with pytest.raises(common.CheckpointError, match="x.pt: the replay memory cannot be rebuilt: 3 of 3") as refused:
        common.expand_episodes(compact, sim_config(human_v_pref=0.8), tmp_path / "x.pt")
    assert "written with numpy's SVML kernels on an AVX-512 CPU" in str(refused.value)


def test_auto_precision_is_bf16_only_where_the_cpu_multiplies_bf16_natively():
    cpu = torch.device("cpu")
    assert common.resolve_precision("fp32", cpu) == "fp32" and common.resolve_precision("bf16", cpu) == "bf16"
    assert common.resolve_precision("auto", cpu) == ("bf16" if common.cpu_multiplies_bf16() else "fp32")
    with common.autocast(cpu, "auto"):
        product = torch.ones(2, 2) @ torch.ones(2, 2)
    assert product.dtype == (torch.bfloat16 if common.cpu_multiplies_bf16() else torch.float32)
