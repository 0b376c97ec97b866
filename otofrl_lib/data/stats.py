"""Episode metrics and their aggregates: the columns of the paper's Tables I and II.

"Reward" is the mean undiscounted episode return (the paper's Table II values only fit
that reading, see README); CrowdNav's discounted return sum_t gamma^(t dt v_pref) r_t is
reported beside it.
"""

from __future__ import annotations

import numpy as np

from otofrl_lib.config import SimConfig
from otofrl_lib.sim import libm
from otofrl_lib.sim.crowd import COLLISION, SUCCESS, TIMEOUT

GAMMA = 0.99  # paper, Table: discount factor


def episode_metrics(episodes: list[dict], cfg: SimConfig, gamma: float = GAMMA) -> dict[str, np.ndarray]:
    """Per-episode arrays [E]: outcome, length, time, return, discounted return, discomfort, d_min, path."""
    n = len(episodes)
    out = {k: np.zeros(n) for k in ("length", "time", "return", "discounted_return", "discomfort_steps",
                                    "min_distance", "path_length")}
    out["event"] = np.zeros(n, dtype=np.int8)
    for e, ep in enumerate(episodes):
        rewards = np.asarray(ep["rewards"], dtype=np.float64)
        length = len(rewards)
        d_min = np.asarray(ep["infos"]["min_distance"][1:])  # per step; entry 0 is the reset state
        positions = np.asarray(ep["infos"]["robot_position"])
        exponent = np.arange(length) * cfg.time_step * cfg.robot_v_pref  # CrowdNav's discounting
        out["event"][e] = ep["infos"]["event"][-1]
        out["length"][e] = length
        out["time"][e] = length * cfg.time_step
        out["return"][e] = rewards.sum()
        out["discounted_return"][e] = np.sum(libm.power(gamma, exponent) * rewards)
        out["discomfort_steps"][e] = np.count_nonzero(d_min < cfg.discomfort_dist)
        out["min_distance"][e] = d_min.min() if length else np.inf
        out["path_length"][e] = np.linalg.norm(np.diff(positions, axis=0), axis=-1).sum()
    return out


def summarize(metrics: dict[str, np.ndarray]) -> dict[str, float]:
    """Aggregates: rates over episodes; time and path length over successful ones (CrowdNav)."""
    event = metrics["event"]
    success = event == SUCCESS
    n = len(event)
    steps = metrics["length"].sum()
    mean_if_any = lambda x: float(x.mean()) if len(x) else float("nan")  # noqa: E731
    return {
        "episodes": int(n),
        "transitions": int(steps),
        "success_rate": float(np.mean(success)),
        "collision_rate": float(np.mean(event == COLLISION)),
        "timeout_rate": float(np.mean(event == TIMEOUT)),
        "navigation_time": mean_if_any(metrics["time"][success]),
        "reward": float(metrics["return"].mean()),
        "discounted_return": float(metrics["discounted_return"].mean()),
        "discomfort_frequency": float(metrics["discomfort_steps"].sum() / max(steps, 1)),
        "mean_min_distance": float(metrics["min_distance"].mean()),
        "path_length": mean_if_any(metrics["path_length"][success]),
    }


# The paper's Table I is not in the source we have; Table II's ORCA row is the same
# policy (safety space 0.02) on the test scenarios, printed beside ours for reference.
PAPER_ORCA_ROW = {"success_rate": 0.612, "collision_rate": 0.388, "navigation_time": 11.75, "reward": 0.3405}


def table1_markdown(summary: dict[str, float], paper: dict[str, float] = PAPER_ORCA_ROW) -> str:
    """The dataset table (paper, Table I columns) with the paper's ORCA row beside it."""
    def pct(v):
        return f"{100 * v:.1f}%"

    rows = [
        ("Success", pct(summary["success_rate"]), pct(paper["success_rate"])),
        ("Collision", pct(summary["collision_rate"]), pct(paper["collision_rate"])),
        ("Timeout", pct(summary["timeout_rate"]), "–"),
        ("Time (s)", f"{summary['navigation_time']:.2f}", f"{paper['navigation_time']:.2f}"),
        ("Reward", f"{summary['reward']:.4f}", f"{paper['reward']:.4f}"),
        ("Discounted return (γ=0.99)", f"{summary['discounted_return']:.4f}", "–"),
        ("Discomfort frequency", f"{summary['discomfort_frequency']:.4f}", "–"),
        ("Capacity", f"{summary['episodes']} episodes / {summary['transitions']} transitions", "–"),
    ]
    lines = ["| Metric | This dataset | Paper (ORCA row, Table II) |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"
