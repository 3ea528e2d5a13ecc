"""Interruptions: Ctrl-C prints the resume line; kill -9 at any moment loses at most what
was in flight; the rerun finishes with the bytes of an uninterrupted run and leaves no
staging folder behind; a resume that changes only a parallelism setting is accepted.

The kill -9 battery (20 seeded moments of collect, fit, explore and demo each) is
slow-marked: ``pytest -m slow tests/robustness/test_interrupt.py -s``.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml

from latentim.atomic import remove_stale_staging
from latentim.config import load_config_dict
from latentim.data.collect import collect, collect_iter
from latentim.data.integrity import hashes
from latentim.data.store import InteractionStore

from .conftest import LATENTIM, REPO, TINY, Artefacts, run_cli

ENV = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OMP_NUM_THREADS": "1"}
STAGING = re.compile(r"^\..+\.(partial|old|creating)-\d+$")


def _lock_held_by(path: Path, pid: int) -> bool:
    from latentim.outputs import lock_path

    try:
        return json.loads(lock_path(path).read_text() or "{}").get("pid") == pid
    except (OSError, ValueError):
        return False


def test_ctrl_c_prints_the_resume_line_and_exits_130(artefacts: Artefacts, tmp_path: Path) -> None:
    out = tmp_path / "s.zarr"
    args = [a.replace("n_per_combination=4", "n_per_combination=40")
            for a in artefacts.collect_args(out)]  # fmt: skip
    proc = subprocess.Popen(
        [*LATENTIM, *args],
        cwd=tmp_path,
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while not _lock_held_by(out, proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # well into the collection
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the collection finished before the interrupt")
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == (
        "interrupted: everything written so far is kept; rerun the command to resume"
    )
    assert "Traceback" not in err
    assert run_cli(args).code == 0  # and it resumes
    assert not [p for p in tmp_path.iterdir() if STAGING.match(p.name)]


PENDING_AT_INTERRUPT = """
import asyncio
import latentim.cli.config_commands as commands
from latentim.cli import main

def load_config(*args, **kwargs):
    # as zarr's I/O does: a task on an event loop, still pending when Ctrl-C cuts it short
    loop = asyncio.new_event_loop()
    loop.create_task(asyncio.sleep(60))
    loop.run_until_complete(asyncio.sleep(0))
    raise KeyboardInterrupt

