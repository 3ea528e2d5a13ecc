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


# ------------------------------------------------------------------ duplicate YAML keys
DUPLICATES = {
    "a section twice": ("exploration:\n  steps: 100\nexploration:\n  K: 16\n", "'exploration'", 3),
    "a key twice": ("exploration:\n  steps: 100\n  steps: 50\n", "'steps'", 3),
    "flow style": ("exploration: {steps: 100, steps: 50}\n", "'steps'", 1),
    "deep": ("tabletop:\n  collection:\n    seed: 1\n    seed: 2\n", "'seed'", 4),
}


@pytest.mark.parametrize("name", sorted(DUPLICATES))
def test_a_config_with_a_duplicate_key_is_refused(tmp_path: Path, name: str) -> None:
    text, key, line = DUPLICATES[name]
    config = tmp_path / "c.yaml"
    config.write_text(text)
    result = run_cli(["config", "show", "--config", str(config)])
    assert result.code == 2, result.err
    message = result.one_error_line()
    assert f"duplicate key {key}" in message and f"at line {line}," in message, message


def test_merge_keys_still_override() -> None:
    from latentim.config.yaml_io import safe_load

    text = "base: &b {p: 1, q: 2}\nd:\n  <<: *b\n  p: 3\n"
    assert safe_load(text)["d"] == {"p": 3, "q": 2}


def test_every_yaml_the_package_reads_refuses_duplicates(
    artefacts: Artefacts, tmp_path: Path
) -> None:
    """experiment.yaml (report), a variants file (sensitivity), a models folder's config."""
    exp = tmp_path / "exp"
    shutil.copytree(artefacts.experiment, exp)
    header = exp / "experiment.yaml"
    header.write_text(header.read_text() + "grid: other\n")
    result = run_cli(["report", str(exp), "--out", str(tmp_path / "r")])
    assert result.code == 1, result.err
    assert "duplicate key 'grid'" in result.one_error_line()

    variants = tmp_path / "variants.yaml"
    variants.write_text(
        f"- name: a\n  name: b\n  models: {artefacts.models}\n"
        f"  experiments: {artefacts.experiment}\n"
    )
    result = run_cli(["sensitivity", "--variants", str(variants), "--out", str(tmp_path / "s")])
    assert result.code == 2, result.err
    assert "duplicate key 'name'" in result.one_error_line()

    models = tmp_path / "models"
    shutil.copytree(artefacts.models, models)
    cfg = models / "config.yaml"
    cfg.write_text(cfg.read_text() + "exploration:\n  steps: 1\n")
    from latentim.config import ConfigError
    from latentim.fit.artifacts import read_config

    with pytest.raises(ConfigError, match="duplicate key 'exploration'"):
        read_config(models)  # what fit --reuse-encoder and load_fitted read


# ------------------------------------------------------------------ log files
LONG = "n" * 300


@pytest.mark.parametrize(
    ("where", "needle"),
    [
        ("folder", "is a folder"),
        ("long name", "300 bytes long"),
        ("under a file", "is a file, not a folder"),
    ],
)
def test_an_unusable_log_file_is_one_line_and_exit_2(
    tmp_path: Path, where: str, needle: str
) -> None:
    (tmp_path / "afile").write_text("x")
    log = {
        "folder": tmp_path,
        "long name": tmp_path / LONG,
        "under a file": tmp_path / "afile" / "x.log",
    }[where]
    result = run_cli(["config", "show", "-c", "demo", "--log-file", str(log)])
    assert result.code == 2, result.err
    assert needle in result.one_error_line()
    assert "Logging error" not in result.err


def test_a_too_long_out_name_is_one_line_and_exit_2(artefacts: Artefacts, tmp_path: Path) -> None:
    for args in (
        ["report", str(artefacts.experiment), "--out", str(tmp_path / LONG)],
        artefacts.iac_args(tmp_path / LONG / "iac"),
    ):
        result = run_cli(args)
        assert result.code == 2, result.err
        assert "300 bytes long" in result.one_error_line()
        assert "Logging error" not in result.err


def test_a_log_that_breaks_midway_is_one_warning(tmp_path: Path) -> None:
    import logging

    from latentim.cli.common import FolderLog

    log = FolderLog(tmp_path / "log", lambda _p: True, logging.INFO)
    (tmp_path / "log").mkdir()  # now a folder: every append fails
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        for i in range(3):
            log.emit(logging.makeLogRecord({"msg": f"line {i}", "levelno": 20}))
    assert err.getvalue().count("\n") == 1 and "cannot write the log" in err.getvalue()


# ------------------------------------------------------------------ signals
@pytest.mark.parametrize(("name", "code"), [("SIGTERM", 143), ("SIGHUP", 129)])
def test_sigterm_and_sighup_say_rerun_to_resume(
    artefacts: Artefacts, tmp_path: Path, name: str, code: int
) -> None:
    import signal
    import time

    from latentim.outputs import lock_path

    from .conftest import LATENTIM

    out = tmp_path / "s.zarr"
    args = [a.replace("n_per_combination=4", "n_per_combination=40")
            for a in artefacts.collect_args(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [*LATENTIM, *args], cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if str(proc.pid) in (lock_path(out).read_text() if lock_path(out).is_file() else ""):
            break
        time.sleep(0.05)
    time.sleep(1.0)  # well into the collection
    proc.send_signal(getattr(signal, name))
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the collection finished before the signal")
    assert proc.returncode == code, err
    assert err.strip().splitlines()[-1] == (
        "interrupted: everything written so far is kept; rerun the command to resume"
    )
    assert "Traceback" not in err
    assert run_cli(args).code == 0  # and it resumes
