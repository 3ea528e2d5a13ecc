"""Shared test settings: single-threaded maths so that the suite behaves the same on 2 cores."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

# latentim pins numpy's, torch's and the BLAS's SIMD paths when it is imported, but only
# for libraries not loaded yet: imported here, before any test module loads numpy, so that
# the tests' own process computes what the CLI and the pool's workers compute (on an
# AVX-512 machine numpy loaded first would run its AVX-512 loops, the workers not)
import latentim  # noqa: F401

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


@pytest.fixture(scope="session")
def demo_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``latentim demo`` run once per session, single-threaded, as the stored fingerprint
    was taken (tests/reference). Tests only read it: the docs examples work on copies.

    ``LATENTIM_TEST_DEMO=FOLDER`` reuses a demo folder made by that command (to iterate on
    the docs examples without the demo's minutes); the fingerprint test then checks it.
    """
    given = os.environ.get("LATENTIM_TEST_DEMO")
    if given:
        return Path(given)
    out = tmp_path_factory.mktemp("demo") / "demo"
    run = subprocess.run(
        [sys.executable, "-m", "latentim", "demo", "--out", str(out), "-j", "2", "-q"],
        capture_output=True,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"},
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return out
