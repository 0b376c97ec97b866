"""The benchmark's online phase: it starts only from a finished screening pre-training, and names what it runs."""

import pytest

from otofrl_lib.benchmark import datasets, online
from otofrl_lib.config import DatasetVariantConfig, Params, eval_config, sim_config
from otofrl_lib.policies import OrcaPolicy
from otofrl_lib.train.common import CheckpointError

SIM = sim_config()


def test_online_runs_need_the_screening_pre_training_and_known_names(tmp_path):
    episodes = datasets.collect(DatasetVariantConfig(transitions=100, batch_size=4), SIM, progress=False)[0]
    with pytest.raises(CheckpointError, match=f"no offline checkpoint at {tmp_path}/dt_flat/offline.pt"):
        online.pretrained(episodes, Params(), tmp_path)
    with pytest.raises(ValueError, match=r"unknown online run\(s\) \['OTOFRL \(typo\)'\]; known: OTOFRL, ODT"):
        online.finetune(None, Params(), tmp_path, eval_config(), OrcaPolicy(), runs=("OTOFRL (typo)",))
