"""The online phase's repairs (docs/dt_repairs.md): each switch does what it says, and is off by default."""

import dataclasses
import json

import numpy as np
import pytest
import torch
import yaml

from otofrl_lib import config, pipeline
from otofrl_lib.benchmark import dt_repairs, screen
from otofrl_lib.config import dataset_config, eval_config, offline_config, online_config, sim_config
from otofrl_lib.data import dataset, minari_store
from otofrl_lib.data.windows import TrajectoryWindows
from otofrl_lib.models.dt import masked_action_mse
from otofrl_lib.replay import EpisodeSource, HybridReplay, OnlineBuffer, PriorityWeights
from otofrl_lib.train import odt, offline, online
from otofrl_lib.train.common import IDENTITY_DEFAULTS, CheckpointError, load_state, save_atomic
from otofrl_lib.train.losses import expectile_loss
from otofrl_lib.train.td3 import q_term

SIM = sim_config()
HORIZON = SIM.max_steps + 1
OFF = offline_config(
    precision="fp32",
    updates=4,
    batch_size=8,
    context=4,
    hidden=32,
    dt_layers=1,
    rtgp_heads=2,
    warmup_updates=1,
    dropout=0.1,
    checkpoint_every=4,
    holdout_fraction=0.0,
    eval_every=2,
)
SMALL = dict(transitions=200, episodes_per_iteration=4, batch_size=8, dt_updates_per_iteration=2)
TD3 = dict(dt_td3_alpha=2.5, dt_td3_hidden=16, dt_td3_layers=1)
# Every OTOFRL switch on at once.
ALL_ON = TD3 | dict(dt_exploration_noise=0.2, rtgp_expectile=0.8, priority_rule="return_first", replay_blend="union")


@pytest.fixture(scope="module")
def episodes():
    return dataset.collect(SIM, dataset_config(n_episodes=32, batch_size=32), progress=False)


@pytest.fixture(scope="module")
def windows(episodes):
    return TrajectoryWindows(minari_store.pad_episodes(episodes, max_len=HORIZON), OFF.context, OFF.gamma)


def learner_and_replay(windows, cfg, seed=0):
    torch.manual_seed(seed)
    dt, rtgp = offline.build_models(OFF, SIM)
    dt.set_state_statistics(*windows.state_statistics())
    replay = online.hybrid_replay(
        EpisodeSource(windows, np.ones(len(windows.lengths))), cfg, OFF.context, OFF.gamma, HORIZON
    )
    learner = online.OtofrlLearner(
        dt, rtgp, cfg, OFF, target_return=1.0, max_steps=SIM.max_steps, state_statistics=windows.state_statistics()
    )
    return learner, replay


def test_every_repair_is_off_by_default_and_old_checkpoints_read_as_the_defaults():
    cfg = config.OnlineConfig()
    assert (cfg.replay_blend, cfg.priority_rule, cfg.rtgp_expectile) == ("fixed_share", "paper", 0.5)
    assert (cfg.dt_exploration_noise, cfg.dt_td3_alpha, cfg.odt_lr_schedule) == (0.0, 0.0, "carried")
    assert {k: getattr(cfg, k) for k in config.ONLINE_REPAIRS}.items() <= IDENTITY_DEFAULTS.items()
    assert config.ONLINE_REPAIRS[0] == "replay_blend" and config.ONLINE_REPAIRS[-1] == "odt_online_warmup_updates"
    assert not cfg.dt_carry_optimizer


@pytest.mark.parametrize(
    ("key", "value", "allowed"),
    [
        ("replay_blend", "all", r"one of \['fixed_share', 'union'\]"),
        ("priority_rule", "best", r"one of \['paper', 'return_first'\]"),
        ("odt_lr_schedule", "cosine", r"one of \['carried', 'restart'\]"),
        ("rtgp_expectile", 1.0, r"\(0, 1\)"),
        ("dt_td3_alpha", -1.0, ">= 0"),
    ],
)
def test_a_bad_switch_names_its_key_and_the_allowed_values(key, value, allowed):
    with pytest.raises(config.ConfigError, match=rf"online.{key} = .*allowed {allowed}"):
        online_config(**{key: value})


