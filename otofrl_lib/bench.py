"""Benchmarks: ``python -m otofrl_lib.bench NAME``, NAME one of ``BENCHMARKS``.

``sim``: environment steps per second of the batched simulator (observation, the batched
``OrcaPolicy``, ``crowd.step``, autoreset) at batch sizes B, against a reference timed in
the same run on the same scenarios: plain Python advancing one environment at a time as
CrowdNav does (a persistent RVO2 simulator per agent; per-human scalar collision check,
reward, goal renewal and robot-frame rotation). It says what batching buys over the loop
it replaces. The reference uses ``math`` where CrowdNav uses ``np.linalg.norm``, so if
anything it is faster than CrowdNav. Each B is timed a second time with numpy's ufuncs in place of
``sim.libm``'s C-library functions: the price of bits that do not depend on the CPU.

``train``: DT and RTGP updates per second in fp32 and in bf16, and seconds per OTOFRL online
iteration, for both implementations (``offline.implementation``: reference and fast) timed back
to back, with the speedups; CQL's updates per second and the DT's evaluation throughput.
``baselines``: decisions per second of SARL's and LSTM-RL's 81-action lookahead, batched
against one action at a time (CrowdNav's loop), with a check that both choose alike; and
DS-RNN's PPO in environment steps per second, collecting alone and with its updates.
``online``: the offline-to-online loop (``train.online_rl``) with IQL against d3rlpy's ``fit_online`` with its
IQL, in online transitions per second, updates included, at the same update-to-data ratio (1), networks
(2 x 256), batch (256) and threads, both from the same ORCA episodes as D_p; ours in fp32 and in bf16
(``online_rl.precision``), and the ratios.

The last line of stdout is one JSON object; progress bars go to stderr; nothing asserts on
timings.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import inspect
import json
import math
import os
import platform
import random
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pyrvo
from tqdm.auto import tqdm

from otofrl_lib import config
from otofrl_lib.config import IMPLEMENTATIONS
from otofrl_lib.io import write_text_atomic
from otofrl_lib.paths import repo_root
from otofrl_lib.policies.orca import OrcaPolicy
from otofrl_lib.sim import crowd, libm, scenarios


def _timed(run, steps: int | None, warmup: int, min_seconds: float) -> dict:
    """Run ``warmup`` untimed steps, then ``steps`` timed (default: enough for ``min_seconds``)."""
    run(warmup)  # first calls pay for allocation, RVO2 simulator creation and caches
    probe = max(warmup, 1)
    while steps is None:  # probe runs, doubled until they last a tenth of min_seconds
        start = time.perf_counter()
        run(probe)
        took = time.perf_counter() - start
        steps = max(10, math.ceil(min_seconds * probe / took)) if took >= min_seconds / 10 else None
        probe *= 2
    start = time.perf_counter()
    run(steps)
    return {"steps": steps, "seconds": time.perf_counter() - start}


@contextlib.contextmanager
def _numpy_kernels():
    """``sim.libm``'s functions swapped for numpy's ufuncs (SVML on an AVX-512 CPU): what the simulator's
    transcendental functions cost when their bits depended on the CPU, the reference of libm's cost."""
    names = ("sin", "cos", "exp", "arctan2", "power")
    saved = {name: getattr(libm, name) for name in names}
    try:
        for name in names:
            setattr(libm, name, getattr(np, name))
        yield
    finally:
        for name, function in saved.items():
            setattr(libm, name, function)


def _time_batched(batch_size: int, steps, warmup: int, min_seconds: float, cfg) -> dict:
    policy = OrcaPolicy.from_sim(cfg, safety_space=config.dataset_config().safety_space)
    state = crowd.reset(scenarios.scenario_seed("train", np.arange(batch_size)), cfg)
    stream = crowd.ScenarioStream(cfg, first=batch_size)

    def run(n):
        nonlocal state
        for _ in range(n):
            action = policy.act(crowd.observation(state, cfg))
            state, out = crowd.step(state, action, cfg)
            state = crowd.restart_finished(state, out.terminated | out.truncated, stream)

    r = _timed(run, steps, warmup, min_seconds)
    return {**r, "steps_per_s": batch_size * r["steps"] / r["seconds"]}


