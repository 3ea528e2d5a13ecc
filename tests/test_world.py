"""A world is what the collector asks of it (latentim.envs.world): the table-top by default,
and the toy world of docs/world.md, which is tests/world_example/toy_world.py."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from latentim.cli import main
from latentim.config import load_config
from latentim.data.collect import ChunkJob, run_chunk
from latentim.data.store import InteractionStore
from latentim.envs.tabletop.world import TableTopWorld
from latentim.envs.world import World

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "tests" / "world_example" / "toy_world.py"
DOCS = REPO / "docs" / "world.md"


def _toy_world_class() -> type:
    spec = importlib.util.spec_from_file_location("toy_world", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.ToyWorld


def test_the_docs_example_is_the_file_these_tests_run() -> None:
    assert EXAMPLE.read_text() in re.findall(r"```python\n(.*?)```", DOCS.read_text(), re.S)


def test_the_toy_world_fills_a_data_set_that_passes_its_check(tmp_path: Path) -> None:
    store = tmp_path / "toy.zarr"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "src"), *sys.path])}
    run = subprocess.run(
        [sys.executable, str(EXAMPLE), str(store)], capture_output=True, text=True, env=env
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip() == "9 interactions, the block moved 6.7 cm on average"
    rows = InteractionStore.open(store).interactions()
    world = _toy_world_class()(load_config("demo").tabletop)
    for i in range(len(rows)):  # the stored rows are the world's, row by row
        row = world.interact(0, i)
        assert np.array_equal(rows.depth[i], row.depth)
        assert np.array_equal(rows.action[i], row.action)
        assert np.array_equal(rows.effect[i], row.effect)
        assert rows.object_type[i] == row.object_type and rows.index[i] == i
    with pytest.raises(SystemExit) as check:  # schema, counts, ranges: a data set like any
        main(["data", "check", str(store)])
    assert check.value.code == 0


def test_a_chunk_of_the_toy_world_is_the_same_whoever_makes_it() -> None:
    cfg = load_config("demo").tabletop
    toy = _toy_world_class()
    whole = run_chunk(ChunkJob(cfg, 3, 0, 6, world=toy)).rows
    part = run_chunk(ChunkJob(cfg, 3, 2, 4, world=toy)).rows
    assert np.array_equal(whole.effect[2:4], part.effect)
    assert np.array_equal(whole.action[2:4], part.action)


def test_the_tabletop_is_a_world() -> None:
    world: World = TableTopWorld(load_config("demo").tabletop)
    assert world.image_size == 128
    row = world.interact(0, 0)
    assert row.depth.shape == (128, 128) and row.effect.shape == (5,)
    assert row.action.shape == (5,) and row.object_params.shape == (3,)