def test_defaults_leave_the_update_path_as_it_was(windows):
    """No critics, one batch per DT update, eq. 15's plain squared error: the draws and the losses of before."""
    cfg = online_config(**SMALL)
    learner, replay = learner_and_replay(windows, cfg)
    assert learner.td3 is None and "td3" not in learner.training_state()
    drawn = []
    sample = replay.sample
    replay.sample = lambda n, rng: drawn.append(n) or sample(n, rng)
    losses = learner.train_iteration(replay, np.random.default_rng(0))
    assert list(losses) == ["rtgp_loss", "dt_loss"]
    assert len(drawn) == cfg.rtgp_updates_per_iteration + cfg.dt_updates_per_iteration
    assert learner.explorer().noise == 0.0


def test_the_expectile_at_one_half_is_eq_15s_squared_error_bit_for_bit():
    error = torch.randn(64, dtype=torch.float32, requires_grad=True)
    mse, expectile = error.pow(2).mean(), 2.0 * expectile_loss(-error, 0.5)
    assert torch.equal(mse, expectile)
    (g_mse,) = torch.autograd.grad(mse, error)
    (g_expectile,) = torch.autograd.grad(2.0 * expectile_loss(-error, 0.5), error)
    assert torch.equal(g_mse, g_expectile)
    # tau > 0.5: a return above the prediction (G > R̂, error < 0) costs more than one below it.
    assert expectile_loss(torch.tensor([1.0]), 0.8) > expectile_loss(torch.tensor([-1.0]), 0.8)


def test_an_upper_expectile_rtgp_predicts_above_the_mean(windows):
    """The same RTGP updates at tau 0.9 end higher on the same batches than at tau 0.5."""
    predictions = {}
    for tau in (0.5, 0.9):
        cfg = online_config(**SMALL, rtgp_expectile=tau, rtgp_learning_rate=3e-3, priority_error=0.0)
        learner, replay = learner_and_replay(windows, cfg)
        rng = np.random.default_rng(0)
        for _ in range(60):
            learner.rtgp_update(replay, rng)
        batch, _ = replay.sample(256, np.random.default_rng(1))
        with torch.no_grad():
            learner.rtgp.eval()
            b = {k: torch.as_tensor(v) for k, v in batch.items()}
            predictions[tau] = float(online.last_step_error(learner.rtgp, b).mean())
    assert predictions[0.9] > predictions[0.5]


def test_the_td3_term_changes_the_dts_gradient_and_vanishes_at_alpha_zero(windows):
    cfg = online_config(**SMALL, **TD3)
    learner, replay = learner_and_replay(windows, cfg)
    batch, _ = replay.sample(8, np.random.default_rng(0))
    b = {k: torch.as_tensor(v) for k, v in batch.items()}
    learner.dt.eval()  # no dropout: the two gradients differ by the term alone

    def gradient(with_term: bool):
        learner.dt.zero_grad()
        predicted = learner.dt(b["states"], b["actions"], b["returns_to_go"], b["timesteps"], b["mask"])
        loss = masked_action_mse(predicted, b["actions"], b["mask"])
        if with_term:
            loss = loss + learner.td3.actor_term(b, predicted)
        loss.backward()
        return learner.dt.predict_action.weight.grad.clone()

    assert not torch.allclose(gradient(True), gradient(False))
    states, actions = torch.randn(5, 65), torch.randn(5, 2, requires_grad=True)
    (zero,) = torch.autograd.grad(q_term(learner.td3.critic, states, actions, 0.0), actions)
    assert torch.equal(zero, torch.zeros_like(actions))
    assert (
        online_config(**SMALL).dt_td3_alpha == 0 and learner_and_replay(windows, online_config(**SMALL))[0].td3 is None
    )


