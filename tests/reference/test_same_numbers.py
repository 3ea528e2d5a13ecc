"""Same seed, same numbers: ``latentim demo`` reproduces the stored fingerprint exactly.

The fingerprint (tests/reference/demo_fingerprint.json) was taken before the package was
restructured; any refactoring must leave every result in it unchanged. A deliberate change
of numbers (a lock update, a fixed defect) regenerates it and says so in its commit.

The numbers depend on how many threads torch and BLAS use, so both the reference and
this test run single-threaded (``OMP_NUM_THREADS=1``), and on the SIMD paths that
``latentim.numerics`` pins. The reference was retaken on 2026-12-18 on an AMD EPYC (AVX2),
where the one taken on the project's earlier machine differed in 144 of 188 hashes: the
data set was the same, the fitted models, two PE-IAC runs and everything after them were
not. Since then the kernels are pinned; a machine that still differs is a finding.
"""

from __future__ import annotations

import json
from pathlib import Path

from tests.reference.fingerprint import fingerprint

REFERENCE = Path(__file__).with_name("demo_fingerprint.json")


def test_demo_reproduces_the_stored_fingerprint(demo_folder: Path) -> None:
    # demo_folder (tests/conftest.py): `latentim demo --out OUT -j 2 -q`, single-threaded,
    # once per session; the docs examples read the same folder
    expected = json.loads(REFERENCE.read_text())
    got = fingerprint(demo_folder)
    assert sorted(got) == sorted(expected), "the demo's results are not the same set of files"
    changed = [name for name in expected if got[name] != expected[name]]
    assert not changed, f"{len(changed)} result(s) changed: {', '.join(changed[:10])}"
