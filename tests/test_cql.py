"""Continuous CQL: shapes, dataset transitions, the conservative penalty, the Lagrangian, targets, a run."""

import dataclasses

import numpy as np
import pytest
import torch

from otofrl_lib.config import ConfigError, cql_config, dataset_config, eval_config, sim_config
from otofrl_lib.data import dataset
from otofrl_lib.data.transitions import flat_transitions
from otofrl_lib.evaluate import evaluate
from otofrl_lib.models.actors import TanhGaussianActor
from otofrl_lib.models.critics import TwinQ
from otofrl_lib.train import cql
from otofrl_lib.train.common import CheckpointError

SIM = sim_config()
TINY = cql_config(updates=4, batch_size=16, hidden=32, layers=2, cql_samples=4, bc_updates=2, device="cpu")


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def test_networks_have_the_documented_shapes():
    actor, critic = TanhGaussianActor(65, 2, 32, 3, 1.0), TwinQ(65, 2, 32, 3)
    states = torch.randn(7, 65)
    draw, log_prob = actor(states).rsample_with_log_prob()
    assert draw.shape == (7, 2) and log_prob.shape == (7,) and bool((draw.abs() <= 1.0).all())
    assert critic(states, draw).shape == (2, 7)
    assert sum(isinstance(m, torch.nn.Linear) for m in actor.net) == 4  # 3 hidden layers + output


def test_transitions_pair_each_state_with_its_successor(episodes):
    data = flat_transitions(episodes)
    total = sum(len(ep["actions"]) for ep in episodes)
    assert all(len(v) == total for v in data.values())
    first = episodes[0]
    t = len(first["actions"])
    np.testing.assert_array_equal(data["next_states"][: t - 1], data["states"][1:t])
    np.testing.assert_array_equal(data["next_states"][t - 1], first["observations"][-1].ravel())
    assert data["terminated"].sum() == sum(ep["terminations"].sum() for ep in episodes)


def synthetic(n=256, seed=0):
    """Random states, every dataset action near (0.5, 0), zero reward, episodes that end."""
    g = np.random.default_rng(seed)
    states = g.normal(size=(n, 6)).astype(np.float32)
    actions = np.column_stack([0.5 + 0.05 * g.normal(size=n), 0.05 * g.normal(size=n)]).astype(np.float32)
    return {
        "states": states,
        "actions": actions,
        "rewards": np.zeros(n, np.float32),
        "next_states": states,
        "terminated": np.ones(n, np.float32),
    }


def q_gap(learner, data):
    """Mean Q on the dataset actions minus mean Q on actions far from them (out of distribution)."""
    s = torch.as_tensor(data["states"])
    with torch.no_grad():
        q_data = learner.critic(s, torch.as_tensor(data["actions"])).mean()
        q_ood = learner.critic(s, torch.tensor([-0.8, 0.8]).expand(len(s), 2)).mean()
    return float(q_data - q_ood)


def test_the_penalty_lowers_q_on_out_of_distribution_actions():
    data = synthetic()
    base = dict(updates=300, batch_size=64, hidden=32, layers=2, cql_samples=4, bc_updates=300, device="cpu")
    conservative = cql.train_cql(data, SIM, cql_config(cql_alpha=5.0, **base), progress=False).model
    plain = cql.train_cql(data, SIM, cql_config(cql_alpha=0.0, **base), progress=False).model
    # With zero rewards and terminal transitions, plain SAC's Q fits 0 everywhere; CQL's
    # penalty must open a gap in favour of the dataset actions.
    assert q_gap(conservative, data) > 0.5
    assert q_gap(conservative, data) > q_gap(plain, data) + 0.5


def test_lagrangian_weight_follows_the_penalty_against_the_gap():
    data = {k: torch.as_tensor(v[:32]) for k, v in synthetic().items()}
    for gap, direction in ((-100.0, 1), (100.0, -1)):
        torch.manual_seed(0)
        learner = cql.CQL(
            cql_config(
                lagrange=True, target_action_gap=gap, hidden=16, layers=1, cql_samples=2, dual_learning_rate=0.1
            ),
            6,
            2,
            1.0,
            torch.device("cpu"),
        )
        before = float(learner.log_alpha.detach())
        learner.update(data)
        step = float(learner.log_alpha.detach()) - before
        assert step * direction == pytest.approx(0.1, rel=1e-3)  # Adam's first step: the dual's rate, signed


def test_the_backup_action_is_a_draw_of_pi_or_its_squashed_mean():
    data = {k: torch.as_tensor(v[:32]) for k, v in synthetic().items()} | {"terminated": torch.zeros(32)}
    for backup, random in (("sampled", True), ("mean", False)):
        torch.manual_seed(0)
        learner = cql.CQL(cql_config(hidden=16, layers=1, backup_action=backup), 6, 2, 1.0, torch.device("cpu"))
        first, second = learner.bellman_target(data), learner.bellman_target(data)
        assert (not torch.equal(first, second)) == random
    next_q = learner.target(data["next_states"], learner.actor(data["next_states"]).mode()).min(0).values
    torch.testing.assert_close(first, 0.99 * next_q)  # zero rewards, no episode ends
    with pytest.raises(ConfigError, match=r"cql.backup_action = 'max'.*allowed one of \['sampled', 'mean'\]"):
        cql_config(backup_action="max")


def test_targets_move_by_polyak_averaging():
    data = {k: torch.as_tensor(v[:32]) for k, v in synthetic().items()}
    torch.manual_seed(0)
    learner = cql.CQL(cql_config(hidden=16, layers=1, cql_samples=2, tau=0.25), 6, 2, 1.0, torch.device("cpu"))
    old_target = [p.clone() for p in learner.target.parameters()]
    learner.update(data)
    for new, old, online in zip(learner.target.parameters(), old_target, learner.critic.parameters()):
        torch.testing.assert_close(new, 0.75 * old + 0.25 * online)