def test_td3_steps_the_critics_with_the_policy_delay_and_the_targets_after_each_dt_step(windows):
    cfg = online_config(**SMALL, **TD3, dt_td3_policy_delay=3)
    learner, replay = learner_and_replay(windows, cfg)
    target_before = [p.clone() for p in learner.td3.policy_target.parameters()]
    losses = learner.train_iteration(replay, np.random.default_rng(0))
    assert learner.td3.updates == 3 * cfg.dt_updates_per_iteration
    assert learner.dt_sched.last_epoch == cfg.dt_updates_per_iteration
    assert {"dt_loss", "dt_td3_loss", "critic_loss", "q_data"} <= set(losses)
    assert any(not torch.equal(a, b) for a, b in zip(target_before, learner.td3.policy_target.parameters()))
    with pytest.raises(ValueError, match="dt_td3_alpha > 0 needs D_p's state statistics"):
        online.OtofrlLearner(learner.dt, learner.rtgp, cfg, OFF, target_return=1.0, max_steps=SIM.max_steps)


def test_successors_are_the_next_windows_and_drop_a_truncated_end(windows):
    replay = online.hybrid_replay(
        EpisodeSource(windows, np.ones(len(windows.lengths))), online_config(), OFF.context, OFF.gamma, HORIZON
    )
    batch, picks = replay.sample(64, np.random.default_rng(0))
    after = replay.successors(picks)
    last = picks.step == windows.lengths[picks.episode] - 1
    ended = windows.terminations[picks.episode, picks.step]
    np.testing.assert_array_equal(after["keep"], ~last | ended)
    np.testing.assert_array_equal(after["terminated"], ended.astype(np.float32))
    np.testing.assert_array_equal(after["rewards"], windows.rewards[picks.episode, picks.step])
    inner = ~last
    np.testing.assert_array_equal(after["next"]["states"][inner, -2], batch["states"][inner, -1])  # shifted by one
    np.testing.assert_array_equal(
        after["next"]["states"][inner, -1], windows.states[picks.episode, picks.step + 1][inner]
    )


def test_exploration_noise_only_while_collecting(windows):
    cfg = online_config(**SMALL, dt_exploration_noise=0.3)
    learner, _ = learner_and_replay(windows, cfg)
    explorer, evaluator = learner.explorer(), learner.evaluator()
    assert explorer.noise == pytest.approx(0.3 * SIM.v_max) and evaluator.noise == 0.0
    obs = windows.states[:4, 0]
    torch.manual_seed(0)
    noisy = explorer.act(obs)
    clean = evaluator.act(obs)
    assert not np.allclose(noisy, clean) and np.all(np.abs(noisy) <= SIM.v_max)
    assert np.array_equal(explorer.actions[np.arange(4), 0], noisy)  # the history holds the action played
    torch.manual_seed(0)
    assert np.array_equal(learner._policy().act(obs), clean)  # no noise: the deterministic action


def test_union_blend_draws_in_proportion_to_each_parts_transitions(windows, episodes):
    cfg = online_config(replay_blend="union", replay_capacity=10_000)
    replay = online.hybrid_replay(
        EpisodeSource(windows, np.ones(len(windows.lengths))), cfg, OFF.context, OFF.gamma, HORIZON
    )
    assert replay.split(256) == (256, 0)
    replay.online.add(episodes[:8], np.ones(8))
    n_o, n_p = replay.online.n_transitions, windows.n_transitions
    assert replay.split(256) == (256 - round(256 * n_o / (n_o + n_p)), round(256 * n_o / (n_o + n_p)))
    fixed = online.hybrid_replay(
        EpisodeSource(windows, np.ones(len(windows.lengths))), online_config(), 4, 0.99, HORIZON
    )
    fixed.online.add(episodes[:8], np.ones(8))
    assert fixed.split(256) == (128, 128)
    with pytest.raises(ValueError, match=r"replay blend = 'all': allowed \['fixed_share', 'union'\]"):
        HybridReplay(None, OnlineBuffer(10, 4, 0.99, HORIZON), 1.0, PriorityWeights(), "all")


