"""Gymnasium edges over the crowd core: ``CircleCrossingEnv`` (B = 1) and
``CircleCrossingVectorEnv`` (B > 1, one call steps all, next-step autoreset).

Which scenario an episode plays: ``reset(options={"split": "test", "index": i})`` (or
``{"scenario_seed": s}``) picks one explicitly; otherwise episode e of an environment
with key k plays training scenario ``hash(k, e) mod 10^9``, where k is the reset seed
(seed + b for sub-environment b of a vector env, as gymnasium seeds them). A vector env
therefore plays exactly what B single envs seeded alike would play.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from otofrl_lib.config import SimConfig, sim_config
from otofrl_lib.sim import crowd, observe, rng, scenarios


def episode_scenario_seed(key, episode) -> np.ndarray:
    """Training scenario seed of episode ``episode`` of an environment keyed ``key`` (vectorised)."""
    index = rng.hash_u64(key, rng.STREAM_EPISODE, episode) % np.uint64(scenarios.SPLIT_SIZE)
    return scenarios.scenario_seed("train", index.astype(np.int64))


def _config(config: SimConfig | dict | None, overrides: dict) -> SimConfig:
    if isinstance(config, SimConfig):
        return sim_config(vars(config) | overrides) if overrides else config
    return sim_config(config, **overrides)


def _spaces(cfg: SimConfig) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(cfg.n_humans, observe.N_FEATURES), dtype=np.float32)
    act = gym.spaces.Box(-cfg.v_max, cfg.v_max, shape=(2,), dtype=np.float32)
    return obs, act


def _seed_from_options(options: dict) -> int | None:
    """Scenario seed named by reset options, or None when they name none."""
    unknown = set(options) - {"split", "index", "scenario_seed"}
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: split + index, or scenario_seed")
    if "scenario_seed" in options:
        return int(options["scenario_seed"])
    if "split" in options or "index" in options:
        if not {"split", "index"} <= set(options):
            raise ValueError("reset options 'split' and 'index' go together")
        return int(scenarios.scenario_seed(options["split"], options["index"]))
    return None


class CircleCrossingEnv(gym.Env):
    """Robot crossing a circle of ORCA humans that cannot see it (paper, Simulation Setup).

    ## Observation Space
    ``Box(-inf, inf, (N, 13), float32)``: one row per human in the robot frame (x axis
    towards the goal), eqs. (1)-(3):

    | column | feature | unit |
    |---|---|---|
    | 0 | d_g, distance to goal | m |
    | 1 | v_pref of the robot | m/s |
    | 2 | theta, robot heading in the frame | rad |
    | 3 | r, robot radius | m |
    | 4-5 | v_x, v_y, robot velocity | m/s |
    | 6-7 | px_i, py_i, human position | m |
    | 8-9 | vx_i, vy_i, human velocity | m/s |
    | 10 | r_i, human radius | m |
    | 11 | d_i, centre distance robot-human | m |
    | 12 | r + r_i | m |

    ## Action Space
    ``Box(-v_max, v_max, (2,), float32)``: robot velocity [v_x, v_y] in the robot frame,
    clipped to norm v_max (holonomic).

    ## Rewards
    Eq. (5): ``collision_penalty`` (-0.25) on collision; ``(d_min - 0.2) * discomfort_factor``
    when the closest gap d_min during the step is below 0.2 m; ``success_reward`` on
    reaching the goal; 0 otherwise.

    ## Starting State
    Robot at (0, -4) heading to (0, 4); N humans on the circle of radius 4 with perturbed
    starts and opposite, perturbed goals (``scenarios.circle_crossing``).

    ## Episode End
    Terminated on collision or success (robot within its radius of the goal); truncated
    at 25 s (100 steps).

    ``info`` holds world-frame positions, velocities and goals of every agent, the frame
    angle, the scenario seed, ``min_distance`` and ``event`` (0 running, 1 success,
    2 collision, 3 timeout).
    """

    metadata = {"render_modes": []}

    def __init__(self, config: SimConfig | dict | None = None, **overrides):
        self.cfg = _config(config, overrides)
        self.observation_space, self.action_space = _spaces(self.cfg)
        self._key: int | None = None
        self._episode = 0
        self._state: crowd.CrowdState | None = None
        self._ended = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._key, self._episode = seed, 0
        elif self._key is None:
            self._key, self._episode = int(self.np_random.integers(2**62)), 0
        else:
            self._episode += 1
        scenario = _seed_from_options(options or {})
        if scenario is None:
            scenario = int(episode_scenario_seed(self._key, self._episode))
        self._state = crowd.reset([scenario], self.cfg)
        self._ended = False
        return crowd.observation(self._state, self.cfg)[0], _unbatch(crowd.step_info(self._state, None, self.cfg))

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode has ended (terminated or truncated): call reset() before step()")
        action = np.asarray(action)
        if action.shape != (2,):
            raise ValueError(f"action of shape {list(action.shape)}: expected [2], {self.action_space}")
        self._state, out = crowd.step(self._state, action[None], self.cfg)
        self._ended = bool(out.terminated[0] or out.truncated[0])
        obs = crowd.observation(self._state, self.cfg)[0]
        info = _unbatch(crowd.step_info(self._state, out, self.cfg))
        return obs, float(out.reward[0]), bool(out.terminated[0]), bool(out.truncated[0]), info


class CircleCrossingVectorEnv(VectorEnv):
    """B circle-crossing environments stepped by one call (same core as ``CircleCrossingEnv``).

    Autoreset is gymnasium's next-step mode: the step after an episode ends resets that
    environment, ignores its action and returns reward 0 with both flags False.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, config: SimConfig | dict | None = None, **overrides):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: must be an int >= 1")
        self.cfg = _config(config, overrides)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.cfg)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._keys = np.zeros(num_envs, dtype=np.uint64)
        self._episodes = np.zeros(num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._state: crowd.CrowdState | None = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is None:
            seed = int(np.random.default_rng().integers(2**62))
        seeds = [seed + b for b in range(self.num_envs)] if isinstance(seed, int) else list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset got {len(seeds)} seeds for {self.num_envs} environments")
        self._keys = np.asarray(seeds, dtype=np.uint64)
        self._episodes[:] = 0
        self._needs_reset[:] = False
        scenario_seeds = episode_scenario_seed(self._keys, self._episodes)
        if options:
            if set(options) - {"split", "indices"} or not {"split", "indices"} <= set(options):
                raise ValueError("vector reset options: 'split' and 'indices' (one index per environment)")
            indices = np.asarray(options["indices"])
            if indices.shape != (self.num_envs,):
                raise ValueError(
                    f"vector reset options: {len(np.atleast_1d(indices))} indices given for "
                    f"{self.num_envs} environments; one per environment"
                )
            scenario_seeds = scenarios.scenario_seed(options["split"], indices)
        self._state = crowd.reset(scenario_seeds, self.cfg)
        return crowd.observation(self._state, self.cfg), _with_masks(crowd.step_info(self._state, None, self.cfg))

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        stepped, out = crowd.step(self._state, np.asarray(actions, dtype=np.float64), self.cfg)
        resetting = self._needs_reset
        if resetting.any():
            self._episodes[resetting] += 1
            rows = np.flatnonzero(resetting)
            fresh = crowd.reset(episode_scenario_seed(self._keys[rows], self._episodes[rows]), self.cfg)
            stepped = stepped.put_rows(rows, fresh)
            out.reward = np.where(resetting, 0.0, out.reward)
            out.terminated = out.terminated & ~resetting
            out.truncated = out.truncated & ~resetting
            out.event = np.where(resetting, crowd.RUNNING, out.event).astype(np.int8)
            out.min_distance = np.where(resetting, crowd.min_gap(stepped, self.cfg), out.min_distance)
        self._state = stepped
        self._needs_reset = out.terminated | out.truncated
        obs = crowd.observation(stepped, self.cfg)
        info = _with_masks(crowd.step_info(stepped, out, self.cfg))
        return obs, out.reward, out.terminated, out.truncated, info


def _unbatch(info: dict[str, np.ndarray]) -> dict:
    return {k: v[0] for k, v in info.items()}


def _with_masks(info: dict[str, np.ndarray]) -> dict:
    """Gymnasium's vector info convention: each key has a boolean mask ``_key``; every env reports every key."""
    return info | {f"_{k}": np.ones(len(v), dtype=bool) for k, v in info.items()}
