"""Runtime defects of issue 17: readers and writers of one folder, Dask faults, plug-in
outputs, duplicate YAML keys, unusable log files, SIGTERM and SIGHUP."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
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
    target.mkdir()  # a reader of a folder that does not exist locks nothing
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

    from latentim.cli.log import FolderLog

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


# ------------------------------------------------------------------ plug-in outputs
BAD_PLUGIN = """
import numpy as np
from latentim.exploration.selection import register_strategy
from latentim.regions import RegionFormer, register_former

VALUE = {value}

class Bad:
    def select(self, step, lp, rng):
        if VALUE == "raise":
            raise ValueError("boom at step %d" % step)
        return VALUE

class BadFormer(RegionFormer):
    def fit(self, spaces):
        return self
    def predict(self, spaces):
        n = len(spaces)
        if VALUE == "raise":
            raise ValueError("no labels today")
        if VALUE == "1..k":
            return np.arange(n) % self.n_regions + 1
        if VALUE == "short":
            return np.zeros(n - 1, dtype=np.int64)
        if VALUE == "nan":
            out = np.zeros(n); out[3] = np.nan; return out
        if VALUE == "negative":
            out = np.zeros(n, dtype=np.int64); out[0] = -1; return out
        if VALUE == "strings":
            return np.array(["a"] * n)
        return VALUE

register_strategy("bad", lambda spec: Bad())
register_former("badformer", lambda n_regions, ctx: BadFormer(n_regions))
"""


@pytest.fixture
def bad_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[str], str]]:
    """``make(value_source)`` writes a plug-in module returning that value; its name."""
    from latentim import plugins
    from latentim.exploration import selection
    from latentim.regions import formers

    saved = [(d, dict(d)) for d in (formers.REGION_FORMERS, selection.STRATEGIES)]
    loaded = dict(plugins._loaded)
    monkeypatch.syspath_prepend(str(tmp_path))
    names: list[str] = []

    def make(value: str) -> str:
        name = f"bad_parts_{len(names)}"
        (tmp_path / f"{name}.py").write_text(BAD_PLUGIN.format(value=value))
        names.append(name)
        return name

    yield make
    for registry, before in saved:
        registry.clear()
        registry.update(before)
    plugins._loaded.clear()
    plugins._loaded.update(loaded)
    for name in names:
        sys.modules.pop(name, None)


@pytest.mark.parametrize("kernel", ["torch", "auto"])
@pytest.mark.parametrize(
    ("value", "shown"),
    [("-1", "-1"), ("1.7", "1.7"), ("99", "99"), ("None", "None"), ("True", "True"),
     ("np.int64(5)", "np.int64(5)"), ('"raise"', "raised ValueError: boom at step 0")],
)  # fmt: skip
def test_a_strategy_returning_a_bad_region_is_one_line_naming_it(
    bad_plugin: Callable[[str], str], tmp_path: Path, kernel: str, value: str, shown: str
) -> None:
    from latentim.exploration.synthetic import write_synthetic_inputs

    module = bad_plugin(value)
    models = tmp_path / "models"
    write_synthetic_inputs(models / "exploration_inputs.npz", n=300, region_counts=[3])
    out = tmp_path / "exp"
    result = run_cli([
        "explore", "--inputs", models, "--out", out, "-q", "--runs", "1",
        "--methods", "random", "--strategies", "bad", "--region-counts", "3",
        "--set", "exploration.steps=2", "--set", "exploration.probe_every=1",
        "--set", f"exploration.engine_kernel={kernel}", "--plugin", module,
    ])  # fmt: skip
    assert result.code == 1, result.err
    line = result.one_error_line()
    assert f"strategy 'bad' ({module}.Bad): " in line, line
    if value == '"raise"':
        assert "select raised ValueError: boom at step 0" in line, line
    else:
        assert f"select returned {shown} " in line and "int region index in 0..2" in line, line
    assert not (out / "runs.parquet").exists()


FORMER_CASES = {
    "1..k": "labels in 1..2; with 2 regions they must lie in 0..1",
    "short": "labels of shape",
    "nan": "float64 labels (e.g. nan)",
    "negative": "labels in -1..0",
    "strings": "<U1 labels",
    '"raise"': "predict raised ValueError: no labels today",
    "None": "labels of shape ()",
    "[[0, 1], [1]]": "not an array of labels",
}


@pytest.mark.parametrize("case", sorted(FORMER_CASES))
def test_a_former_returning_bad_labels_is_refused(
    bad_plugin: Callable[[str], str], case: str
) -> None:
    import importlib

    import numpy as np

    from latentim.plugins import PluginError
    from latentim.regions import RegionSpaces
    from latentim.regions.formers import FormerContext, former_labels, make_former

    value = case if case.startswith(('"', "N", "[")) else f'"{case}"'
    importlib.import_module(bad_plugin(value))
    spaces = RegionSpaces(np.zeros((10, 8)), np.zeros((10, 5)), np.zeros((10, 5)))
    former = make_former("badformer", 2, FormerContext(seed=0))
    with pytest.raises(PluginError) as err:
        former_labels("badformer", former, spaces, 2)
    message = str(err.value)
    assert "\n" not in message and message.startswith("region former 'badformer' ("), message
    assert FORMER_CASES[case] in message, message


def test_fit_refuses_a_former_with_labels_1_to_k_before_writing(
    artefacts: Artefacts, bad_plugin: Callable[[str], str], tmp_path: Path
) -> None:
    module = bad_plugin('"1..k"')
    out = tmp_path / "models"
    args = artefacts.fit_args(artefacts.store, out)
    args += ["--set", "representation.regions.methods=[latent,badformer]", "--plugin", module]
    result = run_cli(args)
    assert result.code == 1, result.err
    line = result.one_error_line()
    assert "region former 'badformer'" in line and "fit_predict returned labels in 1..2" in line
    assert not (out / "exploration_inputs.npz").exists()
    assert not (out / "manifest.json").exists()
