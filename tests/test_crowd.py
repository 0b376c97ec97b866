"""The crowd core (``sim.crowd``): human dynamics, reward eq. (5), scenarios, frame invariance, determinism."""

import numpy as np
import pytest

from otofrl_lib import config
from otofrl_lib.sim import crowd, observe, scenarios

# ---------------------------------------------------------------- long random rollouts

N_ENV, N_STEPS = 64, 300
# Worst human-human overlap (2r - centre distance) measured on these rollouts
# (64 envs x 300 steps, seeds below): robot invisible: none (closest centres >= 0.6163 m;
# the ORCA radius margin keeps them ~2 x 0.01 m apart); robot visible: 0.0157 m, where the
# randomly moving robot, which does not reciprocate, squeezes humans together (other
# seeds, 256 envs, reach 0.067 m: the tolerance is tied to these rollouts).
OVERLAP_TOL = {False: 1e-6, True: 0.02}


def pairwise_human_distance(state):
    n_h = state.human_position.shape[1]
    i, j = np.triu_indices(n_h, 1)
    return np.linalg.norm(state.human_position[:, i] - state.human_position[:, j], axis=-1)  # [B, pairs]


@pytest.mark.parametrize("robot_visible", [False, True])
@pytest.mark.parametrize("new_goal_on_arrival", [True, False])
def test_random_rollouts_humans_keep_apart_and_below_v_pref(new_goal_on_arrival, robot_visible):
    cfg = config.sim_config(new_goal_on_arrival=new_goal_on_arrival, robot_visible=robot_visible)
    rng = np.random.default_rng(1)
    state = crowd.reset(scenarios.scenario_seed("val", np.arange(N_ENV) + 1000 * new_goal_on_arrival), cfg)
    worst_dist, worst_speed, n_new_goals = np.inf, 0.0, 0
    for _ in range(N_STEPS):
        old_goal = state.human_goal
        state, _ = crowd.step(state, rng.uniform(-1.2, 1.2, (N_ENV, 2)), cfg)
        n_new_goals += int(np.any(state.human_goal != old_goal, axis=-1).sum())
        worst_dist = min(worst_dist, pairwise_human_distance(state).min())
        worst_speed = max(worst_speed, np.linalg.norm(state.human_velocity, axis=-1).max())
    overlap = 2 * cfg.human_radius - worst_dist
    print(
        f"\nnew_goal_on_arrival={new_goal_on_arrival} robot_visible={robot_visible}: worst human-human "
        f"overlap {overlap:.4f} m (closest centres {worst_dist:.4f}), top speed {worst_speed:.15f}, "
        f"{n_new_goals} new goals"
    )
    assert worst_dist >= 2 * cfg.human_radius - OVERLAP_TOL[robot_visible]
    assert worst_speed <= cfg.human_v_pref + 1e-9
    assert worst_speed > 0.9 * cfg.human_v_pref  # the humans do walk
    assert (n_new_goals > 0) == new_goal_on_arrival


def test_human_speed_respects_other_v_pref():
    cfg = config.sim_config(human_v_pref=0.4, robot_visible=True)
    rng = np.random.default_rng(2)
    state = crowd.reset(np.arange(16), cfg)
    top = 0.0
    for _ in range(60):
        state, _ = crowd.step(state, rng.uniform(-1, 1, (16, 2)), cfg)
        top = max(top, np.linalg.norm(state.human_velocity, axis=-1).max())
    assert 0.3 < top <= 0.4 + 1e-9


# ---------------------------------------------------------------- reward, eq. (5)


def hand_state(robot_position, robot_goal, human_positions, step=0, robot_velocity=(0.0, 0.0)):
    """One environment; every human stands on its goal, so (alone, or far from the others) it stays put."""
    robot_position, robot_goal = np.array([robot_position], float), np.array([robot_goal], float)
    humans = np.array([human_positions], float)
    to_goal = robot_goal - robot_position
    return crowd.CrowdState(
        robot_position=robot_position,
        robot_velocity=np.array([robot_velocity], float),
        robot_goal=robot_goal,
        robot_heading=np.arctan2(to_goal[:, 1], to_goal[:, 0]),
        human_position=humans,
        human_velocity=np.zeros_like(humans),
        human_goal=humans.copy(),
        step=np.array([step], dtype=np.int64),
        seed=np.array([12345], dtype=np.uint64),
    )


