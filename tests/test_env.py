"""Gymnasium edges (``sim.env``), config validation, and the ORCA robot policy against RVO2."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import otofrl_lib
from otofrl_lib import config
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.sim import crowd, env, observe, scenarios

ENV_ID = "OTOFRL/CircleCrossing-v0"


def assert_info_equal(a, b, atol=0.0):
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_allclose(np.asarray(a[k], float), np.asarray(b[k], float), atol=atol, rtol=0, err_msg=k)


# ---------------------------------------------------------------- single env


def test_registered():
    assert otofrl_lib.ENV_ID == ENV_ID and ENV_ID in gym.registry


def test_check_env():
    e = gym.make(ENV_ID).unwrapped
    assert isinstance(e, env.CircleCrossingEnv)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The only expected complaints: the observation Box is unbounded, by design.
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(e)


def test_spaces():
    e = env.CircleCrossingEnv(n_humans=3)
    assert e.observation_space.shape == (3, 13) and e.observation_space.dtype == np.float32
    assert e.action_space.shape == (2,)
    obs, _ = e.reset(seed=0)
    assert obs.shape == (3, 13) and obs.dtype == np.float32 and obs in e.observation_space


def test_reset_seed_is_deterministic():
    e = gym.make(ENV_ID).unwrapped
    o1, i1 = e.reset(seed=3)
    o1b, *_ = e.step(np.array([0.5, 0.2], np.float32))
    o2, i2 = e.reset(seed=3)
    o2b, *_ = e.step(np.array([0.5, 0.2], np.float32))
    np.testing.assert_array_equal(o1, o2)
    assert_info_equal(i1, i2)
    np.testing.assert_array_equal(o1b, o2b)
    # A fresh env seeded alike agrees, and another seed gives another scenario.
    o3, _ = gym.make(ENV_ID).unwrapped.reset(seed=3)
    np.testing.assert_array_equal(o1, o3)
    o4, _ = e.reset(seed=4)
    assert not np.array_equal(o1, o4)


def test_reset_options_pick_the_test_scenario():
    cfg = config.sim_config()
    e = gym.make(ENV_ID).unwrapped
    obs, info = e.reset(seed=123, options={"split": "test", "index": 7})
    state = crowd.reset(scenarios.scenario_seed("test", 7), cfg)
    np.testing.assert_array_equal(obs, crowd.observation(state, cfg)[0])
    assert int(info["scenario_seed"]) == int(scenarios.scenario_seed("test", 7))
    np.testing.assert_array_equal(info["human_positions"], state.human_position[0])
    np.testing.assert_array_equal(info["human_goals"], state.human_goal[0])
    # scenario_seed option, and without a reset seed, give the same.
    obs2, _ = e.reset(options={"scenario_seed": int(scenarios.scenario_seed("test", 7))})
    np.testing.assert_array_equal(obs, obs2)
    with pytest.raises(ValueError, match="bogus"):
        e.reset(options={"bogus": 1})


def test_step_before_reset_fails():
    with pytest.raises(RuntimeError, match="reset"):
        env.CircleCrossingEnv().step(np.zeros(2, np.float32))


# ---------------------------------------------------------------- vector env

SEED, N_VEC, N_STEPS = 11, 4, 250


def vector_envs():
    return {
        "make_vec": lambda: gym.make_vec(ENV_ID, num_envs=N_VEC, vectorization_mode="vector_entry_point"),
        "class": lambda: env.CircleCrossingVectorEnv(N_VEC),
    }


@pytest.mark.parametrize("kind", ["make_vec", "class"])
def test_vector_env_equals_single_envs(kind):
    venv = vector_envs()[kind]()
    assert venv.num_envs == N_VEC
    singles = [env.CircleCrossingEnv() for _ in range(N_VEC)]
    rng = np.random.default_rng(6)
    policy = OrcaPolicy.from_sim(config.sim_config(), safety_space=0.02)
    obs, info = venv.reset(seed=SEED)
    for b, s in enumerate(singles):
        o, i = s.reset(seed=SEED + b)
        np.testing.assert_array_equal(obs[b], o)
        assert_info_equal({k: v[b] for k, v in info.items() if not k.startswith("_")}, i)
    done = np.zeros(N_VEC, dtype=bool)
    n_autoresets, events = 0, set()
    for t in range(N_STEPS):
        # Env 0 runs ORCA, env 1 heads for the goal, env 2 dawdles, env 3 wanders: episodes end by
        # success, collision and timeout.
        actions = np.concatenate(
            [
                policy.act(obs[:1]),
                [0.8, 0.0] + rng.uniform(-0.7, 0.7, (1, 2)),
                rng.uniform(-0.05, 0.05, (1, 2)),
                rng.uniform(-1, 1, (1, 2)),
            ]
        ).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(actions)
        for b, s in enumerate(singles):
            if done[b]:  # next-step autoreset: action ignored, reset obs, reward 0, flags False
                o, i = s.reset()
                r, te, tr = 0.0, False, False
                n_autoresets += 1
            else:
                o, r, te, tr, i = s.step(actions[b])
                events.add(int(i["event"]))
            np.testing.assert_array_equal(obs[b], o, err_msg=f"step {t} env {b}")
            assert rew[b] == r, (t, b)
            assert (bool(term[b]), bool(trunc[b])) == (te, tr), (t, b)
            assert_info_equal({k: v[b] for k, v in info.items() if not k.startswith("_")}, i)
        done = np.asarray(term) | np.asarray(trunc)
    print(f"\nvector env ({kind}): {n_autoresets} autoresets, events seen {sorted(events)}")
    assert n_autoresets >= N_VEC * 2
    assert {crowd.SUCCESS, crowd.COLLISION, crowd.TIMEOUT} <= events


def test_vector_env_reset_options():
    venv = env.CircleCrossingVectorEnv(3)
    obs, info = venv.reset(seed=0, options={"split": "test", "indices": [7, 0, 499]})
    cfg = config.sim_config()
    ref = crowd.observation(crowd.reset(scenarios.scenario_seed("test", np.array([7, 0, 499])), cfg), cfg)
    np.testing.assert_array_equal(obs, ref)
    with pytest.raises(ValueError, match="indices"):
        venv.reset(seed=0, options={"split": "test"})


def test_vector_env_rejects_bad_num_envs():
    for bad in (0, -2, 2.0):
        with pytest.raises(ValueError, match="num_envs"):
            env.CircleCrossingVectorEnv(bad)


# ---------------------------------------------------------------- config validation


@pytest.mark.parametrize(
    "overrides,pattern",
    [
        ({"n_humans": -1}, r"sim\.n_humans"),
        ({"n_humans": 0}, r"sim\.n_humans"),
        ({"time_step": 0}, r"sim\.time_step"),
        ({"time_step": 0.0}, r"sim\.time_step"),
        ({"time_step": -0.25}, r"sim\.time_step"),
        ({"scenario": "nope"}, r"sim\.scenario.*circle_crossing"),
        ({"not_a_key": 1}, r"unknown key.*not_a_key"),
        ({"n_humans": 2.5}, r"sim\.n_humans.*int"),
        ({"n_humans": True}, r"sim\.n_humans.*int"),
        ({"time_step": "0.25"}, r"sim\.time_step.*float"),
        ({"time_step": float("nan")}, r"sim\.time_step.*finite"),
        ({"discomfort_dist": -0.1}, r"sim\.discomfort_dist"),
        ({"orca_backend": "cuda"}, r"sim\.orca_backend.*numpy"),
        ({"robot_visible": 1}, r"sim\.robot_visible.*bool"),
        ({"time_limit": 0.1}, r"sim\.time_limit"),
    ],
)
def test_config_rejects_bad_values(overrides, pattern):
    with pytest.raises(config.ConfigError, match=pattern):
        config.sim_config(**overrides)
    with pytest.raises(ValueError, match=pattern):  # ConfigError is a ValueError; dict form too
        config.sim_config(overrides)


def test_config_scenario_error_lists_allowed_names():
    with pytest.raises(config.ConfigError) as err:
        config.sim_config(scenario="nope")
    assert "'nope'" in str(err.value) and "circle_crossing" in str(err.value)


def test_config_accepts_good_values():
    cfg = config.sim_config({"n_humans": 3}, time_step=1)  # an int where a float is expected is fine
    assert cfg.n_humans == 3 and cfg.time_step == 1.0 and isinstance(cfg.time_step, float)
    assert cfg.max_steps == 25
    assert config.sim_config().max_steps == 100
    with pytest.raises(config.ConfigError, match=r"sim\.n_humans"):
        env.CircleCrossingEnv(n_humans=-1)


# ---------------------------------------------------------------- ORCA robot policy vs RVO2

ORCA_RADIUS = 0.3 + 0.01 + 0.02  # radius + CrowdNav's margin + the policy's safety space


def rvo2_robot_velocity(state, b, cfg):
    """RVO2 in the world frame: the robot (agent 0) and every human; the robot's new velocity."""
    import pyrvo

    sim = pyrvo.RVOSimulator()
    sim.set_time_step(0.25)
    args = (10.0, 10, 5.0, 5.0, ORCA_RADIUS)
    pos, goal = state.robot_position[b], state.robot_goal[b]
    sim.add_agent(tuple(pos), *args, cfg.robot_v_pref, tuple(state.robot_velocity[b]))
    to_goal = goal - pos
    dist = np.linalg.norm(to_goal)
    sim.set_agent_pref_velocity(0, tuple(to_goal / dist if dist > 1 else to_goal))
    for j in range(state.human_position.shape[1]):
        sim.add_agent(tuple(state.human_position[b, j]), *args, cfg.human_v_pref, tuple(state.human_velocity[b, j]))
    sim.do_step()
    return np.array(sim.get_agent_velocity(0).to_tuple())


