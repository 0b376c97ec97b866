"""Bad input gets a clear error, never a hang: actions, infeasible scenes, vector resets, the single env.

Each of these hung or went on silently before; a test that hangs fails after ``LIMIT`` seconds.
"""

import signal

import gymnasium as gym
import numpy as np
import pytest

import otofrl_lib  # noqa: F401  (registers the environments)
from otofrl_lib.config import ConfigError, eval_config, sim_config
from otofrl_lib.evaluate import evaluate
from otofrl_lib.policies import Policy
from otofrl_lib.sim import crowd, scenarios

LIMIT = 20  # s


@pytest.fixture(autouse=True)
def no_hang():
    def fail(*_):
        raise TimeoutError(f"hung for {LIMIT} s")

    previous = signal.signal(signal.SIGALRM, fail)
    signal.alarm(LIMIT)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


SIM = sim_config()


@pytest.mark.parametrize(
    "action, message",
    [
        ([np.nan, 0.0], r"non-finite action \[nan, 0.0\] in environment\(s\) \[0\]"),
        ([np.inf, 1.0], "non-finite action"),
        ([1 + 2j, 0], "actions of dtype complex128"),
        (["a", "b"], "actions of dtype <U1"),
    ],
)
def test_the_core_refuses_actions_outside_its_space(action, message):
    state = crowd.reset(scenarios.scenario_seed("test", np.arange(1)), SIM)
    with pytest.raises(ValueError, match=message):
        crowd.step(state, np.array([action]), SIM)
    with pytest.raises(ValueError, match=r"actions of shape \[1, 3\]: expected \[1, 2\], robot-frame velocities"):
        crowd.step(state, np.zeros((1, 3)), SIM)


def test_a_huge_action_is_clipped_in_its_direction_not_zeroed():
    velocity = crowd.clip_norm(np.array([[1e300, 1e300], [3.0, 4.0], [-1e300, 0.0]]), 1.0)
    np.testing.assert_allclose(velocity, [[2**-0.5, 2**-0.5], [0.6, 0.8], [-1.0, 0.0]])


