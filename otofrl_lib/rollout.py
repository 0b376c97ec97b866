"""Batched rollouts: run a policy on a list of scenarios, B at a time, and keep every episode.

Slots play episodes in parallel; a slot whose episode ends takes the next scenario of
the list, so B stays full until the list runs out. The episodes come back in the order
of the scenario list, each the same whatever B was (scenarios are pure functions of
their seeds, policies act per environment).
"""

from __future__ import annotations

import numpy as np
from tqdm.auto import tqdm

from otofrl_lib.config import SimConfig
from otofrl_lib.policies.base import Policy
from otofrl_lib.policies.recorded import RecordedActions
from otofrl_lib.sim import crowd


def rollout(
    policy: Policy,
    scenario_seeds,
    cfg: SimConfig,
    batch_size: int = 1024,
    progress: bool = True,
    world=crowd,
) -> list[dict]:
    """Play one episode per scenario seed; return them in the minari_store episode format.

    ``world`` is where the episodes play: anything with ``crowd``'s ``reset``, ``step``,
    ``observation`` and ``step_info`` over a state with ``step`` and ``put_rows`` (default: the
    simulated crowd; ``realworld.replay.RecordedCrowd`` replays recorded pedestrians, its
    "seeds" the indices of its windows).

    Each episode: observations [T+1, N, 13] float32, actions [T, 2] float32, rewards [T],
    terminations [T], truncations [T], infos (world arrays, min_distance, event; T+1
    entries each, the first at reset) and the scenario seed.
    """
    seeds = np.asarray(scenario_seeds, dtype=np.uint64)
    if seeds.ndim != 1 or len(seeds) == 0:
        raise ValueError("rollout needs a non-empty 1-d list of scenario seeds")
    if batch_size < 1:
        raise ValueError(f"batch_size = {batch_size}: must be >= 1")
    n_slots = min(batch_size, len(seeds))
    horizon = cfg.max_steps + 1
    slot_episode = np.arange(n_slots)  # index into seeds played by each slot; -1: idle
    next_episode = n_slots
    state = world.reset(seeds[:n_slots], cfg)
    policy.reset(np.ones(n_slots, dtype=bool))
    obs = world.observation(state, cfg)
    info = world.step_info(state, None, cfg)
    buffers = _Buffers(n_slots, horizon, obs, info)
    buffers.write_state(np.arange(n_slots), np.zeros(n_slots, dtype=int), obs, info)
    episodes: list[dict | None] = [None] * len(seeds)
    bar = tqdm(total=len(seeds), desc=f"rollout {policy.name}", disable=not progress, leave=False)
    while (slot_episode >= 0).any():
        action = np.asarray(policy.act(obs), dtype=np.float32)
        bad = ~np.isfinite(action).all(axis=1) & (slot_episode >= 0)
        if bad.any():
            rows = np.flatnonzero(bad)
            raise ValueError(
                f"policy {policy.name!r} acted {action[rows[0]].tolist()} in scenario "
                f"{int(seeds[slot_episode[rows[0]]])}: actions must be finite"
            )
        state, out = world.step(state, action, cfg)
        done = out.terminated | out.truncated
        policy.record(out.reward, done)
        obs = world.observation(state, cfg)
        info = world.step_info(state, out, cfg)
        slots = np.flatnonzero(slot_episode >= 0)
        t = state.step[slots]  # steps taken, after this one
        buffers.write_step(slots, t - 1, action[slots], out, slots)
        buffers.write_state(slots, t, obs[slots], {k: v[slots] for k, v in info.items()})
        finished = slots[done[slots]]
        for slot in finished:
            episodes[slot_episode[slot]] = buffers.episode(slot, int(state.step[slot]), int(seeds[slot_episode[slot]]))
        bar.update(len(finished))
        if len(finished):
            take = min(len(finished), len(seeds) - next_episode)
            refill, idle = finished[:take], finished[take:]
            slot_episode[idle] = -1
            if take:
                slot_episode[refill] = np.arange(next_episode, next_episode + take)
                next_episode += take
                state = state.put_rows(refill, world.reset(seeds[slot_episode[refill]], cfg))
                mask = np.zeros(n_slots, dtype=bool)
                mask[refill] = True
                policy.reset(mask)
                obs = world.observation(state, cfg)
                info = world.step_info(state, None, cfg)
                buffers.write_state(
                    refill, np.zeros(take, dtype=int), obs[refill], {k: v[refill] for k, v in info.items()}
                )
    bar.close()
    return episodes


class _Buffers:
    """Per-slot preallocated arrays [slots, T_max + 1, ...] of the episode being played."""

    def __init__(self, n_slots: int, horizon: int, obs: np.ndarray, info: dict):
        self.obs = np.zeros((n_slots, horizon) + obs.shape[1:], dtype=np.float32)
        self.info = {k: np.zeros((n_slots, horizon) + v.shape[1:], dtype=v.dtype) for k, v in info.items()}
        self.action = np.zeros((n_slots, horizon - 1, 2), dtype=np.float32)
        self.reward = np.zeros((n_slots, horizon - 1))
        self.terminated = np.zeros((n_slots, horizon - 1), dtype=bool)
        self.truncated = np.zeros((n_slots, horizon - 1), dtype=bool)

    def write_state(self, slots, t, obs, info):
        self.obs[slots, t] = obs
        for k, v in info.items():
            self.info[k][slots, t] = v

    def write_step(self, slots, t, action, out, rows):
        self.action[slots, t] = action
        self.reward[slots, t] = out.reward[rows]
        self.terminated[slots, t] = out.terminated[rows]
        self.truncated[slots, t] = out.truncated[rows]

    def episode(self, slot: int, length: int, seed: int) -> dict:
        return {
            "observations": self.obs[slot, : length + 1].copy(),
            "actions": self.action[slot, :length].copy(),
            "rewards": self.reward[slot, :length].copy(),
            "terminations": self.terminated[slot, :length].copy(),
            "truncations": self.truncated[slot, :length].copy(),
            "infos": {k: v[slot, : length + 1].copy() for k, v in self.info.items()},
            "seed": seed,
        }


def replay_actions(scenario_seeds, actions: list[np.ndarray], cfg: SimConfig, chunk: int = 512) -> list[dict]:
    """The episodes of ``scenario_seeds`` played again with their recorded ``actions`` [T_i, 2].

    The simulator is deterministic, so this rebuilds recorded episodes bit for bit from the
    little a checkpoint keeps of them (a run's D_o). ``chunk`` episodes play side by side at a time.
    """
    seeds = np.asarray(scenario_seeds, dtype=np.uint64)
    if len(seeds) != len(actions):
        raise ValueError(f"{len(seeds)} scenario seeds given with {len(actions)} action sequences")
    episodes: list[dict] = []
    for start in range(0, len(seeds), chunk):
        part = slice(start, start + chunk)
        policy = RecordedActions(actions[part])
        episodes += rollout(policy, seeds[part], cfg, batch_size=len(seeds[part]), progress=False)
    return episodes
