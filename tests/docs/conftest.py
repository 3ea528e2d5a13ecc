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
    for block in all_blocks():  # the files the blocks use, whichever blocks are selected
        if block.kind == "file":
            (root / block.argument).parent.mkdir(parents=True, exist_ok=True)
            (root / block.argument).write_text(block.code)
    return root


class Counts:
    def __init__(self) -> None:
        self.blocks = all_blocks()
        self.run: set[str] = set()

    def ran(self, block: Block) -> None:
        self.run.add(block.id)

    def line(self) -> str:
        """``docs examples: N blocks run (F of them files), S skipped, W slow (R run), T text``."""
        kinds = {b.id: b.kind for b in self.blocks}
        count = {k: sum(v == k for v in kinds.values()) for k in ("skip", "slow", "text")}
        files = sum(kinds.get(i) == "file" for i in self.run)
        slow_run = sum(kinds.get(i) == "slow" for i in self.run)
        return (
            f"docs examples: {len(self.run)} blocks run ({files} of them files), "
            f"{count['skip']} skipped (doctest: skip), {count['slow']} slow ({slow_run} of them "
            f"run here; `pytest -m slow tests/docs` runs them), {count['text']} text blocks "
            "not run"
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