FORWARD = np.array([[1.0, 0.0]])  # robot frame: full speed towards the goal


def step1(state, cfg, action=FORWARD):
    new, out = crowd.step(state, action, cfg)
    np.testing.assert_allclose(new.human_velocity, 0.0, atol=1e-12)  # the humans stood still
    return new, out


def test_reward_collision():
    cfg = config.sim_config(n_humans=1)
    # Robot at the origin heading north (goal (0, 4)); human 0.7 m ahead: gap 0.1, closes to -0.15.
    new, out = step1(hand_state([0, 0], [0, 4], [[0, 0.7]]), cfg)
    np.testing.assert_allclose(new.robot_position, [[0, 0.25]], atol=1e-12)
    assert out.reward[0] == cfg.collision_penalty
    assert out.terminated[0] and not out.truncated[0]
    assert out.event[0] == crowd.COLLISION
    assert out.min_distance[0] == pytest.approx(0.7 - 0.25 - 0.6, abs=1e-12)


def test_reward_collision_while_passing_through():
    # Start and end gaps are both positive; only the segment crosses the human (dt = 1 s).
    cfg = config.sim_config(n_humans=1, time_step=1.0)
    new, out = step1(hand_state([0, 0], [0, 8], [[0.5, 0.5]]), cfg)
    assert crowd.gaps(new, cfg)[0, 0] > 0 and crowd.gaps(hand_state([0, 0], [0, 8], [[0.5, 0.5]]), cfg)[0, 0] > 0
    assert out.event[0] == crowd.COLLISION and out.reward[0] == cfg.collision_penalty and out.terminated[0]


def test_reward_discomfort():
    cfg = config.sim_config(n_humans=2)
    # Human 1 beside the path: closest centre distance 0.75 at the step's end -> gap 0.15;
    # human 2 farther (gap 0.19). d_min is the smaller one.
    new, out = step1(hand_state([0, 0], [0, 4], [[0.75, 0.25], [-0.79, 0.0]]), cfg)
    d_min = 0.75 - 0.6
    assert out.min_distance[0] == pytest.approx(d_min, abs=1e-12)
    assert out.reward[0] == pytest.approx((d_min - cfg.discomfort_dist) * cfg.discomfort_factor, rel=1e-12, abs=1e-15)
    assert out.reward[0] < 0
    assert not out.terminated[0] and not out.truncated[0]
    assert out.event[0] == crowd.RUNNING


def test_reward_discomfort_is_measured_during_the_step():
    # dt = 1 s: start and end gaps are 0.26 m (comfortable), the closest gap mid-step is 0.1 m.
    cfg = config.sim_config(n_humans=1, time_step=1.0, discomfort_factor=0.5)
    state = hand_state([0, 0], [0, 8], [[0.7, 0.5]])
    new, out = step1(state, cfg)
    assert crowd.gaps(state, cfg)[0, 0] > cfg.discomfort_dist and crowd.gaps(new, cfg)[0, 0] > cfg.discomfort_dist
    assert out.min_distance[0] == pytest.approx(0.1, abs=1e-12)
    assert out.reward[0] == pytest.approx((0.1 - 0.2) * 0.5, abs=1e-12)
    assert not out.terminated[0] and out.event[0] == crowd.RUNNING


def test_reward_success():
    cfg = config.sim_config(n_humans=1)
    # 0.4 m from the goal (beyond its radius, 0.3), 0.15 m after the step.
    state = hand_state([0, 3.6], [0, 4], [[3, -3]])
    new, out = step1(state, cfg)
    assert np.linalg.norm(state.robot_position - state.robot_goal) > cfg.robot_radius
    assert np.linalg.norm(new.robot_position - new.robot_goal) <= cfg.robot_radius
    assert out.reward[0] == cfg.success_reward
    assert out.terminated[0] and not out.truncated[0]
    assert out.event[0] == crowd.SUCCESS


def test_reward_success_needs_the_robot_within_its_radius():
    cfg = config.sim_config(n_humans=1)
    _, out = step1(hand_state([0, 3.4], [0, 4], [[3, -3]]), cfg)  # ends 0.35 m from the goal
    assert out.reward[0] == 0.0 and not out.terminated[0] and out.event[0] == crowd.RUNNING


def test_reward_nothing():
    cfg = config.sim_config(n_humans=2)
    _, out = step1(hand_state([0, -4], [0, 4], [[2, 0], [-2, 1]]), cfg)
    assert out.reward[0] == 0.0
    assert not out.terminated[0] and not out.truncated[0]
    assert out.event[0] == crowd.RUNNING
    assert out.min_distance[0] > cfg.discomfort_dist


