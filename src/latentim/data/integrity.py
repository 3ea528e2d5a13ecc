"""The data set's integrity: its content hash and chunk digests, computed, recorded, checked.

Two hashes, defined here only:

* :func:`content_hash`: sha256 of the schema, N and every array's decoded chunks in the
  order of :data:`HASHED_ARRAYS` (it does not depend on compression); recorded in the
  root attribute ``content_hash`` when a collection finishes, and the data set's identity
  in a models folder's manifest;
* :func:`chunk_digest`: the first 32 hex digits of the sha256 of one decoded chunk;
  recorded per array and chunk (:data:`CHUNK_HASHES_KEY`), so that a damaged chunk is
  named, collected again by a resume, and refused when read.

The rest walks a store (:class:`~latentim.data.store.InteractionStore`) with them:
:func:`hashes` and :func:`record_hashes` at the end of a collection,
:func:`damaged_chunks` before a resume, :func:`verify_integrity` for ``latentim data check``.

>>> chunk_digest(np.zeros(4, dtype=np.uint8)) == hashlib.sha256(bytes(4)).hexdigest()[:32]
True
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from latentim.contract import DATASET_SCHEMA, INTERACTION_FIELDS
from latentim.errors import DataError

if TYPE_CHECKING:  # the store calls this module; this module only walks a store it is given
    from latentim.data.store import InteractionStore

# The data arrays in the order the content hash reads them: every column, depth last.
HASHED_ARRAYS: tuple[str, ...] = (*(f for f in INTERACTION_FIELDS if f != "depth"), "depth")
CONTENT_HASH_KEY = "content_hash"  # root attribute: content_hash(), set when complete
CHUNK_HASHES_KEY = "chunk_hashes"  # root attribute: {array: [digest of chunk 0, 1, ...]}


def chunk_digest(chunk: np.ndarray) -> str:
    """The digest of one decoded chunk: 32 hex digits of the sha256 of its bytes."""
    return hashlib.sha256(np.ascontiguousarray(chunk).tobytes()).hexdigest()[:32]


def content_hash(n: int, arrays: Iterable[tuple[str, Iterable[np.ndarray]]]) -> str:
    """sha256 of the schema and ``n``, then of each array's name and its decoded chunks.

    ``arrays`` gives (name, chunks) in the order of :data:`HASHED_ARRAYS`; the chunks may
    be a generator, so that a store is read once for several checks.
    """
    h = hashlib.sha256()
    h.update(json.dumps({"schema": DATASET_SCHEMA, "n": n}, sort_keys=True).encode())
    for name, chunks in arrays:
        h.update(name.encode())
        for chunk in chunks:
            h.update(np.ascontiguousarray(chunk).tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------- a store


def hashes(store: InteractionStore) -> tuple[str, dict[str, list[str]]]:
    """(content hash, per-array per-chunk digests) of ``store``, in one pass over it.

    DataError naming the chunk if one cannot be decoded.
    """
    digests: dict[str, list[str]] = {name: [] for name in HASHED_ARRAYS}

    def chunks(name: str) -> Iterator[np.ndarray]:
        for c in range(store.n_chunks):
            chunk = store.read_chunk(name, c)
            digests[name].append(chunk_digest(chunk))
            yield chunk

    return content_hash(store.n, ((name, chunks(name)) for name in HASHED_ARRAYS)), digests


def record_hashes(store: InteractionStore) -> None:
    """Store the content hash and the chunk digests (once the collection is complete)."""
    content, per_chunk = hashes(store)
    store.set_attrs({CONTENT_HASH_KEY: content, CHUNK_HASHES_KEY: per_chunk})


def recorded_digests(store: InteractionStore) -> dict[str, list[str]] | None:
    """The per-chunk digests recorded when the collection finished (None: not recorded,
    or malformed, which :func:`verify_integrity` reports)."""
    rec = store.attrs.get(CHUNK_HASHES_KEY)
    if not isinstance(rec, dict) or not all(
        isinstance(rec.get(k), list)
        and len(rec[k]) == store.n_chunks
        and all(isinstance(d, str) for d in rec[k])
        for k in HASHED_ARRAYS
    ):
        return None
    return {k: list(rec[k]) for k in HASHED_ARRAYS}


def damaged_chunks(store: InteractionStore) -> dict[int, str]:
    """Done chunks whose files are missing, undecodable or differ from their recorded
    digest: ``{chunk: why}`` (a resume collects them again)."""
    digests = recorded_digests(store)
    damaged: dict[int, str] = {}
    done = np.zeros(store.n_chunks, dtype=bool)
    for c in range(store.n_chunks):
        try:
            done[c] = bool(store.read_chunk("done", c)[0])
        except DataError as err:
            damaged[c] = str(err)
    for c in map(int, np.flatnonzero(done)):
        for name in HASHED_ARRAYS:
            try:
                chunk = store.read_chunk(name, c)
            except DataError as err:
                damaged[c] = str(err)
                break
            if digests is not None and chunk_digest(chunk) != digests[name][c]:
                damaged[c] = f"array {name!r} chunk {c} differs from its recorded digest"
                break
    for c, line in store.missing_chunk_files(done):
        damaged.setdefault(c, line)
    return damaged


def verify_integrity(store: InteractionStore) -> list[str]:
    """What can be verified of the files themselves, one line per problem naming the
    array, the chunk and its file: every chunk decodes, no done chunk's file is missing,
    the index is 0..N-1 chunk by chunk, and the digests recorded when the collection
    finished (per chunk, and the content hash) still match."""
    problems: list[str] = []
    attrs: dict[str, Any] = store.attrs
    recorded = recorded_digests(store)
    if recorded is None and attrs.get(CHUNK_HASHES_KEY) is not None:
        problems.append(f"{store.path / 'zarr.json'}: root attribute {CHUNK_HASHES_KEY!r} is "
                        "malformed; the store is corrupted")  # fmt: skip
    failed = {"decode": 0, "digest": 0}

    def checked(name: str) -> Iterator[np.ndarray]:
        """The chunks of ``name`` that decode, each checked on the way to the hash."""
        for c in range(store.n_chunks):
            try:
                chunk = store.read_chunk(name, c)
            except DataError as err:
                problems.append(str(err))
                failed["decode"] += 1
                continue
            lo, hi = store.chunk_bounds(c)
            where = (
                f"array {name!r} chunk {c} (interactions {lo}..{hi - 1}), file "
                f"{store.chunk_file(name, c).relative_to(store.path)}"
            )
            if name == "index" and not np.array_equal(chunk, np.arange(lo, hi)):
                problems.append(f"{store.path}: {where}: does not hold {lo}..{hi - 1}")
            if recorded is not None and chunk_digest(chunk) != recorded[name][c]:
                failed["digest"] += 1
                problems.append(
                    f"{store.path}: {where}: content differs from the digest recorded when "
                    "the collection finished"
                )
            yield chunk

    content = content_hash(store.n, ((name, checked(name)) for name in HASHED_ARRAYS))
    for c in range(store.n_chunks):  # the done flags are not hashed: they need only decode
        try:
            store.read_chunk("done", c)
        except DataError as err:
            problems.append(str(err))
            failed["decode"] += 1
    problems += [f"{store.path}: {m}" for m in store.missing_chunks()]
    stored = attrs.get(CONTENT_HASH_KEY)
    if stored is not None and not isinstance(stored, str):
        problems.append(f"{store.path / 'zarr.json'}: root attribute 'content_hash' is not a "
                        "string; the store is corrupted")  # fmt: skip
    elif isinstance(stored, str) and not any(failed.values()) and content != stored:
        problems.append(
            f"{store.path}: content hash differs from the one recorded when the collection "
            "finished (this store has no chunk digests to say where)"
            if recorded is None
            else f"{store.path}: content hash differs from the recorded one (zarr.json)"
        )
    return problems
