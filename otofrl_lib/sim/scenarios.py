"""Scenario generation: circle crossing (paper, Simulation Setup; CrowdNav's generator).

Scenario seeds come from disjoint ranges per split, so a training run can never see a
test scenario, and test scenario i is ``scenario_seed("test", i)`` for every method.
All draws go through ``rng.uniform`` keyed by the scenario seed, so a scenario does not
depend on which other scenarios share its batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from otofrl_lib.config import SCENARIOS, ConfigError, SimConfig
from otofrl_lib.sim import libm, rng

SPLIT_BASE = {"train": 0, "val": 1_000_000_000, "test": 2_000_000_000}
SPLIT_SIZE = 1_000_000_000
_ATTEMPTS = 16  # candidate placements drawn at once per round of rejection sampling
# Rounds of rejection sampling before a placement is given up as infeasible. A feasible scene needs a
# few (the first round's 16 candidates almost always hold one); 1000 rounds are 16,000 candidates.
MAX_ROUNDS = 1000


def _infeasible(what: str, cfg: SimConfig) -> ConfigError:
    return ConfigError(
        f"{what} after {MAX_ROUNDS * _ATTEMPTS} candidates: the scene looks infeasible with "
        f"sim.n_humans = {cfg.n_humans}, sim.circle_radius = {cfg.circle_radius}, "
        f"sim.robot_radius = {cfg.robot_radius}, sim.human_radius = {cfg.human_radius}, "
        f"sim.discomfort_dist = {cfg.discomfort_dist}"
    )


def scenario_seed(split: str, index) -> np.ndarray:
    """Seed of scenario ``index`` (int or array) of ``split`` ('train', 'val' or 'test')."""
    if split not in SPLIT_BASE:
        raise ValueError(f"unknown split {split!r}; allowed: {sorted(SPLIT_BASE)}")
    raw = np.asarray(index)
    if raw.dtype.kind not in "iu":
        raise ValueError(f"scenario index {index!r} for split {split!r}: must be an integer")
    index = raw.astype(np.int64)
    bad = (index < 0) | (index >= SPLIT_SIZE)
    if np.any(bad):
        raise ValueError(f"scenario index {index[bad].flat[0]} out of range [0, {SPLIT_SIZE}) for split {split!r}")
    return (SPLIT_BASE[split] + index).astype(np.uint64)


@dataclass
class Placement:
    """Initial world state of B scenarios."""

    robot_position: np.ndarray  # [B, 2]
    robot_goal: np.ndarray  # [B, 2]
    human_position: np.ndarray  # [B, N, 2]
    human_goal: np.ndarray  # [B, N, 2]


def _circle_draws(seed, stream, counters, components=(0, 1, 2)) -> np.ndarray:
    """Uniform draws of one circle point and its noise, stacked on a last axis of ``components``.

    Draw 0 is the angle, 1 and 2 the noise of x and y; all keyed by
    (seed, stream, *counters, component) and broadcast together.
    """
    return rng.uniform(np.expand_dims(seed, -1), stream, *(np.expand_dims(c, -1) for c in counters), components)


def _circle_point(u: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """Point on the circle at angle 2 pi u (CrowdNav, generate_circle_crossing_human): [..., 2]."""
    angle = 2.0 * np.pi * u
    return cfg.circle_radius * np.stack([libm.cos(angle), libm.sin(angle)], axis=-1)


def _noise(u: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """CrowdNav's perturbation from draws u [..., 2]: each axis (U[0, 1) - 0.5) * v_pref."""
    return (u - 0.5) * cfg.human_v_pref


def _far_enough(candidates: np.ndarray, others: np.ndarray, others_mask: np.ndarray, min_dist: np.ndarray):
    """[B, K] True where a candidate [B, K, 2] keeps min_dist [M] from every masked point of others [B, M, 2]."""
    # [B, M, K]: the reduction over M is then not over the (slow) last axis.
    dx = candidates[:, None, :, 0] - others[:, :, None, 0]
    dy = candidates[:, None, :, 1] - others[:, :, None, 1]
    ok = (np.sqrt(dx * dx + dy * dy) >= min_dist[:, None]) | ~others_mask[:, :, None]
    return ok.all(axis=1)


def draw_human_goals(
    seed: np.ndarray,  # [B] uint64
    stream_counter: np.ndarray,  # [B] int; distinguishes successive draws of one scenario
    human: np.ndarray,  # [B] int; which human gets the goal
    other_points: np.ndarray,  # [B, M, 2]: positions and goals of every other agent
    other_mask: np.ndarray,  # [B, M] bool
    min_dist: np.ndarray,  # [M]: r_i + r_j + discomfort_dist per other point
    cfg: SimConfig,
) -> np.ndarray:
    """New goals [B, 2] on the circle for humans that reached theirs (paper: "a new randomly
    generated destination"), redrawn while closer than r_i + r_j + discomfort_dist to any
    other agent's position or goal, as CrowdNav places starts."""
    goal = np.zeros((len(seed), 2))
    pending = np.ones(len(seed), dtype=bool)
    round_ = 0
    while pending.any():
        k = round_ * _ATTEMPTS + np.arange(_ATTEMPTS)
        u = _circle_draws(seed[:, None], rng.STREAM_NEW_GOAL, (stream_counter[:, None], human[:, None], k))
        cand = _circle_point(u[..., 0], cfg) + _noise(u[..., 1:], cfg)  # [B, K, 2]
        ok = _far_enough(cand, other_points, other_mask, min_dist) & pending[:, None]
        found = ok.any(axis=1)
        first = ok.argmax(axis=1)
        goal[found] = cand[found, first[found]]
        pending &= ~found
        round_ += 1
        if round_ == MAX_ROUNDS and pending.any():
            raise _infeasible(f"no free goal for human {int(human[pending][0])}", cfg)
    return goal