def test_reward_timeout():
    cfg = config.sim_config(n_humans=1)
    state = hand_state([0, -4], [0, 4], [[2, 0]], step=cfg.max_steps - 1)
    new, out = step1(state, cfg)
    assert new.step[0] == cfg.max_steps
    assert out.truncated[0] and not out.terminated[0]
    assert out.event[0] == crowd.TIMEOUT
    assert out.reward[0] == 0.0
    # One step earlier: no timeout.
    _, out = step1(hand_state([0, -4], [0, 4], [[2, 0]], step=cfg.max_steps - 2), cfg)
    assert not out.truncated[0] and out.event[0] == crowd.RUNNING


def test_success_on_the_last_step_is_terminal_not_truncated():
    cfg = config.sim_config(n_humans=1)
    _, out = step1(hand_state([0, 3.6], [0, 4], [[3, -3]], step=cfg.max_steps - 1), cfg)
    assert out.terminated[0] and not out.truncated[0] and out.event[0] == crowd.SUCCESS
    assert out.reward[0] == cfg.success_reward


def test_collision_takes_precedence_over_success():
    cfg = config.sim_config(n_humans=1)
    # The robot reaches its goal (ends 0.15 m short of it) but runs into a human standing just beyond.
    new, out = step1(hand_state([0, 3.6], [0, 4], [[0, 4.3]]), cfg)
    assert np.linalg.norm(new.robot_position - new.robot_goal) <= cfg.robot_radius
    assert out.reward[0] == cfg.collision_penalty
    assert out.terminated[0] and out.event[0] == crowd.COLLISION


def test_reward_branches_batched():
    """The same cases in one batch give the same outcomes (no cross-talk between rows)."""
    cfg = config.sim_config(n_humans=1)
    cases = [
        ([0, 0], [0, 4], [[0, 0.7]]),
        ([0, 0], [0, 4], [[0.75, 0.25]]),
        ([0, 3.6], [0, 4], [[3, -3]]),
        ([0, -4], [0, 4], [[2, 0]]),
    ]
    states = [hand_state(*c) for c in cases]
    batch = crowd.CrowdState(**{k: np.concatenate([getattr(s, k) for s in states]) for k in vars(states[0])})
    _, out = crowd.step(batch, np.tile(FORWARD, (4, 1)), cfg)
    assert list(out.event) == [crowd.COLLISION, crowd.RUNNING, crowd.SUCCESS, crowd.RUNNING]
    np.testing.assert_allclose(
        out.reward, [cfg.collision_penalty, (0.15 - 0.2) * cfg.discomfort_factor, cfg.success_reward, 0.0], atol=1e-12
    )


def test_segment_distance_against_brute_force():
    rng = np.random.default_rng(3)
    start = rng.uniform(-3, 3, (1000, 2))
    end = start + rng.uniform(-2, 2, (1000, 2)) * rng.choice([0.0, 0.01, 1.0], (1000, 1))  # incl. points
    end[:20] = -start[:20] * rng.uniform(0.5, 2, (20, 1))  # segments through/near the origin
    got = crowd.segment_distance(start, end)
    u = np.linspace(0.0, 1.0, 2001)
    samples = start[:, None] + u[None, :, None] * (end - start)[:, None]
    brute = np.linalg.norm(samples, axis=-1).min(axis=1)
    length = np.linalg.norm(end - start, axis=-1)
    assert np.all(got <= brute + 1e-12)
    assert np.all(brute - got <= length / 4000 + 1e-12)  # the true minimum is within half a sample spacing
    np.testing.assert_allclose(crowd.segment_distance(np.array([3.0, 4.0]), np.array([3.0, 4.0])), 5.0)


# ---------------------------------------------------------------- scenario placement


