"""Windows, the DT policy and offline pre-training: resume, refusal, learning on tiny data."""

import warnings

import numpy as np
import pytest
import torch

from otofrl_lib.config import dataset_config, eval_config, offline_config, sim_config
from otofrl_lib.data import dataset, minari_store
from otofrl_lib.data.windows import TrajectoryWindows, returns_to_go
from otofrl_lib.evaluate import evaluate
from otofrl_lib.policies.sequence import DecisionTransformerPolicy
from otofrl_lib.train import common, offline
from otofrl_lib.train.common import CheckpointError

SIM = sim_config()
TINY = offline_config(
    precision="fp32",  # the exact arithmetic the bf16 tests compare with
    updates=6,
    batch_size=8,
    context=4,
    hidden=16,
    dt_layers=1,
    dt_heads=1,
    rtgp_heads=2,
    warmup_updates=2,
    checkpoint_every=2,
    eval_every=3,
    eval_episodes=4,
    holdout_fraction=0.25,
)


@pytest.fixture(scope="module")
def padded():
    episodes = dataset.collect(SIM, dataset_config(n_episodes=8, batch_size=8), progress=False)
    return minari_store.pad_episodes(episodes)


def test_returns_to_go_discounts_per_step():
    rewards = np.array([[0.0, 0.5, 1.0, 0.0]])
    mask = np.array([[True, True, True, False]])
    np.testing.assert_allclose(returns_to_go(rewards, mask, 0.9), [[0.5 * 0.9 + 0.81, 0.5 + 0.9, 1.0, 0.0]])


def test_windows_are_left_padded_histories(padded):
    w = TrajectoryWindows(padded, context=4, gamma=0.99)
    b = w.windows_at(np.array([0, 0]), np.array([1, 10]))
    np.testing.assert_array_equal(b["mask"][0], [False, False, True, True])
    np.testing.assert_array_equal(b["timesteps"][1], [7, 8, 9, 10])
    np.testing.assert_array_equal(b["states"][0, 2], padded["observations"][0, 0])
    assert np.all(b["states"][0, :2] == 0)
    np.testing.assert_array_equal(b["prev_actions"][1, 0], padded["actions"][0, 6])
    assert w.n_transitions == padded["mask"].sum()


def test_fixed_target_policy_follows_the_return_recursion(padded):
    dt, _ = offline.build_models(TINY, SIM)
    policy = DecisionTransformerPolicy(dt, max_steps=SIM.max_steps, gamma=0.9, target_return=1.0)
    evaluate(policy, SIM, eval_config(n_episodes=3, batch_size=3), progress=False)
    t = int(policy.t[0])
    assert t > 1 and policy.rtg[0, 0] == pytest.approx(1.0)
    # R_{t+1} = (R_t - r_t) / gamma from the target on.
    np.testing.assert_allclose(
        policy.rtg[0, 1:t], (policy.rtg[0, : t - 1] - policy.rewards[0, : t - 1]) / 0.9, rtol=1e-5
    )
    with pytest.raises(ValueError, match="exactly one"):
        DecisionTransformerPolicy(dt, max_steps=100, gamma=0.9)


def _weights(run):
    return torch.cat([p.detach().flatten() for p in [*run.dt.parameters(), *run.rtgp.parameters()]])


def test_resume_after_interruption_equals_uninterrupted(padded, tmp_path):
    w = TrajectoryWindows(padded, TINY.context, TINY.gamma)
    whole = offline.pretrain(w, SIM, TINY, tmp_path / "a", progress=False)
    offline.pretrain(w, SIM, TINY, tmp_path / "b", stop_after=3, progress=False)  # "interrupted"
    resumed = offline.pretrain(w, SIM, TINY, tmp_path / "b", progress=False)
    assert resumed.update == whole.update == TINY.updates
    torch.testing.assert_close(_weights(resumed), _weights(whole), rtol=0, atol=0)
    assert resumed.history["dt_loss"] == whole.history["dt_loss"]


def test_checkpoint_of_another_configuration_is_refused(padded, tmp_path):
    w = TrajectoryWindows(padded, TINY.context, TINY.gamma)
    offline.pretrain(w, SIM, TINY, tmp_path, stop_after=2, progress=False)
    other = offline_config(**{**TINY.__dict__, "hidden": 32})
    with pytest.raises(CheckpointError, match="hidden: checkpoint 16 vs config 32"):
        offline.pretrain(w, SIM, other, tmp_path, progress=False)
    (tmp_path / offline.CHECKPOINT).write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="offline.pt"):
        offline.pretrain(w, SIM, TINY, tmp_path, progress=False)


