"""How strongly a policy avoids, measured against the ORCA behaviour policy on its own states.

Cloning ORCA is fragile here: ORCA's robot (safety space 0.02 m, humans blind to it) only
just clears the humans, and scaling its deviation from the preferred velocity by a gain g
(``OrcaPolicy.avoidance_gain``) moves its success steeply with g. An action regressor
shrinks the manoeuvres towards the mean action, i.e. acts with g < 1. ``avoidance_gain``
measures g for any policy from its recorded episodes: at every step where ORCA would
deviate by more than ``threshold`` from the preferred velocity, the policy's deviation is
regressed on ORCA's (least squares through the origin).
"""

from __future__ import annotations

import numpy as np

from otofrl_lib.policies.orca import OrcaPolicy
from otofrl_lib.sim.crowd import preferred_velocity


def deviations(episodes: list[dict], reference: OrcaPolicy) -> tuple[np.ndarray, np.ndarray]:
    """Per step of ``episodes`` (rollout format): (policy's, the ``reference`` ORCA's) action minus the
    preferred velocity, [T, 2] each."""
    obs = np.concatenate([e["observations"][: len(e["actions"])] for e in episodes])  # [T, N, 13]
    actions = np.concatenate([e["actions"] for e in episodes]).astype(np.float64)
    d_goal = obs[:, 0, 0].astype(np.float64)
    # In the robot frame the goal lies on +x: the preferred velocity is (min(d_g, 1), 0).
    preferred = np.stack(preferred_velocity(d_goal, np.zeros_like(d_goal)), axis=-1)
    return actions - preferred, reference.act(obs).astype(np.float64) - preferred


def avoidance_gain(episodes: list[dict], reference: OrcaPolicy, threshold: float = 0.2) -> dict[str, float]:
    """g = <policy deviation, ORCA deviation> / |ORCA deviation|^2 over the steps where |ORCA deviation| > threshold,
    ORCA being ``reference`` (the dataset's: ``OrcaPolicy.from_sim(sim, dataset.safety_space)``)."""
    policy_dev, orca_dev = deviations(episodes, reference)
    steps = np.linalg.norm(orca_dev, axis=1) > threshold
    if not steps.any():
        raise ValueError(f"no step where ORCA deviates by more than {threshold} m/s: the gain is undefined")
    gain = float((policy_dev[steps] * orca_dev[steps]).sum() / (orca_dev[steps] ** 2).sum())
    return {"gain": gain, "steps": int(steps.sum()), "threshold": threshold}


def recorded_action_error(episodes: list[dict], policy: OrcaPolicy) -> dict[str, float]:
    """``policy`` run again on the recorded observations of ``episodes``: the largest difference from the
    recorded actions. Zero says the dataset's actions are a function of the observation alone, so
    a state comes with one action whatever the episode's return (nothing for a return token to select)."""
    obs = np.concatenate([e["observations"][: len(e["actions"])] for e in episodes])  # [T, N, 13]
    actions = np.concatenate([e["actions"] for e in episodes])  # [T, 2]
    difference = np.abs(policy.act(obs).astype(np.float64) - actions.astype(np.float64))
    return {"episodes": len(episodes), "steps": len(obs), "max_abs_difference": float(difference.max())}