def test_return_first_puts_a_success_above_any_error(windows):
    errors = np.linspace(0.0, 5.0, len(windows.lengths))
    source = EpisodeSource(windows, errors)
    w = PriorityWeights(1.0, 1.0, 1.0, "return_first")
    best = max(source.returns.max(), 1e-12)
    expected = (
        1.0 + source.success * (1.0 + np.clip(source.returns, 0, None) / best) + source.risk + errors / errors.max()
    )
    np.testing.assert_allclose(source.priorities(w), expected)
    no_risk = PriorityWeights(1.0, 0.0, 1.0, "return_first")
    successes, failures = source.priorities(no_risk)[source.success], source.priorities(no_risk)[~source.success]
    assert successes.min() >= failures.max()
    with pytest.raises(ValueError, match=r"PriorityWeights.rule = 'x': allowed \['paper', 'return_first'\]"):
        PriorityWeights(rule="x")


def test_every_switch_on_resumes_bit_for_bit(windows, tmp_path):
    cfg = online_config(**(SMALL | ALL_ON | dict(rtgp_updates_per_iteration=2, transitions=400, checkpoint_every=1)))
    small_val = eval_config(split="val", n_episodes=2, batch_size=2)

    def go(path, stop_after=None):
        learner, replay = learner_and_replay(windows, cfg)
        return online.finetune(
            learner, replay, SIM, cfg, validation=small_val, checkpoint=path, stop_after=stop_after, progress=False
        )

    whole = go(None)
    go(tmp_path / "run.pt", stop_after=1)
    resumed = go(tmp_path / "run.pt")
    assert resumed.history == whole.history and "critic_loss" in whole.history
    for a, b in zip(_tensors(resumed.learner.training_state()), _tensors(whole.learner.training_state())):
        assert torch.equal(a, b)


def test_odt_restart_warms_up_from_the_new_step_size_and_keeps_lambs_moments(windows, episodes, tmp_path):
    cfg = online_config(**SMALL, **TD3, odt_lr_schedule="restart", odt_online_learning_rate=2e-4)
    cfg = online_config(**{**dataclasses.asdict(cfg), "odt_online_warmup_updates": 4, "checkpoint_every": 1})
    learner, _, _ = odt.pretrain_odt(windows, SIM, OFF, cfg, eval_target=0.5, progress=False)
    moments = [s["exp_avg"].clone() for s in learner.opt.state.values()]
    learner.begin_online(windows.state_statistics())
    assert all(torch.equal(s["exp_avg"], m) for s, m in zip(learner.opt.state.values(), moments))
    lrs = []
    for _ in range(6):
        lrs.append(learner.opt.param_groups[0]["lr"])
        learner.sched.step()
    assert lrs == pytest.approx([2e-4 * k / 4 for k in (1, 2, 3, 4, 4, 4)])

    def go(folder, stop_online=None):
        learner, _, _ = odt.pretrain_odt(
            windows, SIM, OFF, cfg, eval_target=0.5, checkpoint=folder / "pre.pt", progress=False
        )
        learner.begin_online(windows.state_statistics())
        replay = odt.odt_replay(episodes, cfg, OFF.context, OFF.gamma, HORIZON)
        return online.finetune(
            learner, replay, SIM, cfg, checkpoint=folder / "online.pt", stop_after=stop_online, progress=False
        )

    whole = go(tmp_path / "a")
    assert "odt_td3_loss" in whole.history and "critic_loss" in whole.history
    go(tmp_path / "b", stop_online=1)
    resumed = go(tmp_path / "b")
    assert resumed.history == whole.history
    for a, b in zip(_tensors(resumed.learner.training_state()), _tensors(whole.learner.training_state())):
        assert torch.equal(a, b)


