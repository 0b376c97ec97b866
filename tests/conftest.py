"""Fixtures shared by the test modules."""

import otofrl_lib  # noqa: F401, I001  first: it pins numpy's kernels before torch imports numpy (otofrl_lib.cpu)
import pytest
import torch


@pytest.fixture
def one_thread():
    """Tensors this small run fastest on one thread (and unhurt by other jobs on the cores)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