class _OrcaAgent:
    """CrowdNav's ``ORCA.predict``: a persistent RVO2 simulator holding this agent (id 0)
    and the agents it sees, re-positioned and stepped each call; only id 0 is read back."""

    def __init__(self, cfg, safety_space: float, others_radius: float):
        self.cfg, self.margin, self.others_radius, self.sim = cfg, 0.01 + safety_space, others_radius, None

    def predict(self, pos, vel, goal, radius, v_pref, others):  # others: [(pos, vel)]
        c, sim = self.cfg, self.sim
        if sim is None:  # built at the first call, as CrowdNav
            self.sim = sim = pyrvo.RVOSimulator()
            sim.set_time_step(c.time_step)
            args = (c.orca_neighbor_dist, c.orca_max_neighbors, c.orca_time_horizon, c.orca_time_horizon_obst)
            sim.add_agent(tuple(pos), *args, radius + self.margin, v_pref, tuple(vel))
            for p, v in others:
                sim.add_agent(tuple(p), *args, self.others_radius + self.margin, 1.0, tuple(v))
        for i, (p, v) in enumerate([(pos, vel)] + others):
            sim.set_agent_position(i, tuple(p))
            sim.set_agent_velocity(i, tuple(v))
            sim.set_agent_pref_velocity(i, (0.0, 0.0))  # the others' goals are unknown
        dx, dy = goal[0] - pos[0], goal[1] - pos[1]
        speed = math.hypot(dx, dy)
        sim.set_agent_pref_velocity(0, (dx / speed, dy / speed) if speed > 1 else (dx, dy))
        sim.do_step()
        return sim.get_agent_velocity(0).to_tuple()


class _ReferenceEnv:
    """One environment stepped alone, as CrowdNav's ``CrowdSim.step`` (ORCA humans, ORCA robot)."""

    def __init__(self, cfg, starts: crowd.CrowdState, first: int, stride: int):
        self.c, self.starts, self.next, self.stride = cfg, starts, first, stride
        self.rng = random.Random(first)
        self.reset()

    def reset(self):
        s, i, c = self.starts, self.next % self.starts.batch_size, self.c
        self.next += self.stride
        self.rp, self.rv, self.rg, self.t = s.robot_position[i].tolist(), [0.0, 0.0], s.robot_goal[i].tolist(), 0
        self.heading = float(s.robot_heading[i])
        self.hp, self.hv, self.hg = s.human_position[i].tolist(), s.human_velocity[i].tolist(), s.human_goal[i].tolist()
        # New humans come with new ORCA policies (CrowdNav's reset); the robot's is renewed too, for brevity.
        self.human_orca = [_OrcaAgent(c, c.human_safety_space, c.human_radius) for _ in self.hp]
        self.robot_orca = _OrcaAgent(c, 0.02, c.human_radius)

    def step(self) -> float:
        c, dt, rr, hr = self.c, self.c.time_step, self.c.robot_radius, self.c.human_radius
        seen = list(zip(self.hp, self.hv))  # humans see each other, not the robot (paper)
        hv = [
            orca.predict(p, v, g, hr, c.human_v_pref, seen[:j] + seen[j + 1 :])
            for j, (orca, p, v, g) in enumerate(zip(self.human_orca, self.hp, self.hv, self.hg))
        ]
        vx, vy = self.robot_orca.predict(self.rp, self.rv, self.rg, rr, c.robot_v_pref, seen)
        speed = math.hypot(vx, vy)
        if speed > c.v_max:
            vx, vy = vx * c.v_max / speed, vy * c.v_max / speed
        dmin = math.inf  # closest approach over the step, per human (CrowdNav's point_to_segment_dist)
        for (hx, hy), (hvx, hvy) in zip(self.hp, hv):
            px, py = hx - self.rp[0], hy - self.rp[1]
            sx, sy = (hvx - vx) * dt, (hvy - vy) * dt
            u = min(1.0, max(0.0, -(px * sx + py * sy) / (sx * sx + sy * sy))) if sx or sy else 0.0
            dmin = min(dmin, math.hypot(px + u * sx, py + u * sy) - hr - rr)
            if dmin < 0:
                break
        self.rp, self.rv, self.t = [self.rp[0] + vx * dt, self.rp[1] + vy * dt], [vx, vy], self.t + 1
        if dmin < 0:
            reward, done = c.collision_penalty, True
        elif math.hypot(self.rp[0] - self.rg[0], self.rp[1] - self.rg[1]) <= rr:
            reward, done = c.success_reward, True
        else:
            reward = (dmin - c.discomfort_dist) * c.discomfort_factor if dmin < c.discomfort_dist else 0.0
            done = self.t >= c.max_steps
        self.hp = [[x + u * dt, y + w * dt] for (x, y), (u, w) in zip(self.hp, hv)]
        self.hv = [list(v) for v in hv]
        for j, ((x, y), (gx, gy)) in enumerate(zip(self.hp, self.hg)):
            if math.hypot(x - gx, y - gy) < hr:  # arrived: a simple random new goal on the circle
                a = 2 * math.pi * self.rng.random()
                self.hg[j] = [c.circle_radius * math.cos(a), c.circle_radius * math.sin(a)]
        self.observation = self._rotate()
        if done:
            self.reset()
        return reward

    def _rotate(self) -> list:
        """CrowdNav's ``rotate``, one human at a time: rows of the joint state (order as observe.py)."""
        (px, py), (gx, gy), (vx, vy), r, rh = self.rp, self.rg, self.rv, self.c.robot_radius, self.c.human_radius
        rot = math.atan2(gy - py, gx - px)
        cos, sin = math.cos(rot), math.sin(rot)
        theta = (self.heading - rot + math.pi) % (2 * math.pi) - math.pi
        me = [math.hypot(gx - px, gy - py), self.c.robot_v_pref, theta, r, vx * cos + vy * sin, vy * cos - vx * sin]
        return [
            me
            + [
                (hx - px) * cos + (hy - py) * sin,
                (hy - py) * cos - (hx - px) * sin,
                hvx * cos + hvy * sin,
                hvy * cos - hvx * sin,
                rh,
                math.hypot(hx - px, hy - py),
                r + rh,
            ]
            for (hx, hy), (hvx, hvy) in zip(self.hp, self.hv)
        ]


