"""Batched rollouts, and episodes rebuilt from their scenario seeds and recorded actions."""

import numpy as np
import pytest

from otofrl_lib.config import sim_config
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.policies.recorded import RecordedActions
from otofrl_lib.rollout import replay_actions, rollout
from otofrl_lib.sim import scenarios

SIM = sim_config()


def assert_same_episodes(got, want):
    assert len(got) == len(want)
    for a, b in zip(got, want):
        assert a["seed"] == b["seed"]
        for key in ("observations", "actions", "rewards", "terminations", "truncations"):
            np.testing.assert_array_equal(a[key], b[key])
        for key in b["infos"]:
            np.testing.assert_array_equal(a["infos"][key], b["infos"][key])


def test_recorded_actions_rebuild_the_episodes_bit_for_bit():
    seeds = scenarios.scenario_seed("train", np.arange(24))
    played = rollout(
        OrcaPolicy.from_sim(SIM, safety_space=0.02), seeds, SIM, batch_size=10, progress=False
    )  # slots refilled
    assert len({len(ep["actions"]) for ep in played}) > 1  # episodes of different lengths
    # Another grouping and other array lengths: nothing may depend on the batch an episode ran in.
    rebuilt = replay_actions(seeds, [ep["actions"] for ep in played], SIM, chunk=7)
    assert_same_episodes(rebuilt, played)


def test_other_actions_give_another_episode():
    seeds = scenarios.scenario_seed("train", np.arange(2))
    played = rollout(OrcaPolicy.from_sim(SIM, safety_space=0.02), seeds, SIM, progress=False)
    nudged = [ep["actions"] + np.float32(0.05) for ep in played]
    rebuilt = replay_actions(seeds, nudged, SIM)
    assert not np.array_equal(rebuilt[0]["observations"], played[0]["observations"])


def test_recorded_actions_refuse_a_refill_and_a_wrong_batch():
    policy = RecordedActions([np.zeros((3, 2), np.float32), np.ones((1, 2), np.float32)])
    policy.reset(np.array([True, True]))
    np.testing.assert_array_equal(policy.act(np.zeros((2, 5, 13))), [[0, 0], [1, 1]])
    policy.record(np.zeros(2), np.array([False, True]))
    np.testing.assert_array_equal(policy.act(np.zeros((2, 5, 13))), [[0, 0], [0, 0]])  # ran out: stands still
    with pytest.raises(ValueError, match="refilled"):
        policy.reset(np.array([False, True]))
    with pytest.raises(ValueError, match="3 observations for 2 recorded episodes"):
        policy.act(np.zeros((3, 5, 13)))
    with pytest.raises(ValueError, match="3 scenario seeds given with 2 action sequences"):
        replay_actions(np.arange(3), [np.zeros((1, 2))] * 2, SIM)
