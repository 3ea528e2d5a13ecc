"""The interaction data set on disk: a Zarr v3 store, written in chunks, crash-safe.

Layout (one array per column of ``latentim.contract.INTERACTION_FIELDS``, chunked along N
by ``chunk_size`` interactions)::

    depth          [N, H, W] uint16  millimetres, blosc/zstd (read back as float32 metres)
    object_type    [N]       int8    index into OBJECT_NAMES
    object_params  [N, 3]    float32 (radius, height, yaw) [m, m, rad]
    action         [N, 5]    float32 (r_path, phi_path, one-hot closed / half-open / open)
    effect         [N, 5]    float32 (dx, dy, dz, sin dphi_z, cos dphi_z)
    flags          [N]       uint8   FLAG_* bits
    index          [N]       int64   interaction index (seed, index -> parameters)
    done           [n_chunks] bool   set after a chunk's data: resume skips these

Root attributes: ``schema`` (``contract.DATASET_SCHEMA``), ``config`` (the full config
that made it), ``code_version``, ``libraries`` (the versions that decide the numbers, see
``latentim.versions``), ``seed``, ``n``, ``chunk_size``, ``image_size``; once complete,
the content hash and chunk digests of :mod:`latentim.data.integrity`, which reading checks.

A ``kill -9`` loses at most the chunks in flight: every chunk is its own file, and a
chunk counts only once its ``done`` flag, written after its data, is on disk.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import zarr
from zarr.codecs import BloscCodec

from latentim.atomic import staged_folder
from latentim.contract import DATASET_SCHEMA, INTERACTION_FIELDS
from latentim.data.integrity import CONTENT_HASH_KEY, chunk_digest, hashes, recorded_digests
from latentim.data.interactions import Interactions
from latentim.errors import DataError
from latentim.versions import PROVENANCE_KEY, code_version, library_versions

if TYPE_CHECKING:
    from latentim.config import LatentIMConfig

_ZARR_PARTIAL = re.compile(r"\.[0-9a-f]{32}\.partial$")  # zarr's atomic-write temporaries
DEPTH_SCALE = 1000.0  # stored uint16 millimetres per metre
# How each column of INTERACTION_FIELDS but depth is stored: name -> (dtype, shape after N).
# Depth is laid out apart: uint16 millimetres, its shape that of the image.
FIELDS: dict[str, tuple[str, tuple[int, ...]]] = {
    "object_type": ("int8", ()),
    "object_params": ("float32", (3,)),
    "action": ("float32", (5,)),
    "effect": ("float32", (5,)),
    "flags": ("uint8", ()),
    "index": ("int64", ()),
}
if ("depth", *FIELDS) != INTERACTION_FIELDS:  # the store's columns are the contract's
    raise ImportError("data.store's FIELDS differ from contract.INTERACTION_FIELDS")


@dataclass(frozen=True)
class Chunk:
    """The interactions ``start .. start + len(rows)``: one chunk of the store."""

    start: int
    rows: Interactions  # depth as float32 metres
    # MuJoCo's warnings while simulating it (not stored: the flags record the outcome)
    warnings: tuple[str, ...] = ()


def _chunk_key(array: zarr.Array, c: int) -> str:
    """The key (path in the array's folder) of chunk ``c`` along the first axis."""
    encoding: Any = getattr(array.metadata, "chunk_key_encoding", None)
    index = (c,) + (0,) * (array.ndim - 1)
    return str(encoding.encode_chunk_key(index)) if encoding else ".".join(map(str, index))


class DepthArray:
    """Lazy view of the stored depth: slices read only their chunks, as float32 metres.

    Supports ``len``, ``shape``, integer, slice, integer-array and bool-mask indexing
    along the first axis (e.g. ``depth[i:i + 256]`` to iterate in batches).
    """

    def __init__(
        self,
        array: zarr.Array,
        rows: np.ndarray | None = None,
        where: str = "depth",
        digests: list[str] | None = None,
    ) -> None:
        self._array = array
        self._rows = rows
        self._where = where  # names the store in a read error
        self._digests = digests  # per-chunk digests recorded at collection, checked on read

    @property
    def shape(self) -> tuple[int, ...]:
        n = self._array.shape[0] if self._rows is None else len(self._rows)
        return (n, *self._array.shape[1:])

    dtype = np.dtype("float32")

    def __len__(self) -> int:
        return self.shape[0]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        out = self[:]
        return out if dtype is None else out.astype(dtype)

    def __getitem__(self, key: Any) -> np.ndarray:
        rest: tuple[Any, ...] = ()
        if isinstance(key, tuple):
            key, rest = key[0], key[1:]
        scalar = isinstance(key, int | np.integer)
        if self._rows is None and isinstance(key, slice):
            start, stop, _ = key.indices(self._array.shape[0])
            raw = self._checked(lambda: np.asarray(self._array[key]), start, stop)
            self._verify(key, raw)
        elif self._rows is None and isinstance(key, int | np.integer):
            i = int(key) % max(self._array.shape[0], 1)
            raw = self._checked(lambda: np.asarray(self._array[int(key)]), i, i + 1)
        else:
            rows = (
                np.arange(len(self))[key]
                if isinstance(key, slice | int | np.integer)
                else np.asarray(key)
            )
            if rows.dtype == bool:
                rows = np.flatnonzero(rows)
            rows = np.atleast_1d(rows).astype(np.int64)
            if self._rows is not None:
                rows = self._rows[rows]
            lo, hi = (int(rows.min()), int(rows.max()) + 1) if len(rows) else (0, 0)
            raw = self._checked(lambda: self._read_rows(rows), lo, hi)
            raw = raw[0] if scalar else raw
        out = raw.astype(np.float32) / np.float32(DEPTH_SCALE)
        if rest:
            out = out[rest] if scalar else out[(slice(None), *rest)]
        return out

    def _verify(self, key: slice, raw: np.ndarray) -> None:
        """Compare every whole chunk a slice read covers with its recorded digest."""
        if self._digests is None:
            return
        start, stop, step = key.indices(self._array.shape[0])
        if step != 1:
            return
        size = int(self._array.chunks[0])
        n = self._array.shape[0]
        for c in range(-(-start // size), stop // size + 1):
            lo, hi = c * size, min((c + 1) * size, n)
            if lo < start or hi > stop or lo >= hi or c >= len(self._digests):
                continue
            if chunk_digest(raw[lo - start : hi - start]) != self._digests[c]:
                raise DataError(
                    f"{self._where}: array 'depth' chunk {c} (interactions {lo}..{hi - 1}): "
                    "content differs from the digest recorded when the collection finished; "
                    "run `latentim data check` on it"
                )

    def _checked(self, read: Any, lo: int, hi: int) -> np.ndarray:
        """``read()``; on a decoding error, find the chunk among rows lo..hi and name it."""
        try:
            return np.asarray(read())
        except Exception as err:  # blosc, zstd, a short file: the codecs raise many types
            size = int(self._array.chunks[0])
            for c in range(lo // size, max(-(-hi // size), lo // size + 1)):
                try:
                    self._array[c * size : (c + 1) * size]
                except Exception:
                    key = _chunk_key(self._array, c)
                    last = min((c + 1) * size, self._array.shape[0]) - 1
                    raise DataError(
                        f"{self._where}: array 'depth' chunk {c} (interactions {c * size}.."
                        f"{last}), file depth/{key}: cannot be decoded ({type(err).__name__})"
                    ) from None
            raise DataError(
                f"{self._where}: array 'depth' cannot be read ({type(err).__name__}: {err}); "
                "run `latentim data check` on it to find the chunk"
            ) from None

    def _read_rows(self, rows: np.ndarray) -> np.ndarray:
        if len(rows) == 0:
            return np.zeros((0, *self._array.shape[1:]), dtype=np.uint16)
        order = np.argsort(rows, kind="stable")
        sorted_rows = rows[order]
        lo, hi = int(sorted_rows[0]), int(sorted_rows[-1]) + 1
        if hi - lo <= 4 * len(rows):  # dense enough: one contiguous read
            block = np.asarray(self._array[lo:hi])
            picked = block[sorted_rows - lo]
        else:
            picked = np.asarray(self._array.oindex[sorted_rows])
        out = np.empty_like(picked)
        out[order] = picked
        return out


class InteractionStore:
    """Open or create the Zarr store of one data set; the only code that touches its files."""

    def __init__(self, path: str | Path, group: zarr.Group) -> None:
        self.path = Path(path)
        self.group = group

    # -- creation and opening ----------------------------------------------------------------
    @classmethod
    def create(
        cls,
        path: str | Path,
        *,
        n: int,
        chunk_size: int,
        image_size: int,
        seed: int,
        config: dict[str, Any],
    ) -> InteractionStore:
        """A new empty store (the path must not exist).

        Built in ``.NAME.creating-PID`` beside ``path`` and renamed into place when whole,
        so a kill at any moment leaves either no store or a complete empty one (zarr
        writes its attributes one key at a time).
        """
        path = Path(path)
        if path.exists():
            raise DataError(
                f"{path} already exists; resume it with the same config or choose another --out"
            )
        with staged_folder(path, tag="creating") as staging:
            cls._build(staging, n, chunk_size, image_size, seed, config)
        return cls(path, zarr.open_group(str(path), mode="r+"))

    @staticmethod
    def _build(
        path: Path, n: int, chunk_size: int, image_size: int, seed: int, config: dict[str, Any]
    ) -> None:
        group = zarr.open_group(str(path), mode="w-", zarr_format=3)
        compressor = BloscCodec(cname="zstd", clevel=5, shuffle="bitshuffle")
        group.create_array(
            "depth",
            shape=(n, image_size, image_size),
            chunks=(chunk_size, image_size, image_size),
            dtype="uint16",
            compressors=compressor,
            fill_value=0,
        )
        for name, (dtype, tail) in FIELDS.items():
            group.create_array(
                name, shape=(n, *tail), chunks=(chunk_size, *tail), dtype=dtype, fill_value=0
            )
        n_chunks = -(-n // chunk_size)
        group.create_array("done", shape=(n_chunks,), chunks=(1,), dtype="bool", fill_value=False)
        # attributes last: a store without them is an unfinished creation, refused on open
        group.attrs.update(
            {
                "schema": DATASET_SCHEMA,
                "n": n,
                "chunk_size": chunk_size,
                "image_size": image_size,
                "seed": seed,
                "config": config,
                "code_version": code_version(),
                PROVENANCE_KEY: library_versions(),
                "depth_scale": DEPTH_SCALE,
            }
        )

    @classmethod
    def open(cls, path: str | Path, mode: str = "r") -> InteractionStore:
        """Open an existing store and verify its schema, arrays and shapes."""
        path = Path(path)
        if not path.exists():
            raise DataError(
                f"data set {path} does not exist; make it with `latentim collect --out {path}`"
            )
        try:
            group = zarr.open_group(str(path), mode=mode)  # type: ignore[arg-type]
        except Exception as err:  # zarr raises several types for a foreign folder
            meta = path / "zarr.json"
            if not meta.exists() and (path / "depth" / "zarr.json").is_file():
                raise DataError(
                    f"{meta}: missing (a latentim store's root metadata); the store is corrupted"
                ) from None
            if meta.is_file():
                raise DataError(
                    f"{meta}: the store's metadata cannot be read ({err.__class__.__name__}); "
                    "the store is corrupted"
                ) from None
            raise DataError(
                f"{path} is not a Zarr store ({err.__class__.__name__}: {err})"
            ) from None
        store = cls(path, group)
        try:
            store.verify_layout()
        except DataError:
            raise
        except Exception as err:  # a damaged zarr.json of an array, a foreign node
            raise DataError(
                f"{path}: the store's metadata cannot be read ({type(err).__name__}: {err}); "
                "the store is corrupted"
            ) from None
        return store

    def verify_layout(self) -> None:
        """Raise DataError naming the first thing that is not as this schema writes it."""
        attrs: dict[str, Any] = dict(self.group.attrs)
        if not isinstance(attrs.get("config", {}), dict):
            raise DataError(
                f"{self.path / 'zarr.json'}: root attribute 'config' is a "
                f"{type(attrs['config']).__name__}, not a mapping; the store is corrupted"
            )
        if "schema" not in attrs and {"depth", "done"} <= set(self.group.array_keys()):
            raise DataError(
                f"{self.path / 'zarr.json'}: a latentim store whose creation was interrupted "
                "(no schema attribute); nothing was collected into it: delete it and rerun"
            )
        if attrs.get("schema") != DATASET_SCHEMA:
            raise DataError(
                f"{self.path / 'zarr.json'}: not a latentim table-top data set (schema is "
                f"{attrs.get('schema')!r}, expected {DATASET_SCHEMA!r})"
            )
        for key in ("n", "chunk_size", "image_size", "seed", "config"):
            if key not in attrs:
                raise DataError(
                    f"{self.path / 'zarr.json'}: root attribute {key!r} is missing; the store "
                    "is corrupted"
                )
        self._verify_stored_config(attrs)
        sizes = [attrs["n"], attrs["image_size"], attrs["chunk_size"]]
        if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in sizes):
            raise DataError(
                f"{self.path / 'zarr.json'}: root attributes n / image_size / chunk_size must be "
                f"positive integers, found {sizes}; the store is corrupted"
            )
        n, size, chunk = (int(v) for v in sizes)
        expected: dict[str, tuple[tuple[int, ...], str]] = {
            "depth": ((n, size, size), "uint16"),
            "done": ((-(-n // chunk),), "bool"),
        }
        expected.update({k: ((n, *tail), dtype) for k, (dtype, tail) in FIELDS.items()})
        for name, (shape, dtype) in expected.items():
            meta = self.path / name / "zarr.json"
            if not meta.is_file():
                raise DataError(
                    f"{self.path}: array {name!r} is missing ({meta} not found); "
                    "the store is corrupted"
                )
            try:
                arr = self.array(name)
            except DataError:
                raise
            except Exception as err:
                raise DataError(
                    f"{meta}: the metadata of array {name!r} cannot be read "
                    f"({type(err).__name__}); the store is corrupted"
                ) from None
            if tuple(arr.shape) != shape or str(arr.dtype) != dtype:
                raise DataError(
                    f"{meta}: array {name!r} has shape {tuple(arr.shape)} dtype {arr.dtype}, "
                    f"expected {shape} {dtype}; the store is corrupted"
                )
            chunks = tuple(arr.chunks)
            if chunks[0] != (1 if name == "done" else chunk) or chunks[1:] != shape[1:]:
                raise DataError(
                    f"{meta}: array {name!r} has chunks {chunks}, expected one chunk per "
                    f"{chunk} interactions; the store is corrupted"
                )

    def _verify_stored_config(self, attrs: dict[str, Any]) -> None:
        """The world part of the stored config (seed, tabletop) must be a valid config, and
        the recorded library versions a mapping: every reader relies on their types."""
        from latentim.config import ConfigError, load_config_dict

        meta = self.path / "zarr.json"
        stored = attrs["config"]
        world = {k: stored[k] for k in ("seed", "tabletop") if k in stored}
        try:
            cfg = load_config_dict(world, source="config")
        except ConfigError as err:
            raise DataError(f"{meta}: the stored {err}; the store is corrupted") from None
        missing = [k for k in ("seed", "tabletop") if k not in stored]
        if missing:
            raise DataError(
                f"{meta}: the stored config lacks {', '.join(missing)}; the store is corrupted"
            )
        tt = cfg.tabletop
        for key, value in (
            ("seed", cfg.seed),
            ("n", tt.n_interactions),
            ("chunk_size", tt.collection.chunk_size),
            ("image_size", tt.camera.image_size),
        ):
            if attrs[key] != value:
                raise DataError(
                    f"{meta}: root attribute {key!r} = {attrs[key]!r} disagrees with the "
                    f"stored config ({value!r}); the store is corrupted"
                )
        libraries = attrs.get(PROVENANCE_KEY)
        if libraries is not None and not (
            isinstance(libraries, dict) and all(isinstance(v, str) for v in libraries.values())
        ):
            raise DataError(
                f"{meta}: root attribute {PROVENANCE_KEY!r} is not a mapping of versions; "
                "the store is corrupted"
            )

    # -- properties ---------------------------------------------------------------------------
    def array(self, name: str) -> zarr.Array:
        """One of the store's arrays (DataError if that name is a group or missing)."""
        node = self.group.get(name)
        if not isinstance(node, zarr.Array):
            raise DataError(f"{self.path}: array {name!r} is missing; the store is corrupted")
        return node

    @property
    def attrs(self) -> dict[str, Any]:
        return dict(self.group.attrs)  # JSON values; callers know each key's type

    @property
    def n(self) -> int:
        return int(self.attrs["n"])

    @property
    def chunk_size(self) -> int:
        return int(self.attrs["chunk_size"])

    @property
    def n_chunks(self) -> int:
        return int(self.array("done").shape[0])

    def chunk_bounds(self, c: int) -> tuple[int, int]:
        start = c * self.chunk_size
        return start, min(start + self.chunk_size, self.n)

    def done(self) -> np.ndarray:
        """[n_chunks] bool: which chunks are completely written."""
        return np.asarray(self.read("done", 0, self.n_chunks), dtype=bool)

    # -- integrity ---------------------------------------------------------------------------
    def chunk_file(self, name: str, c: int) -> Path:
        """The file of chunk ``c`` of array ``name`` (zarr's chunk key encoding)."""
        return self.path / name / _chunk_key(self.array(name), c)

    def _rows_of_chunk(self, name: str, c: int) -> tuple[int, int]:
        return (c, c + 1) if name == "done" else self.chunk_bounds(c)

    def read_chunk(self, name: str, c: int) -> np.ndarray:
        """Chunk ``c`` of array ``name``, decoded; DataError naming array, chunk and file."""
        lo, hi = self._rows_of_chunk(name, c)
        try:
            return np.asarray(self.array(name)[lo:hi])
        except Exception as err:  # blosc, zstd, a short file: the codecs raise many types
            rel = self.chunk_file(name, c).relative_to(self.path)
            rows = f"chunk {c}" if name == "done" else f"chunk {c} (interactions {lo}..{hi - 1})"
            raise DataError(
                f"{self.path}: array {name!r} {rows}, file {rel}: cannot be decoded "
                f"({type(err).__name__}: {' '.join(str(err).split())[:120]})"
            ) from None

    def read(self, name: str, lo: int, hi: int) -> np.ndarray:
        """Rows ``lo:hi`` of array ``name``; a chunk that cannot be decoded is named."""
        try:
            return np.asarray(self.array(name)[lo:hi])
        except DataError:
            raise
        except Exception:
            per = 1 if name == "done" else self.chunk_size
            for c in range(lo // per, -(-hi // per)):
                self.read_chunk(name, c)  # raises, naming the chunk
            raise DataError(
                f"{self.path}: array {name!r} rows {lo}..{hi - 1} cannot be read"
            ) from None

    def refuse_lost_done(self, done: np.ndarray) -> None:
        """A finished collection (its content hash is recorded) whose done flags say
        otherwise lost a ``done`` chunk: name it, rather than call the store unfinished."""
        if done.all() or CONTENT_HASH_KEY not in self.attrs:
            return
        c = int(np.flatnonzero(~done)[0])
        rel = self.chunk_file("done", c).relative_to(self.path)
        raise DataError(
            f"{self.path}: array 'done' chunk {c}, file {rel}: "
            "says not done, but the collection had finished (its content hash is recorded); "
            "the store is damaged: rerun the same `latentim collect` to repair it"
        )

    def remove_partial_writes(self) -> int:
        """Delete zarr's ``*.<uuid>.partial`` files that a kill left (call with the lock
        held: a live writer's are in flight); returns how many."""
        leftovers = [p for p in self.path.rglob("*.partial") if _ZARR_PARTIAL.search(p.name)]
        for p in leftovers:
            p.unlink(missing_ok=True)
        return len(leftovers)

    def mark_not_done(self, chunks: list[int]) -> None:
        for c in chunks:
            self.array("done")[c] = False

    def missing_chunks(self) -> list[str]:
        """Chunk files that are absent although their chunk is done and cannot be all zeros.

        Zarr does not write a chunk equal to its fill value (0) and reads a missing one as
        zeros, so a deleted chunk reads back silently: depth (> 0 m), action (one-hot),
        effect (cos of the rotation), object_params (sizes > 0) and index (0..N-1) are
        never all zero; flags and object_type can be, so only their digest can tell.
        """
        return [line for _c, line in self.missing_chunk_files(self.done())]

    def missing_chunk_files(self, done: np.ndarray) -> list[tuple[int, str]]:
        """(chunk, why) for each chunk file :meth:`missing_chunks` looks for among ``done``."""
        out = []
        for name in ("depth", "action", "effect", "object_params", "index"):
            for c in map(int, np.flatnonzero(done)):
                if name == "index" and self.chunk_bounds(c) == (0, 1):
                    continue  # the single interaction 0 has index 0, the fill value
                f = self.chunk_file(name, c)
                if not f.is_file():
                    lo, hi = self.chunk_bounds(c)
                    out.append((c, f"array {name!r} chunk {c} (interactions {lo}..{hi - 1}), "
                                   f"file {f.relative_to(self.path)}: missing although the "
                                   "chunk is done"))  # fmt: skip
        return out

    @property
    def complete(self) -> bool:
        return bool(self.done().all())

    # -- writing ------------------------------------------------------------------------------
    def write_chunk(self, chunk: Chunk) -> None:
        """Write one chunk's arrays, then mark it done (the order makes it crash-safe)."""
        start = chunk.start
        if start % self.chunk_size:
            raise ValueError(
                f"chunk start {start} is not a multiple of chunk_size {self.chunk_size}"
            )
        stop = start + len(chunk.rows)
        if stop > self.n:
            raise ValueError(f"chunk [{start}, {stop}) exceeds the store's {self.n} interactions")
        rows = chunk.rows
        for name, arr in (
            ("effect", rows.effect),
            ("action", rows.action),
            ("object_params", rows.object_params),
        ):
            if not np.isfinite(arr).all():
                raise DataError(
                    f"refusing to store NaN/inf in {name} of interactions {start}..{stop - 1}"
                )
        if not np.isfinite(rows.depth).all():
            raise DataError(
                f"refusing to store NaN/inf in depth of interactions {start}..{stop - 1}"
            )
        mm = np.clip(np.rint(rows.depth * DEPTH_SCALE), 0, np.iinfo(np.uint16).max).astype(
            np.uint16
        )
        self.array("depth")[start:stop] = mm
        for name, (dtype, _tail) in FIELDS.items():
            self.array(name)[start:stop] = getattr(rows, name).astype(dtype)
        self.array("done")[start // self.chunk_size] = True

    def set_attr(self, key: str, value: Any) -> None:
        self.group.attrs[key] = value

    def set_attrs(self, values: dict[str, Any]) -> None:
        self.group.attrs.update(values)

    # -- reading ------------------------------------------------------------------------------
    def interactions(self, only_valid: bool = False, allow_partial: bool = False) -> Interactions:
        """The data set as :class:`Interactions`; depth stays lazy (see :class:`DepthArray`)."""
        done = self.done()
        self.refuse_lost_done(done)
        if not done.all() and not allow_partial:
            raise DataError(
                f"{self.path}: collection incomplete ({int(done.sum())} of {len(done)} chunks); "
                "rerun the same `latentim collect` command to resume it"
            )
        rows = np.concatenate(
            [np.arange(*self.chunk_bounds(int(c))) for c in np.flatnonzero(done)]
            or [np.zeros(0, dtype=np.int64)]
        ).astype(np.int64)
        missing = self.missing_chunks()
        if missing:
            raise DataError(f"{self.path}: {missing[0]}; run `latentim data check` on it")
        columns = {name: self.read(name, 0, self.n) for name in FIELDS}
        digests = recorded_digests(self)
        if digests is not None:  # cheap for these small arrays; depth is checked as read
            for name in FIELDS:
                for c in np.flatnonzero(done):
                    lo, hi = self.chunk_bounds(int(c))
                    if chunk_digest(columns[name][lo:hi]) != digests[name][c]:
                        raise DataError(
                            f"{self.path}: array {name!r} chunk {c} (interactions {lo}..{hi - 1}), "
                            f"file {self.chunk_file(name, int(c)).relative_to(self.path)}: content "
                            "differs from the digest recorded when the collection finished"
                        )
        keep = rows
        if only_valid:
            keep = rows[columns["flags"][rows] == 0]
        full = len(keep) == self.n
        depth = DepthArray(
            self.array("depth"),
            None if full else keep,
            where=str(self.path),
            digests=None if digests is None else digests["depth"],
        )
        return Interactions(depth=depth, **{name: columns[name][keep] for name in FIELDS})


def open_interactions(
    path: str | Path, only_valid: bool = False, allow_partial: bool = False
) -> Interactions:
    """Load a collected data set. ``depth`` is lazy: slicing it reads float32 metres.

    ``only_valid`` drops flagged interactions (IK failed, left the table, unstable).
    An unfinished collection is refused unless ``allow_partial``.
    """
    return InteractionStore.open(path).interactions(
        only_valid=only_valid, allow_partial=allow_partial
    )


def world_config(path: str | Path) -> LatentIMConfig:
    """The config of the world that made the data set at ``path``: its seed and tabletop
    sections only (later stages' sections may have changed since)."""
    from latentim.config import load_config_dict

    stored = InteractionStore.open(path).attrs["config"]
    world = {"seed": stored.get("seed", 0), "tabletop": stored.get("tabletop", {})}
    return load_config_dict(world, source=f"{path} (stored config)")


def dataset_hash(path: str | Path) -> str:
    """Stable hash of a data set's content (for model provenance).

    Computed from the decoded arrays, so it does not depend on compression; cached in
    the root attribute ``content_hash`` once the collection is complete.
    """
    store = InteractionStore.open(path)
    cached = store.attrs.get(CONTENT_HASH_KEY)
    if isinstance(cached, str) and store.complete:
        return cached
    return hashes(store)[0]
