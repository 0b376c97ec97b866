"""PPO for the DS-RNN baseline, on the batched crowd simulator (Liu et al. 2021's settings).

Each update collects ``n_steps`` steps in each of ``n_envs`` environments (finished episodes
restart at once on new training scenarios, the recurrent state reset through ``masks``),
computes GAE(lambda) advantages, and makes ``epochs`` passes of the clipped surrogate
objective with a clipped value loss (a2c-ppo-acktr, the authors' code base) over
``minibatches`` groups of whole environment sequences, re-running the recurrent network
over each sequence from the hidden state it started with. A step cut by the time limit
is handled as a2c-ppo-acktr handles its "bad transitions": its advantage is zero and its
return target is the value predicted there, so the cut is not mistaken for a terminal state.

The rewards PPO learns from are eq. 5's plus DS-RNN's progress term (its ``crowd_sim``
pays ``pot_factor * (last distance to the goal - distance now)`` on the steps that are
neither terminal, timed out nor uncomfortable, and only those steps move the last distance
on). Without it no episode of random exploration gets near the goal 8 m away, so eq. 5's
success reward is never seen. Episode returns, validation and test use eq. 5 alone.

Given a ``checkpoint`` file, the run checkpoints every ``checkpoint_every`` updates (model,
optimiser, the environments' states and recurrent states, the best-validated weights, random
states, curves) and resumes from there as if it had not stopped.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from otofrl_lib.config import EvalConfig, PPOConfig, SimConfig
from otofrl_lib.models.dsrnn import DSRNN
from otofrl_lib.policies.base import Policy
from otofrl_lib.sim import crowd, scenarios
from otofrl_lib.train.common import (
    Checkpointer,
    TrainClock,
    TrainingRun,
    optimizer_step,
    record_validation,
    resolve_device,
    resume_identity,
    seeded,
    validation_curve,
)


def gae(
    rewards: np.ndarray, values: np.ndarray, terminated: np.ndarray, truncated: np.ndarray, gamma: float, lam: float
) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and return targets [T, B] from rewards, flags [T, B] and values [T + 1, B]."""
    steps = len(rewards)
    advantages = np.zeros_like(rewards, dtype=np.float64)
    running = np.zeros(rewards.shape[1])
    for t in range(steps - 1, -1, -1):
        ends = terminated[t] | truncated[t]  # the next value belongs to another episode
        delta = rewards[t] + gamma * values[t + 1] * ~ends - values[t]
        running = np.where(truncated[t], 0.0, delta + gamma * lam * ~ends * running)
        advantages[t] = running
    return advantages, advantages + values[:-1]


def ppo_losses(
    model: DSRNN, mean: torch.Tensor, value: torch.Tensor, b: dict[str, torch.Tensor], cfg: PPOConfig
) -> dict[str, torch.Tensor]:
    """Clipped surrogate, clipped value loss and entropy, each averaged over [T, B] (inputs [T, B, ...])."""
    dist = model.distribution(mean)
    log_prob = dist.log_prob(b["actions"]).sum(-1)
    ratio = torch.exp(log_prob - b["log_prob"])
    surrogate = torch.min(ratio * b["advantages"], ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * b["advantages"])
    clipped_value = b["values"] + (value - b["values"]).clamp(-cfg.clip, cfg.clip)
    value_loss = 0.5 * torch.max((value - b["returns"]) ** 2, (clipped_value - b["returns"]) ** 2).mean()
    return {"policy": -surrogate.mean(), "value": value_loss, "entropy": dist.entropy().sum(-1).mean()}


def goal_distance(state: crowd.CrowdState) -> np.ndarray:
    """Robot centre to goal [B]."""
    return np.linalg.norm(state.robot_goal - state.robot_position, axis=1)