def _time_reference(n_envs: int, steps, warmup: int, min_seconds: float, cfg) -> dict:
    # Start states from crowd.reset, so the reference plays the batched side's scenarios.
    starts = crowd.reset(scenarios.scenario_seed("train", np.arange(max(64, 4 * n_envs))), cfg)
    envs = [_ReferenceEnv(cfg, starts, e, n_envs) for e in range(n_envs)]

    def run(n):
        for _ in range(n):
            for env in envs:  # one environment after the other, as a Python vector env of CrowdSims
                env.step()

    r = _timed(run, steps, warmup, min_seconds)
    return {
        "envs": n_envs,
        "steps_per_env": r["steps"],
        "seconds": r["seconds"],
        "steps_per_s": n_envs * r["steps"] / r["seconds"],
    }


def sim(batch_sizes=(1, 64, 1024), steps=None, reference_envs=16, reference_steps=None, warmup=5, min_seconds=2.0):
    """Batched vs reference env steps/s: prints a table, returns the result dict.

    The headline numbers are for B = 1024, or for the largest B when 1024 is not measured.
    """
    cfg = config.sim_config()
    bar = tqdm(total=len(batch_sizes) + 1, desc="sim", file=sys.stderr, leave=False)
    per_b = {}
    for b in batch_sizes:
        bar.set_postfix_str(f"batched B={b}")
        per_b[str(b)] = _time_batched(b, steps, warmup, min_seconds, cfg)
        with _numpy_kernels():
            numpy_kernels = _time_batched(b, steps, warmup, min_seconds, cfg)["steps_per_s"]
        per_b[str(b)] |= {
            "numpy_kernels_steps_per_s": numpy_kernels,
            "libm_over_numpy_kernels": per_b[str(b)]["steps_per_s"] / numpy_kernels,
        }
        bar.update()
    bar.set_postfix_str(f"reference x{reference_envs}")
    ref = _time_reference(reference_envs, reference_steps, warmup, min_seconds, cfg)
    bar.close()
    header = ("B", 6), ("batched steps/s", 16), ("reference steps/s", 18), ("ratio", 7), ("numpy kernels", 14)
    print(" ".join(f"{name:>{width}}" for name, width in header), f"{'libm/numpy':>11}")
    for b, r in per_b.items():
        r["ratio"] = r["steps_per_s"] / ref["steps_per_s"]
        print(
            f"{b:>6} {r['steps_per_s']:>16,.0f} {ref['steps_per_s']:>18,.0f} {r['ratio']:>7.2f} "
            f"{r['numpy_kernels_steps_per_s']:>14,.0f} {r['libm_over_numpy_kernels']:>11.2f}"
        )
    head = str(1024 if 1024 in batch_sizes else max(batch_sizes))
    machine = {
        "cpu_count": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)),
        "numpy": np.__version__,
        "pyrvo": version("pyrvo"),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    return {
        "benchmark": "sim",
        "batch_size": int(head),
        "batched_steps_per_s": per_b[head]["steps_per_s"],
        "reference_steps_per_s": ref["steps_per_s"],
        "ratio": per_b[head]["ratio"],
        "per_batch_size": per_b,
        "reference": ref,
        "machine": machine,
    }


