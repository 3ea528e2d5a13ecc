"""The corruption battery: every file of a store, a models folder, an experiment folder and
an IAC run is deleted, truncated or overwritten with garbage; every command that reads it
is run; it must exit non-zero with one line naming the file, or recover. Never a
traceback, never an "ok" over damaged data.

The default suite runs a deterministic sample of (file, damage) pairs; the exhaustive
battery is slow-marked (``pytest -m slow tests/robustness/test_corruption.py``) and
prints its counts.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import zlib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from .conftest import Artefacts, Outcome, run_cli

DAMAGES = ("delete", "truncate", "garbage")


def damage(path: Path, how: str) -> None:
    """Delete, halve, or overwrite with seeded garbage of the same length."""
    if how == "delete":
        path.unlink()
        return
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
        return
    seed = zlib.crc32(path.name.encode())
    garbage = np.random.default_rng(seed).integers(0, 256, max(len(data), 16), dtype=np.uint8)
    path.write_bytes(garbage.tobytes())


def files_of(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())


# ----------------------------------------------------------------------------- what is equal


def store_content(store: Path) -> str | None:
    """Digest of a store's decoded arrays and config, or None if it cannot be read."""
    import zarr

    try:
        g = zarr.open_group(str(store), mode="r")
        h = hashlib.sha256(json.dumps(dict(g.attrs).get("config"), sort_keys=True).encode())
        for name in ("depth", "object_type", "object_params", "action", "effect", "flags",
                     "index", "done"):  # fmt: skip
            h.update(np.ascontiguousarray(np.asarray(g[name][:])).tobytes())
        return h.hexdigest()
    except Exception:
        return None


def tables(folder: Path, names: tuple[str, ...]) -> str | None:
    """Digest of the Parquet tables ``names`` of a folder (None if one cannot be read)."""
    h = hashlib.sha256()
    try:
        for name in names:
            frame = pd.read_parquet(folder / f"{name}.parquet")
            h.update(pd.util.hash_pandas_object(frame, index=False).to_numpy().tobytes())
    except Exception:
        return None
    return h.hexdigest()


