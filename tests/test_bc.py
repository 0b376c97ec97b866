"""Behaviour cloning and the set encoder: invariance, shapes, learning, resume, refusal, the policy."""

import dataclasses

import numpy as np
import pytest
import torch

from otofrl_lib.config import bc_config, eval_config, sim_config
from otofrl_lib.evaluate import evaluate
from otofrl_lib.models.bc import BCNetwork
from otofrl_lib.models.set_encoder import SetEncoder, pooled_statistics
from otofrl_lib.models.standardize import feature_statistics
from otofrl_lib.train import bc
from otofrl_lib.train.common import CheckpointError

SIM = sim_config()
N = SIM.n_humans
TINY = bc_config(updates=4, batch_size=16, hidden=32, layers=2, human_hidden=16, device="cpu")
VAL = eval_config(split="val", n_episodes=2, batch_size=2)


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def joint_states(*batch, n=N, seed=0):
    """Random joint states [*batch, n, 13] whose robot features (columns 0..5) repeat on every row, as observed."""
    g = torch.Generator().manual_seed(seed)
    robot = torch.randn(*batch, 1, 6, generator=g).expand(*batch, n, 6)
    return torch.cat((robot, torch.randn(*batch, n, 7, generator=g)), dim=-1)


def synthetic(n=64, seed=0):
    """Flattened joint states [n, N * 13] and random actions in [-0.8, 0.8]^2: pure memorisation."""
    g = np.random.default_rng(seed)
    return {
        "states": joint_states(n, seed=seed).reshape(n, -1).numpy(),
        "actions": g.uniform(-0.8, 0.8, size=(n, 2)).astype(np.float32),
    }


def shuffled_humans(states: torch.Tensor, seed=1) -> torch.Tensor:  # [B, N, F], each row of B its own order
    g = torch.Generator().manual_seed(seed)
    order = torch.stack([torch.randperm(states.shape[-2], generator=g) for _ in range(len(states))])  # [B, N]
    return states.gather(-2, order[..., None].expand_as(states))


def test_set_encoder_ignores_the_humans_order_but_reads_the_robot():
    torch.manual_seed(0)
    encoder = SetEncoder(13, 24, 16)
    states = joint_states(8)  # [8, N, 13]
    out = encoder(states)
    assert out.shape == (8, 24) and encoder(joint_states(2, 3)).shape == (2, 3, 24)
    torch.testing.assert_close(encoder(shuffled_humans(states)), out, rtol=0, atol=1e-6)
    robot_moved = states.clone()
    robot_moved[..., :6] += 1.0  # the robot's own features, on every row
    assert bool(((encoder(robot_moved) - out).abs().amax(-1) > 1e-2).all())  # every state's output moves
    human_moved = states.clone()
    human_moved[:, 2, 6:] += 1.0  # one human
    assert bool(((encoder(human_moved) - out).abs().amax(-1) > 1e-3).all())


@pytest.mark.parametrize("encoder", ["flat", "set"])
def test_network_shapes_bound_and_standardisation(encoder):
    torch.manual_seed(0)
    network = BCNetwork(N * 13, 2, 32, 3, 16, encoder, v_max=0.5)
    states = joint_states(7).reshape(7, -1) * 100  # large inputs saturate tanh; the bound must hold
    actions = network(states)
    assert actions.shape == (7, 2) and bool((actions.abs() <= 0.5).all())
    assert sum(isinstance(m, torch.nn.Linear) for m in network.head) == 4  # 3 hidden layers + output
    assert network.head[0].in_features == (32 if encoder == "set" else N * 13)
    g = np.random.default_rng(0)
    mean, std = g.normal(size=N * 13).astype(np.float32), g.uniform(0.5, 2, size=N * 13).astype(np.float32)
    network.set_state_statistics(mean, std)
    expected = pooled_statistics(mean, std, N) if encoder == "set" else (mean, std)
    for buffer, value in zip((network.standardize.mean, network.standardize.std), expected):
        torch.testing.assert_close(buffer, torch.as_tensor(value, dtype=torch.float32))
    if encoder == "set":  # per-slot statistics pooled: the standardised policy is still blind to the order
        rows = joint_states(7)
        torch.testing.assert_close(
            network(shuffled_humans(rows).reshape(7, -1)), network(rows.reshape(7, -1)), rtol=0, atol=1e-6
        )


