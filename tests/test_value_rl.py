"""LSTM-RL and SARL: the action set, the lookahead's physics, the greedy choice, the networks, training."""

import numpy as np
import pytest
import torch
from torch import nn

from otofrl_lib.config import eval_config, sim_config, value_rl_config
from otofrl_lib.evaluate import evaluate
from otofrl_lib.models.lstm_rl import LSTMRLValue
from otofrl_lib.models.sarl import SARLValue
from otofrl_lib.policies.value import ValuePolicy, holonomic_actions, propagate
from otofrl_lib.sim import crowd, observe, scenarios
from otofrl_lib.sim.observe import FEATURES
from otofrl_lib.train import value_rl
from otofrl_lib.train.common import CheckpointError

SIM = sim_config()
F = {name: i for i, name in enumerate(FEATURES)}
STRAIGHT = 1 + 4 * 16  # full speed, heading 0: straight at the goal


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def test_holonomic_action_set_is_crowdnavs():
    a = holonomic_actions(1.0)
    assert a.shape == (81, 2) and np.all(a[0] == 0)
    speeds = np.linalg.norm(a[1:], axis=1).reshape(5, 16)
    np.testing.assert_allclose(speeds[:, 0], (np.exp(np.arange(1, 6) / 5) - 1) / (np.e - 1))
    assert speeds.max() == pytest.approx(1.0)
    np.testing.assert_allclose(a[STRAIGHT], [1.0, 0.0], atol=1e-12)  # fastest, straight at the goal


def mid_episode_states(n=6, steps=5, seed=0):
    state = crowd.reset(scenarios.scenario_seed("val", np.arange(n)), SIM)
    g = np.random.default_rng(seed)
    for _ in range(steps):
        state, _ = crowd.step(state, g.uniform(-1, 1, (n, 2)), SIM)
    return state


def test_propagate_equals_the_joint_state_of_humans_moving_on_at_constant_velocity():
    state = mid_episode_states()
    obs = crowd.observation(state, SIM)
    actions = holonomic_actions(1.0)[[0, 7, 40, 80]]
    nxt, _, _ = propagate(obs, actions, SIM)
    angle = observe.frame_angle(state.robot_position, state.robot_goal)
    for m, a in enumerate(actions):
        velocity = observe.to_world(np.broadcast_to(a, (len(obs), 2)), angle)
        expected = observe.joint_state(
            state.robot_position + velocity * SIM.time_step,
            velocity,
            state.robot_goal,
            state.robot_heading,
            SIM.robot_radius,
            SIM.robot_v_pref,
            state.human_position + state.human_velocity * SIM.time_step,
            state.human_velocity,
            SIM.human_radius,
        )
        np.testing.assert_allclose(nxt[:, m], expected, atol=2e-5)


def hand_built(d_goal=2.0, human=(3.0, 3.0), human_velocity=(0.0, 0.0)):
    """One joint state [1, 1, 13]: goal straight ahead, one human."""
    row = np.zeros(13, np.float32)
    row[[F["d_g"], F["v_pref"], F["r"], F["r_i"], F["r_sum"]]] = d_goal, 1.0, 0.3, 0.3, 0.6
    row[[F["px_i"], F["py_i"]]] = human
    row[[F["vx_i"], F["vy_i"]]] = human_velocity
    row[F["d_i"]] = np.hypot(*human)
    return row[None, None]


def test_propagate_rewards_collision_and_success():
    actions = holonomic_actions(1.0)
    _, reward, terminal = propagate(hand_built(human=(0.8, 0.0)), actions, SIM)
    assert reward[0, STRAIGHT] == SIM.collision_penalty and terminal[0, STRAIGHT]  # full speed into the human
    _, reward, terminal = propagate(hand_built(human=(0.9, 0.0)), actions, SIM)
    assert reward[0, 0] == 0 and not terminal[0, 0]  # standing still: 0.3 m gap, no discomfort
    assert reward[0, STRAIGHT] == pytest.approx((0.05 - SIM.discomfort_dist) * SIM.discomfort_factor, abs=1e-6)
    _, reward, terminal = propagate(hand_built(d_goal=0.5), actions, SIM)
    assert reward[0, STRAIGHT] == SIM.success_reward and terminal[0, STRAIGHT]


