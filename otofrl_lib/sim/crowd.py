"""The crowd simulator core: state, reset and step as functions of arrays.

B environments with N humans each advance together; nothing here loops over
environments or humans in Python. The gymnasium ``Env`` (B = 1) and ``VectorEnv``
(B > 1) in ``env.py`` are thin edges over these functions, so dynamics and reward
exist exactly once. Everything that is random is keyed by the scenario seed
(``rng``), so an episode is a pure function of its seed and the robot's actions.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import cache

import numpy as np

from otofrl_lib.config import SimConfig
from otofrl_lib.sim import libm, observe, orca, scenarios

ORCA_RADIUS_MARGIN = 0.01  # CrowdNav's orca.py adds 0.01 m to every radius given to RVO2

# Episode outcome codes, per step.
RUNNING, SUCCESS, COLLISION, TIMEOUT = 0, 1, 2, 3
EVENTS = {RUNNING: "running", SUCCESS: "success", COLLISION: "collision", TIMEOUT: "timeout"}


class BatchRows:
    """Row operations of a dataclass of arrays whose first axis is the environment ([B, ...] each)."""

    def rows(self, selection: slice):
        """The environments ``selection``, as a state of their own (views)."""
        return type(self)(**{f.name: getattr(self, f.name)[selection] for f in fields(self)})

    def concatenate(self, other):
        """This state's environments followed by ``other``'s."""
        return type(self)(
            **{f.name: np.concatenate([getattr(self, f.name), getattr(other, f.name)]) for f in fields(self)}
        )

    def put_rows(self, rows: np.ndarray, fresh):
        """A copy with rows ``rows`` replaced by the rows of ``fresh`` (autoreset of finished envs)."""
        out = {}
        for f in fields(self):
            column = getattr(self, f.name).copy()
            column[rows] = getattr(fresh, f.name)
            out[f.name] = column
        return type(self)(**out)


@dataclass
class CrowdState(BatchRows):
    """World-frame state of B environments."""

    robot_position: np.ndarray  # [B, 2]
    robot_velocity: np.ndarray  # [B, 2]
    robot_goal: np.ndarray  # [B, 2]
    robot_heading: np.ndarray  # [B]; fixed for the holonomic robot, as CrowdNav
    human_position: np.ndarray  # [B, N, 2]
    human_velocity: np.ndarray  # [B, N, 2]
    human_goal: np.ndarray  # [B, N, 2]
    step: np.ndarray  # [B] int64, steps taken this episode
    seed: np.ndarray  # [B] uint64, the scenario seed

    @property
    def batch_size(self) -> int:
        return len(self.seed)


@dataclass
class StepOutcome:
    """What one step returned for each of the B environments."""

    reward: np.ndarray  # [B] float64, eq. (5)
    terminated: np.ndarray  # [B] bool: success or collision
    truncated: np.ndarray  # [B] bool: time limit
    event: np.ndarray  # [B] int8, one of EVENTS
    min_distance: np.ndarray  # [B]: d_min, closest robot-human gap during the step


def reset(seeds, cfg: SimConfig) -> CrowdState:
    """Initial state of the scenarios ``seeds`` [B]."""
    seeds = np.atleast_1d(np.asarray(seeds, dtype=np.uint64))
    p = scenarios.place(seeds, cfg)
    n_env = len(seeds)
    to_goal = p.robot_goal - p.robot_position
    return CrowdState(
        robot_position=p.robot_position,
        robot_velocity=np.zeros((n_env, 2)),
        robot_goal=p.robot_goal,
        robot_heading=libm.arctan2(to_goal[:, 1], to_goal[:, 0]),
        human_position=p.human_position,
        human_velocity=np.zeros_like(p.human_position),
        human_goal=p.human_goal,
        step=np.zeros(n_env, dtype=np.int64),
        seed=seeds,
    )


class ScenarioStream:
    """Initial states of scenarios ``first``, ``first + 1``, ... of ``split``, handed out in order.

    A reset has a fixed cost of ~0.35 ms per call (its loops run over humans and rejection
    rounds), as much as ~12 environments' own cost. The ~25 of 1024 environments that finish
    in a step would pay it every step; resetting ``block`` scenarios ahead pays it once per
    block (``python -m otofrl_lib.bench sim``: 5-9 % more steps per second at B = 1024). A
    scenario is a pure function of its seed, so what comes out is the same either way.
    """

    def __init__(self, cfg: SimConfig, first: int = 0, split: str = "train", block: int = 256):
        if block < 1:
            raise ValueError(f"ScenarioStream block = {block}: must be >= 1")
        scenarios.scenario_seed(split, first)  # fails here, naming the split or index, if either is bad
        self.cfg, self.split, self.block = cfg, split, block
        self.next_index = first  # the next scenario take() hands out
        self._ahead: CrowdState | None = None  # reset ahead; its rows from _used on are scenarios next_index, ...
        self._used = 0

    def take(self, n: int) -> CrowdState:
        """The next ``n`` scenarios' initial states [n] (views into the block reset ahead)."""
        have = 0 if self._ahead is None else self._ahead.batch_size - self._used
        if self._ahead is None or have < n:
            first_new = self.next_index + have
            fresh = reset(
                scenarios.scenario_seed(self.split, first_new + np.arange(max(self.block, n - have))), self.cfg
            )
            self._ahead = fresh if have == 0 else self._ahead.rows(slice(self._used, None)).concatenate(fresh)
            self._used = 0
        out = self._ahead.rows(slice(self._used, self._used + n))
        self._used += n
        self.next_index += n
        return out


