"""Shared test settings: single-threaded maths so that the suite behaves the same on 2 cores."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

# The example plug-in registers its parts on import: only the tests that load it may import
# it (collecting its doctests would register them for every test).
collect_ignore = ["plugin_example"]
