"""The benchmark's datasets: behaviour policies, collection by transitions, shares, cards, determinism."""

import json

import numpy as np
import pytest
import yaml

from otofrl_lib import methods
from otofrl_lib.benchmark import datasets
from otofrl_lib.config import DatasetVariantConfig, Params, dataset_config, dataset_variants, sim_config
from otofrl_lib.data import dataset as paper_dataset
from otofrl_lib.paths import minari_root
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.policies.noisy import GaussianNoise
from otofrl_lib.policies.value import holonomic_actions
from otofrl_lib.rollout import replay_actions
from otofrl_lib.sim.crowd import clip_norm

SIM = sim_config()
NOISY = DatasetVariantConfig(action_noise=0.1, transitions=300, batch_size=8, dataset_id="test/noisy-v0")
MIXED = DatasetVariantConfig(safety_spaces=(0.02, 0.15), transitions=301, batch_size=8, dataset_id="test/mixed-v0")


def _observations(n=64):
    episodes = paper_dataset.collect(SIM, dataset_config(n_episodes=4, batch_size=4), progress=False)
    return np.concatenate([ep["observations"][:-1] for ep in episodes])[:n]


def test_noise_is_gaussian_around_the_base_and_the_recorded_action_is_the_executed_one():
    obs = np.repeat(_observations(8), 500, axis=0)
    base = OrcaPolicy.from_sim(SIM, safety_space=0.02)
    noisy = GaussianNoise(base, 0.1, SIM.v_max, np.random.default_rng(0)).act(obs)
    assert noisy.dtype == np.float32 and np.abs(noisy).max() <= SIM.v_max
    np.testing.assert_allclose(clip_norm(noisy.astype(np.float64), SIM.v_max), noisy, atol=1e-6)  # the sim's clip: none
    inside = np.linalg.norm(base.act(obs), axis=1) < 0.8  # far from the bounds the noise is not clipped
    deviation = (noisy - base.act(obs))[inside]
    assert abs(deviation.mean()) < 0.01 and abs(deviation.std() - 0.1) < 0.01
    np.testing.assert_array_equal(GaussianNoise(base, 0.0, SIM.v_max, np.random.default_rng(0)).act(obs), base.act(obs))
    with pytest.raises(ValueError, match="sigma = -0.1"):
        GaussianNoise(base, -0.1, SIM.v_max, np.random.default_rng(0))


def test_shares_split_the_transitions_equally():
    assert datasets.share_sizes(MIXED) == [(0.02, 151), (0.15, 150)]
    assert datasets.share_sizes(NOISY) == [(0.02, 300)]


def test_collection_stops_at_the_first_episode_reaching_the_transitions():
    policy = OrcaPolicy.from_sim(SIM, safety_space=0.02)
    episodes = datasets.collect_transitions(policy, 5, 250, SIM, batch_size=4, progress=False)
    lengths = [len(ep["actions"]) for ep in episodes]
    assert sum(lengths) >= 250 > sum(lengths[:-1])
    assert [ep["seed"] for ep in episodes] == list(range(5, 5 + len(episodes)))  # consecutive training scenarios


def test_noisy_dataset_is_deterministic_and_replays_from_its_recorded_actions(tmp_path):
    first, shares = datasets.collect(NOISY, SIM, progress=False)
    again, _ = datasets.collect(NOISY, SIM, progress=False)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a["actions"], b["actions"])
    # The recorded actions, executed again, give the recorded episode: what was recorded was executed.
    replayed = replay_actions([ep["seed"] for ep in first], [ep["actions"] for ep in first], SIM)
    for a, b in zip(first, replayed, strict=True):
        np.testing.assert_allclose(a["observations"], b["observations"], atol=1e-5)
    orca = OrcaPolicy.from_sim(SIM, safety_space=0.02)
    assert not np.allclose(orca.act(first[0]["observations"][:-1]), first[0]["actions"])  # noise was added
    assert shares == [
        {
            "behaviour": "ORCA (safety 0.02 m) + N(0, 0.1)",
            "safety_space": 0.02,
            "first_episode": 0,
            "episodes": len(first),
        }
    ]
    path_a = datasets.write(first, NOISY, shares, SIM, tmp_path / "a")
    path_b = datasets.write(again, NOISY, shares, SIM, tmp_path / "b")
    files = lambda p: {f.relative_to(p): f.read_bytes() for f in sorted(p.rglob("*")) if f.is_file()}  # noqa: E731
    assert files(path_a) == files(path_b)