def test_pretraining_learns_and_records_validation(padded, tmp_path):
    cfg = offline_config(**{**TINY.__dict__, "updates": 60, "learning_rate": 3e-3, "dropout": 0.0})
    train, held = offline.split_holdout(padded, cfg)
    run = offline.pretrain(
        train, SIM, cfg, tmp_path, validation=eval_config(split="val", n_episodes=4, batch_size=4), progress=False
    )
    assert np.mean(run.history["dt_loss"][-10:]) < 0.7 * np.mean(run.history["dt_loss"][:5])
    assert np.mean(run.history["rtgp_loss"][-10:]) < 0.7 * np.mean(run.history["rtgp_loss"][:5])
    assert run.history["validation"]["step"] == [3 * i for i in range(1, 21)]
    errors = offline.holdout_errors(run.rtgp, train, held)
    assert set(errors) == {"rtgp_mse", "constant_mse"} and errors["rtgp_mse"] > 0


def test_bf16_updates_track_fp32_and_resume_across_precisions(padded, tmp_path):
    w = TrajectoryWindows(padded, TINY.context, TINY.gamma)
    exact = offline.pretrain(w, SIM, TINY, tmp_path / "fp32", progress=False)
    bf16 = offline_config(**{**TINY.__dict__, "precision": "bf16"})
    mixed = offline.pretrain(w, SIM, bf16, tmp_path / "bf16", progress=False)
    # Same batches and dropout draws; only the rounding of the matrix products differs.
    np.testing.assert_allclose(mixed.history["dt_loss"], exact.history["dt_loss"], rtol=0.05)
    np.testing.assert_allclose(mixed.history["rtgp_loss"], exact.history["rtgp_loss"], rtol=0.05)
    assert not torch.equal(_weights(mixed), _weights(exact))
    assert all(p.dtype == torch.float32 for p in mixed.dt.parameters())  # the weights stay fp32
    # Precision is how the updates are computed, not what is trained: a checkpoint resumes under either.
    offline.pretrain(w, SIM, TINY, tmp_path / "switch", stop_after=3, progress=False)
    resumed = offline.pretrain(w, SIM, bf16, tmp_path / "switch", progress=False)
    assert resumed.update == TINY.updates


def test_unknown_precision_is_refused_with_the_allowed_values():
    with pytest.raises(ValueError, match="precision.*fp32.*bf16"):
        offline_config(precision="fp16")


@pytest.mark.parametrize("native", [True, False])
def test_bf16_on_a_cpu_without_bf16_matrix_units_warns_once_and_names_the_key(native, monkeypatch):
    monkeypatch.setattr(common, "cpu_multiplies_bf16", lambda: native)
    cpu = torch.device("cpu")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")  # Python's own filter: once per calling line
        for _ in range(3):
            with common.autocast(cpu, "bf16"):
                y = torch.ones(2, 2) @ torch.ones(2, 2)
        with common.autocast(cpu, "fp32"):
            torch.ones(2, 2) @ torch.ones(2, 2)
    assert y.dtype == torch.bfloat16  # slow or not, the arithmetic is the same
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == (0 if native else 1)
    assert all("offline.precision" in m and "'fp32'" in m for m in messages)


def test_state_statistics_cover_the_real_steps_and_centre_constant_features(padded, tmp_path):
    w = TrajectoryWindows(padded, TINY.context, TINY.gamma)
    mean, std = w.state_statistics()
    real = padded["observations"][padded["mask"]].reshape(int(padded["mask"].sum()), -1).astype(np.float64)
    np.testing.assert_allclose(mean, real.mean(0), rtol=1e-5, atol=1e-6)
    constant = real.std(0) < 1e-6  # the radii and v_pref
    assert constant.any() and np.all(std[constant] == 1.0)
    np.testing.assert_allclose(std[~constant], real.std(0)[~constant], rtol=1e-5)
    # Pre-training standardises by the data it trains on, and the checkpoint keeps them.
    run = offline.pretrain(w, SIM, TINY, tmp_path, progress=False)
    np.testing.assert_array_equal(run.dt.standardize.mean.numpy(), mean)
    dt, _, _ = offline.load_pretrained(tmp_path, TINY, SIM)
    np.testing.assert_array_equal(dt.standardize.std.numpy(), std)