def _human_candidates(seeds: np.ndarray, humans: np.ndarray, round_: int, cfg: SimConfig):
    """Candidate starts and goals [B, H, K, 2] of ``humans`` [H] in rejection round ``round_``."""
    counters = (humans[:, None], round_ * _ATTEMPTS + np.arange(_ATTEMPTS))
    seeds = seeds[:, None, None]
    u = _circle_draws(seeds, rng.STREAM_START, counters)  # [B, H, K, 3]
    centre = _circle_point(u[..., 0], cfg)
    start = centre + _noise(u[..., 1:], cfg)
    if cfg.perturb_goals:
        goal = -centre + _noise(_circle_draws(seeds, rng.STREAM_GOAL, counters, (1, 2)), cfg)
    else:
        goal = -start
    return start, goal


def circle_crossing(seeds: np.ndarray, cfg: SimConfig) -> Placement:
    """Place the robot and N humans for each seed (paper, Simulation Setup).

    Robot: (0, -R) -> (0, R). Human j: start on the circle of radius R at a uniform
    angle plus noise; goal opposite (plus independent noise of the same law when
    ``perturb_goals``, the paper's "random perturbations ... to both the initial and
    target positions"; CrowdNav mirrors the noisy start instead). A candidate whose
    start or goal is closer than r_i + r_j + discomfort_dist to a placed agent's
    position or goal is redrawn (CrowdNav checks the start; we check both, since
    independent goal noise can otherwise put two goals on top of each other).
    """
    seeds = np.asarray(seeds, dtype=np.uint64)
    n_env, n_h = len(seeds), cfg.n_humans
    robot_pos = np.tile([0.0, -cfg.circle_radius], (n_env, 1))
    robot_goal = np.tile([0.0, cfg.circle_radius], (n_env, 1))
    # Placed points: the robot's position and goal first, then each placed human's.
    placed = np.zeros((n_env, 2 + 2 * n_h, 2))
    placed[:, 0], placed[:, 1] = robot_pos, robot_goal
    human_pos = np.zeros((n_env, n_h, 2))
    human_goal = np.zeros((n_env, n_h, 2))
    # The first round's candidates of every human in one draw; a redraw is rare.
    first_start, first_goal = _human_candidates(seeds, np.arange(n_h), 0, cfg)
    min_dist = cfg.human_radius + np.where(np.arange(placed.shape[1]) < 2, cfg.robot_radius, cfg.human_radius)
    min_dist = min_dist + cfg.discomfort_dist
    # Humans are placed one after another, as CrowdNav does: each is checked against
    # the agents placed before it. The loop is over N (reset only), vectorised over B.
    for j in range(n_h):
        n_placed = 2 + 2 * j
        others, mask = placed[:, :n_placed], np.ones((n_env, n_placed), dtype=bool)
        start, goal = first_start[:, j], first_goal[:, j]  # [B, K, 2]
        pending = np.ones(n_env, dtype=bool)
        round_ = 0
        while True:
            # Starts and goals checked in one go: [B, 2K].
            far = _far_enough(np.concatenate([start, goal], axis=1), others, mask, min_dist[:n_placed])
            ok = far[:, :_ATTEMPTS] & far[:, _ATTEMPTS:] & pending[:, None]
            found = ok.any(axis=1)
            first = ok.argmax(axis=1)
            human_pos[found, j] = start[found, first[found]]
            human_goal[found, j] = goal[found, first[found]]
            pending &= ~found
            if not pending.any():
                break
            round_ += 1
            if round_ == MAX_ROUNDS:
                raise _infeasible(f"no free start and goal for human {j}", cfg)
            start, goal = (c[:, 0] for c in _human_candidates(seeds, np.array([j]), round_, cfg))
        placed[:, n_placed], placed[:, n_placed + 1] = human_pos[:, j], human_goal[:, j]
    return Placement(robot_pos, robot_goal, human_pos, human_goal)


_GENERATORS = {"circle_crossing": circle_crossing}
assert set(_GENERATORS) == set(SCENARIOS)


def place(seeds: np.ndarray, cfg: SimConfig) -> Placement:
    """Initial placement for each seed by the configured scenario generator."""
    if cfg.scenario not in _GENERATORS:
        raise ConfigError(f"sim.scenario = {cfg.scenario!r}: allowed one of {sorted(_GENERATORS)}")
    return _GENERATORS[cfg.scenario](seeds, cfg)