@dataclass
class Rollout:
    """One rollout of T steps in B environments, and the hidden state it started from."""

    obs: np.ndarray  # [T, B, N, 13]
    masks: np.ndarray  # [T, B], 0 where obs[t] starts an episode
    actions: np.ndarray  # [T, B, 2]
    log_prob: np.ndarray  # [T, B]
    values: np.ndarray  # [T + 1, B], the last one the bootstrap value
    rewards: np.ndarray  # [T, B]
    terminated: np.ndarray  # [T, B]
    truncated: np.ndarray  # [T, B]
    hidden: dict[str, torch.Tensor]  # at t = 0


class Collector:
    """B environments that play on across rollouts, restarting finished episodes on new scenarios."""

    def __init__(self, model: DSRNN, sim: SimConfig, cfg: PPOConfig):
        self.model, self.sim, self.cfg = model, sim, cfg
        self.device = next(model.parameters()).device
        self.scenarios = crowd.ScenarioStream(sim, first=cfg.first_scenario + cfg.n_envs)
        self.state = crowd.reset(scenarios.scenario_seed("train", cfg.first_scenario + np.arange(cfg.n_envs)), sim)
        self.obs = crowd.observation(self.state, sim)
        self.hidden = model.initial_hidden(cfg.n_envs, sim.n_humans, self.device)
        self.masks = np.zeros(cfg.n_envs, np.float32)
        self.last_distance = goal_distance(self.state)  # [B], where the progress term was last paid
        self.episode_return = np.zeros(cfg.n_envs)
        self.finished_returns: list[float] = []
        self.steps = 0

    def _tensor(self, x) -> torch.Tensor:
        return torch.as_tensor(x, dtype=torch.float32, device=self.device)

    def _progress(self, out: crowd.StepOutcome) -> np.ndarray:
        """DS-RNN's progress term [B] for the step just taken (before finished rows restart)."""
        distance = goal_distance(self.state)
        pays = (out.event == crowd.RUNNING) & (out.min_distance >= self.sim.discomfort_dist)  # eq. 5 pays 0
        progress = np.where(pays, self.cfg.potential_factor * (self.last_distance - distance), 0.0)
        self.last_distance = np.where(pays, distance, self.last_distance)
        return progress

    @torch.no_grad()
    def collect(self) -> Rollout:
        cfg, sim = self.cfg, self.sim
        t_steps, b = cfg.n_steps, cfg.n_envs
        buf = {
            "obs": np.zeros((t_steps,) + self.obs.shape, np.float32),
            "masks": np.zeros((t_steps, b), np.float32),
            "actions": np.zeros((t_steps, b, 2), np.float32),
            "log_prob": np.zeros((t_steps, b), np.float32),
            "values": np.zeros((t_steps + 1, b), np.float32),
            "rewards": np.zeros((t_steps, b)),
            "terminated": np.zeros((t_steps, b), bool),
            "truncated": np.zeros((t_steps, b), bool),
        }
        start_hidden = {k: v.clone() for k, v in self.hidden.items()}
        self.model.eval()
        for t in range(t_steps):
            mean, value, self.hidden = self.model(self._tensor(self.obs), self.hidden, self._tensor(self.masks))
            dist = self.model.distribution(mean)
            action = dist.sample()
            buf["obs"][t], buf["masks"][t] = self.obs, self.masks
            buf["actions"][t], buf["log_prob"][t] = action.cpu().numpy(), dist.log_prob(action).sum(-1).cpu().numpy()
            buf["values"][t] = value.cpu().numpy()
            self.state, out = crowd.step(self.state, buf["actions"][t], sim)
            buf["rewards"][t] = out.reward + self._progress(out)
            buf["terminated"][t], buf["truncated"][t] = out.terminated, out.truncated
            done = out.terminated | out.truncated
            self.episode_return += out.reward
            self.finished_returns += self.episode_return[done].tolist()
            self.episode_return[done] = 0.0
            self.masks = (~done).astype(np.float32)
            self.state = crowd.restart_finished(self.state, done, self.scenarios)
            self.last_distance[done] = goal_distance(self.state)[done]
            self.obs = crowd.observation(self.state, sim)
        _, value, _ = self.model(self._tensor(self.obs), self.hidden, self._tensor(self.masks))
        buf["values"][t_steps] = value.cpu().numpy()
        self.steps += t_steps * b
        return Rollout(**buf, hidden=start_hidden)

    _ARRAYS = ("masks", "last_distance", "episode_return")

    def state_dict(self) -> dict:
        """Where the environments are: their states, recurrent states and counters (the observation follows)."""
        return {
            "state": dataclasses.asdict(self.state),
            "hidden": self.hidden,
            "next_scenario": self.scenarios.next_index,
            "finished_returns": self.finished_returns,
            "steps": self.steps,
            **{name: getattr(self, name) for name in self._ARRAYS},
        }

    def load_state_dict(self, state: dict) -> None:
        self.state = crowd.CrowdState(**state["state"])
        self.obs = crowd.observation(self.state, self.sim)
        self.hidden = {k: v.to(self.device) for k, v in state["hidden"].items()}
        # Scenarios are pure functions of their index: a stream started there hands out the same ones.
        self.scenarios = crowd.ScenarioStream(self.sim, first=state["next_scenario"])
        self.finished_returns, self.steps = list(state["finished_returns"]), state["steps"]
        for name in self._ARRAYS:
            setattr(self, name, state[name].copy())


