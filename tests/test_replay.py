"""The hybrid replay D_h: priorities, proportional and uniform sampling, the blend, D_o's capacity."""

import numpy as np
import pytest

from otofrl_lib.data import minari_store
from otofrl_lib.data.windows import TrajectoryWindows, returns_to_go
from otofrl_lib.replay import OFFLINE, ONLINE, EpisodeSource, HybridReplay, OnlineBuffer, PriorityWeights

CONTEXT, GAMMA, HORIZON = 3, 0.9, 12
UNIFORM = PriorityWeights(0.0, 0.0, 0.0)


def episode(rewards, seed=0):
    """A minimal stored episode with the given rewards (observations tag the step index)."""
    t = len(rewards)
    obs = np.zeros((t + 1, 2, 13), np.float32)
    obs[:, 0, 0] = np.arange(t + 1)
    return {
        "observations": obs,
        "actions": np.zeros((t, 2), np.float32),
        "rewards": np.asarray(rewards, float),
        "terminations": np.eye(1, t, t - 1, dtype=bool)[0],
        "truncations": np.zeros(t, bool),
        "infos": {},
        "seed": seed,
    }


def source(episodes, errors=None):
    padded = minari_store.pad_episodes(episodes, max_len=HORIZON)
    errors = np.ones(len(episodes)) if errors is None else np.asarray(errors, float)
    return EpisodeSource(TrajectoryWindows(padded, CONTEXT, GAMMA), errors)


# success (ends on +1), collision (ends on -0.25), a discomfort step then timeout-like zeros
EPISODES = [episode([0, 0, 1.0]), episode([0, -0.25]), episode([0, -0.05, 0, 0, 0, 0]), episode([0, 0, 0, 0.5 + 0.5])]


def test_priority_terms_on_a_hand_built_source():
    s = source(EPISODES, errors=[1.0, 3.0, 0.0, 0.0])
    np.testing.assert_array_equal(s.success, [True, False, False, True])
    np.testing.assert_allclose(s.risk, [0, 1 / 2, 1 / 6, 0])
    g0 = np.array([0.81, -0.225, -0.045, 0.729])  # discounted returns at gamma = 0.9
    np.testing.assert_allclose(s.returns, g0, atol=1e-6)
    p = s.priorities(PriorityWeights(return_=2.0, risk=3.0, error=0.5))
    expected = 1 + 2.0 * np.array([1, 0, 0, 0.729 / 0.81]) + 3.0 * s.risk + 0.5 * np.array([1, 3, 0, 0])
    np.testing.assert_allclose(p, expected, rtol=1e-6)


def test_sampling_draws_in_proportion_to_length_times_priority():
    s = source(EPISODES, errors=[1.0, 3.0, 0.0, 0.0])
    weights = PriorityWeights(return_=2.0, risk=3.0, error=0.5)
    replay = HybridReplay(s, OnlineBuffer(100, CONTEXT, GAMMA, HORIZON), 0.5, weights)
    n = 40_000
    _, picks = replay.sample(n, np.random.default_rng(0))
    expected = s.windows.lengths * s.priorities(weights)
    expected = expected / expected.sum()
    counts = np.bincount(picks.episode, minlength=len(EPISODES))
    # Each count is binomial: 5 standard deviations is a test that fails on a wrong rule, not by chance.
    assert np.all(np.abs(counts - n * expected) < 5 * np.sqrt(n * expected * (1 - expected)))
    assert not np.allclose(expected, s.windows.lengths / s.windows.lengths.sum(), atol=0.02)  # not uniform


def test_zero_weights_sample_transitions_uniformly():
    s = source(EPISODES, errors=[1.0, 3.0, 0.0, 0.0])
    replay = HybridReplay(s, OnlineBuffer(100, CONTEXT, GAMMA, HORIZON), 0.5, UNIFORM)
    n = 30_000
    batch, picks = replay.sample(n, np.random.default_rng(1))
    step = batch["timesteps"][:, -1]
    flat = np.cumsum(np.r_[0, s.windows.lengths[:-1]])[picks.episode] + step  # transition index
    total = int(s.windows.lengths.sum())
    counts = np.bincount(flat, minlength=total)
    p = 1 / total
    assert np.all(np.abs(counts - n * p) < 5 * np.sqrt(n * p * (1 - p)))
    assert np.all(step < s.windows.lengths[picks.episode])  # windows end at real steps


def test_blend_follows_the_online_fraction_once_online_data_exists():
    online = OnlineBuffer(100, CONTEXT, GAMMA, HORIZON)
    replay = HybridReplay(source(EPISODES), online, 0.25, UNIFORM)
    assert replay.split(64) == (64, 0)  # nothing online yet: all offline
    online.add([episode([0, 1.0], seed=7)], np.ones(1))
    assert replay.split(64) == (48, 16)
    _, picks = replay.sample(64, np.random.default_rng(0))
    assert np.count_nonzero(picks.source == ONLINE) == 16 and np.count_nonzero(picks.source == OFFLINE) == 48
    only_online = HybridReplay(None, online, 1.0, UNIFORM)
    assert only_online.split(10) == (0, 10)
    with pytest.raises(ValueError, match="online_fraction = 1"):
        HybridReplay(None, online, 0.5, UNIFORM)
    with pytest.raises(ValueError, match="online_fraction"):
        HybridReplay(source(EPISODES), online, 1.5, UNIFORM)