class DistanceToGoal(nn.Module):
    """A stand-in value: the closer to the goal, the better."""

    def __init__(self):
        super().__init__()
        self.unused = nn.Parameter(torch.zeros(()))

    def forward(self, states):
        return -states[:, 0, F["d_g"]]


def test_lookahead_picks_the_best_action_on_hand_built_cases():
    policy = ValuePolicy(DistanceToGoal(), SIM, gamma=0.9)
    np.testing.assert_allclose(policy.act(hand_built()), [[1.0, 0.0]], atol=1e-6)  # straight at the goal
    # A human standing right ahead: the full-speed straight move collides, so it is avoided.
    blocked = hand_built(human=(0.75, 0.0))
    scores = policy.scores(blocked)
    assert scores[0, STRAIGHT] == pytest.approx(SIM.collision_penalty)  # terminal: no value added
    assert not np.allclose(policy.act(blocked), [[1.0, 0.0]])
    assert scores[0].argmax() == np.argmax(scores[0])


def test_sarl_and_lstm_rl_values_ignore_the_order_of_the_humans():
    obs = crowd.observation(mid_episode_states(n=4), SIM)
    states = torch.as_tensor(obs)
    shuffled = states[:, torch.tensor([3, 0, 4, 1, 2])]
    torch.manual_seed(0)
    for net in (SARLValue(), LSTMRLValue()):
        torch.testing.assert_close(net(states), net(shuffled), rtol=1e-5, atol=1e-6)
        assert net(states).shape == (4,)
    sarl = SARLValue()
    assert [m.out_features for m in sarl.mlp3 if isinstance(m, nn.Linear)] == [150, 100, 100, 1]
    weights = sarl.attention_weights(states)
    torch.testing.assert_close(weights.sum(1), torch.ones(4))


def test_lstm_rl_reads_the_closest_human_last():
    seen = []
    net = LSTMRLValue()
    net.lstm.register_forward_hook(lambda module, inputs, output: seen.append(inputs[0]))
    obs = torch.as_tensor(crowd.observation(mid_episode_states(n=3), SIM))
    net(obs)
    distance = seen[0][..., F["d_i"]]
    assert torch.all(distance[:, :-1] >= distance[:, 1:])


def test_discounted_values_epsilon_and_replay_memory():
    np.testing.assert_allclose(value_rl.discounted_values(np.array([0.0, -0.1, 1.0]), 0.5), [0.2, 0.4, 1.0])
    cfg = value_rl_config(epsilon_start=0.5, epsilon_end=0.1, epsilon_decay=100)
    assert value_rl.epsilon(cfg, 0) == 0.5 and value_rl.epsilon(cfg, 50) == pytest.approx(0.3)
    assert value_rl.epsilon(cfg, 500) == 0.1
    memory = value_rl.ReplayMemory(5, (1, 13))
    obs = np.arange(4 * 13, dtype=np.float32).reshape(4, 1, 13)
    episode = {"observations": obs, "rewards": np.array([0.0, 0.0, 1.0]), "terminations": np.array([0, 0, 1], bool)}
    memory.push_episodes([episode, episode])
    assert memory.size == 5 and memory.cursor == 1
    np.testing.assert_array_equal(memory.terminal, [1, 0, 1, 0, 0])  # the oldest step was overwritten
    np.testing.assert_array_equal(memory.next_states[2], obs[3])


TINY = value_rl_config(
    il_episodes=4,
    il_epochs=3,
    rl_episodes=4,
    n_envs=2,
    train_batches=2,
    batch_size=16,
    target_update_interval=2,
    eval_every=2,
    eval_episodes=2,
    device="cpu",
)


@pytest.mark.parametrize("method", ["SARL", "LSTM-RL"])
def test_training_runs_end_to_end_and_is_deterministic(method):
    val = eval_config(split="val", n_episodes=2, batch_size=2)
    run = value_rl.train_value_rl(method, SIM, TINY, validation=val, progress=False)
    value, history, again = run.model, run.history, value_rl.train_value_rl(method, SIM, TINY, progress=False).model
    assert history["episodes"] == [2, 4] and history["validation"]["step"] == [0, 2, 4]
    assert len(history["il_loss"]) == 3 and history["il_loss"][-1] < history["il_loss"][0]
    assert run.transitions > 4 and history["epsilon"] == [0.5, pytest.approx(0.5 - 0.4 * 2 / 4000)]
    for a, b in zip(value.parameters(), again.parameters()):
        assert torch.equal(a, b)
    with pytest.raises(ValueError, match="allowed"):
        value_rl.build_value("DQN")