def test_orca_policy_matches_rvo2_in_world_frame():
    pytest.importorskip("pyrvo")
    cfg = config.sim_config()
    rng = np.random.default_rng(8)
    b = 10
    state = crowd.reset(scenarios.scenario_seed("val", np.arange(b)), cfg)
    policy = OrcaPolicy.from_sim(cfg, safety_space=0.02)
    diffs, n_checked, near, deviates = [], 0, 0, 0
    for t in range(25):
        obs = crowd.observation(state, cfg)
        action = policy.act(obs)
        assert action.shape == (b, 2) and action.dtype == np.float32
        if t % 5 == 4:  # 5 snapshots x 10 envs = 50 states
            angle = observe.frame_angle(state.robot_position, state.robot_goal)
            # RVO2 sees the world state the observation was made from (rounded as the observation is).
            f32 = lambda x: np.asarray(x, np.float32).astype(np.float64)  # noqa: E731
            s32 = crowd.CrowdState(**{k: (f32(v) if v.dtype == np.float64 else v) for k, v in vars(state).items()})
            ref = np.stack([rvo2_robot_velocity(s32, i, cfg) for i in range(b)])
            ref = observe.to_frame(ref, angle)
            diffs.append(np.abs(action - ref).max(axis=1))
            n_checked += b
            near += int((crowd.min_gap(state, cfg) < 1.0).sum())
            pref = np.stack([np.minimum(obs[:, 0, 0], 1.0), np.zeros(b)], -1)  # towards the goal, norm <= 1
            deviates += int((np.linalg.norm(action - pref, axis=1) > 0.05).sum())
        # Move on with the policy's action plus noise, so the states vary.
        state, _ = crowd.step(state, action + rng.uniform(-0.3, 0.3, (b, 2)), cfg)
    diffs = np.concatenate(diffs)
    print(
        f"\nOrcaPolicy vs RVO2 on {n_checked} states ({near} with a human within 1 m, {deviates} avoiding): "
        f"max |diff| {diffs.max():.2e}"
    )
    assert n_checked >= 50 and near >= 5 and deviates >= 10
    assert np.all(diffs <= 1e-4), diffs