def restart_finished(state: CrowdState, done: np.ndarray, stream: ScenarioStream) -> CrowdState:
    """Environments where ``done`` [B] start the next scenarios of ``stream`` (in row order).

    Only finished rows are reset.
    """
    rows = np.flatnonzero(done)
    if len(rows) == 0:
        return state
    return state.put_rows(rows, stream.take(len(rows)))


def observation(state: CrowdState, cfg: SimConfig) -> np.ndarray:
    """The robot-centric joint state [B, N, 13] float32 (eqs. (1)-(3))."""
    return observe.joint_state(
        state.robot_position,
        state.robot_velocity,
        state.robot_goal,
        state.robot_heading,
        cfg.robot_radius,
        cfg.robot_v_pref,
        state.human_position,
        state.human_velocity,
        cfg.human_radius,
    )


def world_info(state: CrowdState) -> dict[str, np.ndarray]:
    """World-frame arrays of every agent, for plots and replay."""
    return {
        "robot_position": state.robot_position.copy(),
        "robot_velocity": state.robot_velocity.copy(),
        "robot_goal": state.robot_goal.copy(),
        "human_positions": state.human_position.copy(),
        "human_velocities": state.human_velocity.copy(),
        "human_goals": state.human_goal.copy(),
        "frame_angle": observe.frame_angle(state.robot_position, state.robot_goal),
    }


def gaps(state: CrowdState, cfg: SimConfig) -> np.ndarray:
    """Centre distance minus both radii, robot to each human, now: [B, N]."""
    d = np.linalg.norm(state.human_position - state.robot_position[:, None], axis=-1)
    return d - cfg.robot_radius - cfg.human_radius


def min_gap(state: CrowdState, cfg: SimConfig) -> np.ndarray:
    """Smallest robot-human gap now [B] (inf without humans)."""
    gap = gaps(state, cfg)
    return gap.min(axis=1) if gap.shape[1] else np.full(state.batch_size, np.inf)


def step_info(state: CrowdState, outcome: StepOutcome | None, cfg: SimConfig) -> dict[str, np.ndarray]:
    """Info arrays [B, ...]: world state, scenario seed, d_min and event (at reset: current gap, no event)."""
    info = world_info(state)
    info["scenario_seed"] = state.seed.copy()
    if outcome is None:
        info["min_distance"] = min_gap(state, cfg)
        info["event"] = np.zeros(state.batch_size, dtype=np.int8)
    else:
        info["min_distance"] = np.asarray(outcome.min_distance, dtype=np.float64)
        info["event"] = outcome.event
    return info


def _others_index(n: int) -> np.ndarray:
    """[n, n-1]: for each agent, the indices of the others."""
    m = np.arange(n - 1)
    return m + (m >= np.arange(n)[:, None])


