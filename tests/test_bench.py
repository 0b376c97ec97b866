"""The benchmark CLI runs end to end on tiny settings; timings themselves are not checked."""

import json

import numpy as np
import pytest

from otofrl_lib import bench, config
from otofrl_lib.policies.orca import OrcaPolicy
from otofrl_lib.sim import crowd, scenarios
from otofrl_lib.train.common import cpu_multiplies_bf16

TINY = ["--batch-sizes", "1", "4", "--steps", "3", "--warmup", "1", "--reference-envs", "2", "--reference-steps", "3"]


def test_sim_prints_table_and_json_last(capsys):
    returned = bench.main(["sim", *TINY])
    lines = capsys.readouterr().out.strip().splitlines()
    printed = json.loads(lines[-1])
    assert printed == json.loads(json.dumps(returned))
    assert lines[0].split()[0] == "B" and len(lines) == 1 + 2 + 1  # header, one row per B, JSON
    for key in ("batched_steps_per_s", "reference_steps_per_s", "ratio"):
        assert printed[key] > 0
    assert printed["batch_size"] == 4  # the largest B when 1024 is not measured
    assert set(printed["per_batch_size"]) == {"1", "4"}
    for row in printed["per_batch_size"].values():
        assert row["steps"] == 3 and row["seconds"] > 0 and row["steps_per_s"] > 0 and row["ratio"] > 0
        assert row["numpy_kernels_steps_per_s"] > 0
        assert row["libm_over_numpy_kernels"] == row["steps_per_s"] / row["numpy_kernels_steps_per_s"]
    assert printed["reference"]["envs"] == 2 and printed["reference"]["steps_per_env"] == 3
    assert printed["machine"]["cpu_count"] >= 1 and printed["machine"]["numpy"] == np.__version__


def test_sim_function_defaults_calibrate_steps():
    result = bench.sim(batch_sizes=[2], reference_envs=1, warmup=2, min_seconds=0.01)
    assert result["per_batch_size"]["2"]["steps"] >= 10
    assert result["reference"]["steps_per_env"] >= 10


def test_an_option_of_another_benchmark_is_refused_by_name(capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["sim", "--repeats", "2", "--eval-episodes", "3"])
    assert exc.value.code == 2
    assert "--eval-episodes, --repeats: not an option of the sim benchmark" in capsys.readouterr().err


def test_unknown_benchmark_names_the_allowed_ones(capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["nope"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "nope" in err and all(name in err for name in bench.BENCHMARKS)


def test_reference_env_follows_the_batched_simulator():
    """Both sides simulate the same scenarios: the same start, the same dynamics while no goal is renewed."""
    cfg = config.sim_config()
    seeds = scenarios.scenario_seed("train", np.arange(2))
    ref = bench._ReferenceEnv(cfg, crowd.reset(seeds, cfg), 1, 2)
    state, policy = crowd.reset(seeds[1:], cfg), OrcaPolicy.from_sim(cfg, safety_space=0.02)
    for _ in range(5):
        state, out = crowd.step(state, policy.act(crowd.observation(state, cfg)), cfg)
        reward = ref.step()
        assert reward == pytest.approx(out.reward[0], abs=1e-4)
    # RVO2 computes in float32, the batched port in float64.
    np.testing.assert_allclose(ref.hp, state.human_position[0], atol=1e-4)
    np.testing.assert_allclose(ref.rp, state.robot_position[0], atol=1e-4)
    np.testing.assert_allclose(ref.observation, crowd.observation(state, cfg)[0], atol=1e-4)


def test_train_benchmark_times_both_implementations(capsys, tmp_path):
    out = tmp_path / "bench" / "train.json"
    result = bench.main(
        [
            "train",
            "--batch-sizes",
            "4",
            "--steps",
            "1",
            "--warmup",
            "0",
            "--eval-episodes",
            "6",
            "--offline-episodes",
            "4",
            "--repeats",
            "2",
            "--out",
            str(out),
        ]
    )
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    cells = [f"{name}_{precision}" for name in ("dt", "rtgp", "rtgp_last_step") for precision in ("fp32", "bf16")]
    assert set(result["speedups"]) == set(cells)
    for cell in cells:
        ref, fast = (result["updates"][f"{cell}_{impl}"]["runs"] for impl in ("reference", "fast"))
        assert len(ref) == len(fast) == 2 and all(r["steps"] == 1 and r["updates_per_s"] > 0 for r in ref + fast)
        ratios = [f["updates_per_s"] / r["updates_per_s"] for r, f in zip(ref, fast)]
        assert result["speedups"][cell] == pytest.approx(float(np.median(ratios)))
    # params.yaml's offline.precision ('auto': bf16 where this CPU multiplies bf16 natively) decides the headline
    assert result["precision"] == ("bf16" if cpu_multiplies_bf16() else "fp32")
    assert result["bf16_native"] == cpu_multiplies_bf16()  # why bf16 may be the slower arithmetic here
    assert result["dt_speedup"] == result["speedups"][f"dt_{result['precision']}"]
    assert result["rtgp_speedup"] == result["speedups"][f"rtgp_{result['precision']}"]
    assert result["rtgp_last_step_speedup"] == result["speedups"][f"rtgp_last_step_{result['precision']}"]
    seconds = result["online_iteration_seconds"]
    assert seconds["reference"] > 0 and seconds["fast"] > 0 and result["online_iterations"] == 1
    assert result["online_iteration_speedup"] == seconds["reference"] / seconds["fast"]
    assert result["cql_updates_per_s"] > 0 and result["eval_episodes"] == 6 and result["eval_episodes_per_s"] > 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert json.loads(lines[-1])["benchmark"] == "train"
    assert [line.split()[0] for line in lines[1:7]] == cells  # the table, one row per cell


def test_baselines_benchmark_matches_the_one_at_a_time_reference(capsys):
    result = bench.main(["baselines", "--batch-sizes", "2", "--steps", "1", "--warmup", "0"])
    assert set(result["methods"]) == {"SARL", "LSTM-RL"}
    for rates in result["methods"].values():
        assert rates["same_choices"] and rates["ratio"] > 0
    ppo = result["ppo"]
    assert ppo["rollouts_collected"] == ppo["rollouts_trained"] == 1
    assert ppo["train_steps_per_s"] > 0 and ppo["collect_steps_per_s"] > ppo["train_steps_per_s"]
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["benchmark"] == "baselines"


def test_online_benchmark_times_our_loop_and_d3rlpys_on_the_same_settings(capsys):
    argv = ["online", "--transitions", "20", "--warmup", "10", "--repeats", "1", "--offline-episodes", "2"]
    result = bench.main(argv + ["--episodes-per-iteration", "1"])
    rates = result["transitions_per_s"]
    assert set(rates) == {"d3rlpy", "ours_fp32", "ours_bf16"} and min(rates.values()) > 0
    assert result["ratio"] == {name: rates[name] / rates["d3rlpy"] for name in ("ours_fp32", "ours_bf16")}
    assert result["d3rlpy"] == "2.8.1" and result["hidden"] == [256, 256] and result["updates_per_transition"] == 1
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["benchmark"] == "online"