def test_pretraining_keeps_the_earliest_best_validation_state_and_load_selected_takes_it(windows, tmp_path):
    val = eval_config(split="val", n_episodes=2, batch_size=2)
    run = offline.pretrain(windows, SIM, OFF, tmp_path, validation=val, progress=False)
    curve = run.history["validation"]
    best = int(np.argmax(curve["success_rate"]))  # argmax: the first of equals
    assert run.selected["update"] == curve["step"][best] and run.selected["success_rate"] == curve["success_rate"][best]
    dt, rtgp, target, selection, optimizers = offline.load_selected(tmp_path, OFF, SIM)
    assert selection == {
        "update": curve["step"][best],
        "success_rate": curve["success_rate"][best],
        "rule": "best validation",
    }
    for name, p in dt.state_dict().items():
        assert torch.equal(p, run.selected["dt"][name])
    assert set(optimizers) == {"dt_opt", "rtgp_opt"}
    for saved, kept in zip(_tensors(optimizers["dt_opt"]["state"]), _tensors(run.selected["dt_opt"]["state"])):
        assert torch.equal(saved, kept)
    # A checkpoint written before the selection: the last weights only when alone at the curve's best.
    path = tmp_path / offline.CHECKPOINT
    state = load_state(path, torch.device("cpu"))
    legacy = {k: v for k, v in state.items() if k != "selected"}
    legacy["history"]["validation"]["success_rate"] = [0.1, 0.3]
    save_atomic(path, legacy)
    assert offline.load_selected(tmp_path, OFF, SIM)[3] == {
        "update": OFF.updates,
        "success_rate": 0.3,
        "rule": "last, alone at the curve's best",
    }
    legacy["history"]["validation"]["success_rate"] = [0.3, 0.3]
    save_atomic(path, legacy)
    with pytest.raises(CheckpointError, match=r"last weights are not the best of its curve \(update: success 2: 0.300"):
        offline.load_selected(tmp_path, OFF, SIM)


def _tensors(state):
    for key in sorted(state, key=str):
        value = state[key]
        if isinstance(value, dict):
            yield from _tensors(value)
        elif isinstance(value, torch.Tensor):
            yield value


TINY = config.Params.of(
    offline={
        "hidden": 32,
        "dt_layers": 1,
        "rtgp_heads": 2,
        "context": 4,
        "eval_every": 2,
        "dropout": 0.0,
        "checkpoint_every": 2,
        "device": "cpu",
        "precision": "fp32",
    },
    benchmark={"updates": 4, "batch_size": 8},
    online={
        "transitions": 100,
        "episodes_per_iteration": 2,
        "batch_size": 8,
        "dt_updates_per_iteration": 1,
        "rtgp_updates_per_iteration": 1,
        "eval_every": 1,
        "eval_episodes": 2,
        "checkpoint_every": 1,
    },
    evaluation={"n_episodes": 2, "batch_size": 2},
)


@pytest.mark.parametrize("variant", ["td3", "odt_td3"])
def test_the_driver_starts_from_the_selected_pretraining_and_records_start_and_end(
    variant, episodes, tmp_path, monkeypatch
):
    monkeypatch.setattr(dt_repairs, "SCREEN_TRANSITIONS", 60)
    monkeypatch.setattr(dt_repairs, "SCREEN_SCENARIOS", 2)
    monkeypatch.setattr(dt_repairs.datasets, "load", lambda name, params, root: episodes)
    off = screen.dt_config(TINY, "flat")
    padded = minari_store.pad_episodes(episodes, max_len=HORIZON)
    train, _ = offline.split_holdout(padded, off)
    screening = screen.dt_run_dir(screen.run_dir_of(tmp_path, "orca-mixed"), "flat")
    val = eval_config(split="val", n_episodes=2, batch_size=2)
    selected = offline.pretrain(train, SIM, off, screening, validation=val, progress=False).selected
    record = dt_repairs.run(variant, "orca-mixed", 1, TINY, tmp_path, progress=False)
    assert record["method"] == dt_repairs.VARIANTS[variant][0] and record["overrides"] == {"dt_td3_alpha": 2.5}
    assert record["tested_on"] == {"split": "val", "scenarios": 2} and record["online"]["transitions"] >= 60
    if variant == "td3":
        assert record["selected"]["update"] == selected["update"]
    else:
        assert record["selected"]["rule"].startswith("last")
        assert dt_repairs.odt_pretraining_path(tmp_path, "orca-mixed", 1).is_file()
        other = dt_repairs.run("odt", "orca-mixed", 1, TINY, tmp_path, progress=False)
        assert other["online"]["pretrain_seconds"] == record["online"]["pretrain_seconds"]  # shared, not run again
    written = json.loads(dt_repairs.record_path(tmp_path, "orca-mixed", variant, 1).read_text())
    assert (
        written["variant"] == variant
        and written["end"]["summary"]["success_rate"] == record["end"]["summary"]["success_rate"]
    )
    again = dt_repairs.run(variant, "orca-mixed", 1, TINY, tmp_path, progress=False)  # finished: tested again only
    assert again["online"]["validation"] == record["online"]["validation"]
    assert again["end"]["avoidance_gain"] == record["end"]["avoidance_gain"]  # the same end weights
    with pytest.raises(SystemExit):
        dt_repairs.main(["nothing"])