def train(batch_sizes=(256,), steps=3, warmup=1, repeats=3, eval_episodes=500, iterations=1, offline_episodes=10000):
    """Both implementations of the DT and the RTGP (``offline.implementation``), timed back to back:
    updates per second at the paper's batch 256 in fp32 and bf16 (DT, RTGP offline, the RTGP's online
    update on the last step of each window), and seconds per OTOFRL online iteration at the
    ``online`` section's settings with its rollouts (over ``offline_episodes`` ORCA episodes as D_p).
    Each pair starts from the same weights on the same batch, the reference first; update rates are
    the medians of ``repeats`` pairs, speedups the medians of the pairs' ratios. Then the DT's
    evaluation throughput on the test scenarios (one batched rollout) and CQL's updates per second.
    The headline speedups (fast over reference) are at ``offline.precision``."""
    import torch

    from otofrl_lib.evaluate import evaluate
    from otofrl_lib.policies.sequence import DecisionTransformerPolicy
    from otofrl_lib.train import offline, online
    from otofrl_lib.train.common import cpu_multiplies_bf16, resolve_device, resolve_precision

    params = config.Params.load(repo_root() / "params.yaml")  # the pipeline's settings: paper scale, its precision
    sim_cfg, off_cfg = params.sim, params.offline
    device = resolve_device(off_cfg.device, "offline")
    batch_size = batch_sizes[0]
    k, n = off_cfg.context, sim_cfg.n_humans
    rng = torch.Generator().manual_seed(0)
    batch = {  # random windows of the right shapes: speed does not depend on the values
        "states": torch.randn(batch_size, k, n, 13, generator=rng),
        "actions": torch.rand(batch_size, k, 2, generator=rng),
        "returns_to_go": torch.randn(batch_size, k, generator=rng),
        "prev_actions": torch.rand(batch_size, k, 2, generator=rng),
        "prev_rewards": torch.randn(batch_size, k, generator=rng),
        "timesteps": torch.arange(k).repeat(batch_size, 1),
        "mask": torch.ones(batch_size, k, dtype=torch.bool),
    }
    batch = {key: v.to(device) for key, v in batch.items()}

    def fresh_model(name: str, implementation: str):
        """The DT (``name`` "dt") or the RTGP, from the same weights for both implementations."""
        torch.manual_seed(0)
        dt, rtgp = offline.build_models(dataclasses.replace(off_cfg, implementation=implementation), sim_cfg)
        return (dt if name == "dt" else rtgp).to(device)

    losses = {
        "dt": offline.dt_loss,
        "rtgp": offline.rtgp_loss,
        "rtgp_last_step": lambda model, b: online.last_step_error(model, b).pow(2).mean(),
    }
    rates, speedups = {}, {}
    bar = tqdm(total=repeats * len(losses) * 2 * 2 + 2, desc="train", file=sys.stderr, leave=False)
    for name, loss_fn in losses.items():
        for precision in ("fp32", "bf16"):
            cell = f"{name}_{precision}"
            runs = {implementation: [] for implementation in IMPLEMENTATIONS}
            for _ in range(repeats):  # pairs, the reference first: a drift of the machine's speed hits both
                for implementation in IMPLEMENTATIONS:
                    runs[implementation].append(
                        _updates_per_s(
                            fresh_model(name, implementation), loss_fn, batch, precision, off_cfg, device, steps, warmup
                        )
                    )
                    bar.update()
            for implementation, rows in runs.items():
                rates[f"{cell}_{implementation}"] = {
                    "updates_per_s": float(np.median([r["updates_per_s"] for r in rows])),
                    "runs": rows,
                }
            speedups[cell] = float(
                np.median(
                    [fast["updates_per_s"] / ref["updates_per_s"] for ref, fast in zip(runs["reference"], runs["fast"])]
                )
            )
    iteration = {}
    source = _orca_source(offline_episodes, sim_cfg, off_cfg)
    on_cfg = config.validate(dataclasses.replace(params.online, batch_size=batch_size), "online")
    for implementation in IMPLEMENTATIONS:
        iteration[implementation] = _online_iteration_seconds(
            implementation, iterations, source, sim_cfg, off_cfg, on_cfg
        )
        bar.update()
    bar.close()
    dt = fresh_model("dt", off_cfg.implementation).eval()
    policy = DecisionTransformerPolicy(dt, max_steps=sim_cfg.max_steps, gamma=off_cfg.gamma, target_return=1.0)
    start = time.perf_counter()
    result = evaluate(policy, sim_cfg, config.eval_config(n_episodes=eval_episodes, batch_size=eval_episodes))
    seconds = time.perf_counter() - start
    precision = resolve_precision(off_cfg.precision, device)
    out = {
        "benchmark": "train",
        "device": str(device),
        "batch_size": batch_size,
        "torch_threads": torch.get_num_threads(),
        "bf16_native": device.type != "cpu" or cpu_multiplies_bf16(),
        "precision": precision,
        "dt_speedup": speedups[f"dt_{precision}"],
        "rtgp_speedup": speedups[f"rtgp_{precision}"],
        "rtgp_last_step_speedup": speedups[f"rtgp_last_step_{precision}"],
        "online_iteration_speedup": iteration["reference"] / iteration["fast"],
        "online_iteration_seconds": iteration,
        "online_iterations": iterations,
        "offline_episodes": offline_episodes,
        "speedups": speedups,
        "updates": rates,
        "cql_updates_per_s": _cql_updates_per_s(steps, warmup)["updates_per_s"],
        "eval_episodes": eval_episodes,
        "eval_seconds": seconds,
        "eval_episodes_per_s": eval_episodes / seconds,
        "eval_env_steps_per_s": result.summary["transitions"] / seconds,
    }
    print(f"{'updates/s at batch ' + str(batch_size):24} {'reference':>10} {'fast':>10} {'speedup':>8}")
    for key, ratio in speedups.items():
        ref, fast = rates[f"{key}_reference"]["updates_per_s"], rates[f"{key}_fast"]["updates_per_s"]
        print(f"{key:24} {ref:>10.2f} {fast:>10.2f} {ratio:>8.2f}")
    print(
        f"{'online iteration, s':24} {iteration['reference']:>10.1f} {iteration['fast']:>10.1f} "
        f"{out['online_iteration_speedup']:>8.2f}"
    )
    print(
        f"CQL {out['cql_updates_per_s']:.2f} updates/s; DT evaluation {out['eval_episodes_per_s']:.1f} episodes/s "
        f"({device}, {out['torch_threads']} torch threads, native bf16 matrix products: {out['bf16_native']})"
    )
    return out


