"""Online fine-tuning (Algorithm 1's online loop): timescales, budget, determinism, learning."""

import numpy as np
import pytest
import torch

from otofrl_lib.config import dataset_config, eval_config, offline_config, online_config, sim_config
from otofrl_lib.data import dataset, minari_store
from otofrl_lib.data.windows import TrajectoryWindows
from otofrl_lib.replay import EpisodeSource
from otofrl_lib.train import odt, offline, online
from otofrl_lib.train.common import CheckpointError, episode_digest

SIM = sim_config()
HORIZON = SIM.max_steps + 1
OFF = offline_config(
    precision="fp32",  # the exact arithmetic the bf16 tests compare with
    updates=4,
    batch_size=8,
    context=4,
    hidden=32,
    dt_layers=1,
    rtgp_heads=2,
    warmup_updates=1,
    dropout=0.0,
    checkpoint_every=4,
    holdout_fraction=0.0,
)
VAL = eval_config(split="val", n_episodes=16, batch_size=16)


@pytest.fixture(scope="module")
def windows():
    episodes = dataset.collect(SIM, dataset_config(n_episodes=64, batch_size=64), progress=False)
    return TrajectoryWindows(minari_store.pad_episodes(episodes, max_len=HORIZON), OFF.context, OFF.gamma)


def fresh_models(seed=0):
    torch.manual_seed(seed)
    return offline.build_models(OFF, SIM)


def run(windows, cfg, validation=None, models=None, *, sim=SIM, checkpoint=None, stop_after=None):
    dt, rtgp = models or fresh_models()
    replay = online.hybrid_replay(
        EpisodeSource(windows, np.ones(len(windows.lengths))), cfg, OFF.context, OFF.gamma, HORIZON
    )
    learner = online.OtofrlLearner(dt, rtgp, cfg, OFF, target_return=1.0, max_steps=sim.max_steps)
    return online.finetune(
        learner, replay, sim, cfg, validation=validation, checkpoint=checkpoint, stop_after=stop_after, progress=False
    ), replay


def test_fast_and_slow_update_counts_follow_the_parameters(windows):
    cfg = online_config(
        transitions=300,
        episodes_per_iteration=4,
        batch_size=8,
        dt_updates_per_iteration=1,
        rtgp_updates_per_iteration=3,
    )
    result, _ = run(windows, cfg)
    iterations = result.history["iteration"][-1]
    assert iterations >= 1
    assert result.learner.rtgp_sched.last_epoch == 3 * iterations
    assert result.learner.dt_sched.last_epoch == 1 * iterations
    assert result.learner.rtgp_opt.param_groups[0]["lr"] == cfg.rtgp_learning_rate
    assert result.learner.dt_opt.param_groups[0]["lr"] == cfg.dt_learning_rate


def test_fixed_target_ablation_leaves_the_rtgp_untouched(windows):
    cfg = online_config(transitions=200, episodes_per_iteration=4, batch_size=8, use_rtgp=False)
    dt, rtgp = fresh_models()
    before = [p.detach().clone() for p in rtgp.parameters()]
    result, _ = run(windows, cfg, models=(dt, rtgp))
    assert result.learner.rtgp_sched.last_epoch == 0 and "rtgp_loss" not in result.history
    assert all(torch.equal(a, b) for a, b in zip(before, rtgp.parameters()))
    assert result.learner.explorer().target == 1.0 and result.learner.explorer().rtgp is None


def test_budget_counts_every_online_transition_and_stops_once_spent(windows):
    cfg = online_config(transitions=350, episodes_per_iteration=4, batch_size=8, replay_capacity=250)
    result, replay = run(windows, cfg)
    per_iteration = np.diff(np.r_[0, result.history["transitions"]])
    assert result.online_transitions == result.history["transitions"][-1] >= cfg.transitions
    assert result.history["transitions"][-2] < cfg.transitions  # the last iteration was the one that crossed
    assert np.all(per_iteration >= cfg.episodes_per_iteration)
    assert replay.online.n_transitions <= cfg.replay_capacity


def test_same_seed_same_curves(windows):
    cfg = online_config(transitions=150, episodes_per_iteration=4, batch_size=8, eval_every=1)
    small_val = eval_config(split="val", n_episodes=4, batch_size=4)
    first, _ = run(windows, cfg, small_val)
    second, _ = run(windows, cfg, small_val)
    assert first.history == second.history


