"""The region tree of IAC (5.2.2): each internal node stores its cut dimension and value.

Exemplars with ``sm[cut_dim] < cut_value`` belong to the left child, the others to
the right; so every SM vector is routed to exactly one leaf.

>>> import numpy as np
>>> tree = RegionTree()
>>> left, right = tree.split(0, dim=2, value=0.5, at=10)
>>> tree.leaf_of(np.array([[0.0, 0.0, 0.1], [0.0, 0.0, 0.9]])).tolist()
[1, 2]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


@dataclass
class Region:
    """One node of the tree; a leaf holds exemplars (indices into the agent's memory).

    ``errors`` is the list LP is computed from (Eq. 5.2-5.4); its first
    ``n_initial_errors`` entries came from the parent (V-IAC) or from the split
    search (PE-IAC); the later ones were recorded live at ``error_times``.
    """

    id: int
    parent: int | None
    depth: int
    born_at: int
    cut_dim: int | None = None
    cut_value: float | None = None
    left: int | None = None
    right: int | None = None
    split_at: int | None = None
    exemplars: list[int] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)
    n_initial_errors: int = 0
    error_times: list[int] = field(default_factory=list)
    learning_progress: float = 0.0

    @property
    def is_leaf(self) -> bool:
        return self.left is None

    @property
    def live_errors(self) -> list[float]:
        return self.errors[self.n_initial_errors :]


class RegionTree:
    """A binary partition of the SM space, grown by :meth:`split`."""

    def __init__(self) -> None:
        self.regions: list[Region] = [Region(id=0, parent=None, depth=0, born_at=0)]
        self._dim = np.zeros(1, dtype=np.intp)
        self._value = np.zeros(1)
        self._left = np.full(1, -1, dtype=np.intp)
        self._right = np.full(1, -1, dtype=np.intp)

    def __len__(self) -> int:
        return len(self.regions)

    @property
    def leaves(self) -> list[Region]:
        return [r for r in self.regions if r.is_leaf]

    @property
    def n_splits(self) -> int:
        return (len(self.regions) - 1) // 2

    def split(self, region_id: int, dim: int, value: float, at: int) -> tuple[Region, Region]:
        """Turn a leaf into an internal node with two empty leaf children."""
        parent = self.regions[region_id]
        if not parent.is_leaf:
            raise ValueError(f"region {region_id} is already split")
        children = []
        for _ in range(2):
            child = Region(
                id=len(self.regions), parent=region_id, depth=parent.depth + 1, born_at=at
            )
            self.regions.append(child)
            children.append(child)
        parent.cut_dim, parent.cut_value, parent.split_at = dim, float(value), at
        parent.left, parent.right = children[0].id, children[1].id
        self._dim = np.append(self._dim, [0, 0])
        self._value = np.append(self._value, [0.0, 0.0])
        self._left = np.append(self._left, [-1, -1])
        self._right = np.append(self._right, [-1, -1])
        self._dim[region_id], self._value[region_id] = dim, value
        self._left[region_id], self._right[region_id] = children[0].id, children[1].id
        return children[0], children[1]

    def leaf_of(self, sm: NDArray[np.float64]) -> NDArray[np.intp]:
        """Leaf id of each SM vector (rows of ``sm``)."""
        sm = np.atleast_2d(sm)
        node = np.zeros(sm.shape[0], dtype=np.intp)
        rows = np.arange(sm.shape[0])
        for _ in range(len(self.regions)):
            inner = self._left[node] >= 0
            if not inner.any():
                break
            go_left = sm[rows, self._dim[node]] < self._value[node]
            node = np.where(inner, np.where(go_left, self._left[node], self._right[node]), node)
        return node

    def bounds(
        self, region_id: int, low: NDArray[np.float64], high: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The box ``[low, high)`` of SM space a region covers (within the given bounds)."""
        lo, hi = np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)
        node = self.regions[region_id]
        while node.parent is not None:
            parent = self.regions[node.parent]
            assert parent.cut_dim is not None and parent.cut_value is not None
            if node.id == parent.left:
                hi[parent.cut_dim] = min(hi[parent.cut_dim], parent.cut_value)
            else:
                lo[parent.cut_dim] = max(lo[parent.cut_dim], parent.cut_value)
            node = parent
        return lo, hi