def _updates_per_s(model, loss_fn, batch: dict, precision: str, off_cfg, device, steps: int, warmup: int) -> dict:
    """Updates per second of ``model`` on ``batch`` under ``precision``, with the offline optimiser."""
    import torch

    from otofrl_lib.train import offline
    from otofrl_lib.train.common import autocast, make_optimizer

    model.train()
    opt, sched = make_optimizer(model.parameters(), off_cfg.learning_rate, off_cfg.weight_decay, off_cfg.warmup_updates)

    def run(count):
        for _ in range(count):
            with autocast(device, precision):
                loss = loss_fn(model, batch)
            offline.apply_update(model, opt, sched, loss, off_cfg.grad_clip, "the benchmark's loss")
        if device.type == "cuda":
            torch.cuda.synchronize()

    timing = _timed(run, steps, warmup, min_seconds=0.0)
    return {"updates_per_s": timing["steps"] / timing["seconds"], **timing}


def _orca_source(n_episodes: int, sim_cfg, off_cfg):
    """D_p for the online iteration: ``n_episodes`` episodes of the dataset's ORCA robot, equal priorities."""
    from otofrl_lib.data import dataset, minari_store
    from otofrl_lib.data.windows import TrajectoryWindows
    from otofrl_lib.replay import EpisodeSource

    cfg = config.dataset_config(n_episodes=n_episodes, batch_size=min(n_episodes, 1024))
    padded = minari_store.pad_episodes(dataset.collect(sim_cfg, cfg, progress=False), max_len=sim_cfg.max_steps + 1)
    return EpisodeSource(TrajectoryWindows(padded, off_cfg.context, off_cfg.gamma), np.ones(n_episodes))


def _online_iteration_seconds(implementation: str, iterations: int, source, sim_cfg, off_cfg, on) -> float:
    """Seconds per OTOFRL online iteration (rollouts, replay, both timescales' updates), fresh models."""
    import torch

    from otofrl_lib.train import offline, online

    off = dataclasses.replace(off_cfg, implementation=implementation)
    torch.manual_seed(0)
    dt, rtgp = offline.build_models(off, sim_cfg)
    dt.set_state_statistics(*source.windows.state_statistics())
    replay = online.hybrid_replay(source, on, off.context, off.gamma, sim_cfg.max_steps + 1)
    learner = online.OtofrlLearner(dt, rtgp, on, off, target_return=1.0, max_steps=sim_cfg.max_steps)
    run = online.finetune(learner, replay, sim_cfg, on, stop_after=iterations, progress=False)
    return run.seconds / iterations


