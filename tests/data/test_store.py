"""The Zarr data set: layout, lazy reading, hashing, resume after kill -9, refusals."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from latentim.config import LatentIMConfig, load_config_dict
from latentim.contract import DATASET_SCHEMA
from latentim.data.check import check_store
from latentim.data.collect import ChunkJob, collect, collect_iter, run_chunk
from latentim.data.integrity import hashes
from latentim.data.store import InteractionStore, dataset_hash, open_interactions
from latentim.envs.tabletop.names import OBJECT_NAMES
from latentim.errors import DataError

REPO = Path(__file__).resolve().parents[2]
LATENTIM = [sys.executable, "-c", "from latentim.cli import main; main()"]


def tiny_config(n_per: int = 2, chunk: int = 6, seed: int = 0) -> LatentIMConfig:
    return load_config_dict(
        {
            "seed": seed,
            "tabletop": {
                "carrier": "floating",
                "collection": {"n_per_combination": n_per, "chunk_size": chunk},
            },
        }
    )


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("store") / "tiny.zarr"
    collect(tiny_config(), out, n_jobs=1, progress=False)
    return out


def test_layout_and_attributes(tiny_store: Path) -> None:
    g = zarr.open_group(str(tiny_store), mode="r")
    assert g.attrs["schema"] == DATASET_SCHEMA
    assert g.attrs["n"] == 18 and g.attrs["seed"] == 0
    assert g.attrs["config"]["tabletop"]["collection"]["n_per_combination"] == 2
    assert g.attrs["code_version"].startswith("0.")
    assert g["depth"].dtype == np.uint16 and g["depth"].shape == (18, 128, 128)
    assert g["depth"].chunks == (6, 128, 128)
    assert np.asarray(g["done"][:]).all()


def test_open_interactions_matches_a_fresh_recomputation(tiny_store: Path) -> None:
    data = open_interactions(tiny_store)
    assert len(data) == 18
    assert data.depth.shape == (18, 128, 128)
    chunk = run_chunk(ChunkJob(tiny_config().tabletop, 0, 6, 12)).rows
    np.testing.assert_array_equal(data.effect[6:12], chunk.effect)
    np.testing.assert_array_equal(data.action[6:12], chunk.action)
    depth = data.depth[6:12]
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth, chunk.depth, atol=0.0005 + 1e-6)  # stored as whole mm
    # every (object, aperture) twice, in index order
    assert np.bincount(data.object_type * 3 + data.aperture).tolist() == [2] * 9
    assert set(data.object_type.tolist()) == set(range(len(OBJECT_NAMES)))


def test_depth_indexing_is_lazy_and_consistent(tiny_store: Path) -> None:
    data = open_interactions(tiny_store)
    whole = data.depth[:]
    np.testing.assert_array_equal(data.depth[3], whole[3])
    np.testing.assert_array_equal(data.depth[np.array([17, 2, 9])], whole[[17, 2, 9]])
    mask = np.zeros(18, dtype=bool)
    mask[[1, 4]] = True
    np.testing.assert_array_equal(data.depth[mask], whole[mask])
    np.testing.assert_array_equal(data.depth[2:5, 60:64, 10], whole[2:5, 60:64, 10])
    sub = data.subset(np.array([5, 0]))
    np.testing.assert_array_equal(sub.depth, whole[[5, 0]])


def test_only_valid_drops_flagged_rows(tmp_path: Path, tiny_store: Path) -> None:
    copy = tmp_path / "copy.zarr"
    shutil.copytree(tiny_store, copy)
    g = zarr.open_group(str(copy), mode="r+")
    flags = np.asarray(g["flags"][:])
    flags[[2, 7]] = 2
    g["flags"][:] = flags
    with pytest.raises(DataError, match=r"array 'flags' chunk 0 .* differs from the digest"):
        open_interactions(copy, only_valid=True)  # an edited store no longer matches
    del g.attrs["chunk_hashes"]  # a store whose digests were never recorded
    valid = open_interactions(copy, only_valid=True)
    assert len(valid) == 16 and 2 not in valid.index and 7 not in valid.index
    whole = open_interactions(copy).depth[:]
    np.testing.assert_array_equal(valid.depth[:], whole[valid.index])


def test_dataset_hash_is_stable_and_follows_content(tmp_path: Path, tiny_store: Path) -> None:
    h = dataset_hash(tiny_store)
    assert h == dataset_hash(tiny_store) == hashes(InteractionStore.open(tiny_store))[0]
    other = tmp_path / "seed1.zarr"
    collect(tiny_config(n_per=1, chunk=9, seed=1), other, n_jobs=1, progress=False)
    assert dataset_hash(other) != h
    copy = tmp_path / "copy.zarr"
    shutil.copytree(tiny_store, copy)
    g = zarr.open_group(str(copy), mode="r+")
    g["effect"][0, 0] = np.float32(g["effect"][0, 0]) + 1e-3
    assert hashes(InteractionStore.open(copy))[0] != h


def test_check_summarises_and_finds_nan(tmp_path: Path, tiny_store: Path) -> None:
    report = check_store(tiny_store)
    assert report.problems == [] and report.n == 18
    assert len(report.groups) == 9 and all(g.n == 2 for g in report.groups)
    closed = [g for g in report.groups if g.aperture == "closed"]
    assert all(g.lifted == 0.0 for g in closed)
    copy = tmp_path / "nan.zarr"
    shutil.copytree(tiny_store, copy)
    g = zarr.open_group(str(copy), mode="r+")
    g["effect"][4, 1] = np.nan
    damaged = check_store(copy)
    assert not damaged.verified and any(
        "array 'effect' chunk 0" in p and "digest" in p for p in damaged.problems
    )
    for key in ("chunk_hashes", "content_hash"):  # as if never recorded: the values speak
        del g.attrs[key]
    assert any("effect" in p and "NaN" in p for p in check_store(copy).problems)


def test_identical_chunks_whatever_the_chunking(tmp_path: Path) -> None:
    a = run_chunk(ChunkJob(tiny_config().tabletop, 0, 3, 5)).rows
    b = run_chunk(ChunkJob(tiny_config().tabletop, 0, 0, 6)).rows
    assert a.depth.tobytes() == b.depth[3:5].tobytes()
    assert a.effect.tobytes() == b.effect[3:5].tobytes()


# -- crash safety ------------------------------------------------------------------------------


def _done_chunks(path: Path) -> int:
    try:
        return int(np.asarray(zarr.open_group(str(path), mode="r")["done"][:]).sum())
    except Exception:
        return 0


def test_resume_after_kill_does_not_redo_finished_chunks(tmp_path: Path) -> None:
    out = tmp_path / "killed.zarr"
    args = [
        "collect",
        "--out",
        str(out),
        "-j",
        "1",
        "-q",
        "--set",
        "tabletop.carrier=floating",
        "--set",
        "tabletop.collection.n_per_combination=8",
        "--set",
        "tabletop.collection.chunk_size=4",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([*LATENTIM, *args], cwd=REPO, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while _done_chunks(out) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    done_before = _done_chunks(out)
    assert 3 <= done_before < 18, "the collection must be killed midway"
    store = InteractionStore.open(out)
    kept = {
        c: np.asarray(store.group["effect"][c * 4 : c * 4 + 4])
        for c in np.flatnonzero(store.done())
    }
    stored = store.attrs["config"]
    cfg = load_config_dict({"seed": stored["seed"], "tabletop": stored["tabletop"]})
    steps = list(collect_iter(cfg, out, n_jobs=1))
    assert steps[0][0] == 4 * done_before  # resumed from what was on disk
    assert sum(s[2] for s in steps) == 72 - 4 * done_before  # only the rest was simulated
    final = open_interactions(out)
    assert len(final) == 72 and final.index.tolist() == list(range(72))
    for c, eff in kept.items():
        np.testing.assert_array_equal(final.effect[c * 4 : c * 4 + 4], eff)
    # a chunk done after the restart equals its recomputation: nothing half-written
    last = run_chunk(ChunkJob(cfg.tabletop, cfg.seed, 68, 72)).rows
    np.testing.assert_array_equal(final.effect[68:72], last.effect)


def test_resume_with_another_config_is_refused(tmp_path: Path, tiny_store: Path) -> None:
    with pytest.raises(DataError, match=r"different config \(seed differ"):
        collect(tiny_config(seed=3), tiny_store, n_jobs=1, progress=False)
    with pytest.raises(DataError, match=r"tabletop\.collection"):
        collect(tiny_config(n_per=3), tiny_store, n_jobs=1, progress=False)


# -- refusals ------------------------------------------------------------------------------------


def test_foreign_and_corrupted_stores_are_refused(tmp_path: Path, tiny_store: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        open_interactions(tmp_path / "nothing.zarr")
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "notes.txt").write_text("hello")
    with pytest.raises(DataError, match=r"not a Zarr store|not a latentim"):
        open_interactions(plain)
    foreign = tmp_path / "foreign.zarr"
    zarr.open_group(str(foreign), mode="w").attrs["schema"] = "someone.else/3"
    with pytest.raises(DataError, match=r"not a latentim table-top data set .*'someone.else/3'"):
        open_interactions(foreign)
    missing = tmp_path / "missing.zarr"
    shutil.copytree(tiny_store, missing)
    shutil.rmtree(missing / "effect")
    with pytest.raises(DataError, match="array 'effect' is missing"):
        open_interactions(missing)
    reshaped = tmp_path / "reshaped.zarr"
    shutil.copytree(tiny_store, reshaped)
    meta = json.loads((reshaped / "action" / "zarr.json").read_text())
    meta["shape"] = [18, 4]
    meta["chunk_grid"]["configuration"]["chunk_shape"] = [6, 4]
    (reshaped / "action" / "zarr.json").write_text(json.dumps(meta))
    with pytest.raises(DataError, match=r"array 'action' has shape \(18, 4\)"):
        open_interactions(reshaped)


def test_partial_store_is_refused_unless_asked(tmp_path: Path) -> None:
    out = tmp_path / "partial.zarr"
    steps = collect_iter(tiny_config(), out, n_jobs=1)
    next(steps), next(steps)  # the first chunk only
    steps.close()
    with pytest.raises(DataError, match=r"collection incomplete \(1 of 3 chunks\)"):
        open_interactions(out)
    assert len(open_interactions(out, allow_partial=True)) == 6


def test_cli_errors_are_one_line(tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.zarr"
    zarr.open_group(str(foreign), mode="w").attrs["schema"] = "x"
    r = subprocess.run(
        [*LATENTIM, "data", "check", str(foreign)], capture_output=True, text=True, cwd=REPO
    )
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "not a latentim table-top data set" in r.stderr
    r = subprocess.run(
        [
            *LATENTIM,
            "collect",
            "--out",
            str(tmp_path / "x.zarr"),
            "--set",
            "tabletop.apertures=[wide]",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert r.returncode == 2 and "unknown aperture(s) ['wide']" in r.stderr
    assert not (tmp_path / "x.zarr").exists()
    r = subprocess.run(
        [*LATENTIM, "show", "--out", str(tmp_path / "x.png"), "--r-path", "0.5"],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert r.returncode == 2 and "r_path = 0.5 m is outside [0.26, 0.31] m" in r.stderr


def test_dask_backend_on_a_local_cluster(tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster:
        out = collect(
            tiny_config(n_per=1, chunk=5),
            tmp_path / "dask.zarr",
            n_jobs=2,
            backend="dask",
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    data = open_interactions(out)
    ref = run_chunk(ChunkJob(tiny_config(n_per=1, chunk=5).tabletop, 0, 0, 5)).rows
    np.testing.assert_array_equal(data.effect[:5], ref.effect)