def test_carrying_the_optimiser_goes_on_with_pretrainings_lamb_at_the_online_step_sizes(windows, tmp_path):
    offline.pretrain(
        windows, SIM, OFF, tmp_path, validation=eval_config(split="val", n_episodes=2, batch_size=2), progress=False
    )
    dt, rtgp, _, _, optimizers = offline.load_selected(tmp_path, OFF, SIM)
    cfg = online_config(**SMALL, dt_carry_optimizer=True)
    learner = online.OtofrlLearner(
        dt, rtgp, cfg, OFF, target_return=1.0, max_steps=SIM.max_steps, optimizer_states=optimizers
    )
    carried = learner.dt_opt.state_dict()
    assert [s["step"] for s in carried["state"].values()] == [s["step"] for s in optimizers["dt_opt"]["state"].values()]
    assert learner.dt_opt.param_groups[0]["lr"] == cfg.dt_learning_rate
    assert learner.rtgp_opt.param_groups[0]["lr"] == cfg.rtgp_learning_rate
    replay = online.hybrid_replay(
        EpisodeSource(windows, np.ones(len(windows.lengths))), cfg, OFF.context, OFF.gamma, HORIZON
    )
    learner.dt_update(replay, np.random.default_rng(0))
    assert learner.dt_opt.param_groups[0]["lr"] == cfg.dt_learning_rate  # the schedule's base: the online rate
    fresh = online.OtofrlLearner(dt, rtgp, online_config(**SMALL), OFF, target_return=1.0, max_steps=SIM.max_steps)
    assert fresh.dt_opt.state_dict()["state"] == {}
    with pytest.raises(ValueError, match="online.dt_carry_optimizer needs pre-training's LAMB states"):
        online.OtofrlLearner(dt, rtgp, cfg, OFF, target_return=1.0, max_steps=SIM.max_steps)


def test_the_pipeline_table_reads_a_repair_runs_training_time(tmp_path):
    from dvc.repo import Repo

    Repo.init(str(tmp_path), no_scm=True)
    metrics = "data/metrics/dt_repairs/orca-mixed/${item}_seed0.json"
    command = "python -m otofrl_lib.benchmark.dt_repairs ${item} --dataset orca-mixed --seed 0"
    stage = {"foreach": ["td3", "odt"], "do": {"cmd": command, "metrics": [{metrics: {"cache": False}}]}}
    (tmp_path / "dvc.yaml").write_text(yaml.safe_dump({"stages": {"dt_repairs_screen": stage}}))
    record = tmp_path / "data/metrics/dt_repairs/orca-mixed/odt_seed0.json"
    record.parent.mkdir(parents=True)
    record.write_text(json.dumps({"variant": "odt", "online": {"seconds": 30.0, "pretrain_seconds": 12.0}}))
    assert pipeline.training_seconds("dt_repairs_screen@odt", tmp_path) == 42.0
    assert pipeline.training_seconds("dt_repairs_screen@td3", tmp_path) == pipeline.NOT_RUN