def _cql_updates_per_s(steps: int, warmup: int) -> dict:
    """CQL updates per second at the ``cql`` section's sizes on random transitions."""
    import torch

    from otofrl_lib.train import cql
    from otofrl_lib.train.common import resolve_device

    cql_cfg = config.cql_config()
    device = resolve_device(cql_cfg.device, "cql")
    learner = cql.CQL(cql_cfg, 65, 2, 1.0, device)
    rng = torch.Generator().manual_seed(0)
    b = cql_cfg.batch_size
    batch = {
        "states": torch.randn(b, 65, generator=rng),
        "actions": torch.rand(b, 2, generator=rng) * 2 - 1,
        "rewards": torch.zeros(b),
        "next_states": torch.randn(b, 65, generator=rng),
        "terminated": torch.zeros(b),
    }
    batch = {k: v.to(device) for k, v in batch.items()}

    def run(count):
        for _ in range(count):
            learner.update(batch)

    timing = _timed(run, steps, warmup, min_seconds=0.0)
    return {"updates_per_s": timing["steps"] / timing["seconds"], **timing}


def baselines(batch_sizes=(32,), steps=None, warmup=1, min_seconds=2.0):
    """SARL's and LSTM-RL's one-step lookahead: all B x 81 candidates in one forward pass,
    against the reference CrowdNav runs (per environment, per action: propagate one state,
    evaluate it alone), timed in the same run; decisions per second. Then DS-RNN's PPO at the
    ``ppo`` section's sizes (``steps`` rollouts, or enough for ``min_seconds``)."""
    import torch

    from otofrl_lib.policies.value import ValuePolicy, propagate
    from otofrl_lib.train.value_rl import VALUE_NETWORKS

    sim_cfg = config.sim_config()
    b = batch_sizes[0]
    state = crowd.reset(scenarios.scenario_seed("val", np.arange(b)), sim_cfg)
    obs = crowd.observation(state, sim_cfg)
    out = {"benchmark": "baselines", "batch_size": b, "torch_threads": torch.get_num_threads(), "methods": {}}
    for method, network in VALUE_NETWORKS.items():
        torch.manual_seed(0)
        policy = ValuePolicy(network().eval(), sim_cfg, gamma=0.9)
        batched = _timed(lambda n: [policy.act(obs) for _ in range(n)], steps, warmup, min_seconds)

        choices = []

        @torch.no_grad()
        def one_at_a_time(n, policy=policy):
            for _ in range(n):
                choices.clear()
                for env in range(b):
                    scores = []
                    for action in policy.actions:
                        nxt, reward, terminal = propagate(obs[env : env + 1], action[None], sim_cfg)
                        value = float(policy.value(torch.as_tensor(nxt[0])))
                        scores.append(reward[0, 0] + policy.discount * (0.0 if terminal[0, 0] else value))
                    choices.append(int(np.argmax(scores)))

        reference = _timed(one_at_a_time, 1, 0, 0.0)
        rates = {
            "batched_decisions_per_s": b * batched["steps"] / batched["seconds"],
            "reference_decisions_per_s": b * reference["steps"] / reference["seconds"],
            "same_choices": bool(np.array_equal(choices, policy.scores(obs).argmax(axis=1))),
        }
        rates["ratio"] = rates["batched_decisions_per_s"] / rates["reference_decisions_per_s"]
        out["methods"][method] = rates
        print(
            f"{method:8} batched {rates['batched_decisions_per_s']:,.1f} decisions/s, one action at a time "
            f"{rates['reference_decisions_per_s']:,.2f}: ratio {rates['ratio']:.0f}"
        )
    out["ppo"] = _ppo_steps_per_s(steps, warmup, min_seconds)
    print(
        f"DS-RNN PPO {out['ppo']['collect_steps_per_s']:,.0f} env steps/s collecting, "
        f"{out['ppo']['train_steps_per_s']:,.0f} with the updates"
    )
    return out


