"""The Return-to-Go predictor: shapes, config checks, causality, padding, human order, learning."""

import pytest
import torch

from otofrl_lib.models.rtgp import RTGP, RTGPConfig, masked_mse

N, K = 3, 6
TINY = RTGPConfig(n_humans=N, hidden=32, n_heads=2, max_timestep=32, context=K)
D_I = TINY.sort_feature  # index of the distance-to-human feature


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def _inputs(b: int, k: int = K, seed: int = 0):
    """Random (states [B, K, N, 13], prev_actions [B, K, 2], prev_rewards [B, K], timesteps [B, K], mask [B, K])."""
    g = torch.Generator().manual_seed(seed)
    states = torch.randn(b, k, N, TINY.human_features, generator=g)
    prev_actions = torch.randn(b, k, TINY.act_dim, generator=g)
    prev_rewards = torch.randn(b, k, generator=g)
    start = torch.randint(0, TINY.max_timestep - k, (b, 1), generator=g)
    timesteps = start + torch.arange(k)
    mask = torch.ones(b, k, dtype=torch.bool)
    return states, prev_actions, prev_rewards, timesteps, mask


def _model(cfg: RTGPConfig = TINY, seed: int = 0) -> RTGP:
    torch.manual_seed(seed)
    return RTGP(cfg).eval()


def test_shapes():
    model = _model()
    inputs = _inputs(4)
    assert model(*inputs).shape == (4, K)
    assert model.predict(*inputs).shape == (4,)
    assert model(*(x[:, :2] for x in inputs)).shape == (4, 2)
    with pytest.raises(ValueError, match="context"):
        model(*_inputs(1, K + 1))


def test_last_only_is_the_full_windows_last_step_with_its_gradients():
    model = _model()
    states, prev_actions, prev_rewards, timesteps, mask = _inputs(5)
    mask[:2, :3] = False  # left padding in two windows
    full = model(states, prev_actions, prev_rewards, timesteps, mask)[:, -1]  # [B]
    last = model(states, prev_actions, prev_rewards, timesteps, mask, last_only=True)  # [B, 1]
    assert last.shape == (5, 1)
    torch.testing.assert_close(last[:, 0], full, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(
        model.predict(states, prev_actions, prev_rewards, timesteps, mask), full, rtol=1e-5, atol=1e-6
    )
    grads = []
    for use_last in (False, True):
        model.zero_grad()
        out = model(states, prev_actions, prev_rewards, timesteps, mask, last_only=use_last)[:, -1]
        out.pow(2).sum().backward()
        grads.append(torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None]))
    torch.testing.assert_close(grads[1], grads[0], rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"hidden": 0}, "hidden"),
        ({"hidden": 30, "n_heads": 4}, "n_heads"),
        ({"dropout": 1.0}, "dropout"),
        ({"n_humans": 2.5}, "n_humans"),
        ({"human_features": 6}, "human_features"),
        ({"sort_feature": 13}, "sort_feature"),
    ],
)
def test_config_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"RTGPConfig.{field}"):
        RTGPConfig(**kwargs)


def test_predictions_depend_only_on_past_steps():
    model = _model()
    inputs = _inputs(2)
    base = model(*inputs)
    for t in range(K - 1):
        changed = [x.clone() for x in inputs]
        later = _inputs(2, seed=t + 1)
        for x, y in zip(changed, later):
            x[:, t + 1 :] = y[:, t + 1 :]
        changed[4][0, t + 1 :] = False  # even turning later steps into padding changes nothing before
        torch.testing.assert_close(model(*changed)[:, : t + 1], base[:, : t + 1], atol=1e-6, rtol=0)


def test_left_padding_is_ignored():
    model = _model()
    short = 4
    states, actions, rewards, timesteps, mask = _inputs(2, short)
    unpadded = model(states, actions, rewards, timesteps, mask)
    garbage = _inputs(2, K - short, seed=7)
    padded = [torch.cat([g * 100.0, x], dim=1) for g, x in zip(garbage[:3], (states, actions, rewards))]
    padded.append(torch.cat([garbage[3] + 1000, timesteps], dim=1))  # even out of the embedding's range
    padded[0][1, 0] = float("nan")  # not even non-finite padding leaks into real steps
    pad_mask = torch.cat([torch.zeros(2, K - short, dtype=torch.bool), mask], dim=1)
    out = model(*padded, pad_mask)
    torch.testing.assert_close(out[:, K - short :], unpadded, atol=1e-5, rtol=0)


def test_human_order_does_not_matter():
    model = _model()
    states, *rest = _inputs(3)
    perm = torch.tensor([2, 0, 1])
    torch.testing.assert_close(model(states[:, :, perm], *rest), model(states, *rest), atol=1e-5, rtol=0)


def _fit(model: RTGP, inputs, target, steps: int, lr: float = 3e-3) -> None:
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    for _ in range(steps):
        loss = masked_mse(model(*inputs), target, inputs[4])
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()


def test_overfits_a_tiny_dataset():
    model = _model(RTGPConfig(n_humans=N, hidden=32, n_heads=2, max_timestep=32, context=K, dropout=0.0))
    inputs = list(_inputs(8))
    inputs[4][:4, :2] = False  # some left padding
    target = torch.randn(8, K, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        before = masked_mse(model(*inputs), target, inputs[4]).item()
    _fit(model, inputs, target, steps=300)
    with torch.no_grad():
        after = masked_mse(model(*inputs), target, inputs[4]).item()
    assert after <= 0.1 * before


def test_beats_a_constant_on_held_out_data():
    """Target: the distance to the nearest human, plus noise; learnable from s_t alone."""
    model = _model(RTGPConfig(n_humans=N, hidden=32, n_heads=2, max_timestep=32, context=K, dropout=0.0))
    train, test = _inputs(64, seed=10), _inputs(64, seed=11)
    g = torch.Generator().manual_seed(12)

    def target(inputs):
        nearest = inputs[0][..., D_I].min(dim=-1).values  # [B, K]
        return nearest + 0.1 * torch.randn(nearest.shape, generator=g)

    train_y, test_y = target(train), target(test)
    _fit(model, train, train_y, steps=150)
    with torch.no_grad():
        model_mse = masked_mse(model(*test), test_y, test[4]).item()
    constant_mse = masked_mse(torch.full_like(test_y, train_y.mean().item()), test_y, test[4]).item()
    assert model_mse < 0.5 * constant_mse