def update(
    model: DSRNN, opt: torch.optim.Optimizer, rollout: Rollout, cfg: PPOConfig, rng: np.random.Generator
) -> dict[str, float]:
    """``epochs`` passes of PPO over the rollout, mini-batches of whole environment sequences."""
    device = next(model.parameters()).device
    advantages, returns = gae(
        rollout.rewards, rollout.values, rollout.terminated, rollout.truncated, cfg.gamma, cfg.gae_lambda
    )
    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-5)
    data = {
        k: torch.as_tensor(v, dtype=torch.float32, device=device)
        for k, v in {
            "obs": rollout.obs,
            "masks": rollout.masks,
            "actions": rollout.actions,
            "log_prob": rollout.log_prob,
            "values": rollout.values[:-1],
            "returns": returns,
            "advantages": advantages,
        }.items()
    }
    model.train()
    totals: dict[str, list[float]] = {"policy": [], "value": [], "entropy": []}
    for epoch in range(cfg.epochs):
        for group in np.array_split(rng.permutation(cfg.n_envs), cfg.minibatches):
            g = torch.as_tensor(group, device=device)
            hidden = {k: v[g] for k, v in rollout.hidden.items()}
            # Re-run the sequences: the recurrent state carries the history.
            means, values, _ = model.forward_sequence(data["obs"][:, g], hidden, data["masks"][:, g])
            b = {k: v[:, g] for k, v in data.items()}
            losses = ppo_losses(model, means, values, b, cfg)
            loss = losses["policy"] + cfg.value_coef * losses["value"] - cfg.entropy_coef * losses["entropy"]
            optimizer_step(
                opt,
                loss,
                "PPO's loss",
                f"epoch {epoch + 1} of a rollout",
                clip=cfg.grad_clip,
                parameters=model.parameters(),
            )
            for k, v in losses.items():
                totals[k].append(float(v.detach()))
    return {k: float(np.mean(v)) for k, v in totals.items()}


class RecurrentPolicy(Policy):
    """DS-RNN acting with the mean of its Gaussian, one recurrent state per environment."""

    def __init__(self, model: DSRNN, n_humans: int, name: str = "DS-RNN"):
        self.model, self.n_humans, self.name = model, n_humans, name
        self.device = next(model.parameters()).device
        self.hidden: dict[str, torch.Tensor] | None = None

    def reset(self, env_mask: np.ndarray) -> None:
        if self.hidden is None or len(self.hidden["node"]) != len(env_mask):
            self.hidden = self.model.initial_hidden(len(env_mask), self.n_humans, self.device)
        else:
            rows = torch.as_tensor(np.flatnonzero(env_mask), device=self.device)
            for v in self.hidden.values():
                v[rows] = 0.0

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        if self.hidden is None or len(self.hidden["node"]) != len(obs):
            self.reset(np.ones(len(obs), dtype=bool))
        self.model.eval()
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        mean, _, self.hidden = self.model(x, self.hidden, torch.ones(len(obs), device=self.device))
        return mean.cpu().numpy()