commands.load_config = load_config
main(["config", "show"])
"""


def test_tasks_cut_short_by_ctrl_c_leave_the_resume_line_last() -> None:
    """asyncio's "Task was destroyed but it is pending!" for a task the interrupt cut short
    (zarr's I/O loop) does not follow the resume line."""
    proc = subprocess.run(
        [sys.executable, "-c", PENDING_AT_INTERRUPT], env=ENV, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        "interrupted: everything written so far is kept; rerun the command to resume"
    ), proc.stderr
    assert "Task was destroyed" not in proc.stderr


def _tiny(n_jobs: int = 1) -> Any:
    return load_config_dict(
        {"tabletop": {"collection": {"n_per_combination": 2, "chunk_size": 6, "n_jobs": n_jobs}}}
    )


def test_an_interrupted_creation_leaves_no_store_and_reruns(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "s.zarr"
    original = InteractionStore._build

    def killed(path: Path, *args: Any) -> None:
        original(path, *args)
        raise KeyboardInterrupt  # after the arrays, before the rename

    monkeypatch.setattr(InteractionStore, "_build", staticmethod(killed))
    with pytest.raises(KeyboardInterrupt):
        collect(_tiny(), out, n_jobs=1, progress=False)
    assert not out.exists()
    monkeypatch.undo()
    collect(_tiny(), out, n_jobs=1, progress=False)
    assert InteractionStore.open(out).complete
    assert sorted(p.name for p in tmp_path.iterdir()) == [".latentim-locks", "s.zarr"]


def test_a_store_left_by_the_old_non_atomic_creation_is_recreated(tmp_path: Path) -> None:
    out = tmp_path / "s.zarr"
    collect(_tiny(), tmp_path / "ref.zarr", n_jobs=1, progress=False)
    shutil.copytree(tmp_path / "ref.zarr", out, ignore=shutil.ignore_patterns("c"))
    root = json.loads((out / "zarr.json").read_text())
    root["attributes"] = {"schema": root["attributes"]["schema"]}  # killed mid-attributes
    (out / "zarr.json").write_text(json.dumps(root))
    collect(_tiny(), out, n_jobs=1, progress=False)
    assert (
        hashes(InteractionStore.open(out))[0]
        == hashes(InteractionStore.open(tmp_path / "ref.zarr"))[0]
    )


def test_stale_staging_folders_are_removed_live_ones_kept(tmp_path: Path) -> None:
    target = tmp_path / "models"
    dead = subprocess.Popen(["true"])
    dead.wait()
    live = subprocess.Popen(["sleep", "30"])
    try:
        for pid in (dead.pid, live.pid):
            (tmp_path / f".models.partial-{pid}").mkdir()
        (tmp_path / f".models.old-{dead.pid}").mkdir()
        (tmp_path / f".other.partial-{dead.pid}").mkdir()  # another target's: not ours here
        removed = {p.name for p in remove_stale_staging(target)}
        assert removed == {f".models.partial-{dead.pid}", f".models.old-{dead.pid}"}
        assert (tmp_path / f".models.partial-{live.pid}").is_dir()
    finally:
        live.kill()
        live.wait()


def test_a_resume_with_another_n_jobs_is_accepted_with_the_same_bytes(tmp_path: Path) -> None:
    ref, out = tmp_path / "ref.zarr", tmp_path / "s.zarr"
    collect(_tiny(), ref, n_jobs=1, progress=False)
    steps = collect_iter(_tiny(n_jobs=1), out, n_jobs=1)
    next(steps), next(steps)  # one chunk, then stop
    steps.close()
    collect(_tiny(n_jobs=2), out, n_jobs=2, progress=False)
    assert _tree(out) == _tree(ref)


def test_a_resume_with_another_shard_runs_is_accepted(artefacts: Artefacts, tmp_path: Path) -> None:
    exp = tmp_path / "exp"
    args = artefacts.explore_args(artefacts.models, exp)
    assert run_cli(args).code == 0
    other = [a.replace("shard_runs=2", "shard_runs=3") for a in args]
    result = run_cli(other)
    assert result.code == 0, result.err
    for name in ("runs", "steps", "probes"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(exp / f"{name}.parquet"),
            pd.read_parquet(artefacts.experiment / f"{name}.parquet"),
        )


def test_a_fit_rerun_from_the_same_config_and_data_keeps_the_folder(
    artefacts: Artefacts, tmp_path: Path
) -> None:
    """What lets demo and reproduce resume after a kill during explore: no refit, so the
    experiments keep the exploration inputs they were begun on."""
    models = tmp_path / "models"
    shutil.copytree(artefacts.models, models)
    before = _tree(models)
    result = run_cli(artefacts.fit_args(artefacts.store, models))
    assert result.code == 0, result.err
    assert "already fitted from this config and data; kept" in result.err
    assert _tree(models) == before


# ----------------------------------------------------------------------------- kill -9


LOG = "latentim.log"  # says when each run started and ended: never equal between two runs


def _tree(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != LOG
    }


def _decoded(root: Path) -> dict[str, str]:
    """Like _tree, but .npz / .pt by their arrays (zip entries carry the time) and the
    manifest without its timings: what a refit must reproduce."""
    import torch

    out = {}
    for rel, digest in _tree(root).items():
        path = root / rel
        if path.suffix == ".npz":
            with np.load(path) as z:
                h = hashlib.sha256()
                for k in sorted(z.files):
                    h.update(k.encode() + np.ascontiguousarray(z[k]).tobytes())
                digest = h.hexdigest()
        elif path.suffix == ".pt":
            state = torch.load(path, weights_only=True)
            buf = io.BytesIO()
            for k in sorted(state):
                v = state[k]
                buf.write(k.encode() + (v.numpy().tobytes() if hasattr(v, "numpy") else
                                        repr(v).encode()))  # fmt: skip
            digest = hashlib.sha256(buf.getvalue()).hexdigest()
        elif rel.endswith("manifest.json"):
            manifest = json.loads(path.read_text())
            manifest.pop("timings_s", None)
            manifest.pop("data_path", None)
            digest = hashlib.sha256(json.dumps(manifest, sort_keys=True).encode()).hexdigest()
        elif rel.endswith("experiment.yaml"):  # its inputs: the models' path, their npz's
            header = yaml.safe_load(path.read_text())  # sha (zip entries carry the time)
            header.pop("inputs", None)
            digest = hashlib.sha256(json.dumps(header, sort_keys=True).encode()).hexdigest()
        elif rel.endswith("provenance.json"):  # names the experiment folders by their path
            text = path.read_text().replace(json.dumps(str(root))[1:-1], "ROOT")
            digest = hashlib.sha256(text.encode()).hexdigest()
        elif rel.endswith(".latentim-outputs.json") or rel.endswith("index.html"):
            continue  # the record hashes the raw files; the page says when it was made
        out[rel] = digest
    return out


def _kill_at(args: list[str], cwd: Path, seconds: float) -> None:
    proc = subprocess.Popen(
        [*LATENTIM, *args], cwd=cwd, env=ENV, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    time.sleep(seconds)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def _run(args: list[str], cwd: Path) -> float:
    start = time.monotonic()
    r = subprocess.run([*LATENTIM, *args], cwd=cwd, env=ENV, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    return time.monotonic() - start


def _leftovers(root: Path) -> list[str]:
    """Staging folders beside the outputs, zarr's partial writes inside them."""
    out = [p.name for p in root.rglob("*") if STAGING.match(p.name)]
    out += [p.name for p in root.rglob("*.partial")]
    return out


def _battery(
    name: str,
    make_args: Callable[[Path], list[str]],
    compare: Callable[[Path], dict[str, str]],
    tmp: Path,
    kills: int,
) -> list[str]:
    ref_dir = tmp / "ref"
    ref_dir.mkdir()
    wall = _run(make_args(ref_dir), ref_dir)
    reference = compare(ref_dir)
    rng = np.random.default_rng(zlib.crc32(name.encode()))  # a seeded schedule
    moments = np.sort(rng.uniform(0.3, wall, kills))
    problems = []
    for i, t in enumerate(moments):
        work = tmp / f"k{i}"
        work.mkdir()
        _kill_at(make_args(work), work, float(t))
        _run(make_args(work), work)  # the rerun must finish
        got = compare(work)
        if got != reference:
            diff = sorted(k for k in set(got) | set(reference) if got.get(k) != reference.get(k))
            problems.append(f"{name} killed at {t:.2f}s: differs in {diff[:5]}")
        left = _leftovers(work)
        if left:
            problems.append(f"{name} killed at {t:.2f}s: left {left}")
        for log in work.rglob(LOG):  # the killed run's lines, then the rerun's, whole
            lines = log.read_text(encoding="utf-8").splitlines()
            if not lines or not re.search(r"finished in .*, exit 0$", lines[-1]):
                problems.append(f"{name} killed at {t:.2f}s: {log} ends {lines[-1:]}")
        shutil.rmtree(work, ignore_errors=True)
    print(f"{name}: {kills} kills in [0.3, {wall:.1f}] s, {len(problems)} problem(s)")
    return problems


KILLS = int(os.environ.get("LATENTIM_KILLS", "20"))
# demo's own grids (region counts 2..5) on 72 interactions, every stage a few seconds
DEMO_TINY = [
    "--set", "tabletop.collection.n_per_combination=8",
    "--set", "tabletop.collection.chunk_size=24",
    "--set", "representation.autoencoder.epochs=1",
    "--set", "representation.vae.epochs=2",
    "--set", "representation.regions.elbow_max=6",
    "--set", "exploration.steps=10",
    "--set", "exploration.K=16",
    "--set", "exploration.kappa=4",
    "--set", "exploration.hidden_units=16",
    "--set", "exploration.probe_every=5",
    "--set", "iac.n_seeds=2",
    "--set", "iac.n_iterations=200",
    "--set", "iac.training_sizes=[100,200]",
    "--set", "iac.split_threshold=50",
    "--set", "iac.test_set_size=50",
    "--set", "iac.n_test_sets=2",
]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("command", ["collect", "explore", "fit", "demo"])
def test_kill_9_at_random_moments_then_rerun_gives_the_same_bytes(
    artefacts: Artefacts, tmp_path: Path, command: str
) -> None:
    store = artefacts.store
    bigger = [a.replace("n_per_combination=4", "n_per_combination=30") for a in TINY]
    if command == "collect":

        def make(d: Path) -> list[str]:
            return ["collect", "-c", "demo", *bigger, "--set",
                    "tabletop.collection.chunk_size=10", "--out", str(d / "s.zarr"), "-q",
                    "-j", "1"]  # fmt: skip

        def compare(d: Path) -> dict[str, str]:
            return _tree(d / "s.zarr")

    elif command == "explore":

        def make(d: Path) -> list[str]:
            return ["explore", "--config", "demo", *TINY, "--set", "exploration.steps=400",
                    "--set", "exploration.hidden_units=512", "--inputs", str(artefacts.models),
                    "--out", str(d / "exp"), "--runs", "6", "-q"]  # fmt: skip

        def compare(d: Path) -> dict[str, str]:
            return _tree(d / "exp")

    elif command == "fit":

        def make(d: Path) -> list[str]:
            return artefacts.fit_args(store, d / "models")

        def compare(d: Path) -> dict[str, str]:
            return _decoded(d / "models")

    else:

        def make(d: Path) -> list[str]:
            return ["demo", "--out", str(d / "demo"), "--config", "demo", *DEMO_TINY,
                    "--n-jobs", "1"]  # fmt: skip

        def compare(d: Path) -> dict[str, str]:
            return _decoded(d / "demo")

    problems = _battery(command, make, compare, tmp_path, KILLS)
    assert not problems, "\n".join(problems)