@pytest.mark.parametrize("n_humans,perturb_goals", [(5, True), (5, False), (10, True)])
def test_placement_keeps_distances(n_humans, perturb_goals):
    cfg = config.sim_config(n_humans=n_humans, perturb_goals=perturb_goals)
    seeds = scenarios.scenario_seed("train", np.arange(1500 if n_humans <= 5 else 400))
    p = scenarios.place(seeds, cfg)
    robot_pts = np.stack([p.robot_position, p.robot_goal], 1)  # [B, 2, 2]
    human_pts = np.stack([p.human_position, p.human_goal], 2)  # [B, N, 2, 2]
    min_rh = cfg.robot_radius + cfg.human_radius + cfg.discomfort_dist
    min_hh = 2 * cfg.human_radius + cfg.discomfort_dist
    d_rh = np.linalg.norm(human_pts[:, :, :, None] - robot_pts[:, None, None], axis=-1)  # [B, N, 2, 2]
    assert d_rh.min() >= min_rh - 1e-12
    flat = human_pts.reshape(len(seeds), -1, 2)  # [B, 2N]: start_j at 2j, goal_j at 2j + 1
    d_hh = np.linalg.norm(flat[:, :, None] - flat[:, None], axis=-1)
    owner = np.arange(2 * n_humans) // 2
    other = owner[:, None] != owner[None, :]
    assert d_hh[:, other].min() >= min_hh - 1e-12
    # Starts (and goals) on the circle, off by at most the noise, each axis within +-v_pref/2.
    bound = 0.5 * np.sqrt(2) * cfg.human_v_pref
    assert np.abs(np.linalg.norm(p.human_position, axis=-1) - cfg.circle_radius).max() <= bound + 1e-12
    assert np.abs(np.linalg.norm(p.human_goal, axis=-1) - cfg.circle_radius).max() <= bound + 1e-12
    np.testing.assert_array_equal(p.robot_position, np.tile([0, -cfg.circle_radius], (len(seeds), 1)))
    np.testing.assert_array_equal(p.robot_goal, np.tile([0, cfg.circle_radius], (len(seeds), 1)))
    if not perturb_goals:
        np.testing.assert_array_equal(p.human_goal, -p.human_position)
    else:  # goals roughly opposite the starts
        assert np.linalg.norm(p.human_goal + p.human_position, axis=-1).max() <= 2 * bound + 1e-12
    # The starts are spread round the circle, not clumped.
    angle = np.arctan2(p.human_position[..., 1], p.human_position[..., 0])
    hist, _ = np.histogram(angle, bins=8, range=(-np.pi, np.pi))
    assert hist.min() > 0.5 * hist.mean()


def arrived_state(n_env, cfg):
    """n_env copies of: robot at its start, two humans at (+-4, 0) standing on their goals."""
    humans = np.tile([[[4.0, 0.0], [-4.0, 0.0]]], (n_env, 1, 1))
    return crowd.CrowdState(
        robot_position=np.tile([0.0, -4.0], (n_env, 1)),
        robot_velocity=np.zeros((n_env, 2)),
        robot_goal=np.tile([0.0, 4.0], (n_env, 1)),
        robot_heading=np.full(n_env, np.pi / 2),
        human_position=humans,
        human_velocity=np.zeros_like(humans),
        human_goal=humans.copy(),
        step=np.full(n_env, 17, dtype=np.int64),
        seed=scenarios.scenario_seed("train", np.arange(n_env)),
    )


def test_new_goals_on_arrival_keep_clear_of_other_agents():
    """Each new goal keeps r_i + r_j + discomfort_dist from every other agent's position and
    goal (``scenarios.draw_human_goals``), also when two humans arrive on the same step."""
    cfg = config.sim_config(n_humans=2)
    n_env = 2000
    state = arrived_state(n_env, cfg)
    new, _ = crowd.step(state, np.zeros((n_env, 2)), cfg)
    np.testing.assert_allclose(new.human_position, state.human_position, atol=1e-12)  # they stood still
    goal = new.human_goal
    assert np.all(np.linalg.norm(goal - state.human_goal, axis=-1) > 0)  # every human got a new goal
    min_rh = cfg.robot_radius + cfg.human_radius + cfg.discomfort_dist
    min_hh = 2 * cfg.human_radius + cfg.discomfort_dist
    for p in (new.robot_position, new.robot_goal):
        assert np.linalg.norm(goal - p[:, None], axis=-1).min() >= min_rh - 1e-12
    assert np.linalg.norm(goal - new.human_position[:, ::-1], axis=-1).min() >= min_hh - 1e-12
    gap = np.linalg.norm(goal[:, 0] - goal[:, 1], axis=-1)
    clash = np.flatnonzero(gap < min_hh)
    assert len(clash) == 0, (
        f"{len(clash)} of {n_env} envs: the two new goals are {gap[clash].min():.3f} m apart (< {min_hh}), "
        f"e.g. env {clash[0]}: {goal[clash[0]].tolist()}"
    )