def _ppo_steps_per_s(rollouts, warmup: int, min_seconds: float) -> dict:
    """Environment steps per second of DS-RNN's PPO: rollouts alone, and rollouts each followed by its update."""
    import torch

    from otofrl_lib.models.dsrnn import DSRNN
    from otofrl_lib.train import ppo
    from otofrl_lib.train.common import resolve_device

    sim_cfg, cfg = config.sim_config(), config.ppo_config()
    torch.manual_seed(0)
    model = DSRNN().to(resolve_device(cfg.device, "ppo"))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate, eps=1e-5)
    collector, rng = ppo.Collector(model, sim_cfg, cfg), np.random.default_rng(0)
    collect = _timed(lambda n: [collector.collect() for _ in range(n)], rollouts, warmup, min_seconds)
    train = _timed(
        lambda n: [ppo.update(model, opt, collector.collect(), cfg, rng) for _ in range(n)],
        rollouts,
        warmup,
        min_seconds,
    )
    per_rollout = cfg.n_envs * cfg.n_steps
    return {
        "n_envs": cfg.n_envs,
        "n_steps": cfg.n_steps,
        "rollouts_collected": collect["steps"],
        "rollouts_trained": train["steps"],
        "collect_steps_per_s": per_rollout * collect["steps"] / collect["seconds"],
        "train_steps_per_s": per_rollout * train["steps"] / train["seconds"],
    }


def online(transitions=1000, warmup=500, repeats=5, offline_episodes=500, episodes_per_iteration=None):
    """Online transitions per second, updates included, of our loop (``train.online_rl.finetune``) and of d3rlpy's
    ``fit_online``, both with IQL at the ``iql`` section's sizes from ``offline_episodes`` ORCA episodes as D_p
    (standardised states), one update of 256 per transition, on torch's threads. d3rlpy steps one environment at
    a time (its loop); ours plays ``episodes_per_iteration`` episodes at once (default ``online_rl``'s), then takes
    their updates, in fp32 and in bf16 (``online_rl.precision``). Each learner first runs ``warmup`` untimed
    transitions (allocation, caches), then ``repeats`` rounds time each of them over ``transitions``, one after
    the other, so that a load on the machine that comes and goes falls on all alike; rates and ratios (ours over
    d3rlpy's) are the medians over the rounds, the ratios taken within each round."""
    import torch

    from otofrl_lib.d3rlpy_bridge import import_d3rlpy
    from otofrl_lib.data import dataset
    from otofrl_lib.data.transitions import flat_transitions
    from otofrl_lib.models.standardize import feature_statistics

    d3rlpy = import_d3rlpy()
    params = config.Params.load(repo_root() / "params.yaml")
    if episodes_per_iteration is not None:
        online_cfg = dataclasses.replace(params.online_rl, episodes_per_iteration=episodes_per_iteration)
        params = dataclasses.replace(params, online_rl=config.validate(online_cfg, "online_rl"))
    cfg = config.dataset_config(n_episodes=offline_episodes, batch_size=min(offline_episodes, 1024))
    episodes = dataset.collect(params.sim, cfg, progress=False)
    data = flat_transitions(episodes)
    mean, std = feature_statistics(data["states"])
    loops = {
        f"ours_{precision}": _our_online_loop(data, mean, std, params, precision) for precision in ("fp32", "bf16")
    }
    loops["d3rlpy"] = _d3rlpy_online_loop(d3rlpy, episodes, mean, std, params.iql)
    for run in loops.values():
        run(warmup)
    rounds = [{name: run(transitions) for name, run in loops.items()} for _ in range(repeats)]
    iql_cfg = params.iql
    return {
        "benchmark": "online",
        "method": "IQL",
        "transitions": transitions,
        "warmup": warmup,
        "repeats": repeats,
        "offline_transitions": len(data["states"]),
        "batch_size": iql_cfg.batch_size,
        "hidden": [iql_cfg.hidden] * iql_cfg.layers,
        "updates_per_transition": 1,
        "episodes_per_iteration": params.online_rl.episodes_per_iteration,
        "torch_threads": torch.get_num_threads(),
        "d3rlpy": d3rlpy.__version__,
        "rounds": rounds,
        "transitions_per_s": {name: float(np.median([r[name] for r in rounds])) for name in loops},
        "ratio": {
            name: float(np.median([r[name] / r["d3rlpy"] for r in rounds])) for name in loops if name != "d3rlpy"
        },
    }


def _our_online_loop(data, mean, std, params, precision):
    """A function that runs our online loop with one IQL learner over (about) n more transitions and returns
    its transitions per second (the loop plays whole iterations: it may run a little past n)."""
    import torch

    from otofrl_lib.train import iql, online_rl
    from otofrl_lib.train.offline_to_online import adapt_iql

    torch.manual_seed(0)
    learner = iql.IQL(
        params.iql, data["states"].shape[1], data["actions"].shape[1], params.sim.v_max, torch.device("cpu")
    )
    learner.set_state_statistics(mean, std)
    method = adapt_iql(learner, params.online_rl, "IQL")

    def run(n: int) -> float:
        cfg = dataclasses.replace(params.online_rl, transitions=n, precision=precision)
        start = time.perf_counter()
        done = online_rl.finetune(method, data, params.sim, cfg, params.iql.batch_size, identity={}, progress=False)
        return done.online_transitions / (time.perf_counter() - start)

    return run


