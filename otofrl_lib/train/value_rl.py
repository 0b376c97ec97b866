"""CrowdNav's training of the value-based baselines LSTM-RL and SARL, batched.

1. Imitation: ``il_episodes`` demonstrations of an ORCA robot (safety space 0.15 m for the
   invisible robot, as CrowdNav) give every visited state its discounted return
   V_t = sum_k gamma_bar^(k - t) r_k, gamma_bar = gamma^(dt * v_pref); the value network
   regresses on them for ``il_epochs`` epochs (SGD with momentum 0.9, MSE).
2. RL: ``rl_episodes`` episodes, ``n_envs`` at a time, chosen by the one-step lookahead with
   epsilon-greedy exploration (0.5 -> 0.1 over 4000 episodes); every transition enters a
   replay memory of 10^5 (which starts with the demonstrations, as CrowdNav's memory does);
   after each batch of episodes, ``train_batches`` updates per episode regress V(s) on
   r + gamma_bar * V_target(s') (0 after a terminal step), the target network copied every
   ``target_update_interval`` episodes.

Difference from CrowdNav, documented in README: the RL target is computed when a transition
is sampled, with the current target network (CrowdNav computes it once, when the episode is
stored).

Given a ``checkpoint`` file, the run checkpoints after imitation and every ``checkpoint_every``
RL episodes (networks, optimiser, the replay memory as the seeds and actions of its episodes,
random states, curves) and resumes from there as if it had not stopped.
"""

from __future__ import annotations

import copy
import dataclasses
from collections import deque
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, SimConfig, ValueRLConfig
from otofrl_lib.data.windows import returns_to_go
from otofrl_lib.models.lstm_rl import LSTMRLValue
from otofrl_lib.models.sarl import SARLValue
from otofrl_lib.policies.orca import OrcaPolicy
from otofrl_lib.policies.value import ValuePolicy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.sim.observe import N_FEATURES
from otofrl_lib.train.common import (
    Checkpointer,
    TrainClock,
    TrainingRun,
    compact_episodes,
    expand_episodes,
    optimizer_step,
    record_validation,
    resolve_device,
    resume_identity,
    seeded,
    validation_curve,
)

VALUE_NETWORKS = {"LSTM-RL": LSTMRLValue, "SARL": SARLValue}


def build_value(method: str) -> nn.Module:
    if method not in VALUE_NETWORKS:
        raise ValueError(f"unknown value-based method {method!r}; allowed: {sorted(VALUE_NETWORKS)}")
    return VALUE_NETWORKS[method]()


def discount_per_step(cfg: ValueRLConfig, sim: SimConfig) -> float:
    """gamma_bar = gamma^(dt * v_pref), CrowdNav's per-step discount."""
    return cfg.gamma ** (sim.time_step * sim.robot_v_pref)


def discounted_values(rewards: np.ndarray, gamma_bar: float) -> np.ndarray:
    """V_t = sum_{k >= t} gamma_bar^(k - t) r_k of one episode's rewards [T] (the DT's returns-to-go)."""
    rewards = np.asarray(rewards, dtype=np.float64)[None]  # [1, T]
    return returns_to_go(rewards, np.ones(rewards.shape, dtype=bool), gamma_bar)[0]