def test_fine_tuning_improves_a_weak_policy(windows):
    # An untrained DT barely moves and is run over by the humans; blending in the ORCA data
    # of D_p must teach it to reach goals within a few thousand online transitions.
    cfg = online_config(
        transitions=4000,
        episodes_per_iteration=8,
        batch_size=32,
        dt_updates_per_iteration=30,
        dt_learning_rate=1e-3,
        use_rtgp=False,
        eval_every=1000,
    )
    result, _ = run(windows, cfg, VAL)
    rewards, success = result.history["validation"]["reward"], result.history["validation"]["success_rate"]
    assert len(rewards) == 2  # before and after
    assert rewards[-1] > rewards[0] + 0.1 and success[-1] > success[0]


def test_load_pretrained_refuses_missing_and_unfinished_runs(windows, tmp_path):
    with pytest.raises(CheckpointError, match="no offline checkpoint"):
        offline.load_pretrained(tmp_path, OFF, SIM)
    offline.pretrain(windows, SIM, OFF, tmp_path, stop_after=2, progress=False)
    with pytest.raises(CheckpointError, match="did not finish"):
        offline.load_pretrained(tmp_path, OFF, SIM)
    offline.pretrain(windows, SIM, OFF, tmp_path, progress=False)
    dt, rtgp, target = offline.load_pretrained(tmp_path, OFF, SIM)
    assert not dt.training and not rtgp.training and np.isfinite(target)


def test_odt_replay_starts_with_the_best_offline_episodes_and_replaces_the_worst_first():
    episodes = dataset.collect(SIM, dataset_config(n_episodes=24, batch_size=24), progress=False)
    cfg = online_config(replay_capacity=300)
    replay = odt.odt_replay(episodes, cfg, OFF.context, OFF.gamma, HORIZON)
    returns = np.array([ep["rewards"].sum() for ep in episodes])  # undiscounted, online-dt's ranking
    kept = np.array([ep["rewards"].sum() for ep in replay.online.episodes])
    assert replay.online.n_transitions <= 300 and replay.split(8) == (0, 8)
    assert kept.min() >= np.sort(returns)[::-1][len(kept)]  # nothing left out beats anything kept
    first_out = replay.online.episodes[0]["seed"]
    replay.online.add(episodes[:1], np.ones(1))  # one online episode evicts from the front
    assert first_out not in [ep["seed"] for ep in replay.online.episodes]
    assert kept[0] == kept.min()


def test_odt_pretrains_and_fine_tunes_end_to_end(windows):
    episodes = dataset.collect(SIM, dataset_config(n_episodes=16, batch_size=16), progress=False)
    cfg = online_config(transitions=200, episodes_per_iteration=4, batch_size=8, dt_updates_per_iteration=1)
    learner, history, _ = odt.pretrain_odt(windows, SIM, OFF, cfg, eval_target=0.5, progress=False)
    assert len(history["odt_nll"]) == OFF.updates
    assert learner.explorer().target == pytest.approx(1.0) and learner.evaluator().target == 0.5
    start_temperature = float(learner.model.temperature().detach())
    replay = odt.odt_replay(episodes, cfg, OFF.context, OFF.gamma, HORIZON)
    result = online.finetune(learner, replay, SIM, cfg, progress=False)
    assert (
        result.online_transitions >= 200 and len(result.history["odt_temperature"]) == result.history["iteration"][-1]
    )
    # Adam's first step is exactly lr * sign(gradient): the temperature moves towards -|A|.
    first_entropy, first_temperature = result.history["odt_entropy"][0], result.history["odt_temperature"][0]
    assert first_entropy != learner.model.target_entropy
    assert (first_temperature - start_temperature) * (first_entropy - learner.model.target_entropy) < 0