# ---------------------------------------------------------------- frame invariance


def rotate(v, phi):
    c, s = np.cos(phi), np.sin(phi)
    shape = (-1,) + (1,) * (v.ndim - 2)
    c, s = c.reshape(shape), s.reshape(shape)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


def transform(state, phi, shift):
    pos = lambda x: rotate(x, phi) + shift.reshape((-1,) + (1,) * (x.ndim - 2) + (2,))  # noqa: E731
    return crowd.CrowdState(
        robot_position=pos(state.robot_position),
        robot_velocity=rotate(state.robot_velocity, phi),
        robot_goal=pos(state.robot_goal),
        robot_heading=state.robot_heading + phi,
        human_position=pos(state.human_position),
        human_velocity=rotate(state.human_velocity, phi),
        human_goal=pos(state.human_goal),
        step=state.step.copy(),
        seed=state.seed.copy(),
    )


@pytest.mark.parametrize("robot_visible", [False, True])
def test_rotation_translation_invariance(robot_visible):
    cfg = config.sim_config(robot_visible=robot_visible)
    rng = np.random.default_rng(4)
    b = 32
    state = crowd.reset(np.arange(b) + 77, cfg)
    for _ in range(12):  # move the crowd so that velocities are non-zero and humans meet
        state, _ = crowd.step(state, np.array([0.7, 0.0]) + rng.uniform(-0.5, 0.5, (b, 2)), cfg)
    phi = rng.uniform(-np.pi, np.pi, b)
    shift = rng.uniform(-20, 20, (b, 2))
    moved = transform(state, phi, shift)
    obs = crowd.observation(state, cfg)
    np.testing.assert_allclose(crowd.observation(moved, cfg), obs, atol=1e-5)
    assert np.abs(obs[..., 8:10]).max() > 0.5  # the humans do move
    for _ in range(3):
        action = rng.uniform(-1, 1, (b, 2))
        state, out = crowd.step(state, action, cfg)
        moved, out_m = crowd.step(moved, action, cfg)
        np.testing.assert_allclose(crowd.observation(moved, cfg), crowd.observation(state, cfg), atol=1e-4)
        np.testing.assert_allclose(out_m.min_distance, out.min_distance, atol=1e-4)
        np.testing.assert_array_equal(out_m.event, out.event)


def test_observation_layout():
    cfg = config.sim_config(n_humans=2)
    # Robot at (1, 1) heading to (1, 5): the frame's x axis is world +y.
    state = hand_state([1, 1], [1, 5], [[1, 3], [0, 1]], robot_velocity=(0.0, 0.5))
    state.human_velocity[0, 0] = [-0.2, 0.0]
    obs = crowd.observation(state, cfg)
    assert obs.shape == (1, 2, observe.N_FEATURES) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[0, :, :6], [[4.0, 1.0, 0.0, 0.3, 0.5, 0.0]] * 2, atol=1e-6)
    np.testing.assert_allclose(obs[0, 0, 6:], [2.0, 0.0, 0.0, 0.2, 0.3, 2.0, 0.6], atol=1e-6)
    np.testing.assert_allclose(obs[0, 1, 6:], [0.0, 1.0, 0.0, 0.0, 0.3, 1.0, 0.6], atol=1e-6)


# ---------------------------------------------------------------- determinism


def assert_states_equal(a, b, rows_a=slice(None), rows_b=slice(None)):
    for name in vars(a):
        np.testing.assert_array_equal(getattr(a, name)[rows_a], getattr(b, name)[rows_b], err_msg=name)


def test_reset_is_deterministic():
    cfg = config.sim_config()
    seeds = scenarios.scenario_seed("test", np.arange(50))
    assert_states_equal(crowd.reset(seeds, cfg), crowd.reset(seeds, cfg))


def test_scenario_independent_of_its_batch():
    cfg = config.sim_config()
    s = int(scenarios.scenario_seed("test", 41))
    a, b = int(scenarios.scenario_seed("test", 3)), int(scenarios.scenario_seed("train", 99))
    alone, batch = crowd.reset([s], cfg), crowd.reset([a, s, b], cfg)
    assert_states_equal(alone, batch, 0, 1)
    assert not np.array_equal(alone.human_position[0], batch.human_position[0])
    # The whole episode, new goals included, is the same alone and in a batch.
    rng = np.random.default_rng(5)
    for _ in range(80):
        action = rng.uniform(-1, 1, (3, 2))
        alone, out_a = crowd.step(alone, action[1:2], cfg)
        batch, out_b = crowd.step(batch, action, cfg)
        np.testing.assert_allclose(alone.human_position[0], batch.human_position[1], atol=1e-12)
        np.testing.assert_array_equal(alone.human_goal[0], batch.human_goal[1])
        assert out_a.event[0] == out_b.event[1]


