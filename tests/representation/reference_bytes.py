"""Byte-level references of the code before a change: a digest of arrays, and the torch
version the stored digests were computed with. The ``one_thread`` fixture is in
tests/conftest.py."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch


def digest(arrays: list[np.ndarray]) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


needs_reference_torch = pytest.mark.skipif(
    not torch.__version__.startswith("2.13.0"),
    reason="reference bytes were computed with torch 2.13.0",
)