def test_bf16_online_updates_track_fp32(windows):
    """The DT, RTGP and ODT updates under a bf16 autocast follow their fp32 losses on the same draws."""
    cfg = online_config(
        transitions=100,
        episodes_per_iteration=4,
        batch_size=8,
        dt_updates_per_iteration=2,
        rtgp_updates_per_iteration=2,
    )
    bf16 = offline_config(**{**OFF.__dict__, "precision": "bf16"})
    losses = {}
    for off in (OFF, bf16):
        torch.manual_seed(0)
        dt, rtgp = offline.build_models(off, SIM)
        learner = online.OtofrlLearner(dt, rtgp, cfg, off, target_return=1.0, max_steps=SIM.max_steps)
        replay = online.hybrid_replay(
            EpisodeSource(windows, np.ones(len(windows.lengths))), cfg, off.context, off.gamma, HORIZON
        )
        otofrl = learner.train_iteration(replay, np.random.default_rng(0))
        odt_learner, _, _ = odt.pretrain_odt(windows, SIM, off, cfg, eval_target=0.5, progress=False)
        losses[off.precision] = otofrl | odt_learner.update(windows.sample(8, np.random.default_rng(1)))
    for key, exact in losses["fp32"].items():
        assert np.isfinite(losses["bf16"][key]), key
        assert losses["bf16"][key] == pytest.approx(exact, rel=0.05, abs=1e-3), key


def _all_weights(learner):
    return torch.cat([t.detach().flatten().float() for t in _tensors(learner.training_state())])


def _tensors(state):
    for key in sorted(state, key=str):
        value = state[key]
        if isinstance(value, dict):
            yield from _tensors(value)
        elif isinstance(value, torch.Tensor):
            yield value


def test_resume_after_interruption_equals_uninterrupted(windows, tmp_path):
    cfg = online_config(
        transitions=600,
        episodes_per_iteration=2,
        batch_size=8,
        dt_updates_per_iteration=2,
        rtgp_updates_per_iteration=3,
        replay_capacity=250,
        eval_every=2,
        checkpoint_every=2,
    )
    small_val = eval_config(split="val", n_episodes=4, batch_size=4)

    def go(path, stop_after=None):
        dt, rtgp = fresh_models()
        replay = online.hybrid_replay(
            EpisodeSource(windows, np.ones(len(windows.lengths))), cfg, OFF.context, OFF.gamma, HORIZON
        )
        learner = online.OtofrlLearner(dt, rtgp, cfg, OFF, target_return=1.0, max_steps=SIM.max_steps)
        return online.finetune(
            learner, replay, SIM, cfg, validation=small_val, checkpoint=path, stop_after=stop_after, progress=False
        ), replay

    whole, whole_replay = go(None)
    interrupted, _ = go(tmp_path / "run.pt", stop_after=3)  # an odd count: saved off the cadence
    assert interrupted.history["iteration"][-1] == 3 < whole.history["iteration"][-1]
    resumed, resumed_replay = go(tmp_path / "run.pt")
    assert resumed.history == whole.history and resumed.online_transitions == whole.online_transitions
    torch.testing.assert_close(_all_weights(resumed.learner), _all_weights(whole.learner), rtol=0, atol=0)
    np.testing.assert_array_equal(resumed_replay.offline.errors, whole_replay.offline.errors)
    np.testing.assert_array_equal(resumed_replay.online.source.errors, whole_replay.online.source.errors)
    again, _ = go(tmp_path / "run.pt")  # finished: returned as it is, nothing trained
    assert again.history == whole.history and again.learner.dt_sched.last_epoch == whole.learner.dt_sched.last_epoch


def test_online_checkpoint_of_another_config_or_other_weights_is_refused(windows, tmp_path):
    cfg = online_config(
        transitions=100,
        episodes_per_iteration=4,
        batch_size=8,
        dt_updates_per_iteration=1,
        rtgp_updates_per_iteration=1,
    )
    path = tmp_path / "run.pt"

    def go(cfg, seed=0):
        dt, rtgp = fresh_models(seed)
        replay = online.hybrid_replay(
            EpisodeSource(windows, np.ones(len(windows.lengths))), cfg, OFF.context, OFF.gamma, HORIZON
        )
        learner = online.OtofrlLearner(dt, rtgp, cfg, OFF, target_return=1.0, max_steps=SIM.max_steps)
        return online.finetune(learner, replay, SIM, cfg, checkpoint=path, stop_after=1, progress=False)

    go(cfg)
    with pytest.raises(CheckpointError, match="online_fraction: checkpoint 0.5 vs config 0.25"):
        go(online_config(**{**cfg.__dict__, "online_fraction": 0.25}))
    with pytest.raises(CheckpointError, match="start: checkpoint"):
        go(cfg, seed=1)
    go(online_config(**{**cfg.__dict__, "transitions": 200}))  # a longer budget goes on
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(CheckpointError, match="run.pt: not a readable online checkpoint"):
        go(cfg)