def test_online_buffer_keeps_the_newest_whole_episodes_within_capacity():
    online = OnlineBuffer(10, CONTEXT, GAMMA, HORIZON)
    lengths = [4, 3, 5, 2, 6]
    for i, t in enumerate(lengths):
        online.add([episode([0.0] * t, seed=i)], np.ones(1))
        assert online.n_transitions <= 10
        kept = [ep["seed"] for ep in online.episodes]
        assert kept[-1] == i and sum(lengths[j] for j in kept) == online.n_transitions
        # FIFO: the kept ones are the newest, and one more (older) would not have fitted.
        assert kept == list(range(kept[0], i + 1))
        if kept[0] > 0:
            assert online.n_transitions + lengths[kept[0] - 1] > 10
    assert online.source.windows.n_transitions == online.n_transitions
    with pytest.raises(ValueError, match="exceeds the capacity"):
        online.add([episode([0.0] * 11)], np.ones(1))


def test_hindsight_returns_are_the_rewards_to_go_of_the_stored_rewards():
    online = OnlineBuffer(100, CONTEXT, GAMMA, HORIZON)
    rewards = [[0.0, -0.05, 0.0, 1.0], [0.0, -0.25]]
    online.add([episode(r, seed=i) for i, r in enumerate(rewards)], np.ones(2))
    w = online.source.windows
    for e, r in enumerate(rewards):
        expected = [sum(GAMMA**k * x for k, x in enumerate(r[t:])) for t in range(len(r))]
        np.testing.assert_allclose(w.returns_to_go[e, : len(r)], expected, rtol=1e-6)
    np.testing.assert_allclose(w.returns_to_go, returns_to_go(w.rewards, w.mask, GAMMA), rtol=1e-6)


def test_errors_refresh_priorities_and_survive_rebuilds():
    online = OnlineBuffer(100, CONTEXT, GAMMA, HORIZON)
    replay = HybridReplay(source(EPISODES), online, 0.5, PriorityWeights(0.0, 0.0, 1.0))
    online.add([episode([0, 1.0], seed=1), episode([0, 0, 1.0], seed=2)], np.full(2, replay.largest_error()))
    batch, picks = replay.sample(8, np.random.default_rng(0))
    errors = np.arange(8, dtype=float) + 5.0
    replay.update_errors(picks, errors)
    last = {}
    for tag, ep, err in zip(picks.source, picks.episode, errors):
        last[(tag, ep)] = err  # the latest write wins
    for (tag, ep), err in last.items():
        part = replay.offline if tag == OFFLINE else online.source
        assert part.errors[ep] == err
    assert replay.largest_error() == max(last.values())
    online.add([episode([0, 0, 0], seed=3)], np.full(1, replay.largest_error()))  # rebuild
    for (tag, ep), err in last.items():
        if tag == ONLINE:
            assert online.source.errors[ep] == err
    assert online.source.errors[-1] == max(last.values())  # novel: the largest error known


def test_state_dict_round_trip_and_a_foreign_offline_part_is_refused():
    replay = HybridReplay(source(EPISODES), OnlineBuffer(10, CONTEXT, GAMMA, HORIZON), 0.5, UNIFORM)
    replay.online.add(EPISODES[:2], np.array([2.0, 4.0]))
    _, picks = replay.sample(8, np.random.default_rng(0))
    replay.update_errors(picks, np.arange(8.0))
    state = replay.state_dict()
    copy = HybridReplay(source(EPISODES), OnlineBuffer(10, CONTEXT, GAMMA, HORIZON), 0.5, UNIFORM)
    copy.load_state_dict(state)
    np.testing.assert_array_equal(copy.offline.errors, replay.offline.errors)
    np.testing.assert_array_equal(copy.online.source.errors, replay.online.source.errors)
    assert copy.online.n_transitions == replay.online.n_transitions == 5
    assert [ep["seed"] for ep in copy.online.episodes] == [ep["seed"] for ep in replay.online.episodes]
    smaller = HybridReplay(source(EPISODES[:3]), OnlineBuffer(10, CONTEXT, GAMMA, HORIZON), 0.5, UNIFORM)
    with pytest.raises(ValueError, match=r"offline part \(4 episodes\) is not this replay's \(3 episodes\)"):
        smaller.load_state_dict(state)
    tight = HybridReplay(source(EPISODES), OnlineBuffer(4, CONTEXT, GAMMA, HORIZON), 0.5, UNIFORM)
    with pytest.raises(ValueError, match="5 transitions exceeds the capacity 4"):
        tight.load_state_dict(state)
