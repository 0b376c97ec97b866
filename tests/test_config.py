"""params.yaml is valid at paper scale, and every section maps onto its dataclass."""

import pytest

from otofrl_lib import config
from otofrl_lib.paths import repo_root

SECTIONS = {
    "sim": config.sim_config,
    "dataset": config.dataset_config,
    "offline": config.offline_config,
    "online": config.online_config,
    "cql": config.cql_config,
    "value_rl": config.value_rl_config,
    "ppo": config.ppo_config,
    "evaluation": config.eval_config,
    "results": config.results_config,
    "realworld": config.realworld_config,
    "bc": config.bc_config,
    "iql": config.iql_config,
    "benchmark": config.benchmark_config,
}


def test_params_yaml_sections_validate():
    params = config.load_params(repo_root() / "params.yaml")
    assert set(params) == set(SECTIONS) | {"ablations", "datasets"}
    for name, build in SECTIONS.items():
        build(params[name])
    variants = config.online_variants(params["online"], params["ablations"])
    assert list(variants) == ["OTOFRL", *params["ablations"]]
    assert not variants["OTOFRL (fixed RTG)"].use_rtgp and variants["OTOFRL"].use_rtgp
    datasets = config.dataset_variants(params["datasets"])
    assert datasets["orca-mixed"].safety_spaces == (0.02, 0.05, 0.1, 0.15, 0.2)
    ids = [d.dataset_id for d in datasets.values()] + [params["dataset"]["dataset_id"]]
    assert len(set(ids)) == len(ids)


def test_bad_datasets_name_the_dataset_and_the_key():
    with pytest.raises(config.ConfigError, match=r"datasets.noisy.safety_spaces = \(-0.1,\): allowed a non-empty list"):
        config.dataset_variants({"noisy": {"safety_spaces": [-0.1]}})
    with pytest.raises(config.ConfigError, match="datasets.noisy.safety_spaces = 'wide': expected a list"):
        config.dataset_variants({"noisy": {"safety_spaces": "wide"}})
    with pytest.raises(config.ConfigError, match="datasets.sarl.epsilon = 0.1: only the SARL behaviour"):
        config.dataset_variants({"sarl": {"epsilon": 0.1}})
    with pytest.raises(config.ConfigError, match=r"unknown key\(s\) in section 'datasets.sarl': \['eps'\]"):
        config.dataset_variants({"sarl": {"behaviour": "sarl", "eps": 0.1}})
    with pytest.raises(config.ConfigError, match="a dataset name is letters"):
        config.dataset_variants({"a/b": {}})


def test_bad_ablations_name_the_ablation_and_the_key():
    with pytest.raises(config.ConfigError, match=r"unknown key\(s\) in section 'ablations.fast': \['rtgp_lr'\]"):
        config.online_variants({}, {"fast": {"rtgp_lr": 1.0}})
    with pytest.raises(config.ConfigError, match="ablations.slow.dt_learning_rate = -1.0"):
        config.online_variants({}, {"slow": {"dt_learning_rate": -1.0}})
    with pytest.raises(config.ConfigError, match="ablations.OTOFRL"):
        config.online_variants({}, {"OTOFRL": {}})


def test_params_yaml_holds_the_paper_scale():
    params = config.load_params(repo_root() / "params.yaml")
    assert params["dataset"]["n_episodes"] == 10_000 and params["evaluation"]["n_episodes"] == 500
    assert params["offline"]["batch_size"] == 256 and params["offline"]["learning_rate"] == 5e-4
    assert params["online"]["replay_capacity"] == 100_000 and params["online"]["batch_size"] == 256


def test_bad_params_files_name_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.yaml"):
        config.load_params(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim: [unclosed")
    with pytest.raises(config.ConfigError, match="bad.yaml"):
        config.load_params(bad)
    with pytest.raises(config.ConfigError, match="offline.gamma = 1.5: allowed"):
        config.offline_config(gamma=1.5)
    with pytest.raises(config.ConfigError, match="offline.device"):
        config.offline_config(device="tpu")
