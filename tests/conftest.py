"""Fixtures shared by several test files."""

import pytest


@pytest.fixture
def one_torch_thread():
    """Tiny networks: one thread avoids OpenMP overhead (and erratic timing when the CPUs are shared)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