def preferred_velocity(to_goal_x: np.ndarray, to_goal_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Towards the goal, norm clipped to 1 (CrowdNav's orca.py: ``velocity / speed if speed > 1``).

    Takes and returns x and y components (any shape) of the goal minus the position.
    """
    dist = np.sqrt(to_goal_x * to_goal_x + to_goal_y * to_goal_y)
    far = dist > 1.0
    scale = np.where(far, dist, 1.0)
    return np.where(far, to_goal_x / scale, to_goal_x), np.where(far, to_goal_y / scale, to_goal_y)


def human_velocities(state: CrowdState, cfg: SimConfig) -> np.ndarray:
    """The humans' next velocities [B, N, 2] by ORCA (CrowdNav's parameters).

    Each human sees the other humans, and the robot only when ``robot_visible``.
    Radii get CrowdNav's 0.01 m margin plus the humans' safety space.
    """
    if cfg.orca_backend == "pyrvo":
        return _human_velocities_rvo2(state, cfg)
    n_env, n_h = state.human_position.shape[:2]
    margin = ORCA_RADIUS_MARGIN + cfg.human_safety_space
    params = orca_params(cfg)
    # Slot-major ORCA inputs [M, N * B]: agent a = human j of env b is a = j * B + b.
    pos = np.ascontiguousarray(state.human_position.transpose(2, 1, 0))  # [2, N, B]
    vel = np.ascontiguousarray(state.human_velocity.transpose(2, 1, 0))
    # Each pair j < k once, from j's side; k's lines towards j are their exact negation.
    first, second, slot_pair = _pair_slots(n_h)
    dist_sq, *signed = orca.line_geometry(
        *(pos[:, second] - pos[:, first]),
        *(vel[:, first] - vel[:, second]),
        (cfg.human_radius + margin) + (cfg.human_radius + margin),
        params,
    )
    n_pairs = len(first)
    signed = np.stack(signed)  # [4, P, B]
    geometry = [dist_sq[slot_pair % n_pairs], *np.concatenate([signed, -signed], axis=1)[:, slot_pair]]  # [M, N, B]
    if cfg.robot_visible:
        robot = orca.line_geometry(
            *(state.robot_position.T[:, None, :] - pos),
            *(vel - state.robot_velocity.T[:, None, :]),
            (cfg.human_radius + margin) + (cfg.robot_radius + margin),
            params,
        )
        geometry = [np.concatenate([q, r[None]]) for q, r in zip(geometry, robot)]
    n_agents, n_nb = n_env * n_h, len(geometry[0])
    goal = np.ascontiguousarray(state.human_goal.transpose(2, 1, 0))
    pref_x, pref_y = preferred_velocity(goal[0] - pos[0], goal[1] - pos[1])
    new_x, new_y, _ = orca.solve_lines(
        [q.reshape(n_nb, n_agents) for q in geometry],
        *vel.reshape(2, n_agents),
        np.full(n_agents, cfg.human_v_pref),
        pref_x.ravel(),
        pref_y.ravel(),
        params,
    )
    return np.stack([new_x.reshape(n_h, n_env).T, new_y.reshape(n_h, n_env).T], axis=-1)


@cache
def _pair_slots(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs j < k of n humans (first, second [P]) and, per neighbour slot of ``_others_index``,
    [M, N]: the pair p seen from its first human, or P + p seen from its second."""
    first, second = np.triu_indices(n, 1)
    pair = np.empty((n, n), dtype=np.intp)
    pair[first, second] = np.arange(len(first))
    pair[second, first] = len(first) + np.arange(len(first))
    return first, second, pair[np.arange(n)[:, None], _others_index(n)].T


def _human_velocities_rvo2(state: CrowdState, cfg: SimConfig) -> np.ndarray:
    """``human_velocities`` by RVO2 itself (``orca_backend = "pyrvo"``), agent-major."""
    n_env, n_h = state.human_position.shape[:2]
    margin = ORCA_RADIUS_MARGIN + cfg.human_safety_space
    others = _others_index(n_h)
    nb_pos = state.human_position[:, others]  # [B, N, N-1, 2]
    nb_vel = state.human_velocity[:, others]
    nb_rad = np.full(nb_pos.shape[:3], cfg.human_radius + margin)
    if cfg.robot_visible:
        robot_pos = np.broadcast_to(state.robot_position[:, None, None], (n_env, n_h, 1, 2))
        robot_vel = np.broadcast_to(state.robot_velocity[:, None, None], (n_env, n_h, 1, 2))
        nb_pos = np.concatenate([nb_pos, robot_pos], axis=2)
        nb_vel = np.concatenate([nb_vel, robot_vel], axis=2)
        nb_rad = np.concatenate([nb_rad, np.full((n_env, n_h, 1), cfg.robot_radius + margin)], axis=2)
    n_agents, n_nb = n_env * n_h, nb_pos.shape[2]
    to_goal = state.human_goal - state.human_position
    pref = np.stack(preferred_velocity(to_goal[..., 0], to_goal[..., 1]), axis=-1)
    new = orca.orca_velocities_rvo2(
        state.human_position.reshape(n_agents, 2),
        state.human_velocity.reshape(n_agents, 2),
        np.full(n_agents, cfg.human_radius + margin),
        np.full(n_agents, cfg.human_v_pref),
        pref.reshape(n_agents, 2),
        nb_pos.reshape(n_agents, n_nb, 2),
        nb_vel.reshape(n_agents, n_nb, 2),
        nb_rad.reshape(n_agents, n_nb),
        np.ones((n_agents, n_nb), dtype=bool),
        orca_params(cfg),
    )
    return new.reshape(n_env, n_h, 2)


def orca_params(cfg: SimConfig) -> orca.OrcaParams:
    return orca.OrcaParams(cfg.time_step, cfg.orca_neighbor_dist, cfg.orca_max_neighbors, cfg.orca_time_horizon)


def _norm(v: np.ndarray) -> np.ndarray:
    """|v| over a last axis of 2, keeping it (as np.linalg.norm, which is several times slower here)."""
    x, y = v[..., :1], v[..., 1:]
    return np.sqrt(x * x + y * y)


def clip_norm(v: np.ndarray, max_norm: float) -> np.ndarray:
    """``v`` [..., 2] scaled down to norm ``max_norm`` where longer (finite components)."""
    with np.errstate(over="ignore"):  # handled below
        norm = _norm(v)
    clipped = np.where(norm > max_norm, v * (max_norm / np.where(norm > 0, norm, 1.0)), v)
    huge = np.isinf(norm[..., 0])  # |v| overflows float64 (components beyond ~1e154): its direction, rescaled
    if huge.any():
        w = v[huge] / np.abs(v[huge]).max(axis=-1, keepdims=True)
        clipped[huge] = w * (max_norm / _norm(w))
    return clipped


ACTION_SPACE = "robot-frame velocities [B, 2] (m/s, finite, real; norms above sim.v_max are clipped)"


def checked_actions(action, batch_size: int) -> np.ndarray:
    """``action`` as float64 [B, 2], or an error naming the action space: a non-finite, wrongly shaped
    or non-real action would otherwise move the robot to NaN and leave the simulator's loops nothing
    to terminate on."""
    action = np.asarray(action)
    if action.dtype.kind not in "biuf":  # bool, integer, float: complex, object and strings are refused
        raise ValueError(f"actions of dtype {action.dtype}: expected {ACTION_SPACE}")
    if action.shape != (batch_size, 2):
        raise ValueError(f"actions of shape {list(action.shape)}: expected [{batch_size}, 2], {ACTION_SPACE}")
    action = action.astype(np.float64)
    bad = ~np.isfinite(action).all(axis=1)
    if bad.any():
        raise ValueError(
            f"non-finite action {action[bad][0].tolist()} in environment(s) {np.flatnonzero(bad)[:8].tolist()}: "
            f"expected {ACTION_SPACE}"
        )
    return action


def segment_distance(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distance from the origin to the segment start-end ([..., 2] each): closest approach."""
    seg = end - start
    sx, sy, seg_x, seg_y = start[..., 0], start[..., 1], seg[..., 0], seg[..., 1]
    length_sq = seg_x * seg_x + seg_y * seg_y
    u = np.clip(-(sx * seg_x + sy * seg_y) / np.where(length_sq > 0, length_sq, 1.0), 0.0, 1.0)
    return _norm(start + u[..., None] * seg)[..., 0]


def reward_and_outcome(min_distance, reached_goal, last_step, cfg: SimConfig) -> StepOutcome:
    """Eq. (5) and the episode flags, from d_min [B], goal reached [B] and time limit [B].

    Case order: collision, success, discomfort (CrowdNav's ``step``; the paper lists
    discomfort before success, but a step that reaches the goal ends the episode as a
    success either way, so we give it the success reward). Collision is d_min < 0.
    """
    collision = min_distance < 0.0
    success = reached_goal & ~collision
    discomfort = ~collision & ~success & (min_distance < cfg.discomfort_dist)
    reward = np.where(collision, cfg.collision_penalty, 0.0)
    reward = np.where(success, cfg.success_reward, reward)
    reward = np.where(discomfort, (min_distance - cfg.discomfort_dist) * cfg.discomfort_factor, reward)
    terminated = collision | success
    truncated = last_step & ~terminated
    event = np.select([collision, success, truncated], [COLLISION, SUCCESS, TIMEOUT], RUNNING).astype(np.int8)
    return StepOutcome(reward, terminated, truncated, event, min_distance)


def robot_motion(state, action: np.ndarray, cfg: SimConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The robot's step: world velocity [B, 2] of ``action`` [B, 2] (robot frame, clipped to norm
    v_max), its new position [B, 2], and whether it reached its goal [B] (d_g <= r). ``state``: any
    with the robot's position and goal (the simulated crowd's, or a replay of recorded pedestrians)."""
    action = checked_actions(action, len(state.robot_position))
    robot_vel = observe.to_world(
        clip_norm(action, cfg.v_max), observe.frame_angle(state.robot_position, state.robot_goal)
    )
    robot_position = state.robot_position + robot_vel * cfg.time_step
    reached = _norm(robot_position - state.robot_goal)[:, 0] <= cfg.robot_radius
    return robot_vel, robot_position, reached


def step_gaps(relative_position: np.ndarray, relative_velocity: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """The closest robot-human gap [B, N] over a step, from each human's position and velocity relative
    to the robot at its start ([B, N, 2] each): the closest approach of the relative motion segment
    minus both radii (d_min of eq. 5 is its minimum over the humans)."""
    end = relative_position + relative_velocity * cfg.time_step
    return segment_distance(relative_position, end) - cfg.robot_radius - cfg.human_radius


def step(state: CrowdState, action: np.ndarray, cfg: SimConfig) -> tuple[CrowdState, StepOutcome]:
    """Advance every environment by one time step.

    ``action`` [B, 2] is the robot's velocity in the robot frame (x towards the goal),
    clipped to norm v_max. Order as CrowdNav's ``step``: the humans choose their
    velocities from the current state, the step's collision and d_min are measured
    on the relative motion segment, then everyone moves.
    """
    dt = cfg.time_step
    human_vel = human_velocities(state, cfg)
    robot_vel, robot_position, reached = robot_motion(state, action, cfg)
    # Closest approach over the step's relative motion (CrowdNav uses the humans' previous
    # velocity here; we use the velocity they actually move with in this step).
    gap = step_gaps(state.human_position - state.robot_position[:, None], human_vel - robot_vel[:, None], cfg)  # [B, N]
    min_distance = gap.min(axis=1) if gap.shape[1] else np.full(state.batch_size, np.inf)
    outcome = reward_and_outcome(min_distance, reached, state.step + 1 >= cfg.max_steps, cfg)

    human_position = state.human_position + human_vel * dt
    human_goal = state.human_goal
    if cfg.new_goal_on_arrival:
        human_goal = _renew_goals(state, robot_position, human_position, cfg)
    new_state = replace(
        state,
        robot_position=robot_position,
        robot_velocity=robot_vel,
        human_position=human_position,
        human_velocity=human_vel,
        human_goal=human_goal,
        step=state.step + 1,
    )
    return new_state, outcome


def _renew_goals(state: CrowdState, robot_position, human_position, cfg: SimConfig) -> np.ndarray:
    """New goals for the humans within their radius of their goal (CrowdNav's reached_destination).

    Humans of one environment that arrive in the same step are served one after another
    (rank 0, 1, ... among that environment's arrivals), so each new goal also keeps clear
    of the new goals drawn before it; there is rarely more than one round.
    """
    arrived = _norm(human_position - state.human_goal)[..., 0] < cfg.human_radius  # [B, N]
    goal = state.human_goal.copy()
    if not arrived.any():
        return goal
    n_h = human_position.shape[1]
    rank = np.cumsum(arrived, axis=1) - 1  # order of each arrival within its environment
    other_radius = np.concatenate([[cfg.robot_radius] * 2, [cfg.human_radius] * (2 * n_h)])
    min_dist = cfg.human_radius + other_radius + cfg.discomfort_dist
    for r in range(int(rank[arrived].max()) + 1):
        env, human = np.nonzero(arrived & (rank == r))
        # Points to keep clear of: robot position and goal, every human's position and (current) goal.
        points = np.concatenate(
            [robot_position[env, None], state.robot_goal[env, None], human_position[env], goal[env]], axis=1
        )
        mask = np.ones(points.shape[:2], dtype=bool)
        rows = np.arange(len(env))
        mask[rows, 2 + human] = False  # the human itself
        mask[rows, 2 + n_h + human] = False  # and its old goal
        goal[env, human] = scenarios.draw_human_goals(
            state.seed[env], state.step[env], human, points, mask, min_dist, cfg
        )
    return goal
