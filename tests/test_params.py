"""params.yaml is what otofrl_lib.params writes from the dataclasses of otofrl_lib.config: one source of defaults."""

import dataclasses

import pytest
import yaml

from otofrl_lib import config, methods, params
from otofrl_lib.paths import repo_root


def test_params_yaml_is_what_the_generator_writes():
    assert (repo_root() / "params.yaml").read_text() == params.render(), (
        "params.yaml differs from the dataclasses' defaults: change them in otofrl_lib/config.py, then run "
        "python -m otofrl_lib.params"
    )


def test_every_section_reads_back_as_its_dataclass_defaults():
    read = yaml.safe_load(params.render())
    assert list(read) == list(params.SECTIONS)
    for name, source in params.SECTIONS.items():
        if isinstance(source, dict):
            assert read[name] == yaml.safe_load(yaml.safe_dump({k: {**v} for k, v in source.items()})), name
            continue
        built = config.from_dict(source, read[name], name)
        assert built == source(), name
        assert list(read[name]) == [f.name for f in config.section_fields(source)], name
    assert list(config.online_variants(read["online"], read["ablations"]))[1:] == list(methods.ABLATIONS)
    assert list(config.dataset_variants(read["datasets"])) == list(config.DATASET_VARIANTS)


def test_the_check_says_whether_a_file_differs(tmp_path, capsys):
    path = tmp_path / "params.yaml"
    assert params.main(["--path", str(path)]) == 0 and params.main(["--path", str(path), "--check"]) == 0
    path.write_text(path.read_text().replace("n_humans: 5", "n_humans: 6"))
    assert params.main(["--path", str(path), "--check"]) == 1
    assert "differs from what python -m otofrl_lib.params writes" in capsys.readouterr().out


def test_params_parses_every_section_once_into_its_dataclass():
    assert [f.name for f in dataclasses.fields(config.Params)] == list(params.SECTIONS)
    read = config.Params.load(repo_root() / "params.yaml")
    assert read == config.Params.of(), "params.yaml holds the defaults"
    assert read.online_variants["OTOFRL"] == read.online and list(read.ablations) == list(config.ABLATIONS)
    assert list(read.datasets) == list(config.DATASET_VARIANTS)
    partial = config.Params.of({"offline": {"hidden": 64}}, datasets={}, ablations={"mine": {"use_rtgp": False}})
    assert partial.offline.hidden == 64 and partial.offline.context == config.OfflineConfig().context
    assert partial.datasets == {} and partial.ablations["mine"] == config.online_config(use_rtgp=False)
    with pytest.raises(config.ConfigError, match=r"unknown section\(s\) \['offlne'\].*known: \['sim'"):
        config.Params.of(offlne={})
    with pytest.raises(config.ConfigError, match="ablations.mine.use_rtgp"):
        config.Params.of(ablations={"mine": {"use_rtgp": 1}})


def test_every_trainer_shares_the_loop_fields_each_in_its_own_unit():
    trainers = [s for s in params.SECTIONS.values() if isinstance(s, type) and issubclass(s, config.LoopConfig)]
    assert {s.__name__ for s in trainers} == {
        "OfflineConfig",
        "OnlineConfig",
        "CQLConfig",
        "ValueRLConfig",
        "PPOConfig",
        "BCConfig",
        "IQLConfig",
        "TD3BCConfig",
        "RLPDConfig",
        "OnlineRLConfig",
    }
    assert not hasattr(config.OnlineConfig(), "device")  # the online phase trains offline.device's models
    assert config.OnlineConfig().eval_every == 20 and config.PPOConfig().eval_every == 200  # iterations, updates
    validation = config.ValueRLConfig(eval_episodes=7).validation
    assert (validation.split, validation.n_episodes, validation.batch_size) == ("val", 7, 7)
