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
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, SimConfig, ValueRLConfig
from otofrl_lib.data.windows import returns_to_go
from otofrl_lib.evaluate import evaluate
from otofrl_lib.models.lstm_rl import LSTMRLValue
from otofrl_lib.models.sarl import SARLValue
from otofrl_lib.policies.orca import OrcaPolicy
from otofrl_lib.policies.value import ValuePolicy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import scenarios
from otofrl_lib.train.offline import resolve_device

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
    """Ring buffer of (s, r, s', terminal), oldest overwritten first."""

    def __init__(self, capacity: int, obs_shape: tuple[int, ...]):
        self.states = np.zeros((capacity,) + obs_shape, np.float32)
        self.next_states = np.zeros((capacity,) + obs_shape, np.float32)
        self.rewards = np.zeros(capacity, np.float32)
        self.terminal = np.zeros(capacity, np.float32)
        self.capacity, self.size, self.cursor = capacity, 0, 0

    def push_episodes(self, episodes: list[dict]) -> None:
        """Every step of the episodes; only a termination (not the time limit) is terminal."""
        for ep in episodes:
            obs = ep["observations"]
            self._push(obs[:-1], ep["rewards"], obs[1:], ep["terminations"])

    def _push(self, states, rewards, next_states, terminal) -> None:
        rows = (self.cursor + np.arange(len(rewards))) % self.capacity
        self.states[rows], self.next_states[rows] = states, next_states
        self.rewards[rows], self.terminal[rows] = rewards, terminal
        self.cursor = int((self.cursor + len(rewards)) % self.capacity)
        self.size = min(self.capacity, self.size + len(rewards))

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        pick = rng.integers(self.size, size=batch_size)
        return {"states": self.states[pick], "rewards": self.rewards[pick], "next_states": self.next_states[pick],
                "terminal": self.terminal[pick]}  # fmt: skip


def demonstrations(cfg: ValueRLConfig, sim: SimConfig) -> list[dict]:
    """CrowdNav's imitation data: the ORCA robot with ``il_safety_space`` on fresh training scenarios."""
    seeds = scenarios.scenario_seed("train", cfg.first_scenario + np.arange(cfg.il_episodes))
    policy = OrcaPolicy(safety_space=cfg.il_safety_space, time_step=sim.time_step,
                        neighbor_dist=sim.orca_neighbor_dist, max_neighbors=sim.orca_max_neighbors,
                        time_horizon=sim.orca_time_horizon)  # fmt: skip
    return rollout(policy, seeds, sim, batch_size=cfg.n_envs, progress=False)


def _sgd(value: nn.Module, lr: float) -> torch.optim.Optimizer:
    return torch.optim.SGD(value.parameters(), lr=lr, momentum=0.9)  # CrowdNav's Trainer


def imitate(value: nn.Module, episodes: list[dict], cfg: ValueRLConfig, sim: SimConfig,
            rng: np.random.Generator, progress: bool = True) -> list[float]:  # fmt: skip
    """Regress V on the demonstrations' discounted returns; the mean loss of each epoch."""
    gamma_bar = discount_per_step(cfg, sim)
    states = torch.as_tensor(np.concatenate([ep["observations"][:-1] for ep in episodes]))
    targets = torch.as_tensor(np.concatenate([discounted_values(ep["rewards"], gamma_bar) for ep in episodes]),
                              dtype=torch.float32)  # fmt: skip
    device = next(value.parameters()).device
    states, targets = states.to(device), targets.to(device)
    opt, losses = _sgd(value, cfg.il_learning_rate), []
    value.train()
    for _ in tqdm(range(cfg.il_epochs), desc="imitation", disable=not progress, leave=False):
        order = torch.as_tensor(rng.permutation(len(states)), device=device)
        epoch = []
        for batch in order.split(cfg.batch_size):
            loss = nn.functional.mse_loss(value(states[batch]), targets[batch])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            epoch.append(float(loss.detach()))
        losses.append(float(np.mean(epoch)))
    return losses


def epsilon(cfg: ValueRLConfig, episode: int) -> float:
    """CrowdNav's linear decay from epsilon_start to epsilon_end over epsilon_decay episodes."""
    if episode >= cfg.epsilon_decay:
        return cfg.epsilon_end
    return cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * episode / cfg.epsilon_decay


def train_value_rl(method: str, sim: SimConfig, cfg: ValueRLConfig, *, validation: EvalConfig | None = None,
                   progress: bool = True) -> tuple[nn.Module, dict]:  # fmt: skip
    """Imitation then RL; returns the value network and the curves (with transitions consumed)."""
    device = resolve_device(cfg.device)
    gamma_bar = discount_per_step(cfg, sim)
    history: dict[str, list] = {"rl_loss": [], "episodes": [], "epsilon": [], "episode_return": [],
                                "val_episode": [], "val_success_rate": [], "val_reward": []}  # fmt: skip
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        rng = np.random.default_rng(cfg.seed)
        value = build_value(method).to(device)
        demos = demonstrations(cfg, sim)
        history["il_loss"] = imitate(value, demos, cfg, sim, rng, progress)
        memory = ReplayMemory(cfg.capacity, demos[0]["observations"].shape[1:])
        memory.push_episodes(demos)
        consumed = sum(len(ep["actions"]) for ep in demos)
        target, opt = copy.deepcopy(value).requires_grad_(False), _sgd(value, cfg.rl_learning_rate)

        def curve_point(episode):
            result = evaluate(ValuePolicy(value, sim, cfg.gamma, name=method), sim, validation, progress=False)
            history["val_episode"].append(episode)
            history["val_success_rate"].append(result.summary["success_rate"])
            history["val_reward"].append(result.summary["reward"])

        if validation is not None:
            curve_point(0)
        done, first_rl = 0, cfg.first_scenario + cfg.il_episodes
        bar = tqdm(total=cfg.rl_episodes, desc=f"{method} RL", disable=not progress, leave=False)
        while done < cfg.rl_episodes:
            n = min(cfg.n_envs, cfg.rl_episodes - done)
            explore = epsilon(cfg, done)
            policy = ValuePolicy(value, sim, cfg.gamma, epsilon=explore, rng=rng, name=method)
            episodes = rollout(policy, scenarios.scenario_seed("train", first_rl + done + np.arange(n)), sim,
                               batch_size=n, progress=False)  # fmt: skip
            memory.push_episodes(episodes)
            consumed += sum(len(ep["actions"]) for ep in episodes)
            value.train()
            losses = []
            for _ in range(cfg.train_batches * n):
                b = {k: torch.as_tensor(v, device=device) for k, v in memory.sample(cfg.batch_size, rng).items()}
                with torch.no_grad():
                    goal = b["rewards"] + gamma_bar * (1.0 - b["terminal"]) * target(b["next_states"])
                loss = nn.functional.mse_loss(value(b["states"]), goal)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                losses.append(float(loss.detach()))
            before, done = done, done + n
            if done // cfg.target_update_interval > before // cfg.target_update_interval:
                target.load_state_dict(value.state_dict())
            history["rl_loss"].append(float(np.mean(losses)))
            history["episodes"].append(done)
            history["epsilon"].append(explore)
            history["episode_return"].append(float(np.mean([ep["rewards"].sum() for ep in episodes])))
            bar.update(n)
            if validation is not None and (done // cfg.eval_every > before // cfg.eval_every or done == cfg.rl_episodes):
                curve_point(done)
        bar.close()
    history["transitions_consumed"] = consumed
    value.eval()
    return value, history
