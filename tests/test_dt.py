"""The Decision Transformer network: shapes, causality, left padding, the loss, and that it can learn."""

import dataclasses
import math

import pytest
import torch

from otofrl_lib.config import offline_config, sim_config
from otofrl_lib.models.dt import DecisionTransformer, DTConfig, masked_action_mse
from otofrl_lib.models.set_encoder import SetEncoder
from otofrl_lib.train import offline

TINY = DTConfig(n_humans=2, hidden=32, n_layers=2, n_heads=2, context=6, max_timestep=16)
K, B = TINY.context, 3


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def _model(cfg=TINY, seed=0):
    torch.manual_seed(seed)
    return DecisionTransformer(cfg).eval()  # eval: dropout off, outputs deterministic


def _inputs(b=B, k=K, seed=1, first_step=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "states": torch.randn(b, k, TINY.n_humans, TINY.human_features, generator=g),
        "actions": torch.rand(b, k, TINY.act_dim, generator=g) * 2 - 1,
        "returns_to_go": torch.randn(b, k, generator=g),
        "timesteps": (first_step + torch.arange(k)).expand(b, k).clone(),
        "mask": torch.ones(b, k, dtype=torch.bool),
    }


def _perturbed(x, name, steps):
    x = {key: value.clone() for key, value in x.items()}
    x[name][:, steps] += 3.0
    return x


def test_output_shape_and_speed_bound():
    cfg = DTConfig(n_humans=2, hidden=32, n_layers=2, n_heads=2, context=6, max_timestep=16, v_max=0.5)
    model = _model(cfg)
    x = _inputs()
    x["states"] *= 100  # large inputs saturate tanh; the bound must still hold
    pred = model(**x)
    assert pred.shape == (B, K, 2)
    assert pred.abs().max() <= cfg.v_max
    assert model.act(**x).shape == (B, 2)
    assert model(**{**x, "returns_to_go": x["returns_to_go"][..., None]}).shape == (B, K, 2)


def test_default_config_matches_the_paper():
    cfg = DTConfig()
    assert cfg.state_dim == 65
    assert DecisionTransformer(cfg).embed_state.weight.shape == (128, 65)  # the paper's (65, 128) layer


@pytest.mark.parametrize(
    "field, value",
    [
        ("hidden", 30),
        ("n_heads", 0),
        ("n_layers", 0),
        ("context", -1),
        ("max_timestep", 0),
        ("n_humans", 2.0),
        ("dropout", 1.0),
        ("dropout", -0.1),
        ("v_max", 0.0),
        ("state_encoder", "mlp"),
    ],
)
def test_config_validation_names_the_field(field, value):
    kwargs = {"hidden": 32, "n_heads": 4, field: value}
    with pytest.raises(ValueError, match=f"DTConfig.{field}"):
        DTConfig(**kwargs)


def test_bad_inputs_are_refused():
    model = _model()
    x = _inputs()
    right_padded = x["mask"].clone()
    right_padded[:, -1] = False
    with pytest.raises(ValueError, match="left"):
        model(**{**x, "mask": right_padded})
    with pytest.raises(ValueError, match="context"):
        model(**_inputs(k=K + 1))
    with pytest.raises(ValueError, match="max_timestep"):
        model(**_inputs(first_step=TINY.max_timestep - 2))
    with pytest.raises(ValueError, match="states"):
        model(**{**x, "states": x["states"].flatten(2)})
    with pytest.raises(ValueError, match="timesteps must be integers"):
        model(**{**x, "timesteps": x["timesteps"].float()})


@pytest.mark.parametrize("name", ["states", "returns_to_go", "actions"])
def test_future_steps_never_change_earlier_predictions(name):
    model = _model()
    x = _inputs()
    pred = model(**x)
    for t in range(K - 1):
        later = model(**_perturbed(x, name, slice(t + 1, K)))
        torch.testing.assert_close(later[:, : t + 1], pred[:, : t + 1], rtol=0, atol=1e-6)


def test_own_action_does_not_change_its_prediction_but_own_state_does():
    model = _model()
    x = _inputs()
    pred = model(**x)
    for t in range(K):
        torch.testing.assert_close(model(**_perturbed(x, "actions", [t]))[:, t], pred[:, t], rtol=0, atol=1e-6)
        # Not vacuous: the step's own state and return-to-go are seen.
        for name in ("states", "returns_to_go"):
            assert (model(**_perturbed(x, name, [t]))[:, t] - pred[:, t]).abs().max() > 1e-5


