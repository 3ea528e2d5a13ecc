"""Runtime defects of issue 17: readers and writers of one folder, Dask faults, plug-in
outputs, duplicate YAML keys, unusable log files, SIGTERM and SIGHUP."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from latentim.errors import DataError
from latentim.outputs import reader_lock, writer_lock

from .conftest import REPO, Artefacts, run_cli

HOLD = """
import sys, time
from latentim.outputs import reader_lock, writer_lock
lock = reader_lock if sys.argv[2] == "read" else writer_lock
with lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


def _hold(target: Path, how: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(target), how], stdout=subprocess.PIPE, text=True, env=env
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


# ------------------------------------------------------------------ readers and writers
def test_a_fit_into_models_being_explored_is_refused(artefacts: Artefacts, tmp_path: Path) -> None:
    models = tmp_path / "models"
    shutil.copytree(artefacts.models, models)
    before = {p.name: p.read_bytes() for p in models.iterdir() if p.name != "latentim.log"}
    reader = _hold(models, "read")  # what explore --inputs holds while it runs
    try:
        result = run_cli(artefacts.fit_args(artefacts.store, models))
        assert result.code == 1, result.err
        line = result.one_error_line()
        assert f"is being read by pid {reader.pid} on " in line, line
    finally:
        reader.kill()
        reader.wait()
    assert {p.name: p.read_bytes() for p in models.iterdir() if p.name != "latentim.log"} == before


def test_an_explore_of_models_being_fitted_is_refused(artefacts: Artefacts, tmp_path: Path) -> None:
    models = tmp_path / "models"
    shutil.copytree(artefacts.models, models)
    writer = _hold(models, "write")
    try:
        result = run_cli(artefacts.explore_args(models, tmp_path / "exp"))
        assert result.code == 1, result.err
        line = result.one_error_line()
        assert f"--inputs {models} is being written by pid {writer.pid}" in line, line
    finally:
        writer.kill()
        writer.wait()
    assert not (tmp_path / "exp" / "runs.parquet").exists()


def test_an_explore_into_an_experiment_being_reported_is_refused(
    artefacts: Artefacts, tmp_path: Path
) -> None:
    exp = tmp_path / "exp"
    shutil.copytree(artefacts.experiment, exp)
    reader = _hold(exp, "read")  # what report holds on its experiments
    try:
        result = run_cli(artefacts.explore_args(artefacts.models, exp))
        assert result.code == 1, result.err
        assert f"is being read by pid {reader.pid}" in result.one_error_line()
    finally:
        reader.kill()
        reader.wait()


def test_readers_share_and_a_killed_reader_frees_the_lock(tmp_path: Path) -> None:
    target = tmp_path / "models"
    other = _hold(target, "read")
    try:
        with (
            reader_lock(target),
            pytest.raises(DataError, match="is being read by pid"),
            writer_lock(target),
        ):
            pass
    finally:
        other.kill()
        other.wait()
    # the kernel dropped the dead reader's lock
    with (
        writer_lock(target),
        pytest.raises(DataError, match="is being written by pid"),
        reader_lock(target),
    ):
        pass