def run_identity(cfg: PPOConfig, sim: SimConfig) -> dict:
    return resume_identity(cfg, **{f"sim.{k}": v for k, v in dataclasses.asdict(sim).items()})


def selected_weights(last: dict, best: dict | None) -> dict:
    """The weights a run tests: the best-validated point's when it kept one, else the last."""
    return last if best is None else best["weights"]


def train_ppo(
    sim: SimConfig,
    cfg: PPOConfig,
    *,
    validation: EvalConfig | None = None,
    checkpoint: str | Path | None = None,
    stop_after: int | None = None,
    progress: bool = True,
) -> TrainingRun:
    """DS-RNN trained by PPO for ``total_steps`` environment steps (whole rollouts).

    With ``validation`` and ``cfg.checkpoint = "best_validation"`` the returned model is the
    one of the validation point with the highest success rate (then reward; the earliest of
    equals), as the authors test a checkpoint they pick; ``history["selected_update"]`` says
    which. Otherwise it is the last. ``checkpoint``: a file to checkpoint to and resume from
    (None: neither); ``stop_after`` ends the run after that many updates in total, as an
    interruption would.
    """
    device = resolve_device(cfg.device, "ppo")
    n_updates = max(1, cfg.total_steps // (cfg.n_envs * cfg.n_steps))
    resume = Checkpointer(checkpoint, run_identity(cfg, sim), "DS-RNN")
    history: dict = {
        "update": [],
        "steps": [],
        "episode_return": [],
        "policy": [],
        "value": [],
        "entropy": [],
        "validation": validation_curve("update"),
    }
    keep_best = validation is not None and cfg.checkpoint == "best_validation"
    best: dict | None = None  # the best-validated point: its score (success, reward), weights and update
    with seeded(cfg.seed, device):
        rng = np.random.default_rng(cfg.seed)
        model = DSRNN().to(device)
        opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate, eps=1e-5)
        collector = Collector(model, sim, cfg)
        done, clock = 0, TrainClock()
        state = resume.load(rng)
        if state is not None:
            model.load_state_dict(state["model"]), opt.load_state_dict(state["opt"])
            collector.load_state_dict(state["collector"])
            history, best, done, clock = state["history"], state["best"], state["update"], TrainClock(state["seconds"])
        end = n_updates if stop_after is None else min(n_updates, stop_after)
        for i in tqdm(
            range(done + 1, end + 1), initial=done, total=end, desc="DS-RNN PPO", disable=not progress, leave=False
        ):
            with clock.running():
                losses = update(model, opt, collector.collect(), cfg, rng)
                recent = collector.finished_returns[-100:]
                history["update"].append(i)
                history["steps"].append(collector.steps)
                history["episode_return"].append(float(np.mean(recent)) if recent else None)  # None: none finished yet
                for k, v in losses.items():
                    history[k].append(v)
                if validation is not None and (i % cfg.eval_every == 0 or i == n_updates):
                    summary = record_validation(
                        history["validation"], RecurrentPolicy(model, sim.n_humans), sim, validation, i, collector.steps
                    )
                    score = [summary["success_rate"], summary["reward"]]
                    if keep_best and (best is None or score > best["score"]):
                        best = {
                            "score": score,
                            "weights": {k: v.detach().clone() for k, v in model.state_dict().items()},
                            "update": i,
                        }
            if i % cfg.checkpoint_every == 0 or i == end:
                resume.save(
                    rng,
                    model=model.state_dict(),
                    opt=opt.state_dict(),
                    collector=collector.state_dict(),
                    history=history,
                    best=best,
                    update=i,
                    seconds=clock.seconds,
                    config=dataclasses.asdict(cfg),
                )
    model.load_state_dict(selected_weights(model.state_dict(), best))
    history["selected_update"] = [best["update"] if best is not None else n_updates]
    model.eval()
    return TrainingRun(model, history, clock.seconds, collector.steps)