def _d3rlpy_online_loop(d3rlpy, episodes, mean, std, iql_cfg):
    """The same for d3rlpy's ``fit_online`` with its IQL at our settings, on our environment with its [N, 13]
    observation flattened, D_p in its replay buffer (D_o appended there, as ours)."""
    import gymnasium

    import otofrl_lib
    from otofrl_lib.d3rlpy_bridge import quiet, replay_buffer

    hidden = [iql_cfg.hidden] * iql_cfg.layers
    buffer = replay_buffer(d3rlpy, episodes)
    with quiet():
        algo = d3rlpy.algos.IQLConfig(
            batch_size=iql_cfg.batch_size,
            gamma=iql_cfg.gamma,
            actor_learning_rate=iql_cfg.actor_learning_rate,
            critic_learning_rate=iql_cfg.critic_learning_rate,
            actor_encoder_factory=d3rlpy.models.VectorEncoderFactory(hidden),
            critic_encoder_factory=d3rlpy.models.VectorEncoderFactory(hidden),
            value_encoder_factory=d3rlpy.models.VectorEncoderFactory(hidden),
            tau=iql_cfg.tau,
            expectile=iql_cfg.expectile,
            weight_temp=iql_cfg.beta,
            max_weight=iql_cfg.max_weight,
            observation_scaler=d3rlpy.preprocessing.StandardObservationScaler(mean=mean, std=std),
        ).create(device="cpu:0")
    env = gymnasium.wrappers.FlattenObservation(gymnasium.make(otofrl_lib.ENV_ID))
    no_logs = {"logger_adapter": d3rlpy.logging.NoopAdapterFactory(), "show_progress": False, "save_interval": 10**9}

    def run(n: int) -> float:
        with quiet():
            start = time.perf_counter()
            algo.fit_online(env, buffer, n_steps=n, n_steps_per_epoch=n, **no_logs)
            return n / (time.perf_counter() - start)

    return run


BENCHMARKS = {"sim": sim, "train": train, "baselines": baselines, "online": online}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(prog="python -m otofrl_lib.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("name", metavar="NAME", choices=sorted(BENCHMARKS), help=f"one of {sorted(BENCHMARKS)}")
    parser.add_argument("--batch-sizes", type=int, nargs="+", help="batch sizes B (sim: 1 64 1024)")
    parser.add_argument("--steps", type=int, help="timed steps per B (default: enough for --min-seconds)")
    parser.add_argument("--reference-envs", type=int, help="environments the reference advances (sim: 16)")
    parser.add_argument("--reference-steps", type=int, help="timed steps per reference env (default: as --steps)")
    parser.add_argument("--warmup", type=int, help="untimed steps before timing (sim: 5)")
    parser.add_argument("--min-seconds", type=float, help="timed seconds aimed at per measurement (sim: 2)")
    parser.add_argument("--eval-episodes", type=int, help="test scenarios of the evaluation throughput (train: 500)")
    parser.add_argument("--iterations", type=int, help="timed OTOFRL online iterations per implementation (train: 1)")
    parser.add_argument(
        "--offline-episodes", type=int, help="ORCA episodes of D_p (train: 10⁴, its online iteration; online: 500)"
    )
    parser.add_argument(
        "--repeats", type=int, help="train: timed pairs (reference, fast) per cell (3); online: timed rounds (5)"
    )
    parser.add_argument(
        "--transitions", type=int, help="timed online transitions of each loop per round (online: 1000)"
    )
    parser.add_argument("--episodes-per-iteration", type=int, help="episodes our loop plays at once (online: 8)")
    parser.add_argument("--out", type=Path, help="also write the JSON to this file (a temporary file, then renamed)")
    args = parser.parse_args(argv)
    # Flags left out fall back to the benchmark's own defaults.
    options = {k: v for k, v in vars(args).items() if k not in ("name", "out") and v is not None}
    foreign = sorted(set(options) - set(inspect.signature(BENCHMARKS[args.name]).parameters))
    if foreign:
        parser.error(
            f"{', '.join('--' + k.replace('_', '-') for k in foreign)}: not an option of the {args.name} benchmark"
        )
    result = BENCHMARKS[args.name](**options)
    print(json.dumps(result, sort_keys=True))
    if args.out is not None:
        write_text_atomic(args.out, json.dumps(result, sort_keys=True, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
