"""DS-RNN and its PPO: shapes, order of the humans, resets, GAE, the clipped objective, replay, a run."""

import dataclasses

import numpy as np
import pytest
import torch

from otofrl_lib.config import ConfigError, eval_config, ppo_config, sim_config
from otofrl_lib.evaluate import evaluate
from otofrl_lib.models.dsrnn import DSRNN
from otofrl_lib.sim import crowd, scenarios
from otofrl_lib.train import ppo
from otofrl_lib.train.common import CheckpointError

SIM = sim_config()
TINY = ppo_config(
    total_steps=48, n_envs=4, n_steps=6, epochs=2, minibatches=2, eval_every=1, eval_episodes=2, device="cpu"
)


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def observations(n=3):
    state = crowd.reset(scenarios.scenario_seed("val", np.arange(n)), SIM)
    state, _ = crowd.step(state, np.full((n, 2), 0.5), SIM)
    return torch.as_tensor(crowd.observation(state, SIM))


def test_shapes_and_the_order_of_the_humans():
    torch.manual_seed(0)
    model = DSRNN()
    obs = observations()
    hidden = model.initial_hidden(3, SIM.n_humans)
    mean, value, new = model(obs, hidden, torch.ones(3))
    assert mean.shape == (3, 2) and value.shape == (3,) and new["spatial"].shape == (3, SIM.n_humans, 256)
    order = torch.tensor([2, 4, 0, 1, 3])
    # Two steps, so the recurrent spatial states are non-trivial and must follow their humans.
    mean2, value2, _ = model(obs, new, torch.ones(3))
    shuffled = {**new, "spatial": new["spatial"][:, order]}
    mean2_s, value2_s, _ = model(obs[:, order], shuffled, torch.ones(3))
    torch.testing.assert_close(mean2, mean2_s, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(value2, value2_s, rtol=1e-5, atol=1e-6)


def test_a_zero_mask_resets_the_recurrent_state():
    torch.manual_seed(0)
    model = DSRNN()
    obs = observations()
    _, _, carried = model(obs, model.initial_hidden(3, SIM.n_humans), torch.ones(3))
    masks = torch.tensor([0.0, 1.0, 0.0])
    mean, _, _ = model(obs, carried, masks)
    fresh, _, _ = model(obs, model.initial_hidden(3, SIM.n_humans), torch.ones(3))
    torch.testing.assert_close(mean[[0, 2]], fresh[[0, 2]])
    assert not torch.allclose(mean[1], fresh[1])


def test_gae_on_a_hand_built_sequence():
    rewards = np.array([[1.0], [0.0], [2.0], [0.5]])
    values = np.array([[0.5], [0.4], [0.3], [0.2], [9.0]])
    terminated = np.array([[False], [True], [False], [False]])
    truncated = np.array([[False], [False], [False], [True]])
    adv, ret = ppo.gae(rewards, values, terminated, truncated, gamma=0.9, lam=0.5)
    d0 = 1.0 + 0.9 * 0.4 - 0.5
    d1 = 0.0 - 0.4  # terminal: no bootstrap
    d2 = 2.0 + 0.9 * 0.2 - 0.3
    np.testing.assert_allclose(adv[:, 0], [d0 + 0.45 * d1, d1, d2, 0.0])  # time-limit cut: advantage 0
    np.testing.assert_allclose(ret[:, 0], adv[:, 0] + values[:-1, 0])


def test_the_clipped_objective_stops_at_the_clip():
    model = DSRNN()
    mean = torch.zeros(1, 4, 2)
    actions = torch.zeros(1, 4, 2)
    new_log_prob = model.distribution(mean).log_prob(actions).sum(-1)  # [1, 4]
    ratios = torch.tensor([[1.5, 0.5, 0.5, 1.1]])
    advantages = torch.tensor([[1.0, 1.0, -1.0, 1.0]])
    b = {
        "actions": actions,
        "log_prob": new_log_prob.detach() - ratios.log(),
        "advantages": advantages,
        "values": torch.zeros(1, 4),
        "returns": torch.tensor([[1.0, 1.0, 1.0, 1.0]]),
    }
    cfg = ppo_config(clip=0.2)
    losses = ppo.ppo_losses(model, mean, torch.tensor([[0.5, 0.1, 0.0, 0.0]]), b, cfg)
    # min(r A, clip(r) A): 1.2 (clipped above), 0.5 (unclipped below, A > 0), -0.8 (clipped, A < 0), 1.1
    assert float(losses["policy"].detach()) == pytest.approx(-(1.2 + 0.5 - 0.8 + 1.1) / 4)
    # Clipped value: the prediction 0.5 moves at most 0.2 from the old 0, so its error counts as max(0.25, 0.64).
    assert float(losses["value"]) == pytest.approx(0.5 * (0.64 + 0.81 + 1.0 + 1.0) / 4)


def test_a_sequence_at_once_equals_its_steps_one_by_one():
    torch.manual_seed(0)
    model = DSRNN()
    rollout = ppo.Collector(model, SIM, ppo_config(n_envs=4, n_steps=20, minibatches=2, device="cpu")).collect()
    obs = torch.as_tensor(rollout.obs)
    masks = torch.ones(20, 4)
    masks[5, 1] = masks[12, 0] = masks[12, 3] = masks[19, 2] = 0.0  # episodes starting mid-sequence
    hidden = {k: torch.randn_like(v) for k, v in rollout.hidden.items()}  # a sequence that started earlier
    with torch.no_grad():
        means, values, last = model.forward_sequence(obs, hidden, masks)
        step_hidden = hidden
        for t in range(20):
            mean, value, step_hidden = model(obs[t], step_hidden, masks[t])
            torch.testing.assert_close(means[t], mean, rtol=1e-5, atol=1e-5)
            torch.testing.assert_close(values[t], value, rtol=1e-5, atol=1e-5)
    for key in last:
        torch.testing.assert_close(last[key], step_hidden[key], rtol=1e-5, atol=1e-5)


def test_the_update_replays_the_sequences_the_collector_saw():
    torch.manual_seed(0)
    model = DSRNN()
    cfg = ppo_config(n_envs=4, n_steps=12, minibatches=2, device="cpu")
    rollout = ppo.Collector(model, SIM, cfg).collect()
    assert (rollout.masks == 0).any(axis=0).all()  # every env started an episode at t = 0
    hidden = {k: v.clone() for k, v in rollout.hidden.items()}
    with torch.no_grad():
        for t in range(cfg.n_steps):
            obs, masks = torch.as_tensor(rollout.obs[t]), torch.as_tensor(rollout.masks[t])
            mean, value, hidden = model(obs, hidden, masks)
            log_prob = model.distribution(mean).log_prob(torch.as_tensor(rollout.actions[t])).sum(-1)
            np.testing.assert_allclose(log_prob.numpy(), rollout.log_prob[t], rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(value.numpy(), rollout.values[t], rtol=1e-5, atol=1e-5)


def test_the_progress_term_is_paid_only_where_eq5_pays_nothing():
    model = DSRNN()
    collector = ppo.Collector(model, SIM, ppo_config(n_envs=4, n_steps=1, minibatches=2, potential_factor=0.5))
    start = ppo.goal_distance(collector.state)
    # Every robot 1 m nearer its goal (straight up in the world), one step taken.
    collector.state.robot_position[:, 1] += 1.0
    event = np.array([crowd.RUNNING, crowd.RUNNING, crowd.COLLISION, crowd.TIMEOUT], dtype=np.int8)
    min_distance = np.array([1.0, 0.1, -0.1, 1.0])  # env 1 is uncomfortably close
    outcome = crowd.StepOutcome(np.zeros(4), event == crowd.COLLISION, event == crowd.TIMEOUT, event, min_distance)
    np.testing.assert_allclose(collector._progress(outcome), [0.5, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(collector.last_distance, start - [1.0, 0.0, 0.0, 0.0])
    # The next paid step of env 1 counts the metre gained during its uncomfortable step too.
    collector.state.robot_position[:, 1] += 1.0
    outcome.event[:], outcome.min_distance[:] = crowd.RUNNING, 1.0
    np.testing.assert_allclose(collector._progress(outcome), [0.5, 1.0, 1.0, 1.0])


def test_the_collector_learns_from_eq5_plus_progress_and_reports_eq5_returns():
    rollouts = {}
    for factor in (0.0, 1.0):
        torch.manual_seed(0)
        collector = ppo.Collector(
            DSRNN(), SIM, ppo_config(n_envs=4, n_steps=12, minibatches=2, potential_factor=factor)
        )
        rollouts[factor] = collector.collect()
    plain, shaped = rollouts[0.0], rollouts[1.0]
    np.testing.assert_array_equal(plain.actions, shaped.actions)  # rewards do not steer the actions
    assert not np.allclose(plain.rewards, shaped.rewards)
    paid = plain.rewards != shaped.rewards
    assert (plain.rewards[paid] == 0.0).all()  # only eq. 5's zero steps get the term


def test_a_short_run_improves_the_validation_return():
    # One human, so that heading for the goal pays off within 2400 steps; a larger step size
    # than the authors' 4e-5, which needs ~10^5 steps for this with five humans.
    sim = sim_config(n_humans=1)
    cfg = ppo_config(
        total_steps=2400, n_envs=8, n_steps=30, minibatches=2, learning_rate=5e-4, eval_every=10, device="cpu"
    )
    val = eval_config(split="val", n_episodes=16, batch_size=16)
    torch.manual_seed(cfg.seed)  # train_ppo initialises its model from the same seed
    before = evaluate(ppo.RecurrentPolicy(DSRNN(), sim.n_humans), sim, val, progress=False).summary
    curve = ppo.train_ppo(sim, cfg, validation=val, progress=False).history["validation"]
    assert curve["step"] == [10]
    assert before["success_rate"] == 0.0 and curve["success_rate"][-1] >= 0.5
    assert curve["reward"][-1] > before["reward"] + 0.3


def test_the_returned_model_is_the_best_validated_one_or_the_last():
    sim = sim_config(n_humans=1)
    cfg = ppo_config(
        total_steps=2880, n_envs=8, n_steps=30, minibatches=2, learning_rate=5e-4, eval_every=4, device="cpu"
    )
    val = eval_config(split="val", n_episodes=16, batch_size=16)
    run = ppo.train_ppo(sim, cfg, validation=val, progress=False)
    model, history, curve = run.model, run.history, run.history["validation"]
    assert curve["step"] == [4, 8, 12]
    scores = list(zip(curve["success_rate"], curve["reward"]))
    chosen = curve["step"][scores.index(max(scores))]
    assert history["selected_update"] == [chosen]
    again = evaluate(ppo.RecurrentPolicy(model, sim.n_humans), sim, val, progress=False).summary
    assert (again["success_rate"], again["reward"]) == max(scores)
    last = ppo.train_ppo(sim, dataclasses.replace(cfg, checkpoint="last"), validation=val, progress=False).history
    assert last["selected_update"] == [12] and last["validation"]["reward"] == curve["reward"]


def test_a_short_run_is_deterministic_and_yields_a_policy():
    val = eval_config(split="val", n_episodes=2, batch_size=2)
    run = ppo.train_ppo(SIM, TINY, validation=val, progress=False)
    model, history, again = run.model, run.history, ppo.train_ppo(SIM, TINY, progress=False).model
    assert history["update"] == [1, 2] and history["steps"] == [24, 48] and history["validation"]["step"] == [1, 2]
    assert run.transitions == 48
    for a, b in zip(model.parameters(), again.parameters()):
        assert torch.equal(a, b)
    result = evaluate(
        ppo.RecurrentPolicy(model, SIM.n_humans), SIM, eval_config(n_episodes=3, batch_size=2), progress=False
    )
    assert result.method == "DS-RNN" and result.summary["episodes"] == 3
    with pytest.raises(ConfigError, match="not divisible"):
        ppo_config(n_envs=5, minibatches=2)


def test_an_interrupted_run_resumes_to_the_same_weights_and_history(tmp_path):
    cfg = ppo_config(
        total_steps=96,
        n_envs=4,
        n_steps=6,
        epochs=2,
        minibatches=2,
        eval_every=2,
        eval_episodes=2,
        checkpoint_every=2,
        device="cpu",
    )
    val = eval_config(split="val", n_episodes=2, batch_size=2)
    whole = ppo.train_ppo(SIM, cfg, validation=val, progress=False)
    path = tmp_path / "ds_rnn.pt"
    part = ppo.train_ppo(SIM, cfg, validation=val, checkpoint=path, stop_after=3, progress=False)  # off the cadence
    assert part.history["update"] == [1, 2, 3]
    resumed = ppo.train_ppo(SIM, cfg, validation=val, checkpoint=path, progress=False)
    assert resumed.history == whole.history and resumed.transitions == whole.transitions == 96
    for a, b in zip(resumed.model.parameters(), whole.model.parameters()):
        assert torch.equal(a, b)
    with pytest.raises(CheckpointError, match="sim.n_humans: checkpoint 5 vs config 4"):
        ppo.train_ppo(sim_config(n_humans=4), cfg, checkpoint=path, progress=False)
