"""The in-memory schema shared by every stage: one row per robot interaction (Section 7.2).

The table-top collector produces it, the representation stage turns ``depth`` into the
8D state, the exploration stage reads ``action`` and ``effect``. Arrays only, no files.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from latentim.contract import INTERACTION_FIELDS
from latentim.errors import DataError


@dataclass(frozen=True)
class Interactions:
    """N interactions, column-wise, one attribute per name of ``INTERACTION_FIELDS``.

    depth:        [N, H, W] float32 depth image in metres before the action (or any
                  array-like that slices like one, e.g. a Zarr array, to stay lazy)
    object_type:  [N] int8 index into OBJECT_NAMES
    object_params:[N, P] float32 object parameters (sizes, yaw), see the collector
    action:       [N, 5] float32 (r_path [m], phi_path [rad], one-hot aperture)
    effect:       [N, 5] float32 (dx, dy, dz [m], sin dphi_z, cos dphi_z)
    flags:        [N] uint8 bit mask of FLAG_*
    index:        [N] int64 interaction index within the data set (seed, index -> parameters)
    """

    depth: Any
    object_type: np.ndarray
    object_params: np.ndarray
    action: np.ndarray
    effect: np.ndarray
    flags: np.ndarray
    index: np.ndarray

    def __len__(self) -> int:
        return int(self.action.shape[0])

    @property
    def aperture(self) -> np.ndarray:
        """[N] int index into APERTURE_NAMES, decoded from the action's one-hot part."""
        return np.argmax(self.action[:, 2:5], axis=1)

    @property
    def valid(self) -> np.ndarray:
        """[N] bool: interactions with no flag set (the ones the learner uses)."""
        return self.flags == 0

    def subset(self, rows: np.ndarray) -> Interactions:
        """The interactions at ``rows`` (bool mask or integer indices), depth sliced lazily."""
        rows = np.asarray(rows)
        if rows.dtype == bool:
            rows = np.flatnonzero(rows)
        depth = self.depth[np.sort(rows)] if len(rows) else self.depth[:0]
        order = np.argsort(np.argsort(rows)) if len(rows) else rows
        return Interactions(
            depth=np.asarray(depth)[order],
            **{name: getattr(self, name)[rows] for name in INTERACTION_FIELDS if name != "depth"},
        )


if tuple(f.name for f in fields(Interactions)) != INTERACTION_FIELDS:
    raise ImportError("Interactions' attributes differ from contract.INTERACTION_FIELDS")


def check_npz(path: Any, fields: tuple[str, ...] = ()) -> None:
    """Refuse, in one line naming the file, an ``.npz`` data set that cannot be read as plain
    arrays: not a zip, a damaged member, an object array (never unpickled), a field missing."""
    import zipfile
    import zlib

    try:
        with np.load(path, allow_pickle=False) as npz:
            names = set(npz.files)
            for name in npz.files:
                npz[name]  # decode every member: a damaged one fails here, not later
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise DataError(
            f"{path}: not a readable .npz of plain arrays ({type(err).__name__}: "
            f"{' '.join(str(err).split())[:100]})"
        ) from None
    missing = [f for f in fields if f not in names]
    if missing:
        raise DataError(f"{path}: field(s) {', '.join(missing)} missing")
