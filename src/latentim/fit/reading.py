"""Reading a data set for the fit: open it, check every field, read the depth images, hash.

A data set is a Zarr store (``latentim collect``) or an ``.npz`` of the fields of
:data:`~latentim.contract.INTERACTION_FIELDS`. :func:`validate_interactions` names the first
missing field, wrong shape or non-finite value; :func:`load_depth` reads the depth images
chunk by chunk while it finishes the data hash of :func:`data_hash_start`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from latentim.contract import INTERACTION_FIELDS
from latentim.data.interactions import Interactions
from latentim.data.store import open_interactions
from latentim.envs.tabletop.names import ACTION_DIM, EFFECT_DIM, OBJECT_NAMES
from latentim.errors import DataError
from latentim.fit.progress import Progress


def validate_interactions(data: Any, image_size: int | None = None) -> None:
    """Raise DataError naming the first missing field, wrong shape or non-finite value.

    Depth images are checked for NaN/inf while they are read (they may be lazy).
    """
    for name in INTERACTION_FIELDS:
        if getattr(data, name, None) is None:
            raise DataError(f"data set: field {name!r} is missing")
    n = int(np.asarray(data.action).shape[0]) if np.ndim(data.action) >= 1 else -1
    shapes = {
        "action": (n, ACTION_DIM),
        "effect": (n, EFFECT_DIM),
        "object_type": (n,),
        "flags": (n,),
        "index": (n,),
    }
    for name, want in shapes.items():
        got = tuple(np.shape(getattr(data, name)))
        if got != want:
            raise DataError(
                f"data set: field {name!r} has shape {list(got)}, expected {list(want)}"
            )
    if np.shape(data.object_params)[:1] != (n,):
        raise DataError(
            f"data set: field 'object_params' has {np.shape(data.object_params)[:1]} rows,"
            f" expected {n}"
        )
    depth_shape = tuple(data.depth.shape)
    if len(depth_shape) != 3 or depth_shape[0] != n:
        raise DataError(
            f"data set: field 'depth' has shape {list(depth_shape)}, expected [{n}, H, W]"
        )
    if image_size is not None and depth_shape[1:] != (image_size, image_size):
        raise DataError(
            f"data set: depth images are {depth_shape[1]}x{depth_shape[2]},"
            f" the autoencoder expects {image_size}x{image_size}"
        )
    valid = np.asarray(data.flags) == 0
    for name in ("action", "effect"):
        bad = ~np.isfinite(np.asarray(getattr(data, name), dtype=np.float64)) & valid[:, None]
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise DataError(
                f"data set: field {name!r} has {int(bad.sum())} NaN/inf values in valid"
                f" interactions (first in row {row}, index {int(np.asarray(data.index)[row])})"
            )
    ot = np.asarray(data.object_type)[valid]
    if ot.size and (ot.min() < 0 or ot.max() >= len(OBJECT_NAMES)):
        raise DataError(
            f"data set: field 'object_type' has values outside 0..{len(OBJECT_NAMES) - 1}"
        )
    onehot = np.asarray(data.action)[valid, 2:5]
    if onehot.size and not np.allclose(onehot.sum(axis=1), 1.0):
        raise DataError("data set: action[:, 2:5] must be a one-hot aperture in every valid row")


def read_interactions(path: str | Path, allow_partial: bool = False) -> Interactions:
    """Open a data set: a Zarr store (via latentim.data.store) or an ``.npz`` of the fields.

    An unfinished Zarr collection is refused unless ``allow_partial``.
    """
    p = Path(path)
    if not p.exists():
        raise DataError(f"data set {str(path)!r} does not exist")
    if p.suffix == ".npz":
        try:
            arrays = np.load(p)
        except (OSError, ValueError) as err:
            raise DataError(f"data set {p}: not a readable .npz file ({err})") from None
        missing = [f for f in INTERACTION_FIELDS if f not in arrays.files]
        if missing:
            raise DataError(f"data set {p}: field {missing[0]!r} is missing")
        return Interactions(**{f: arrays[f] for f in INTERACTION_FIELDS})
    return open_interactions(p, only_valid=False, allow_partial=allow_partial)


def _row_chunk(depth: Any) -> int:
    chunks = getattr(depth, "chunks", None)
    first = int(chunks[0]) if chunks else 512
    return max(first, (1024 // first) * first if first < 1024 else first)


def load_depth(data: Interactions, rows: np.ndarray, progress: Progress, hasher: Any) -> np.ndarray:
    """The depth images of ``rows`` (sorted indices) as float16 metres, read chunk by chunk.

    Every chunk of the whole data set is hashed (the data hash covers all rows).
    """
    depth = data.depth
    n, h, w = (int(s) for s in depth.shape)
    out = np.empty((len(rows), h, w), dtype=np.float16)
    keep = np.zeros(n, dtype=bool)
    keep[rows] = True
    step = _row_chunk(depth)
    task = progress.task("reading depth images", n)
    filled = 0
    for start in range(0, n, step):
        stop = min(n, start + step)
        chunk = np.ascontiguousarray(np.asarray(depth[start:stop]), dtype=np.float32)
        hasher.update(chunk.tobytes())
        sel = chunk[keep[start:stop]]
        bad = ~np.isfinite(sel)
        if bad.any():
            local = int(np.argwhere(bad.any(axis=(1, 2)))[0][0])
            row = int(np.flatnonzero(keep[start:stop])[local]) + start
            raise DataError(
                f"data set: field 'depth' has NaN/inf values in valid interaction row {row}"
                f" (index {int(data.index[row])})"
            )
        out[filled : filled + len(sel)] = sel
        filled += len(sel)
        progress.advance(task, stop - start)
    return out


def data_hash_start(data: Interactions) -> Any:
    """A SHA-256 of every field but the depth images, which :func:`load_depth` adds."""
    h = hashlib.sha256()
    for name in INTERACTION_FIELDS:
        if name == "depth":
            continue
        arr = np.ascontiguousarray(np.asarray(getattr(data, name)))
        h.update(f"{name}:{arr.dtype.str}:{arr.shape}".encode())
        h.update(arr.tobytes())
    return h