class ReplayMemory:
    """Ring buffer of (s, r, s', terminal), oldest overwritten first.

    It remembers the episodes that still hold rows (``state_dict``: their seeds and actions), so a
    checkpoint rebuilds the very same rows by replaying them (``load_state_dict``)."""

    def __init__(self, capacity: int, obs_shape: tuple[int, ...]):
        self.states = np.zeros((capacity,) + obs_shape, np.float32)
        self.next_states = np.zeros((capacity,) + obs_shape, np.float32)
        self.rewards = np.zeros(capacity, np.float32)
        self.terminal = np.zeros(capacity, np.float32)
        self.capacity, self.size, self.cursor = capacity, 0, 0
        self.pushed = 0  # transitions ever pushed
        self.episodes: deque[dict] = deque()  # the episodes with rows still in the ring, oldest first
        self._held = 0  # their transitions

    def push_episodes(self, episodes: list[dict]) -> None:
        """Every step of the episodes; only a termination (not the time limit) is terminal."""
        for ep in episodes:
            obs = ep["observations"]
            self._push(obs[:-1], ep["rewards"], obs[1:], ep["terminations"])
            self.episodes.append(ep)
            self._held += len(ep["rewards"])
            while self._held - len(self.episodes[0]["rewards"]) >= self.capacity:  # the oldest is overwritten
                self._held -= len(self.episodes.popleft()["rewards"])

    def _push(self, states, rewards, next_states, terminal) -> None:
        rows = (self.cursor + np.arange(len(rewards))) % self.capacity
        self.states[rows], self.next_states[rows] = states, next_states
        self.rewards[rows], self.terminal[rows] = rewards, terminal
        self.cursor = int((self.cursor + len(rewards)) % self.capacity)
        self.size = min(self.capacity, self.size + len(rewards))
        self.pushed += len(rewards)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        pick = rng.integers(self.size, size=batch_size)
        return {
            "states": self.states[pick],
            "rewards": self.rewards[pick],
            "next_states": self.next_states[pick],
            "terminal": self.terminal[pick],
        }

    def state_dict(self) -> dict:
        return {"pushed": self.pushed, "episodes": compact_episodes(list(self.episodes))}

    def load_state_dict(self, state: dict, sim: SimConfig, path: Path) -> None:
        """Replay the held episodes and push them again where they were: the same rows, cursor and size."""
        episodes = expand_episodes(state["episodes"], sim, path)
        held = sum(len(ep["rewards"]) for ep in episodes)
        self.__init__(self.capacity, self.states.shape[1:])
        self.cursor, self.pushed = (state["pushed"] - held) % self.capacity, state["pushed"] - held
        self.size = min(self.capacity, self.pushed)
        self.push_episodes(episodes)


def demonstrations(cfg: ValueRLConfig, sim: SimConfig) -> list[dict]:
    """CrowdNav's imitation data: the ORCA robot with ``il_safety_space`` on fresh training scenarios."""
    seeds = scenarios.scenario_seed("train", cfg.first_scenario + np.arange(cfg.il_episodes))
    policy = OrcaPolicy.from_sim(sim, safety_space=cfg.il_safety_space)
    return rollout(policy, seeds, sim, batch_size=cfg.n_envs, progress=False)


def _sgd(value: nn.Module, lr: float) -> torch.optim.Optimizer:
    return torch.optim.SGD(value.parameters(), lr=lr, momentum=0.9)  # CrowdNav's Trainer


def imitate(
    value: nn.Module,
    episodes: list[dict],
    cfg: ValueRLConfig,
    sim: SimConfig,
    rng: np.random.Generator,
    progress: bool = True,
) -> list[float]:
    """Regress V on the demonstrations' discounted returns; the mean loss of each epoch."""
    gamma_bar = discount_per_step(cfg, sim)
    states = torch.as_tensor(np.concatenate([ep["observations"][:-1] for ep in episodes]))
    targets = torch.as_tensor(
        np.concatenate([discounted_values(ep["rewards"], gamma_bar) for ep in episodes]), dtype=torch.float32
    )
    device = next(value.parameters()).device
    states, targets = states.to(device), targets.to(device)
    opt, losses = _sgd(value, cfg.il_learning_rate), []
    value.train()
    for _ in tqdm(range(cfg.il_epochs), desc="imitation", disable=not progress, leave=False):
        order = torch.as_tensor(rng.permutation(len(states)), device=device)
        epoch = []
        for batch in order.split(cfg.batch_size):
            loss = nn.functional.mse_loss(value(states[batch]), targets[batch])
            optimizer_step(opt, loss, "the imitation loss", f"{len(epoch) + 1} of imitation epoch {len(losses) + 1}")
            epoch.append(float(loss.detach()))
        losses.append(float(np.mean(epoch)))
    return losses


def epsilon(cfg: ValueRLConfig, episode: int) -> float:
    """CrowdNav's linear decay from epsilon_start to epsilon_end over epsilon_decay episodes."""
    if episode >= cfg.epsilon_decay:
        return cfg.epsilon_end
    return cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * episode / cfg.epsilon_decay


def run_identity(method: str, cfg: ValueRLConfig, sim: SimConfig) -> dict:
    return resume_identity(cfg, method=method, **{f"sim.{k}": v for k, v in dataclasses.asdict(sim).items()})