def test_checkpoint_keeps_d_o_as_seeds_and_actions_and_refuses_a_changed_simulator(windows, tmp_path):
    # A budget one iteration leaves unfinished: only an unfinished run rebuilds D_o.
    cfg = online_config(
        transitions=10_000,
        episodes_per_iteration=4,
        batch_size=8,
        dt_updates_per_iteration=1,
        rtgp_updates_per_iteration=1,
    )
    path = tmp_path / "run.pt"
    _, replay = run(windows, cfg, checkpoint=path, stop_after=1)
    saved = torch.load(path, weights_only=False)["replay"]
    assert "online_episodes" not in saved and len(saved["online_seeds"]) == 4
    assert saved["online_digests"] == [episode_digest(ep) for ep in replay.online.episodes]
    with pytest.raises(CheckpointError, match="run.pt: the replay memory cannot be rebuilt: 4 of 4 episodes"):
        run(windows, cfg, sim=sim_config(human_v_pref=0.9), checkpoint=path, stop_after=1)


def test_a_finished_run_is_returned_without_rebuilding_d_o(windows, tmp_path):
    """Only training reads D_o, so a finished run loads where the simulator replays D_o otherwise (written
    with numpy's SVML kernels, before otofrl_lib.sim.libm; here another sim config), which the test above refuses for an
    unfinished one."""
    cfg = online_config(
        transitions=60, episodes_per_iteration=4, batch_size=8, dt_updates_per_iteration=1, rtgp_updates_per_iteration=1
    )
    done, _ = run(windows, cfg, checkpoint=tmp_path / "run.pt")
    again, replay = run(windows, cfg, sim=sim_config(human_v_pref=0.9), checkpoint=tmp_path / "run.pt")
    assert again.online_transitions == done.online_transitions >= cfg.transitions and again.history == done.history
    assert torch.equal(_all_weights(again.learner), _all_weights(done.learner))
    assert len(replay.online.episodes) == 0  # D_o was not rebuilt


def test_odt_pretraining_and_fine_tuning_resume_as_if_uninterrupted(windows, tmp_path):
    episodes = dataset.collect(SIM, dataset_config(n_episodes=16, batch_size=16), progress=False)
    off = offline_config(**{**OFF.__dict__, "updates": 6, "checkpoint_every": 2})
    cfg = online_config(
        transitions=200, episodes_per_iteration=4, batch_size=8, dt_updates_per_iteration=1, checkpoint_every=1
    )

    def go(folder, stop_pretraining=None, stop_online=None):
        learner, history, seconds = odt.pretrain_odt(
            windows,
            SIM,
            off,
            cfg,
            eval_target=0.5,
            checkpoint=folder / "pre.pt",
            stop_after=stop_pretraining,
            progress=False,
        )
        assert seconds > 0  # summed over the resumed parts
        if stop_pretraining is not None:
            return None, history
        replay = odt.odt_replay(episodes, cfg, OFF.context, OFF.gamma, HORIZON)
        return online.finetune(
            learner, replay, SIM, cfg, checkpoint=folder / "online.pt", stop_after=stop_online, progress=False
        ), history

    whole, whole_history = go(tmp_path / "a")
    go(tmp_path / "b", stop_pretraining=3)
    go(tmp_path / "b", stop_online=1)
    resumed, resumed_history = go(tmp_path / "b")
    assert resumed_history == whole_history and len(whole_history["odt_nll"]) == 6
    assert resumed.history == whole.history  # exploration draws included: the generator was restored
    torch.testing.assert_close(_all_weights(resumed.learner), _all_weights(whole.learner), rtol=0, atol=0)
    other = online_config(**{**cfg.__dict__, "odt_init_temperature": 0.2})
    with pytest.raises(CheckpointError, match="online.odt_init_temperature: checkpoint 0.1 vs config 0.2"):
        odt.pretrain_odt(
            windows, SIM, off, other, eval_target=0.5, checkpoint=tmp_path / "a" / "pre.pt", progress=False
        )
