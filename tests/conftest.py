"""Fixtures shared by the test modules."""

import pytest
import torch

import otofrl_lib  # noqa: F401  registers the environment with gymnasium


@pytest.fixture
def one_thread():
    """Tensors this small run fastest on one thread (and unhurt by other jobs on the cores)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