def train_value_rl(
    method: str,
    sim: SimConfig,
    cfg: ValueRLConfig,
    *,
    validation: EvalConfig | None = None,
    checkpoint: str | Path | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> TrainingRun:
    """Imitation then RL: the value network, its curves (the validation curve's step: RL episodes),
    the loop's wall seconds and the transitions consumed (demonstrations and RL episodes).

    ``checkpoint``: a file to checkpoint to and resume from (None: neither). ``stop_after`` ends
    the run once that many RL episodes are done (0: right after imitation), as an interruption
    would; the RL rounds stay those of an uninterrupted run.
    """
    device = resolve_device(cfg.device, "value_rl")
    gamma_bar = discount_per_step(cfg, sim)
    resume = Checkpointer(checkpoint, run_identity(method, cfg, sim), method)
    history: dict = {
        "il_loss": [],
        "rl_loss": [],
        "episodes": [],
        "epsilon": [],
        "episode_return": [],
        "validation": validation_curve("RL episode"),
    }
    with seeded(cfg.seed, device):
        rng = np.random.default_rng(cfg.seed)
        value = build_value(method).to(device)
        memory = ReplayMemory(cfg.capacity, (sim.n_humans, N_FEATURES))
        opt = _sgd(value, cfg.rl_learning_rate)
        state = resume.load(rng)
        if state is None:
            clock = TrainClock()
            with clock.running():
                demos = demonstrations(cfg, sim)
                history["il_loss"] = imitate(value, demos, cfg, sim, rng, progress)
                memory.push_episodes(demos)
                done, consumed = 0, sum(len(ep["actions"]) for ep in demos)
                if validation is not None:
                    record_validation(
                        history["validation"],
                        ValuePolicy(value, sim, cfg.gamma, name=method),
                        sim,
                        validation,
                        0,
                        consumed,
                    )
        target = copy.deepcopy(value).requires_grad_(False)
        if state is not None:
            value.load_state_dict(state["value"]), target.load_state_dict(state["target"])
            opt.load_state_dict(state["opt"])
            if state["done"] < cfg.rl_episodes:  # only training reads the memory: a finished run is tested without it
                memory.load_state_dict(state["memory"], sim, resume.path)
            history, done, consumed, clock = (
                state["history"],
                state["done"],
                state["consumed"],
                TrainClock(state["seconds"]),
            )

        def save():
            resume.save(
                rng,
                value=value.state_dict(),
                target=target.state_dict(),
                opt=opt.state_dict(),
                memory=memory.state_dict(),
                history=history,
                done=done,
                consumed=consumed,
                seconds=clock.seconds,
                config=dataclasses.asdict(cfg),
            )

        if state is None:
            save()  # imitation done: the resume point before RL
        end = cfg.rl_episodes if stop_after is None else min(cfg.rl_episodes, stop_after)
        first_rl = cfg.first_scenario + cfg.il_episodes
        bar = tqdm(total=cfg.rl_episodes, initial=done, desc=f"{method} RL", disable=not progress, leave=False)
        while done < end:
            with clock.running():
                n = min(cfg.n_envs, cfg.rl_episodes - done)
                explore = epsilon(cfg, done)
                policy = ValuePolicy(value, sim, cfg.gamma, epsilon=explore, rng=rng, name=method)
                episodes = rollout(
                    policy,
                    scenarios.scenario_seed("train", first_rl + done + np.arange(n)),
                    sim,
                    batch_size=n,
                    progress=False,
                )
                memory.push_episodes(episodes)
                consumed += sum(len(ep["actions"]) for ep in episodes)
                value.train()
                losses = []
                for _ in range(cfg.train_batches * n):
                    b = {k: torch.as_tensor(v, device=device) for k, v in memory.sample(cfg.batch_size, rng).items()}
                    with torch.no_grad():
                        goal = b["rewards"] + gamma_bar * (1.0 - b["terminal"]) * target(b["next_states"])
                    loss = nn.functional.mse_loss(value(b["states"]), goal)
                    optimizer_step(opt, loss, "the value loss", f"{len(losses) + 1} after RL episode {done}")
                    losses.append(float(loss.detach()))
                before, done = done, done + n
                if done // cfg.target_update_interval > before // cfg.target_update_interval:
                    target.load_state_dict(value.state_dict())
                history["rl_loss"].append(float(np.mean(losses)))
                history["episodes"].append(done)
                history["epsilon"].append(explore)
                history["episode_return"].append(float(np.mean([ep["rewards"].sum() for ep in episodes])))
                bar.update(n)
                if validation is not None and (
                    done // cfg.eval_every > before // cfg.eval_every or done == cfg.rl_episodes
                ):
                    record_validation(
                        history["validation"],
                        ValuePolicy(value, sim, cfg.gamma, name=method),
                        sim,
                        validation,
                        done,
                        consumed,
                    )
            if done // cfg.checkpoint_every > before // cfg.checkpoint_every or done >= end:
                save()
        bar.close()
    value.eval()
    return TrainingRun(value, history, clock.seconds, consumed)
