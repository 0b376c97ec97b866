"""The fast implementation of the DT and the RTGP computes the reference's function.

On the same weights and the same dropout masks: outputs and gradients in fp32 to 1e-5, and under
bf16 autocast as close to the fp32 function as the reference is. A short training run gives the
same losses. The masks have the right statistics and follow torch's seed; the tracked checkpoints
load into the fast implementation and predict what the reference predicts.
"""

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from otofrl_lib.config import dataset_config, load_params, offline_config, sim_config
from otofrl_lib.data import dataset, minari_store
from otofrl_lib.data.windows import TrajectoryWindows
from otofrl_lib.models import dropout
from otofrl_lib.models.dt import DecisionTransformer, DTConfig, masked_action_mse
from otofrl_lib.models.rtgp import RTGP, RTGPConfig, masked_mse
from otofrl_lib.paths import repo_root
from otofrl_lib.train import offline

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py

N, K, B = 3, 6, 8
RTGP_SIZES = dict(n_humans=N, hidden=32, n_heads=2, max_timestep=32, context=K, dropout=0.1)
DT_SIZES = dict(n_humans=N, hidden=32, n_layers=2, n_heads=2, context=K, max_timestep=32, dropout=0.1)


def _inputs(seed: int = 0) -> dict[str, torch.Tensor]:
    """A batch of windows; window i has i % K padded steps on the left."""
    g = torch.Generator().manual_seed(seed)
    mask = torch.arange(K) >= (torch.arange(B) % K)[:, None]  # [B, K]
    return {
        "states": torch.randn(B, K, N, 13, generator=g),
        "actions": torch.rand(B, K, 2, generator=g) * 2 - 1,
        "rewards": torch.randn(B, K, generator=g),
        "returns": torch.randn(B, K, generator=g),
        "timesteps": torch.randint(0, 32 - K, (B, 1), generator=g) + torch.arange(K),
        "mask": mask,
    }


DRAW = dropout.keep_mask  # the real draw, kept before the tests patch the module's name


class MaskTape:
    """Records the masks the fast implementation draws, then replays them, in the same order, as the
    reference's dropout (each mask scaled by 1 / (1 - p), as ``nn.Dropout`` scales)."""

    def __init__(self):
        self.masks, self.position = [], 0

    def draw(self, shape, p, device):
        self.masks.append(DRAW(shape, p, device))
        return self.masks[-1]

    def next_mask(self, *_) -> torch.Tensor:
        self.position += 1
        return self.masks[self.position - 1]

    def replay(self, x: torch.Tensor, p: float) -> torch.Tensor:
        mask = self.next_mask()
        if mask.shape != x.shape:  # the fast DT's last block draws for its state tokens (1, 4, 7, ...) alone;
            full = torch.ones(x.shape, dtype=mask.dtype)  # the reference's other rows are never read
            full[..., 1::3, :] = mask
            mask = full
        return x * mask / (1 - p)


class ReplayedDropout(nn.Module):
    def __init__(self, tape: MaskTape, p: float):
        super().__init__()
        self.tape, self.p = tape, p

    def forward(self, x):
        return self.tape.replay(x, self.p)


def _attention_with_tape(tape: MaskTape):
    """torch's scaled_dot_product_attention as its documentation writes it, dropout from the tape."""

    def attention(q, k, v, attn_mask, dropout_p=0.0):
        scores = (q @ k.transpose(-1, -2) / math.sqrt(q.shape[-1])).masked_fill(~attn_mask, float("-inf"))
        weights = torch.softmax(scores, dim=-1)
        return (tape.replay(weights, dropout_p) if dropout_p else weights) @ v

    return attention


def _pair(kind: str, monkeypatch, tape: MaskTape):
    """(fast, reference) models of ``kind`` with the same weights, in training mode; the reference's
    dropout replays what the fast one draws."""
    models = []
    for implementation in ("fast", "reference"):
        torch.manual_seed(0)
        cfg = (RTGPConfig if kind == "rtgp" else DTConfig)(
            **(RTGP_SIZES if kind == "rtgp" else DT_SIZES), implementation=implementation
        )
        models.append((RTGP if kind == "rtgp" else DecisionTransformer)(cfg).train())
    fast, reference = models
    for module in list(reference.modules()):
        for child, sub in list(module.named_children()):
            if isinstance(sub, nn.Dropout):
                setattr(module, child, ReplayedDropout(tape, sub.p))
    monkeypatch.setattr(dropout, "keep_mask", tape.draw)
    monkeypatch.setattr(F, "scaled_dot_product_attention", _attention_with_tape(tape))
    return fast, reference


