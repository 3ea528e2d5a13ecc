"""One code path for the numeric libraries, so that a seed gives the same bytes on any
x86-64 machine with AVX2 and FMA, not only on the machine that made the reference.

numpy, OpenBLAS, MKL, oneDNN and torch each pick their SIMD kernels by the CPU they find
when they are loaded, and kernels of different widths round differently: the demo made
on an AMD EPYC (AVX2) gave 144 of the 190 result hashes that the same code had given on
the project's earlier machine (the data set was identical; the autoencoder, the GMM
covariances and two PE-IAC runs were not). :func:`pin` sets each library's own switch
to its AVX2 path (MKL: its vendor-neutral branch) before the library is loaded. A value
already in the environment wins, and ``LATENTIM_NUMERICS=native`` leaves every library
to pick for itself (faster on some machines; numbers then depend on the machine).

What is not pinned, and so may still differ between machines: the blocking of OpenBLAS
and oneDNN follows the cache sizes they detect. :func:`profile` records what was
in effect, so that two results can be told apart by it.

>>> sorted(PINS)[:3]
['ATEN_CPU_CAPABILITY', 'MKL_CBWR', 'NPY_DISABLE_CPU_FEATURES']
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

# library switch -> the value that selects its AVX2 path
PINS: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",  # torch's vectorised ATen kernels
    "ONEDNN_MAX_CPU_ISA": "AVX2",  # torch's convolutions (oneDNN)
    # torch's matrix products: MKL's reproducible branch that holds on Intel and AMD alike
    # (its AVX2 branch holds on Intel only); MKL's GEMMs run ~2.5x slower in it
    "MKL_CBWR": "COMPATIBLE",
    "OPENBLAS_CORETYPE": "Haswell",  # numpy's and scipy's BLAS
    # numpy's own SIMD loops (exp, log, sums): never their AVX-512 versions. numpy >= 2.4
    # dispatches by the x86-64 levels (X86_V4 is AVX-512) and ignores the older names,
    # which numpy < 2.4 needs: both are listed (an AVX-512 EPYC ran X86_V4 loops under
    # the older names alone, and 79 of the demo's model hashes differed)
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR "
    "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL",
}
SWITCH = "LATENTIM_NUMERICS"  # "pinned" (default) or "native"
_LOADED_EARLY = ("numpy", "torch")


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.partition(":")[2].split())
    return set()


def can_pin() -> bool:
    """True on x86-64 Linux with AVX2 and FMA, where every pinned path exists."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return False
    return {"avx2", "fma"} <= _cpu_flags()


def pin() -> dict[str, str]:
    """Set each library's switch (unless the environment has one) and return what was set.

    Call before numpy or torch is imported: a library reads its switch when it loads.
    """
    if os.environ.get(SWITCH, "pinned") == "native" or not can_pin():
        return {}
    done = {}
    for name, value in PINS.items():
        if name not in os.environ:
            os.environ[name] = value
            done[name] = value
    return done


_LATE = tuple(m for m in _LOADED_EARLY if m in sys.modules)  # loaded before latentim


def profile() -> dict[str, str]:
    """What decided the kernels of this process: the switches in effect, the CPU's vector
    level, and whether numpy or torch were loaded before latentim could pin them."""
    flags = _cpu_flags()
    level = "avx512" if "avx512f" in flags else "avx2" if "avx2" in flags else "other"
    out = {
        "mode": os.environ.get(SWITCH, "pinned") if can_pin() else "unpinnable",
        "cpu": f"{platform.machine()} {level}",
        **{name: os.environ.get(name, "") for name in PINS},
    }
    if _LATE:
        out["loaded_before_pinning"] = ", ".join(_LATE)
    return out