def file_bytes(paths: list[Path]) -> str | None:
    h = hashlib.sha256()
    for p in paths:
        if not p.is_file():
            return None
        h.update(p.read_bytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------- commands


@dataclass(frozen=True)
class Reader:
    """A command that reads files of an artefact, and what "recovered" means for it."""

    name: str
    reads: Callable[[str], bool]  # does it read this file (relative path)?
    args: Callable[[Artefacts, Path, Path], list[str]]  # (artefacts, damaged copy, scratch)
    recovered: Callable[[Artefacts, Path, Path], bool]  # after exit 0: was it right to?


EXP_TABLES = ("runs", "steps", "probes", "regions")


def _same_store(a: Artefacts, copy: Path, _scratch: Path) -> bool:
    return store_content(copy) == store_content(a.store)


def _same_experiment(a: Artefacts, out: Path) -> bool:
    return tables(out, EXP_TABLES) == tables(a.experiment, EXP_TABLES)


def _iac_runs_equal(a: Artefacts, copy: Path, _s: Path) -> bool:
    runs = sorted((a.iac / "runs").glob("*.json"))
    return file_bytes([copy / "runs" / p.name for p in runs]) == file_bytes(runs)


READERS: dict[str, list[Reader]] = {
    "store": [
        Reader("data check", lambda f: True, lambda a, c, s: ["data", "check", str(c)],
               _same_store),
        Reader("collect (resume)", lambda f: True, lambda a, c, s: a.collect_args(c),
               _same_store),
        Reader("fit", lambda f: True, lambda a, c, s: a.fit_args(c, s / "models"),
               _same_store),
        Reader("show --data", lambda f: f == "zarr.json",
               lambda a, c, s: ["show", "--data", str(c), "--out", str(s / "x.png")],
               _same_store),
    ],
    "models": [
        Reader("explore", lambda f: f in ("exploration_inputs.npz", "regions.parquet",
                                          "routing.npz"),
               lambda a, c, s: a.explore_args(c, s / "exp"),
               lambda a, c, s: _same_experiment(a, s / "exp")),
        Reader("fit (again, same folder)", lambda f: True,
               lambda a, c, s: a.fit_args(a.store, c),
               lambda a, c, s: (c / "manifest.json").is_file()),
    ],
    "experiment": [
        Reader("report", lambda f: f.split("/")[0] in {f"{t}.parquet" for t in EXP_TABLES}
               | {"experiment.yaml"},
               lambda a, c, s: ["report", str(c), "--out", str(s / "report"), "--dpi", "50"],
               lambda a, c, s: tables(c, EXP_TABLES) == tables(a.experiment, EXP_TABLES)),
        Reader("explore (resume)", lambda f: not f.startswith("."),
               lambda a, c, s: a.explore_args(a.models, c),
               lambda a, c, s: _same_experiment(a, c)),
    ],
    "iac": [
        Reader("iac (resume)", lambda f: f.startswith("runs/"), lambda a, c, s: a.iac_args(c),
               _iac_runs_equal),
    ],
}  # fmt: skip


def artefact_root(a: Artefacts, kind: str) -> Path:
    return {"store": a.store, "models": a.models, "experiment": a.experiment, "iac": a.iac}[kind]


@dataclass
class Probe:
    kind: str
    file: str
    how: str
    reader: str
    verdict: str  # refused (one line naming the file) / recovered / FAIL: ...
    detail: str = ""


def _names_file(line: str, rel: str, copy: Path) -> bool:
    path = copy / rel
    return rel in line or str(path) in line or (path.name in line and path.parent.name in line)


def classify(result: Outcome, rel: str, copy: Path, ok: Callable[[], bool]) -> tuple[str, str]:
    if result.exception is not None:
        return "FAIL: traceback", repr(result.exception)[:300]
    if "Traceback" in result.err or "internal error" in result.err:
        return "FAIL: traceback", result.err[-300:]
    if result.code == 0:
        return ("recovered", "") if ok() else ("FAIL: silent ok", result.out[-200:])
    lines = [ln for ln in result.err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith(("error:", "problem:"))]
    if not errors:
        return "FAIL: no error line", result.err[-300:]
    if any(ln.startswith("error:") for ln in errors) and len(errors) > 1:
        return "FAIL: several lines", result.err[-300:]
    if not any(_names_file(ln, rel, copy) for ln in errors):
        return "FAIL: file not named", errors[0][:300]
    if "ok:" in result.out:
        return "FAIL: ok printed", result.out[-200:]
    return "refused", errors[0][:200]


def run_probe(a: Artefacts, kind: str, rel: str, how: str, scratch: Path) -> list[Probe]:
    probes = []
    for reader in READERS[kind]:
        if not reader.reads(rel):
            continue
        work = scratch / f"{len(probes)}"
        work.mkdir(parents=True)
        copy = work / artefact_root(a, kind).name
        shutil.copytree(artefact_root(a, kind), copy)
        damage(copy / rel, how)
        result = run_cli(reader.args(a, copy, work))
        recovered = reader.recovered(a, copy, work) if result.code == 0 else False
        verdict, detail = classify(result, rel, copy, lambda r=recovered: r)
        probes.append(Probe(kind, rel, how, reader.name, verdict, detail))
        shutil.rmtree(work, ignore_errors=True)
    return probes


def all_cases(a: Artefacts) -> list[tuple[str, str, str]]:
    cases = []
    for kind in READERS:
        for rel in files_of(artefact_root(a, kind)):
            cases += [(kind, rel, how) for how in DAMAGES]
    return cases


def sample(cases: list[tuple[str, str, str]], per_kind: int) -> list[tuple[str, str, str]]:
    """A deterministic spread: for each artefact, every k-th (file, damage) pair."""
    out = []
    for kind in READERS:
        mine = [c for c in cases if c[0] == kind]
        step = max(1, len(mine) // per_kind)
        out += mine[step // 2 :: step][:per_kind]
    return out


def _summary(probes: list[Probe]) -> str:
    counts = Counter(p.verdict for p in probes)
    lines = [f"{len(probes)} probes: " + ", ".join(f"{v} {n}" for v, n in sorted(counts.items()))]
    lines += [
        f"  {p.verdict}: {p.kind} {p.file} ({p.how}) / {p.reader}: {p.detail}"
        for p in probes
        if p.verdict.startswith("FAIL")
    ]
    return "\n".join(lines)


def test_the_sample_covers_every_artefact_and_damage(artefacts: Artefacts) -> None:
    chosen = sample(all_cases(artefacts), per_kind=4)
    assert {c[0] for c in chosen} == set(READERS)
    assert {c[2] for c in chosen} == set(DAMAGES)


@pytest.mark.parametrize("index", range(16))
def test_a_damaged_file_is_refused_naming_it_or_recovered(
    artefacts: Artefacts, tmp_path: Path, index: int
) -> None:
    kind, rel, how = sample(all_cases(artefacts), per_kind=4)[index]
    probes = run_probe(artefacts, kind, rel, how, tmp_path)
    failed = [p for p in probes if p.verdict.startswith("FAIL")]
    assert not failed, _summary(probes)


@pytest.mark.slow
def test_the_whole_battery(artefacts: Artefacts, tmp_path: Path) -> None:
    probes: list[Probe] = []
    for i, (kind, rel, how) in enumerate(all_cases(artefacts)):
        probes += run_probe(artefacts, kind, rel, how, tmp_path / str(i))
    print("\n" + _summary(probes))
    assert not [p for p in probes if p.verdict.startswith("FAIL")], _summary(probes)


# ----------------------------------------------------------------------------- well-formed lies
# Files that parse but hold the wrong thing: a value of the wrong type, a key removed.

WRONG = [None, "x", [1], {"a": 1}, -1, 1e300, True]


def _store_readers(a: Artefacts, copy: Path, scratch: Path) -> list[list[str]]:
    return [
        ["data", "check", str(copy)],
        ["show", "--data", str(copy), "--out", str(scratch / "x.png")],
        a.collect_args(copy),
    ]


STORE_KEYS = ["schema", "n", "chunk_size", "image_size", "seed", "config", "libraries",
              "content_hash", "chunk_hashes", "config.tabletop", "config.seed",
              "config.tabletop.path", "config.tabletop.camera.max_depth"]  # fmt: skip


def _set(node: dict, dotted: str, value: object) -> None:
    *parents, leaf = dotted.split(".")
    for part in parents:
        node = node[part]
    node[leaf] = value


def _some(i: int, everything: bool) -> list[object]:
    """Two of the wrong values (a different two for each key), or all of them."""
    return list(WRONG) if everything else [WRONG[i % len(WRONG)], WRONG[(i + 3) % len(WRONG)]]


@pytest.mark.parametrize(
    "everything", [False, pytest.param(True, marks=pytest.mark.slow)], ids=["sample", "all"]
)
@pytest.mark.parametrize("key", STORE_KEYS)
def test_a_root_attribute_of_the_wrong_type_is_one_line(
    artefacts: Artefacts, tmp_path: Path, key: str, everything: bool
) -> None:
    for i, value in enumerate(_some(STORE_KEYS.index(key), everything)):
        copy = tmp_path / f"s{i}.zarr"
        shutil.copytree(artefacts.store, copy)
        meta = json.loads((copy / "zarr.json").read_text())
        _set(meta["attributes"], key, value)
        (copy / "zarr.json").write_text(json.dumps(meta))
        for args in _store_readers(artefacts, copy, tmp_path):
            result = run_cli(args)
            if result.code == 0:  # e.g. a content hash of the wrong type only data check reads
                optional = key in ("libraries", "content_hash", "chunk_hashes")
                assert args[0] != "data" or (optional and value is None), (
                    f"{key} = {value!r}: data check said ok"
                )  # null: never recorded (a store made before they were), not a lie
                continue
            line = result.one_error_line()
            assert "zarr.json" in line or "content hash" in line, (key, value, line)


def test_an_iac_run_without_its_keys_or_with_wrong_types_is_one_line(
    artefacts: Artefacts, tmp_path: Path
) -> None:
    original = json.loads((artefacts.iac / "runs" / "pe-seed0.json").read_text())
    variants = [("drop", k) for k in original] + [("drop", f"run.{k}") for k in original["run"]]
    variants += [("type", f"run.{k}") for k in original["run"]]
    for i, (how, key) in enumerate(variants):
        copy = tmp_path / f"i{i}"
        shutil.copytree(artefacts.iac, copy)
        payload = json.loads(json.dumps(original))
        *parents, leaf = key.split(".")
        node = payload
        for part in parents:
            node = node[part]
        if how == "drop":
            node.pop(leaf)
        else:
            node[leaf] = {"x": [1]}
        (copy / "runs" / "pe-seed0.json").write_text(json.dumps(payload))
        result = run_cli(artefacts.iac_args(copy))
        assert result.code == 1, (how, key, result.out[-200:])
        assert "pe-seed0.json" in result.one_error_line(), (how, key)


@pytest.mark.parametrize(
    "everything", [False, pytest.param(True, marks=pytest.mark.slow)], ids=["sample", "all"]
)
@pytest.mark.parametrize("key", ["grid", "n_runs", "inputs", "config"])
def test_an_experiment_header_of_the_wrong_shape_is_one_line(
    artefacts: Artefacts, tmp_path: Path, key: str, everything: bool
) -> None:
    import yaml

    for i, value in enumerate(_some(len(key), everything)):
        copy = tmp_path / f"e{i}"
        shutil.copytree(artefacts.experiment, copy)
        header = yaml.safe_load((copy / "experiment.yaml").read_text())
        header[key] = value
        (copy / "experiment.yaml").write_text(yaml.safe_dump(header))
        for args in (artefacts.explore_args(artefacts.models, copy),
                     ["report", str(copy), "--out", str(tmp_path / f"r{i}")]):  # fmt: skip
            result = run_cli(args)
            assert result.code != 0, (key, value, args[0])
            assert "experiment.yaml" in result.one_error_line(), (key, value, args[0])