def _loss_and_grads(kind: str, model, x: dict, precision: str = "fp32", last_only: bool = False):
    """Prediction and the gradient of every named parameter for a loss over the real steps."""
    model.zero_grad()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
        if kind == "rtgp":
            pred = model(x["states"], x["actions"], x["rewards"], x["timesteps"], x["mask"], last_only=last_only)
            target, mask = (x["returns"][:, -1:], x["mask"][:, -1:]) if last_only else (x["returns"], x["mask"])
            loss = masked_mse(pred.float(), target, mask)
        else:
            pred = model(x["states"], x["actions"], x["returns"], x["timesteps"], x["mask"])
            loss = masked_action_mse(pred.float(), x["actions"], x["mask"])
    loss.backward()
    return pred.detach().float(), {name: p.grad.clone() for name, p in model.named_parameters() if p.grad is not None}


CASES = [("rtgp", False), ("rtgp", True), ("dt", False)]


@pytest.mark.parametrize("kind,last_only", CASES)
def test_fast_equals_reference_in_fp32_on_the_same_masks(kind, last_only, monkeypatch):
    tape = MaskTape()
    fast, reference = _pair(kind, monkeypatch, tape)
    x = _inputs()
    fast_pred, fast_grads = _loss_and_grads(kind, fast, x, last_only=last_only)
    ref_pred, ref_grads = _loss_and_grads(kind, reference, x, last_only=last_only)
    assert tape.masks and tape.position == len(tape.masks)  # every drawn mask was replayed once
    assert any(bool((m == 0).any()) for m in tape.masks)  # dropout did drop
    real = x["mask"][:, -1:] if kind == "rtgp" and last_only else x["mask"]  # padded outputs are meaningless
    torch.testing.assert_close(fast_pred[real], ref_pred[real], rtol=1e-5, atol=1e-5)
    assert fast_grads.keys() == ref_grads.keys()
    for name, grad in ref_grads.items():
        torch.testing.assert_close(fast_grads[name], grad, rtol=1e-5, atol=1e-5, msg=name)


@pytest.mark.parametrize("kind,last_only", CASES)
def test_fast_is_as_close_to_fp32_as_the_reference_under_bf16(kind, last_only, monkeypatch):
    """bf16 keeps 8 mantissa bits, so both implementations round each product by up to 2^-9 relative,
    at different points (the fast one scales weights before the cast and fuses the Q, K, V products).
    The tolerance is therefore relative to the reference's own bf16 error: the fast implementation's
    distance to the fp32 function may be at most twice the reference's, for the prediction and for
    the gradients of all parameters taken together (one parameter's error alone is a few numbers'
    rounding and varies by a factor of 2 either way between the two)."""
    x = _inputs()
    tape = MaskTape()
    fast, reference = _pair(kind, monkeypatch, tape)
    exact_pred, exact_grads = _loss_and_grads(kind, fast, x, last_only=last_only)  # draws the masks, fp32
    results = {}
    for name, model in (("fast", fast), ("reference", reference)):
        tape.position = 0
        if name == "fast":  # the fast model replays the recorded masks too
            monkeypatch.setattr(dropout, "keep_mask", tape.next_mask)
        results[name] = _loss_and_grads(kind, model, x, precision="bf16", last_only=last_only)
    real = x["mask"][:, -1:] if kind == "rtgp" and last_only else x["mask"]

    def relative_errors(pred, grads) -> tuple[float, float]:
        """Distance to the fp32 function: of the prediction, and of all parameters' gradients together."""
        names = list(exact_grads)
        exact = torch.cat([exact_grads[name].flatten() for name in names])
        got = torch.cat([grads[name].flatten() for name in names])
        pred_error = (pred[real] - exact_pred[real]).norm() / exact_pred[real].norm()
        return float(pred_error), float((got - exact).norm() / exact.norm())

    fast_errors = relative_errors(*results["fast"])
    reference_errors = relative_errors(*results["reference"])
    assert min(reference_errors) > 0  # bf16 did round
    for fast_error, reference_error in zip(fast_errors, reference_errors):
        assert fast_error <= 2 * reference_error


@pytest.fixture(scope="module")
def windows():
    sim = sim_config()
    episodes = dataset.collect(sim, dataset_config(n_episodes=8, batch_size=8), progress=False)
    return TrajectoryWindows(minari_store.pad_episodes(episodes, max_len=sim.max_steps + 1), 4, 0.99)