def test_left_padding_gives_the_unpadded_predictions():
    model = _model()
    lengths = [1, 3, K]  # per row of the batch
    padded = _inputs(seed=2)
    garbage = _inputs(seed=3)
    unpadded_preds, unpadded_acts = [], []
    for row, length in enumerate(lengths):
        # The row's real steps: episode steps 4 ... 4 + length - 1, short windows left-padded.
        real = _inputs(b=1, k=length, seed=10 + row, first_step=4)
        unpadded_preds.append(model(**real)[0])
        unpadded_acts.append(model.act(**real)[0])
        pad = K - length
        for name in ("states", "actions", "returns_to_go", "timesteps"):
            padded[name][row, pad:] = real[name][0]
            padded[name][row, :pad] = garbage[name][row, :pad] * 1e6
        padded["mask"][row, :pad] = False
    padded["timesteps"][0, :2] = torch.tensor([-7, 10**6])  # outside the embedding table: ignored
    padded["states"][1, 0] = math.nan
    padded["returns_to_go"][0, 1] = math.inf

    pred = model(**padded)
    assert torch.isfinite(pred).all()  # padded positions are garbage, but finite
    for row, length in enumerate(lengths):
        torch.testing.assert_close(pred[row, K - length :], unpadded_preds[row], rtol=0, atol=1e-5)
    torch.testing.assert_close(model.act(**padded), torch.stack(unpadded_acts), rtol=0, atol=1e-5)


def test_act_is_the_last_prediction_and_refuses_a_padded_current_step():
    model = _model()
    x = _inputs()
    torch.testing.assert_close(model.act(**x), model(**x)[:, -1], rtol=0, atol=0)
    x["mask"][:] = False
    with pytest.raises(ValueError, match="last position"):
        model.act(**x)


def test_masked_action_mse_ignores_padded_steps():
    g = torch.Generator().manual_seed(0)
    pred, target = torch.randn(2, 4, 2, generator=g), torch.randn(2, 4, 2, generator=g)
    mask = torch.tensor([[False, True, True, True], [False, False, False, True]])
    loss = masked_action_mse(pred, target, mask)
    expected = ((pred - target)[mask] ** 2).mean()
    torch.testing.assert_close(loss, expected)
    changed = pred.clone()
    changed[~mask] = math.nan
    changed = changed.requires_grad_()
    changed_loss = masked_action_mse(changed, target, mask)
    assert changed_loss.item() == loss.item()
    changed_loss.backward()
    assert torch.isfinite(changed.grad).all() and (changed.grad[~mask] == 0).all()


def test_overfits_a_tiny_dataset():
    cfg = DTConfig(n_humans=2, hidden=32, n_layers=2, n_heads=2, context=6, max_timestep=16, dropout=0.0)
    torch.manual_seed(0)
    model = DecisionTransformer(cfg)
    x = _inputs(b=16, seed=4)
    x["mask"][:8, :2] = False  # half the windows are left-padded short ones
    target = torch.rand(16, K, 2, generator=torch.Generator().manual_seed(5)) * 1.6 - 0.8
    x["actions"] = target  # teacher forcing, as in training: the past actions are the targets
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(300):
        loss = masked_action_mse(model(**x), target, x["mask"])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] <= 0.1 * losses[0], (losses[0], losses[-1])


def test_states_are_standardised_by_the_set_statistics_and_saved_with_the_weights():
    g = torch.Generator().manual_seed(3)
    mean = torch.randn(TINY.state_dim, generator=g)
    std = torch.rand(TINY.state_dim, generator=g) + 0.5
    x = _inputs()
    standardised = ((x["states"].reshape(B, K, -1) - mean) / std).reshape(x["states"].shape)
    plain, model = _model(), _model()
    model.set_state_statistics(mean, std)
    torch.testing.assert_close(model(**x), plain(**{**x, "states": standardised}))
    restored = _model(seed=1)
    restored.load_state_dict(model.state_dict())
    torch.testing.assert_close(restored(**x), model(**x))