def test_pooled_statistics_are_those_of_every_row_together():
    rows = np.random.default_rng(0).normal(size=(500, N, 13)) * np.arange(1, N + 1)[:, None]  # slots differ
    mean, std = pooled_statistics(*feature_statistics(rows.reshape(500, -1)), N)
    together_mean, together_std = feature_statistics(rows.reshape(-1, 13))
    np.testing.assert_allclose(mean.numpy(), np.tile(together_mean, N), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(std.numpy(), np.tile(together_std, N), rtol=1e-5)


@pytest.mark.parametrize("encoder", ["flat", "set"])
def test_both_encoders_overfit_a_tiny_dataset(encoder):
    data = synthetic()
    cfg = bc_config(dataclasses.asdict(TINY), updates=300, batch_size=64, learning_rate=3e-3)
    losses = bc.train_bc(data, SIM, cfg, encoder, progress=False).history["loss"]
    assert len(losses) == cfg.updates
    assert np.mean(losses[-10:]) < 0.05 * losses[0], (losses[0], losses[-10:])


def test_a_short_run_records_its_curve_and_yields_a_bounded_policy():
    data = synthetic()
    run = bc.train_bc(data, SIM, TINY, "set", validation=VAL, progress=False)
    curve = run.history["validation"]
    assert curve["step"] == [TINY.updates] and curve["transitions"] == [len(data["states"])]
    assert set(curve) >= {"success_rate", "collision_rate", "reward"} and len(curve["reward"]) == 1
    assert run.transitions == len(data["states"]) and run.seconds > 0 and run.model.updates == TINY.updates
    policy = run.model.policy()
    assert policy.name == "BC (set)" and bc.train_bc(data, SIM, TINY, "flat", progress=False).model.name == "BC (MLP)"
    actions = policy.act(joint_states(5).numpy() * 100)
    assert actions.shape == (5, 2) and bool((np.abs(actions) <= SIM.v_max).all())
    result = evaluate(policy, SIM, eval_config(n_episodes=2, batch_size=2), progress=False)
    assert result.method == "BC (set)" and result.summary["episodes"] == 2


def test_an_interrupted_run_resumes_to_the_same_weights_and_history(tmp_path):
    data = synthetic()
    cfg = bc_config(dataclasses.asdict(TINY), updates=6, checkpoint_every=2, eval_every=3)
    straight = bc.train_bc(data, SIM, cfg, "set", validation=VAL, progress=False)
    path = tmp_path / "bc.pt"
    interrupted = bc.train_bc(data, SIM, cfg, "set", checkpoint=path, validation=VAL, stop_after=3, progress=False)
    assert torch.load(path, weights_only=False)["learner"]["updates"] == 3
    resumed = bc.train_bc(data, SIM, cfg, "set", checkpoint=path, validation=VAL, progress=False)
    assert resumed.model.updates == 6 and resumed.history == straight.history
    assert resumed.history["validation"]["step"] == [3, 6]
    assert resumed.seconds > interrupted.seconds  # the clock sums the parts
    for (name, a), b in zip(straight.model.network.state_dict().items(), resumed.model.network.state_dict().values()):
        assert torch.equal(a, b), name


def test_a_foreign_corrupt_or_malformed_input_is_refused(tmp_path):
    data = synthetic()
    path = tmp_path / "bc.pt"
    bc.train_bc(data, SIM, bc_config(dataclasses.asdict(TINY), updates=2), "set", checkpoint=path, progress=False)
    with pytest.raises(CheckpointError, match="state_encoder: checkpoint 'set' vs config 'flat'"):
        bc.train_bc(data, SIM, TINY, "flat", checkpoint=path, progress=False)
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable BC checkpoint"):
        bc.train_bc(data, SIM, TINY, "set", checkpoint=path, progress=False)
    with pytest.raises(ValueError, match="encoder = 'mlp'"):
        bc.train_bc(data, SIM, TINY, "mlp", progress=False)
    with pytest.raises(KeyError, match="actions"):
        bc.train_bc({"states": data["states"]}, SIM, TINY, "set", progress=False)
    with pytest.raises(ValueError, match="no set of 13-feature rows"):
        BCNetwork(64, 2, 8, 1, 8, "set", 1.0)