def test_mixed_shares_play_disjoint_scenarios_with_their_safety_spaces():
    episodes, shares = datasets.collect(MIXED, SIM, progress=False)
    assert [s["safety_space"] for s in shares] == [0.02, 0.15]
    assert shares[1]["first_episode"] == shares[0]["episodes"]
    seeds = [ep["seed"] for ep in episodes]
    assert seeds == list(range(MIXED.first_scenario, MIXED.first_scenario + len(episodes)))
    second = episodes[shares[1]["first_episode"]]
    np.testing.assert_array_equal(
        OrcaPolicy.from_sim(SIM, safety_space=0.15).act(second["observations"][:-1]), second["actions"]
    )
    card = datasets.card(MIXED, episodes, shares, SIM)
    assert sum(s["table1"]["transitions"] for s in card["shares"]) == card["table1"]["transitions"] >= 301
    table = datasets.card_markdown(card)
    assert table.count("\n") == 2 + 3 and "whole dataset" in table


def test_sarl_behaviour_explores_among_its_actions():
    sarl = methods.load_policy("SARL")
    variant = DatasetVariantConfig(behaviour="sarl", epsilon=1.0)
    policy = datasets.behaviour(variant, SIM, 0.02, np.random.default_rng(0), sarl)
    actions = policy.act(_observations(200))
    grid = holonomic_actions(SIM.robot_v_pref).astype(np.float32)
    assert all((np.abs(grid - a).max(axis=1) < 1e-6).any() for a in actions)
    greedy = datasets.behaviour(DatasetVariantConfig(behaviour="sarl"), SIM, 0.02, np.random.default_rng(0), sarl)
    assert (np.abs(actions - greedy.act(_observations(200))).max(axis=1) > 0).mean() > 0.5  # uniform, not greedy
    with pytest.raises(ValueError, match="needs the trained SARL policy"):
        datasets.behaviour(variant, SIM, 0.02, np.random.default_rng(0), OrcaPolicy())


def test_build_reads_the_paper_dataset_and_refuses_unknown_names(tmp_path):
    small = {"n_episodes": 6, "batch_size": 6}
    ds = dataset_config(small)
    paper_dataset.write(paper_dataset.collect(SIM, ds, progress=False), SIM, ds, minari_root(tmp_path))
    episodes, card = datasets.build(datasets.PAPER, Params.of(dataset=small), tmp_path)
    assert len(episodes) == 6 and card["shares"][0]["behaviour"] == "ORCA (safety 0.02 m)"
    with pytest.raises(ValueError, match="unknown benchmark dataset 'orca-typo'; known: orca, orca-noisy"):
        datasets.build("orca-typo", Params.of(datasets={"orca-noisy": {}}), tmp_path)
    variant = {"orca-noisy": {"action_noise": 0.1, "transitions": 120, "batch_size": 8, "dataset_id": "test/noisy-v1"}}
    episodes, card = datasets.build("orca-noisy", Params.of(datasets=variant), tmp_path)
    assert card["config"] == dataset_variants(variant)["orca-noisy"] and card["table1"]["transitions"] >= 120


def test_the_stored_dataset_is_read_back_while_its_settings_hold_and_collected_again_when_they_change(tmp_path):
    """The ``benchmark_dataset`` stage's command stores a dataset and its card; the screening's ``build`` reads it."""
    variant = {"orca-noisy": {"action_noise": 0.1, "transitions": 60, "batch_size": 4, "dataset_id": "test/noisy-v2"}}
    params_file = tmp_path / "params.yaml"
    params_file.write_text(yaml.safe_dump({"datasets": variant}))
    printed = datasets.main(["orca-noisy", "--params", str(params_file), "--root", str(tmp_path)])
    card_file = datasets.card_path(dataset_variants(variant)["orca-noisy"], tmp_path)
    stored = json.loads(card_file.read_text())
    assert stored["card"] == json.loads(json.dumps(printed, default=vars)) and stored["settings"]["sim"] == vars(SIM)
    files = {f: f.stat().st_mtime_ns for f in minari_root(tmp_path).rglob("*") if f.is_file()}
    episodes, card = datasets.build("orca-noisy", Params.of(datasets=variant), tmp_path)
    assert card == stored["card"] and sum(len(ep["actions"]) for ep in episodes) == card["table1"]["transitions"]
    assert {f: f.stat().st_mtime_ns for f in files} == files  # read, not collected again
    variant["orca-noisy"]["action_noise"] = 0.2
    _, card = datasets.build("orca-noisy", Params.of(datasets=variant), tmp_path)
    assert card["config"].action_noise == 0.2
    assert json.loads(card_file.read_text())["settings"]["dataset"]["action_noise"] == 0.2


def test_the_command_names_an_unknown_dataset_and_a_missing_params_file(tmp_path, capsys):
    for argv, words in [
        (["orca-typo", "--params", "params.yaml"], "unknown benchmark dataset 'orca-typo'"),
        (["orca-noisy", "--params", str(tmp_path / "none.yaml")], "params file not found"),
    ]:
        with pytest.raises(SystemExit) as exited:
            datasets.main(argv)
        assert exited.value.code == 2 and words in capsys.readouterr().err
