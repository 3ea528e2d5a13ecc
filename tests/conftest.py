"""Shared test settings: single-threaded maths so that the suite behaves the same on 2 cores."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

# The example plug-in registers its parts on import: only the tests that load it may import
# it (collecting its doctests would register them for every test).
collect_ignore = ["plugin_example"]


@pytest.fixture
def one_thread() -> Iterator[None]:
    """One torch thread, as reference numbers were computed (the autoencoder's convolutions
    sum in another order with two)."""
    import torch  # after the thread settings above

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
