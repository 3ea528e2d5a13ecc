"""The docs examples' workspace, laid out from the session's demo folder, and the summary
line that counts the blocks run, skipped and slow."""

from __future__ import annotations

import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from tests.docs.examples import REPO, Block, all_blocks

# workspace path -> demo folder part: what the docs' commands name
LAYOUT = {
    "runs/demo": ".",
    "data/demo.zarr": "data.zarr",
    "models/demo": "models",
    "MODELS": "models",
    "runs/fig8_2": "experiments/fig8_2",
    **{f"EXP/{g}": f"experiments/{g}" for g in ("fig8_2", "table8_1", "table8_2", "strategies")},
}


@pytest.fixture(scope="session")
def docs_workspace(demo_folder: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder where the docs' commands find what they name; `latentim` and `python`
    are this interpreter (with this checkout's src/ first)."""
    root = tmp_path_factory.mktemp("docs")
    for name, part in LAYOUT.items():
        shutil.copytree(demo_folder / part, root / name)
    shims = root / ".bin"
    shims.mkdir()
    # this checkout's src/ first, whatever PYTHONPATH a block sets itself
    path = f'PYTHONPATH="{REPO / "src"}${{PYTHONPATH:+:$PYTHONPATH}}"'
    for name, args in (("latentim", "-m latentim "), ("python", "")):
        (shims / name).write_text(f'#!/bin/sh\n{path} exec "{sys.executable}" {args}"$@"\n')
        (shims / name).chmod(0o755)
    return root


class Counts:
    def __init__(self) -> None:
        self.blocks = all_blocks()
        self.run: set[str] = set()

    def ran(self, block: Block) -> None:
        self.run.add(block.id)

    def line(self) -> str:
        by_kind: dict[str, list[Block]] = {}
        for b in self.blocks:
            by_kind.setdefault(b.kind, []).append(b)
        slow = by_kind.get("slow", [])
        slow_ran = sum(b.id in self.run for b in slow)
        ran = len(self.run)
        return (
            f"docs examples: {ran} blocks run ({len(by_kind.get('file', []))} of them files), "
            f"{len(by_kind.get('skip', []))} skipped (doctest: skip), {len(slow)} slow "
            f"({slow_ran} of them run here; `pytest -m slow tests/docs` runs them), "
            f"{len(by_kind.get('text', []))} text blocks not run"
        )


COUNTS = Counts()


@pytest.fixture(scope="session")
def doc_counts() -> Counts:
    return COUNTS


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if COUNTS.run:
        terminalreporter.write_line(COUNTS.line())


@pytest.fixture(autouse=True)
def _quiet_matplotlib() -> Iterator[None]:
    import matplotlib

    matplotlib.use("Agg")
    yield
