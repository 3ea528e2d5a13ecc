"""The install that made a store is recorded, and a store of another MuJoCo is not extended."""

from __future__ import annotations

import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest
import zarr
from tests.data.test_store import tiny_config

from latentim.data.collect import collect
from latentim.data.store import InteractionStore, open_interactions
from latentim.errors import DataError
from latentim.versions import DECIDING_LIBRARIES, PROVENANCE_KEY, library_versions


def test_versions_are_those_installed() -> None:
    versions = library_versions()
    assert set(versions) == set(DECIDING_LIBRARIES)
    assert versions["mujoco"] == mujoco.__version__
    assert versions["numpy"] == np.__version__


def test_two_collections_in_one_environment_are_bit_identical(tmp_path: Path) -> None:
    a = collect(tiny_config(n_per=1, chunk=3), tmp_path / "a.zarr", n_jobs=1, progress=False)
    b = collect(tiny_config(n_per=1, chunk=3), tmp_path / "b.zarr", n_jobs=1, progress=False)
    sa, sb = InteractionStore.open(a), InteractionStore.open(b)
    assert sa.attrs[PROVENANCE_KEY] == library_versions()
    assert sa.attrs["content_hash"] == sb.attrs["content_hash"]
    da, db = open_interactions(a), open_interactions(b)
    assert np.asarray(da.depth[:]).tobytes() == np.asarray(db.depth[:]).tobytes()
    assert da.effect.tobytes() == db.effect.tobytes()


def test_resume_under_another_mujoco_is_refused_unless_allowed(tmp_path: Path) -> None:
    cfg = tiny_config(n_per=1, chunk=3)
    full = collect(cfg, tmp_path / "full.zarr", n_jobs=1, progress=False)
    partial = tmp_path / "partial.zarr"
    shutil.copytree(full, partial)
    group = zarr.open_group(str(partial), mode="r+")
    done = np.asarray(group["done"][:])
    done[-1] = False  # one chunk left to do
    group["done"][:] = done
    group.attrs[PROVENANCE_KEY] = {**library_versions(), "mujoco": "3.2.0"}
    ours = mujoco.__version__
    with pytest.raises(DataError, match=rf"MuJoCo 3\.2\.0, this install has MuJoCo {ours}"):
        collect(cfg, partial, n_jobs=1, progress=False)
    assert not np.asarray(zarr.open_group(str(partial))["done"][:])[-1], "nothing written"
    collect(cfg, partial, n_jobs=1, progress=False, allow_version_mismatch=True)
    assert InteractionStore.open(partial).complete