def test_short_training_run_gives_the_same_losses(windows, tmp_path):
    """Dropout off (with it on the implementations draw other masks): 12 updates of both networks."""
    losses = {}
    for implementation in ("reference", "fast"):
        cfg = offline_config(
            updates=12,
            batch_size=16,
            context=4,
            hidden=32,
            dt_layers=2,
            dt_heads=2,
            rtgp_heads=2,
            warmup_updates=2,
            dropout=0.0,
            checkpoint_every=12,
            holdout_fraction=0.0,
            implementation=implementation,
        )
        run = offline.pretrain(windows, sim_config(), cfg, tmp_path / implementation, progress=False)
        losses[implementation] = np.array([run.history["dt_loss"], run.history["rtgp_loss"]])
    np.testing.assert_allclose(losses["fast"], losses["reference"], rtol=1e-3)  # the same to 3 digits


def test_a_run_resumes_in_the_other_implementation(windows, tmp_path):
    """The implementation is not part of a run's identity, like offline.precision."""
    base = dict(
        updates=4,
        batch_size=8,
        context=4,
        hidden=16,
        dt_layers=1,
        rtgp_heads=2,
        warmup_updates=1,
        checkpoint_every=2,
        holdout_fraction=0.0,
    )
    offline.pretrain(
        windows,
        sim_config(),
        offline_config(**base, implementation="reference"),
        tmp_path,
        stop_after=2,
        progress=False,
    )
    run = offline.pretrain(
        windows, sim_config(), offline_config(**base, implementation="fast"), tmp_path, progress=False
    )
    assert run.update == 4 and run.history["update"] == [1, 2, 3, 4]


def test_keep_mask_statistics_and_seeding():
    torch.manual_seed(0)
    mask = dropout.keep_mask((1000, 1000), 0.1, torch.device("cpu"))
    assert mask.dtype == torch.uint8 and mask.shape == (1000, 1000) and set(mask.unique().tolist()) == {0, 1}
    sigma = math.sqrt(0.1 * 0.9 / mask.numel())
    assert abs(float(mask.float().mean()) - 0.9) < 5 * sigma
    # Rows and columns are independent draws: neighbours agree as often as independent coins would.
    agree = float((mask[:, 1:] == mask[:, :-1]).float().mean())
    assert abs(agree - (0.9**2 + 0.1**2)) < 0.002
    torch.manual_seed(0)
    assert torch.equal(dropout.keep_mask((1000, 1000), 0.1, torch.device("cpu")), mask)  # the seed decides
    state = torch.get_rng_state()
    following = dropout.keep_mask((7, 5), 0.3, torch.device("cpu"))
    torch.set_rng_state(state)  # as a resumed run restores the checkpoint's generator state
    assert torch.equal(dropout.keep_mask((7, 5), 0.3, torch.device("cpu")), following)
    assert not torch.equal(dropout.keep_mask((7, 5), 0.3, torch.device("cpu")), following)
    assert bool((dropout.keep_mask((3, 4), 0.0, torch.device("cpu")) == 1).all())
    with pytest.raises(ValueError, match="0 <= p < 1"):
        dropout.keep_mask((3,), 1.0, torch.device("cpu"))


def test_implementation_is_validated():
    with pytest.raises(ValueError, match="implementation"):
        DTConfig(implementation="quick")
    with pytest.raises(ValueError, match="implementation"):
        RTGPConfig(implementation="quick")
    with pytest.raises(ValueError, match="implementation"):
        offline_config(implementation="quick")


def test_tracked_checkpoint_loads_into_the_fast_implementation_and_predicts_alike():
    params = load_params(repo_root() / "params.yaml")
    sim = sim_config(params["sim"])
    run_dir = repo_root() / "data" / "checkpoints" / "offline"
    models = {
        impl: offline.load_pretrained(run_dir, offline_config(params["offline"], implementation=impl), sim)
        for impl in ("reference", "fast")
    }
    g = torch.Generator().manual_seed(1)
    k = params["offline"]["context"]
    states = torch.randn(4, k, sim.n_humans, 13, generator=g)
    actions, rewards = torch.rand(4, k, 2, generator=g), torch.randn(4, k, generator=g) * 0.1
    timesteps, mask = torch.arange(k).repeat(4, 1), torch.ones(4, k, dtype=torch.bool)
    predicted = {}
    for impl, (dt, rtgp, _) in models.items():
        rtg = rtgp(states, actions, rewards, timesteps, mask)
        predicted[impl] = (rtg, dt.act(states, actions, rtg, timesteps, mask))
    for ours, theirs in zip(predicted["fast"], predicted["reference"]):
        torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-5)
