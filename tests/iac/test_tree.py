"""The region tree routes every SM vector to exactly one leaf, consistent with its boxes."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.envs.playground2d import Playground2D
from latentim.iac.tree import RegionTree


def grown_tree(seed: int = 0, n_splits: int = 12) -> RegionTree:
    rng = np.random.default_rng(seed)
    tree = RegionTree()
    world = Playground2D()
    for t in range(n_splits):
        leaf = tree.leaves[int(rng.integers(len(tree.leaves)))]
        lo, hi = tree.bounds(leaf.id, world.sm_low, world.sm_high)
        dim = int(rng.integers(5))
        tree.split(leaf.id, dim, float(rng.uniform(lo[dim], hi[dim])), at=t)
    return tree


def test_every_point_goes_to_exactly_one_leaf_inside_its_box() -> None:
    world = Playground2D()
    tree = grown_tree()
    sm = world.sample_sm(5000, np.random.default_rng(1))
    leaves = tree.leaf_of(sm)
    leaf_ids = {r.id for r in tree.leaves}
    assert set(leaves.tolist()) <= leaf_ids
    inside = np.zeros((len(sm), len(tree)), dtype=bool)
    for r in tree.leaves:
        lo, hi = tree.bounds(r.id, world.sm_low, world.sm_high)
        inside[:, r.id] = ((sm >= lo) & (sm < hi)).all(axis=1)
    # the leaf boxes partition the space: each point is inside exactly one, its own
    assert (inside.sum(axis=1) == 1).all()
    assert inside[np.arange(len(sm)), leaves].all()


def test_split_bookkeeping() -> None:
    tree = RegionTree()
    left, right = tree.split(0, dim=3, value=1.0, at=7)
    assert (left.parent, right.parent, left.depth, left.born_at) == (0, 0, 1, 7)
    root = tree.regions[0]
    assert (root.cut_dim, root.cut_value, root.split_at) == (3, 1.0, 7)
    assert not root.is_leaf and tree.n_splits == 1
    assert tree.leaf_of(np.array([[0, 0, 0, 0.99, 0], [0, 0, 0, 1.0, 0]])).tolist() == [1, 2]
    with pytest.raises(ValueError, match="already split"):
        tree.split(0, dim=1, value=0.0, at=8)
