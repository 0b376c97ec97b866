"""The avoidance gain: ORCA scaled about its preferred velocity, and the gain measured back from episodes."""

import numpy as np
import pytest

from otofrl_lib import diagnostics
from otofrl_lib.config import sim_config
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.rollout import rollout
from otofrl_lib.sim import crowd, scenarios

SIM = sim_config()


def observations(n=16, steps=12):
    state = crowd.reset(scenarios.scenario_seed("val", np.arange(n)), SIM)
    for _ in range(steps):  # into the crossing, where ORCA avoids
        state, _ = crowd.step(state, OrcaPolicy().act(crowd.observation(state, SIM)), SIM)
    return crowd.observation(state, SIM)


def test_the_gain_scales_the_deviation_from_the_preferred_velocity():
    obs = observations()
    orca, preferred = OrcaPolicy().act(obs), OrcaPolicy(avoidance_gain=0.0).act(obs)
    np.testing.assert_array_equal(OrcaPolicy(avoidance_gain=1.0).act(obs), orca)
    np.testing.assert_allclose(preferred, np.stack([np.minimum(obs[:, 0, 0], 1.0), np.zeros(len(obs))], -1), atol=1e-6)
    assert np.abs(orca - preferred).max() > 0.2  # some robots avoid
    np.testing.assert_allclose(OrcaPolicy(avoidance_gain=1.5).act(obs), preferred + 1.5 * (orca - preferred), atol=1e-5)
    with pytest.raises(ValueError, match="avoidance_gain"):
        OrcaPolicy(avoidance_gain=-0.1)


@pytest.mark.parametrize("gain", [0.8, 1.0, 1.25])
def test_the_measured_gain_of_a_scaled_orca_is_its_gain(gain):
    episodes = rollout(
        OrcaPolicy(avoidance_gain=gain), scenarios.scenario_seed("val", np.arange(12)), SIM, progress=False
    )
    measured = diagnostics.avoidance_gain(episodes, OrcaPolicy.from_sim(SIM, safety_space=0.02))
    assert measured["steps"] > 10
    assert measured["gain"] == pytest.approx(gain, abs=1e-4)


def test_no_avoiding_step_means_no_gain():
    episodes = rollout(OrcaPolicy(), scenarios.scenario_seed("val", np.arange(2)), SIM, progress=False)
    with pytest.raises(ValueError, match="no step where ORCA deviates by more than 3"):
        diagnostics.avoidance_gain(
            episodes, OrcaPolicy.from_sim(SIM, safety_space=0.02), threshold=3.0
        )  # deviations are at most 2 v_max


def test_orca_rerun_on_its_recorded_observations_gives_its_actions_and_another_policy_does_not():
    episodes = rollout(
        OrcaPolicy.from_sim(SIM, safety_space=0.02), scenarios.scenario_seed("val", np.arange(6)), SIM, progress=False
    )
    same = diagnostics.recorded_action_error(episodes, OrcaPolicy.from_sim(SIM, safety_space=0.02))
    assert same == {"episodes": 6, "steps": sum(len(e["actions"]) for e in episodes), "max_abs_difference": 0.0}
    other = diagnostics.recorded_action_error(episodes, OrcaPolicy.from_sim(SIM, safety_space=0.15))
    assert other["max_abs_difference"] > 0.01