def test_the_vector_env_refuses_a_nan_action_of_one_environment():
    env = gym.make_vec("OTOFRL/CircleCrossing-v0", num_envs=3, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    actions = np.zeros((3, 2))
    actions[1] = np.nan
    with pytest.raises(ValueError, match=r"in environment\(s\) \[1\]"):
        env.step(actions)


class NanPolicy(Policy):
    name = "nan-emitter"

    def act(self, obs):
        return np.full((len(obs), 2), np.nan)


def test_evaluation_names_the_policy_that_emits_nan():
    with pytest.raises(ValueError, match=r"policy 'nan-emitter' acted \[nan, nan\] in scenario 2000000000"):
        evaluate(NanPolicy(), SIM, eval_config(n_episodes=2, batch_size=2), progress=False)


@pytest.mark.parametrize(
    "overrides", [{"n_humans": 60}, {"robot_radius": 10.0}, {"circle_radius": 0.1}, {"human_radius": 3.0}]
)
def test_clearly_infeasible_scenes_fail_at_load(overrides):
    key = next(iter(overrides))
    with pytest.raises(ConfigError, match=key):
        sim_config(**overrides)
    with pytest.raises(ConfigError, match=key):
        gym.make("OTOFRL/CircleCrossing-v0", **overrides)


def test_a_scene_that_passes_the_load_check_but_cannot_be_placed_gives_up_naming_the_config():
    cfg = sim_config(n_humans=45)  # past the necessary condition, short of room in practice
    with pytest.raises(
        ConfigError, match=r"no free start and goal for human \d+ after 16000 candidates: .*n_humans = 45"
    ):
        crowd.reset(scenarios.scenario_seed("test", np.arange(2)), cfg)


def test_a_vector_reset_needs_one_index_per_environment():
    env = gym.make_vec("OTOFRL/CircleCrossing-v0", num_envs=4, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="2 indices given for 4 environments"):
        env.reset(options={"split": "test", "indices": [0, 1]})


def test_the_single_env_wants_a_reset_after_the_episode_ends_and_an_action_of_its_shape():
    env = gym.make("OTOFRL/CircleCrossing-v0").unwrapped
    env.reset(options={"split": "test", "index": 0})
    with pytest.raises(ValueError, match=r"action of shape \[3\]: expected \[2\]"):
        env.step(np.zeros(3))
    ended = False
    while not ended:  # straight ahead: the episode ends (a collision or the goal) within the time limit
        _, _, terminated, truncated, _ = env.step(np.array([1.0, 0.0]))
        ended = terminated or truncated
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.step(np.array([1.0, 0.0]))
    env.reset()
    env.step(np.array([1.0, 0.0]))


# --- training that diverges, checkpoints that are not ours -------------------------------------------


def test_a_diverging_run_stops_at_its_first_non_finite_loss_and_saves_nothing_non_finite(tmp_path):
    from otofrl_lib.config import dataset_config, offline_config
    from otofrl_lib.data import dataset, minari_store
    from otofrl_lib.data.windows import TrajectoryWindows
    from otofrl_lib.train import offline
    from otofrl_lib.train.common import NonFiniteError, load_state, non_finite_entries

    episodes = dataset.collect(SIM, dataset_config(n_episodes=8, batch_size=8), progress=False)
    windows = TrajectoryWindows(minari_store.pad_episodes(episodes), context=4, gamma=0.99)
    cfg = offline_config(
        updates=30,
        batch_size=8,
        context=4,
        hidden=16,
        dt_layers=1,
        dt_heads=1,
        rtgp_heads=2,
        warmup_updates=1,
        checkpoint_every=1,
        eval_every=30,
        learning_rate=1000.0,
    )
    with pytest.raises(NonFiniteError, match=r"the (DT|RTGP)'s loss \(eq. 1[56]\) = nan at update \d+|gradient of the"):
        offline.pretrain(windows, SIM, cfg, tmp_path, progress=False)
    saved = tmp_path / "offline.pt"
    assert not saved.exists() or non_finite_entries(load_state(saved, __import__("torch").device("cpu"))) == []


def test_a_state_holding_nan_is_neither_saved_nor_loaded(tmp_path):
    import torch

    from otofrl_lib.train.common import CheckpointError, NonFiniteError, read_checkpoint, save_atomic

    state = {"identity": {"a": 1}, "model": {"weight": torch.tensor([1.0, float("nan")])}}
    with pytest.raises(NonFiniteError, match=r"not saving .*: non-finite values in model.weight"):
        save_atomic(tmp_path / "x.pt", state)
    assert list(tmp_path.iterdir()) == []
    torch.save(state, tmp_path / "x.pt")  # written by something else
    with pytest.raises(CheckpointError, match="non-finite values in model.weight"):
        read_checkpoint(tmp_path / "x.pt", {"a": 1}, torch.device("cpu"), "test")


class _Payload:
    def __reduce__(self):
        import os

        return os.mkdir, (str(self.target),)


def test_a_checkpoint_that_would_run_code_is_refused_without_running_it(tmp_path):
    import torch

    from otofrl_lib.train.common import CheckpointError, read_checkpoint

    payload = _Payload()
    payload.target = tmp_path / "ran"
    torch.save({"identity": {}, "evil": payload}, tmp_path / "evil.pt")
    with pytest.raises(CheckpointError, match="not a test checkpoint of this project"):
        read_checkpoint(tmp_path / "evil.pt", {}, torch.device("cpu"), "test")
    assert not (tmp_path / "ran").exists()


@pytest.mark.parametrize(
    "values, message",
    [
        ([1, 2], r"section 'dataset' = \[1, 2\]: expected a mapping"),
        ("{n_episodes: 8}", "give a section as YAML with -y"),
    ],
)
def test_a_section_that_is_not_a_mapping_is_named(values, message):
    from otofrl_lib.config import dataset_config

    with pytest.raises(ConfigError, match=message):
        dataset_config(values)


def test_notebook_01_writes_to_an_output_root_outside_the_repository(tmp_path):
    import papermill

    from otofrl_lib.paths import repo_root

    notebook = repo_root() / "notebooks" / "01_dataset.ipynb"
    papermill.execute_notebook(
        str(notebook),
        str(tmp_path / "out.ipynb"),
        kernel_name="python3",
        progress_bar=False,
        parameters={
            "output_root": str(tmp_path / "elsewhere"),
            "dataset": {"n_episodes": 4, "batch_size": 4, "n_plot_episodes": 1},
        },
    )
    assert (tmp_path / "elsewhere" / "data" / "metrics" / "dataset.json").is_file()
