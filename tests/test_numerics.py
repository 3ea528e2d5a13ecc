"""The numeric libraries run their AVX2 paths under latentim, whatever CPU they find."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from latentim import numerics

PROBE = """
import json, latentim, numpy, torch, threadpoolctl
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
from latentim.numerics import profile
blas = [i.get("architecture") for i in threadpoolctl.threadpool_info()
        if i["internal_api"] == "openblas"]
wide = [f for f in __cpu_dispatch__ if __cpu_features__.get(f) and ("512" in f or f == "X86_V4")]
print(json.dumps({"torch": torch.backends.cpu.get_cpu_capability(), "blas": blas,
                  "numpy_avx512": wide, "profile": profile()}))
"""


def _probe(**env: str) -> dict:
    clean = {k: v for k, v in os.environ.items() if k not in numerics.PINS}
    run = subprocess.run(
        [sys.executable, "-c", PROBE], env={**clean, **env}, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


pinnable = pytest.mark.skipif(not numerics.can_pin(), reason="no x86-64 AVX2+FMA CPU here")


@pinnable
def test_importing_latentim_first_selects_every_library_s_avx2_path() -> None:
    got = _probe()
    assert got["torch"] == "AVX2"
    assert got["blas"] and set(got["blas"]) == {"Haswell"}
    assert got["numpy_avx512"] == []  # numpy dispatches none of its AVX-512 loops
    assert got["profile"]["mode"] == "pinned"
    assert {k: got["profile"][k] for k in numerics.PINS} == numerics.PINS
    assert "loaded_before_pinning" not in got["profile"]


@pinnable
def test_a_switch_of_the_user_s_own_wins_and_native_pins_nothing() -> None:
    own = _probe(ATEN_CPU_CAPABILITY="default")
    assert own["torch"] == "DEFAULT"
    assert own["profile"]["OPENBLAS_CORETYPE"] == "Haswell"  # the others still pinned
    native = _probe(LATENTIM_NUMERICS="native")
    assert native["profile"]["mode"] == "native"
    assert all(native["profile"][k] == "" for k in numerics.PINS)


def test_the_profile_says_when_numpy_was_loaded_before_latentim() -> None:
    code = "import numpy, latentim; from latentim.numerics import profile; print(profile())"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "loaded_before_pinning" in run.stdout and "numpy" in run.stdout


@pinnable
def test_the_test_suite_s_own_process_is_pinned() -> None:
    """tests/conftest.py imports latentim before any test module, and pyproject's addopts
    keep zarr's plug-in from loading numpy earlier still: the tests' own process computes
    what the CLI computes."""
    assert "loaded_before_pinning" not in numerics.profile()
