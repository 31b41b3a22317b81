"""Fixtures and collection order shared by every test file."""

import os

import pytest


def pytest_configure(config):
    """Under pytest-xdist every core already runs a worker: one torch thread each, so that two workers' OpenMP pools
    do not fight over two cores. Subprocesses a test starts keep their own thread settings."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import torch

        torch.set_num_threads(1)


def pytest_collection_modifyitems(config, items):
    """The learning tests (test_learning_*.py, up to 12 min each on a 2 GHz Xeon) first, then the other slow ones,
    then the rest: the longest work starts at once on one worker while the others take the short tests, instead of
    one long test running alone at the end."""
    def rank(item) -> tuple[bool, bool]:
        return not item.path.name.startswith("test_learning"), item.get_closest_marker("slow") is None

    items.sort(key=rank)


@pytest.fixture
def one_torch_thread():
    """Tiny networks: one thread avoids OpenMP overhead (and erratic timing when the CPUs are shared)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