def test_a_short_run_is_deterministic_and_yields_a_policy(episodes):
    data = flat_transitions(episodes)
    val = eval_config(split="val", n_episodes=3, batch_size=3)
    run = cql.train_cql(data, SIM, TINY, validation=val, progress=False)
    first, history, second = run.model, run.history, cql.train_cql(data, SIM, TINY, progress=False).model
    assert history["validation"]["step"] == [TINY.updates] and len(history["critic_loss"]) == TINY.updates
    assert run.transitions == len(data["states"]) and run.seconds > 0
    for a, b in zip(first.actor.parameters(), second.actor.parameters()):
        assert torch.equal(a, b)
    result = evaluate(first.policy(), SIM, eval_config(n_episodes=2, batch_size=2), progress=False)
    assert result.method == "CQL" and result.summary["episodes"] == 2
    with pytest.raises(KeyError, match="next_states"):
        cql.train_cql({"states": data["states"]}, SIM, TINY, progress=False)


def test_an_interrupted_run_resumes_to_the_same_weights_and_history(tmp_path, episodes):
    data = flat_transitions(episodes)
    cfg = cql_config(
        updates=6,
        batch_size=16,
        hidden=16,
        layers=1,
        cql_samples=2,
        bc_updates=2,
        checkpoint_every=2,
        eval_every=3,
        eval_episodes=2,
        device="cpu",
    )
    val = eval_config(split="val", n_episodes=2, batch_size=2)
    straight = cql.train_cql(data, SIM, cfg, validation=val, progress=False)
    path = tmp_path / "cql.pt"
    interrupted = cql.train_cql(data, SIM, cfg, checkpoint=path, validation=val, stop_after=3, progress=False)
    assert torch.load(path, weights_only=False)["learner"]["updates"] == 3
    resumed = cql.train_cql(data, SIM, cfg, checkpoint=path, validation=val, progress=False)
    assert resumed.model.updates == 6 and resumed.history == straight.history
    assert resumed.seconds > interrupted.seconds  # the clock sums the parts
    straight, resumed = straight.model, resumed.model
    for name in ("actor", "critic", "target"):
        for a, b in zip(getattr(straight, name).parameters(), getattr(resumed, name).parameters()):
            assert torch.equal(a, b), name
    assert torch.equal(straight.log_temperature, resumed.log_temperature)


def test_a_foreign_or_corrupt_checkpoint_is_refused(tmp_path, episodes):
    data = flat_transitions(episodes)
    cfg = cql_config(updates=2, batch_size=16, hidden=16, layers=1, cql_samples=2, bc_updates=1, device="cpu")
    path = tmp_path / "cql.pt"
    cql.train_cql(data, SIM, cfg, checkpoint=path, progress=False)
    with pytest.raises(CheckpointError, match="cql_alpha: checkpoint 5.0 vs config 1.0"):
        cql.train_cql(data, SIM, cql_config(dataclasses.asdict(cfg), cql_alpha=1.0), checkpoint=path, progress=False)
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable CQL checkpoint"):
        cql.train_cql(data, SIM, cfg, checkpoint=path, progress=False)


def test_every_network_reads_states_standardised_by_the_data(episodes):
    data = flat_transitions(episodes)
    learner = cql.train_cql(data, SIM, TINY, progress=False).model
    mean, std = data["states"].mean(0, dtype=np.float64), data["states"].std(0, dtype=np.float64)
    constant = std < 1e-6  # radii and v_pref: centred only
    for network in (learner.actor, learner.critic, learner.target):
        np.testing.assert_allclose(network.standardize.mean.numpy(), mean, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(network.standardize.std.numpy()[~constant], std[~constant], rtol=1e-5)
        assert np.all(network.standardize.std.numpy()[constant] == 1.0)
    # A critic with the statistics equals one without them fed pre-standardised states.
    s, a = torch.as_tensor(data["states"][:5]), torch.as_tensor(data["actions"][:5])
    plain = TwinQ(s.shape[1], 2, TINY.hidden, TINY.layers)
    plain.critics.load_state_dict(learner.critic.critics.state_dict())
    torch.testing.assert_close(
        plain((s - learner.critic.standardize.mean) / learner.critic.standardize.std, a), learner.critic(s, a)
    )
    raw = cql.train_cql(data, SIM, cql_config(dataclasses.asdict(TINY), standardize_states=False), progress=False).model
    assert bool((raw.actor.standardize.std == 1).all()) and bool((raw.critic.standardize.mean == 0).all())


def test_a_short_run_improves_the_validation_return():
    # One human: the ORCA robot's data then mostly reach the goal, which an untrained actor does not.
    sim = sim_config(n_humans=1)
    data = flat_transitions(dataset.collect(sim, dataset_config(n_episodes=64, batch_size=64), progress=False))
    cfg = cql_config(
        updates=400, batch_size=64, hidden=64, layers=2, cql_samples=4, bc_updates=100, eval_every=400, device="cpu"
    )
    val = eval_config(split="val", n_episodes=16, batch_size=16)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)  # train_cql initialises from the same seed
        untrained = cql.CQL(cfg, data["states"].shape[1], 2, sim.v_max, torch.device("cpu"))
    before = evaluate(untrained.policy(), sim, val, progress=False).summary
    curve = cql.train_cql(data, sim, cfg, validation=val, progress=False).history["validation"]
    assert curve["step"] == [cfg.updates]
    assert curve["reward"][-1] > before["reward"] + 0.3, (before, curve["reward"])