@pytest.mark.parametrize("method", ["SARL", "LSTM-RL"])
def test_a_short_run_improves_the_validation_return(method):
    # One human; CrowdNav's 50 imitation epochs (after 10, LSTM-RL's values were still too flat
    # to tell the actions apart, and the robot stood still).
    sim = sim_config(n_humans=1)
    cfg = value_rl_config(
        il_episodes=16,
        il_epochs=50,
        rl_episodes=8,
        n_envs=4,
        train_batches=4,
        batch_size=32,
        eval_every=8,
        device="cpu",
    )
    val = eval_config(split="val", n_episodes=16, batch_size=16)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)  # train_value_rl initialises from the same seed
        untrained = value_rl.build_value(method)
    before = evaluate(ValuePolicy(untrained, sim, cfg.gamma), sim, val, progress=False).summary
    curve = value_rl.train_value_rl(method, sim, cfg, validation=val, progress=False).history["validation"]
    assert curve["step"] == [0, 8]
    assert curve["reward"][-1] > before["reward"] + 0.3, (before, curve["reward"])


def test_the_memory_rebuilds_its_rows_from_the_episodes_it_holds(tmp_path):
    episodes = value_rl.demonstrations(value_rl_config(il_episodes=6, n_envs=6), SIM)
    memory = value_rl.ReplayMemory(130, episodes[0]["observations"].shape[1:])  # a few episodes wrap the ring
    memory.push_episodes(episodes)
    assert memory.pushed > 2 * memory.capacity and len(memory.episodes) < len(episodes)
    rebuilt = value_rl.ReplayMemory(130, episodes[0]["observations"].shape[1:])
    rebuilt.load_state_dict(memory.state_dict(), SIM, tmp_path / "run.pt")
    for name in ("states", "next_states", "rewards", "terminal"):
        np.testing.assert_array_equal(getattr(rebuilt, name), getattr(memory, name))
    assert (rebuilt.size, rebuilt.cursor, rebuilt.pushed) == (memory.size, memory.cursor, memory.pushed)


@pytest.mark.parametrize("stop_after", [0, 3])
def test_an_interrupted_run_resumes_to_the_same_weights_and_history(tmp_path, stop_after):
    cfg = value_rl_config(
        il_episodes=4,
        il_epochs=2,
        rl_episodes=8,
        n_envs=2,
        train_batches=2,
        batch_size=16,
        capacity=150,
        target_update_interval=2,
        eval_every=4,
        eval_episodes=2,
        checkpoint_every=2,
        device="cpu",
    )
    val = eval_config(split="val", n_episodes=2, batch_size=2)
    whole = value_rl.train_value_rl("SARL", SIM, cfg, validation=val, progress=False)
    path = tmp_path / "sarl.pt"
    part = value_rl.train_value_rl(
        "SARL", SIM, cfg, validation=val, checkpoint=path, stop_after=stop_after, progress=False
    )
    assert part.history["episodes"][-1:] == ([] if stop_after == 0 else [4])  # whole rounds: 2 and 4
    resumed = value_rl.train_value_rl("SARL", SIM, cfg, validation=val, checkpoint=path, progress=False)
    assert resumed.history == whole.history and resumed.transitions == whole.transitions
    for a, b in zip(resumed.model.parameters(), whole.model.parameters()):
        assert torch.equal(a, b)
    with pytest.raises(CheckpointError, match="method: checkpoint 'SARL' vs config 'LSTM-RL'"):
        value_rl.train_value_rl("LSTM-RL", SIM, cfg, checkpoint=path, progress=False)
    # Only training reads the memory: the finished run loads where the simulator replays it otherwise
    # (written with numpy's SVML kernels, before otofrl_lib.sim.libm; here digests that no replay gives).
    state = torch.load(path, weights_only=False)
    state["memory"]["episodes"]["digests"] = ["another CPU"] * len(state["memory"]["episodes"]["digests"])
    torch.save(state, path)
    finished = value_rl.train_value_rl("SARL", SIM, cfg, checkpoint=path, progress=False)
    assert finished.history == whole.history
    for a, b in zip(finished.model.parameters(), whole.model.parameters()):
        assert torch.equal(a, b)
