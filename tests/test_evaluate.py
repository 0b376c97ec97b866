"""Evaluation on fixed scenarios: scripted policies give the metrics they must."""

import json

import numpy as np
import pytest

from otofrl_lib import evaluate as ev
from otofrl_lib.config import eval_config, sim_config
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.policies.base import Policy

SMALL = eval_config(n_episodes=40, batch_size=16)


class StandStill(Policy):
    name = "stand-still"

    def act(self, obs):
        return np.zeros((len(obs), 2), dtype=np.float32)


class TowardsNearestHuman(Policy):
    name = "towards-nearest-human"

    def act(self, obs):
        nearest = np.argmin(obs[:, :, 11], axis=1)
        rel = obs[np.arange(len(obs)), nearest, 6:8]  # robot-frame position of that human
        return (rel / np.linalg.norm(rel, axis=1, keepdims=True)).astype(np.float32)


def test_standing_still_times_out_when_humans_avoid_the_robot():
    result = ev.evaluate(StandStill(), sim_config(robot_visible=True), SMALL, progress=False)
    s = result.summary
    assert s["timeout_rate"] == 1.0 and s["success_rate"] == 0.0 and s["collision_rate"] == 0.0
    assert np.isnan(s["navigation_time"])  # no successful episode
    assert np.isnan(s["path_length"])  # measured on successful episodes only
    assert np.all(result.per_episode["length"] == 100)  # truncated at 25 s
    assert s["transitions"] == 40 * 100


def test_driving_at_a_human_collides():
    result = ev.evaluate(TowardsNearestHuman(), sim_config(), SMALL, keep_episodes=True, progress=False)
    assert result.summary["collision_rate"] == 1.0
    # The last reward is the collision penalty; discomfort before it can only lower the return.
    assert all(ep["rewards"][-1] == -0.25 for ep in result.episodes)
    assert np.all(result.per_episode["return"] <= -0.25)


def test_every_method_sees_the_same_scenarios():
    a = ev.evaluate(
        OrcaPolicy.from_sim(sim_config(), safety_space=0.02), sim_config(), SMALL, keep_episodes=True, progress=False
    )
    b = ev.evaluate(
        StandStill(), sim_config(), eval_config(n_episodes=40, batch_size=40), keep_episodes=True, progress=False
    )
    np.testing.assert_array_equal(a.scenario_seeds, b.scenario_seeds)
    for x, y in zip(a.episodes, b.episodes):
        np.testing.assert_array_equal(x["observations"][0], y["observations"][0])


def test_efficiency_and_metrics_file(tmp_path):
    assert ev.sampling_efficiency(0.9, 500_000) == pytest.approx(0.18)
    with pytest.raises(ValueError, match="transitions consumed"):
        ev.sampling_efficiency(0.9, 0)
    result = ev.evaluate(
        OrcaPolicy.from_sim(sim_config(), safety_space=0.02),
        sim_config(),
        SMALL,
        transitions_consumed=200_000,
        progress=False,
    )
    assert result.summary["efficiency"] == pytest.approx(result.summary["reward"] / 2)
    path = ev.write_metrics(tmp_path / "orca.json", result)
    written = json.loads(path.read_text())
    assert written["method"] == "ORCA" and written["summary"] == json.loads(json.dumps(result.summary))
    assert len(written["per_episode"]["return"]) == 40


def test_bad_evaluation_parameters_name_the_key():
    with pytest.raises(ValueError, match="evaluation.split"):
        eval_config(split="holdout")
    with pytest.raises(ValueError, match="evaluation.n_episodes"):
        eval_config(n_episodes=0)