def test_test_scenarios_are_distinct():
    cfg = config.sim_config()
    state = crowd.reset(scenarios.scenario_seed("test", np.arange(500)), cfg)
    starts = state.human_position.reshape(500, -1)
    assert len(np.unique(starts, axis=0)) == 500
    assert len(np.unique(state.human_position[:, 0], axis=0)) == 500  # even the first human's start
    goals = state.human_goal.reshape(500, -1)
    assert len(np.unique(goals, axis=0)) == 500


def test_split_seed_ranges_are_disjoint():
    last = scenarios.SPLIT_SIZE - 1
    ranges = {split: scenarios.scenario_seed(split, np.array([0, last])) for split in ("train", "val", "test")}
    assert ranges["train"][1] < ranges["val"][0]
    assert ranges["val"][1] < ranges["test"][0]
    idx = np.arange(1000)
    sets = [set(scenarios.scenario_seed(s, idx).tolist()) for s in ("train", "val", "test")]
    assert len(sets[0] | sets[1] | sets[2]) == 3000
    assert scenarios.scenario_seed("test", 7) == scenarios.scenario_seed("test", np.array([7]))[0]
    assert scenarios.scenario_seed("test", 7).dtype == np.uint64


def test_scenario_seed_rejects_bad_arguments():
    with pytest.raises(ValueError, match=r"unknown split 'nope'.*test"):
        scenarios.scenario_seed("nope", 0)
    for bad, shown in ((-1, "-1"), (scenarios.SPLIT_SIZE, str(scenarios.SPLIT_SIZE)), ([0, -5], "-5")):
        with pytest.raises(ValueError, match=rf"index {shown} out of range.*'test'"):
            scenarios.scenario_seed("test", bad)
    with pytest.raises(ValueError, match="must be an integer"):
        scenarios.scenario_seed("test", 7.5)


def test_restart_finished_resets_only_the_finished_rows_on_the_next_scenarios():
    cfg = config.sim_config()
    state = crowd.reset(scenarios.scenario_seed("train", np.arange(4)), cfg)
    state, _ = crowd.step(state, np.full((4, 2), 0.5), cfg)
    done = np.array([False, True, False, True])
    stream = crowd.ScenarioStream(cfg, first=4)
    restarted = crowd.restart_finished(state, done, stream)
    fresh = crowd.reset(scenarios.scenario_seed("train", [4, 5]), cfg)
    assert stream.next_index == 6
    for name in vars(state):
        np.testing.assert_array_equal(getattr(restarted, name)[~done], getattr(state, name)[~done], err_msg=name)
        np.testing.assert_array_equal(getattr(restarted, name)[done], getattr(fresh, name), err_msg=name)
    unchanged = crowd.restart_finished(restarted, np.zeros(4, bool), stream)
    assert unchanged is restarted and stream.next_index == 6


def test_scenario_stream_hands_out_the_scenarios_in_order_across_its_blocks():
    cfg = config.sim_config()
    stream = crowd.ScenarioStream(cfg, first=10, split="val", block=3)
    taken = [stream.take(n) for n in (2, 1, 5, 0, 3)]  # the third take needs more than a block
    direct = crowd.reset(scenarios.scenario_seed("val", 10 + np.arange(11)), cfg)
    assert stream.next_index == 21
    for name in vars(direct):
        joined = np.concatenate([getattr(t, name) for t in taken])
        np.testing.assert_array_equal(joined, getattr(direct, name), err_msg=name)


def test_scenario_stream_rejects_bad_arguments():
    cfg = config.sim_config()
    with pytest.raises(ValueError, match="block = 0"):
        crowd.ScenarioStream(cfg, block=0)
    with pytest.raises(ValueError, match="unknown split 'dev'"):
        crowd.ScenarioStream(cfg, split="dev")
    with pytest.raises(ValueError, match="index -1 out of range"):
        crowd.ScenarioStream(cfg, first=-1)
