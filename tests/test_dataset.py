"""The offline dataset: determinism on disk, loading errors, and its statistics."""

import json

import nbformat
import numpy as np
import pytest

from otofrl_lib.config import dataset_config, sim_config
from otofrl_lib.data import dataset, minari_store, stats
from otofrl_lib.paths import repo_root
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.sim.crowd import COLLISION, SUCCESS, TIMEOUT

SIM = sim_config()
SMALL = dataset_config(n_episodes=12, batch_size=5)


def _files(path):
    return {p.relative_to(path): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def test_same_config_gives_byte_identical_dataset(tmp_path):
    first = dataset.write(dataset.collect(SIM, SMALL, progress=False), SIM, SMALL, tmp_path / "a")
    # A different batch size must not change a single episode.
    other_batch = dataset_config(n_episodes=12, batch_size=12)
    second = dataset.write(dataset.collect(SIM, other_batch, progress=False), SIM, other_batch, tmp_path / "b")
    assert _files(first) == _files(second)
    assert len(_files(first)) >= 2


def test_dataset_round_trip_keeps_seeds_and_world_infos(tmp_path):
    episodes = dataset.collect(SIM, SMALL, progress=False)
    dataset.write(episodes, SIM, SMALL, tmp_path)
    loaded = dataset.load(SMALL.dataset_id, tmp_path)
    assert [e["seed"] for e in loaded] == list(range(12))  # training scenarios 0..11
    for a, b in zip(episodes, loaded):
        np.testing.assert_array_equal(a["observations"], b["observations"])
        np.testing.assert_array_equal(a["infos"]["human_positions"], b["infos"]["human_positions"])
        assert b["observations"].shape == (len(b["actions"]) + 1, SIM.n_humans, 13)


def test_every_recorded_action_is_the_orca_policy_on_the_recorded_observation():
    # The behaviour policy is a deterministic function of the observation: given s_t the
    # dataset holds exactly one action, whatever the episode's return (README, on the DT).
    episodes = dataset.collect(SIM, SMALL, progress=False)
    observations = np.concatenate([ep["observations"][:-1] for ep in episodes])
    actions = np.concatenate([ep["actions"] for ep in episodes])
    np.testing.assert_array_equal(OrcaPolicy.from_sim(SIM, safety_space=SMALL.safety_space).act(observations), actions)


def test_different_first_scenario_gives_different_episodes():
    a = dataset.collect(SIM, dataset_config(n_episodes=3, batch_size=3), progress=False)
    b = dataset.collect(SIM, dataset_config(n_episodes=3, batch_size=3, first_scenario=3), progress=False)
    assert all(not np.array_equal(x["observations"][0], y["observations"][0]) for x, y in zip(a, b))


def test_missing_and_truncated_dataset_name_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        dataset.load(SMALL.dataset_id, tmp_path)
    path = dataset.write(dataset.collect(SIM, SMALL, progress=False), SIM, SMALL, tmp_path)
    data_file = path / "data" / "main_data.hdf5"
    data_file.write_bytes(data_file.read_bytes()[: data_file.stat().st_size // 2])
    with pytest.raises(minari_store.DatasetError, match="main_data.hdf5"):
        dataset.load(SMALL.dataset_id, tmp_path)


def test_bad_dataset_parameters_name_the_key():
    with pytest.raises(ValueError, match="dataset.n_episodes"):
        dataset_config(n_episodes=0)
    with pytest.raises(ValueError, match="dataset.safety_space"):
        dataset_config(safety_space=-0.1)


def _episode(rewards, event):
    n = len(rewards)
    return {
        "rewards": np.asarray(rewards, dtype=float),
        "infos": {
            "min_distance": np.full(n + 1, 0.5),
            "robot_position": np.zeros((n + 1, 2)),
            "event": np.array([0] * n + [event]),
        },
    }


def test_statistics_on_hand_built_episodes():
    eps = [_episode([0.0, 0.0, 1.0], SUCCESS), _episode([-0.25], COLLISION), _episode([0.0] * 4, TIMEOUT)]
    eps[0]["infos"]["min_distance"][1] = 0.1  # one discomfort step
    eps[0]["infos"]["robot_position"][:, 1] = [0.0, 0.25, 0.5, 0.75]
    summary = stats.summarize(stats.episode_metrics(eps, SIM))
    assert summary["success_rate"] == summary["collision_rate"] == summary["timeout_rate"] == pytest.approx(1 / 3)
    assert summary["navigation_time"] == pytest.approx(0.75)  # successful episodes only
    assert summary["reward"] == pytest.approx(0.75 / 3)
    # CrowdNav: sum_t gamma^(t * dt * v_pref) r_t, t from 0.
    assert summary["discounted_return"] == pytest.approx((0.99**0.5 - 0.25) / 3)
    assert summary["discomfort_frequency"] == pytest.approx(1 / 8)
    assert summary["path_length"] == pytest.approx(0.75)
    assert summary["transitions"] == 8


def test_notebooks_are_stripped_and_parameterised():
    for path in sorted((repo_root() / "notebooks").glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        code = [c for c in nb.cells if c.cell_type == "code"]
        assert not any(c.outputs or c.execution_count for c in code), f"{path.name} has stored outputs"
        assert any("parameters" in c.metadata.get("tags", []) for c in code), f"{path.name}: no parameters cell"


def test_metrics_json_is_plain_json(tmp_path):
    from otofrl_lib.io import write_json_atomic

    target = write_json_atomic(tmp_path / "m.json", {"sim": SIM, "x": np.float64(1.5)})
    assert json.loads(target.read_text())["sim"]["n_humans"] == 5
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]
