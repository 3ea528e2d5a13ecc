"""`data check` verifies what it can and names the array and chunk at fault; --against."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import zarr

from latentim.config import load_config_dict
from latentim.data.check import check_store, compare_stores
from latentim.data.collect import collect

from .conftest import run_cli


def tiny(seed: int = 0, friction: float = 0.8) -> object:
    return load_config_dict(
        {
            "seed": seed,
            "tabletop": {
                "object_model": {"friction": friction},
                "collection": {"n_per_combination": 2, "chunk_size": 6},
            },
        }
    )


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("check") / "s.zarr"
    collect(tiny(), out, n_jobs=1, progress=False)
    return out


def _copy(store: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "s.zarr"
    shutil.copytree(store, copy)
    return copy


def _check(path: Path) -> tuple[int, list[str], str]:
    result = run_cli(["data", "check", str(path)])
    assert result.exception is None and "Traceback" not in result.err
    return result.code, result.err_lines, result.out


def test_a_clean_store_is_ok(store: Path) -> None:
    code, err, out = _check(store)
    assert code == 0 and "ok:" in out and not err


def test_a_deleted_chunk_is_named(store: Path, tmp_path: Path) -> None:
    copy = _copy(store, tmp_path)
    (copy / "object_params" / "c" / "1" / "0").unlink()
    code, err, out = _check(copy)
    assert code == 1 and "ok:" not in out
    assert any("array 'object_params' chunk 1" in e and "object_params/c/1/0" in e for e in err)


def test_two_swapped_depth_chunks_are_named(store: Path, tmp_path: Path) -> None:
    copy = _copy(store, tmp_path)
    a, b = copy / "depth/c/0/0/0", copy / "depth/c/2/0/0"
    data_a, data_b = a.read_bytes(), b.read_bytes()
    a.write_bytes(data_b)
    b.write_bytes(data_a)
    code, err, out = _check(copy)
    assert code == 1 and "ok:" not in out
    named = {e.split("array 'depth' ")[1].split(" (")[0] for e in err if "array 'depth'" in e}
    assert named == {"chunk 0", "chunk 2"}


def test_a_garbage_chunk_is_named_not_a_traceback(store: Path, tmp_path: Path) -> None:
    copy = _copy(store, tmp_path)
    (copy / "depth/c/1/0/0").write_bytes(b"\x00garbage" * 64)
    code, err, _ = _check(copy)
    assert code == 1
    assert len(err) == 1 and "array 'depth' chunk 1 (interactions 6..11)" in err[0]
    assert "cannot be decoded" in err[0]


def test_an_index_out_of_order_and_a_changed_hash_are_found(store: Path, tmp_path: Path) -> None:
    copy = _copy(store, tmp_path)
    g = zarr.open_group(str(copy), mode="r+")
    g["index"][6:12] = np.arange(6, 12)[::-1]
    code, err, _ = _check(copy)
    assert code == 1 and any("array 'index' chunk 1" in e and "6..11" in e for e in err)
    del g.attrs["chunk_hashes"]
    g["index"][6:12] = np.arange(6, 12)
    g["flags"][0] = 4
    report = check_store(copy)
    assert any("content hash differs" in p for p in report.problems)


def test_against_reports_every_field_and_both_summaries(store: Path, tmp_path: Path) -> None:
    same = compare_stores(store, store)
    assert same.identical and {f.field for f in same.fields} >= {"depth", "effect", "index"}
    other = tmp_path / "other.zarr"
    collect(tiny(friction=0.5), other, n_jobs=1, progress=False)
    cmp = compare_stores(store, other)
    by_field = {f.field: f for f in cmp.fields}
    assert not cmp.identical
    assert by_field["effect"].rows_differing > 0 and by_field["effect"].max_abs_diff > 0
    assert by_field["index"].rows_differing == 0 and by_field["depth"].max_abs_diff == 0
    result = run_cli(["data", "check", str(store), "--against", str(other)])
    assert result.code == 1 and "differ: effect" in result.out and "lift A" in result.out
    assert run_cli(["data", "check", str(store), "--against", str(store)]).code == 0