@pytest.mark.parametrize(
    "mean, std, message",
    [
        (torch.zeros(3), torch.ones(3), "expected"),
        (torch.zeros(TINY.state_dim), torch.zeros(TINY.state_dim), "std > 0"),
        (torch.full((TINY.state_dim,), math.nan), torch.ones(TINY.state_dim), "finite"),
    ],
)
def test_bad_state_statistics_are_refused(mean, std, message):
    with pytest.raises(ValueError, match=message):
        _model().set_state_statistics(mean, std)


SET = dataclasses.replace(TINY, state_encoder="set")


def _shared_robot(x):
    """``x`` with the robot's features (columns 0..5) of row 0 on every human's row, as observed."""
    states = x["states"].clone()
    states[..., :6] = states[..., :1, :6]
    return {**x, "states": states}


@pytest.mark.parametrize("implementation", ["reference", "fast"])
def test_set_encoder_dt_trains_under_both_implementations(implementation):
    cfg = dataclasses.replace(SET, implementation=implementation)
    model = _model(cfg).train()  # dropout on: the fast implementation's own masks
    assert isinstance(model.embed_state, SetEncoder)
    x = _inputs()
    x["mask"][0, :2] = False  # a left-padded window
    masked_action_mse(model(**x), x["actions"], x["mask"]).backward()
    grads = {name: p.grad for name, p in model.named_parameters()}
    assert all(g is not None and bool(torch.isfinite(g).all()) for g in grads.values())
    assert all(grads[name].abs().sum() > 0 for name in grads if name.startswith("embed_state."))


def test_set_encoder_dt_implementations_agree_without_dropout():
    reference, fast = (_model(dataclasses.replace(SET, implementation=impl)) for impl in ("reference", "fast"))
    x = _inputs()
    torch.testing.assert_close(fast(**x), reference(**x), rtol=1e-5, atol=1e-6)


def test_set_encoder_dt_ignores_the_humans_order_at_every_step():
    g = torch.Generator().manual_seed(3)
    mean = torch.randn(SET.state_dim, generator=g)  # per-slot statistics: the model pools them
    std = torch.rand(SET.state_dim, generator=g) + 0.5
    x = _shared_robot(_inputs())
    order = torch.stack([torch.randperm(SET.n_humans, generator=g) for _ in range(B * K)]).view(B, K, -1, 1)
    shuffled = {**x, "states": x["states"].gather(2, order.expand_as(x["states"]))}  # each step its own order
    assert not torch.equal(shuffled["states"], x["states"])
    model, flat = _model(SET), _model()
    for m in (model, flat):
        m.set_state_statistics(mean, std)
    torch.testing.assert_close(model(**shuffled), model(**x), rtol=0, atol=1e-6)
    assert (flat(**shuffled) - flat(**x)).abs().max() > 1e-4  # not vacuous: the flat layer reads the order


def test_offline_config_chooses_the_state_encoder():
    sizes = dict(hidden=16, dt_layers=1, dt_heads=1, rtgp_heads=2, context=4)
    dt, _ = offline.build_models(offline_config(state_encoder="set", **sizes), sim_config())
    assert isinstance(dt.embed_state, SetEncoder) and dt.cfg.state_encoder == "set"
    dt, _ = offline.build_models(offline_config(**sizes), sim_config())
    assert type(dt.embed_state) is torch.nn.Linear and dt.cfg.state_encoder == "flat"


def test_a_flat_dt_keeps_its_parameter_names():
    """The names the tracked checkpoints were saved with (data/checkpoints/offline/offline.pt)."""
    block = [
        f"{layer}.{kind}"
        for layer in ("ln_attn", "qkv", "proj", "ln_mlp", "mlp.0", "mlp.2")
        for kind in ("weight", "bias")
    ]
    expected = (
        [
            "embed_return.weight",
            "embed_return.bias",
            "embed_state.weight",
            "embed_state.bias",
            "embed_action.weight",
            "embed_action.bias",
            "embed_timestep.weight",
            "embed_ln.weight",
            "embed_ln.bias",
        ]
        + [f"blocks.{i}.{name}" for i in range(TINY.n_layers) for name in block]
        + [
            "ln_out.weight",
            "ln_out.bias",
            "predict_action.weight",
            "predict_action.bias",
            "standardize.mean",
            "standardize.std",
        ]
    )
    assert list(_model().state_dict()) == expected
    assert _model().embed_state.weight.shape == (TINY.hidden, TINY.state_dim)
