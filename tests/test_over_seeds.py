"""The offline-to-online table over seeds: the two-level bootstrap, the paired gain, the cells, the figure."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from otofrl_lib.benchmark import over_seeds
from otofrl_lib.benchmark.offline_to_online import record_path
from otofrl_lib.io import write_json_atomic
from otofrl_lib.methods import slug
from otofrl_lib.paths import repo_root
from otofrl_lib.sim.crowd import COLLISION, SUCCESS, TIMEOUT


def test_the_bootstrap_resamples_seeds_then_their_scenarios():
    rng = np.random.default_rng(0)
    constant, _, _ = over_seeds.hierarchical_bootstrap(np.full((3, 50), 0.4), 0.95, 200, rng)
    assert (constant.value, constant.low, constant.high) == pytest.approx((0.4, 0.4, 0.4))
    one_seed_succeeds = np.array([[1.0] * 40, [0.0] * 40, [0.0] * 40])
    spread, seeds, episodes = over_seeds.hierarchical_bootstrap(one_seed_succeeds, 0.95, 2000, rng)
    assert spread.value == pytest.approx(1 / 3) and spread.low == 0.0 and spread.high >= 2 / 3  # the seeds' spread
    assert seeds.shape == (2000, 3) and episodes.shape == (2000, 3, 40)
    covered = 0
    for trial in range(100):  # no seed effect: the 95 % interval holds the true rate about 95 times in 100
        draws = np.random.default_rng(trial).random((3, 200)) < 0.3
        estimate, _, _ = over_seeds.hierarchical_bootstrap(draws, 0.95, 400, rng)
        covered += estimate.low <= 0.3 <= estimate.high
    assert covered >= 85


def _record(dataset, method, seed, start_success, end_success, n=20):
    events = lambda k: [SUCCESS] * k + [COLLISION] * ((n - k) // 2) + [TIMEOUT] * (n - k - (n - k) // 2)  # noqa: E731
    curve = {"unit": "iteration", "step": [0, 2], "transitions": [0, 100 + seed], "success_rate": [0.1, 0.4]}
    return {
        "dataset": dataset,
        "method": method,
        "seed": seed,
        "device": "cpu",
        "start": {"scenario_seeds": list(range(n)), "per_episode": {"event": events(start_success)}},
        "end": {"scenario_seeds": list(range(n)), "per_episode": {"event": events(end_success)}},
        "offline": {"seconds": 10.0, "validation": None},
        "online": {"transitions": 100 + seed, "seconds": 5.0, "validation": curve},
    }


def test_the_cells_gain_and_table_from_the_records_that_exist(tmp_path):
    for seed, (start, end) in enumerate([(4, 14), (6, 12), (5, 13)]):
        write_json_atomic(record_path(tmp_path, "orca", "TD3+BC", seed), _record("orca", "TD3+BC", seed, start, end))
    write_json_atomic(record_path(tmp_path, "orca", "SAC", 0), _record("orca", "SAC", 0, 0, 1))
    table = over_seeds.summary(tmp_path, confidence=0.95, resamples=500, seed=0)
    td3 = table["cells"]["orca"]["TD3+BC"]
    assert td3["seeds"] == [0, 1, 2] and td3["start"][0] == pytest.approx(0.25) and td3["end"][0] == pytest.approx(0.65)
    assert td3["gain"][0] == pytest.approx(0.40) and 0 < td3["gain"][1] < 0.40 < td3["gain"][2]
    assert td3["online_transitions"] == 101 and td3["seconds"] == 15.0
    assert (
        "orca/IQL" in table["not_run"] and "orca-mixed/RLPD" in table["not_run"] and "orca/SAC" not in table["not_run"]
    )
    assert table["gains"] == {"orca": ["TD3+BC"]}  # SAC's 0 -> 5 % is no gain of 20 points
    text = over_seeds.markdown(table)
    assert "A gain of at least 20 points, end and start intervals apart: `orca`: TD3+BC → TD3 (3 seeds)." in text
    assert "| TD3+BC → TD3 | 25.0 [" in text and "(+40.0 [" in text and "3 seeds" in text and "Not run yet" in text
    assert table["longer"] is None and "RLPD from `orca` to 200,000 transitions (seed 0): not run yet" in text
    assert over_seeds.figure(table, tmp_path / "o2o.png").stat().st_size > 0
    dataset, method, seed, budget = over_seeds.LONG
    write_json_atomic(record_path(tmp_path, *over_seeds.LONG), _record(dataset, method, seed, 0, 15))
    table = over_seeds.summary(tmp_path, confidence=0.95, resamples=500, seed=0)
    assert table["longer"]["end"][0] == pytest.approx(0.75) and table["longer"]["online_transitions"] == 100
    assert "to 100 transitions (seed 0): 75.0 [" in over_seeds.markdown(table)
    assert over_seeds.figure(table, tmp_path / "o2o.png").stat().st_size > 0
    assert "orca/RLPD" in table["not_run"]  # the longer run is not one of the seeds


def test_a_gain_counts_only_at_20_points_with_the_intervals_apart(tmp_path):
    for seed, (start, end) in enumerate([(2, 16), (16, 2), (2, 16)]):  # +23 points on average, one seed falling
        write_json_atomic(record_path(tmp_path, "orca", "IQL", seed), _record("orca", "IQL", seed, start, end))
    write_json_atomic(record_path(tmp_path, "orca-mixed", "RLPD", 0), _record("orca-mixed", "RLPD", 0, 0, 3))
    table = over_seeds.summary(tmp_path, confidence=0.95, resamples=500, seed=0)
    iql = table["cells"]["orca"]["IQL"]
    assert iql["gain"][0] == pytest.approx(14 / 60) and iql["end"][1] <= iql["start"][2]  # the intervals overlap
    assert table["gains"] == {"orca": [], "orca-mixed": []}
    assert "apart: `orca`: none (1 method run); `orca-mixed`: none (1 method run)." in over_seeds.markdown(table)


def test_the_longer_run_is_the_one_dvc_yaml_stages():
    dataset, method, seed, budget = over_seeds.LONG
    stage = yaml.safe_load((repo_root() / "dvc.yaml").read_text())["stages"]["offline_to_online_long"]
    assert stage["cmd"].split()[3:] == [dataset, slug(method), "--seed", str(seed), "--transitions", str(budget)]
    assert stage["metrics"][0] == {str(record_path(Path(), *over_seeds.LONG)): {"cache": False}}


def test_a_misfiled_record_or_other_scenarios_are_refused(tmp_path):
    write_json_atomic(record_path(tmp_path, "orca", "IQL", 0), _record("orca", "IQL", 1, 1, 2))
    with pytest.raises(ValueError, match="holds another run"):
        over_seeds.summary(tmp_path, confidence=0.95, resamples=10, seed=0)
    other = _record("orca", "IQL", 1, 1, 2)
    other["end"]["scenario_seeds"] = list(range(1, 21))
    write_json_atomic(record_path(tmp_path, "orca", "IQL", 0), _record("orca", "IQL", 0, 1, 2))
    write_json_atomic(record_path(tmp_path, "orca", "IQL", 1), other)
    with pytest.raises(ValueError, match="different scenarios"):
        over_seeds.summary(tmp_path, confidence=0.95, resamples=10, seed=0)
