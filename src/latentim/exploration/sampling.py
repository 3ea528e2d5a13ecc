"""Sampling inside a region and minibatch orders, drawn from the counter-based streams.

Both the reference loop and the engine use these, so that the same run seed gives the
same samples and the same minibatches in both.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from latentim.exploration.streams import stream

ExhaustedSampling = Literal["recycle", "duplicate"]


class RegionSampler:
    """The points one forward model takes from its region, without replacement.

    Points come in the order of a random permutation of the region (stream keyed by
    (run seed, region, pass)). When all are taken a new pass begins with a fresh
    permutation: with ``"recycle"`` the training set stays the distinct points (they
    are all in it already), with ``"duplicate"`` the repeats are appended to it.

    >>> s = RegionSampler(np.array([10, 11, 12]), seed=0, region=0)
    >>> sorted(s.draw(2).tolist() + s.draw(1).tolist())
    [10, 11, 12]
    >>> len(s.draw(2)), s.n_train, s.exhausted
    (2, 3, True)
    """

    def __init__(
        self,
        points: np.ndarray,
        seed: int,
        region: int,
        mode: ExhaustedSampling = "recycle",
    ) -> None:
        if len(points) == 0:
            raise ValueError(f"region {region} has no points")
        self.points = np.asarray(points, dtype=np.int64)
        self.seed, self.region, self.mode = seed, region, mode
        self.taken = 0
        self._first_perm = self._permutation(0)  # positions in points, first pass
        self._pass_order = self.points[self._first_perm]
        self._train: list[np.ndarray] = []
        self._train_flat: np.ndarray = np.empty(0, dtype=np.int64)

    def _permutation(self, pass_id: int) -> np.ndarray:
        return stream(self.seed, "sample", self.region, pass_id).permutation(len(self.points))

    def _order(self, pass_id: int) -> np.ndarray:
        return self.points[self._permutation(pass_id)]

    def drawn_mask(self) -> np.ndarray:
        """[len(points)] bool, in the order of ``points``: the points drawn so far (the
        forward model trains on each point from the step that draws it)."""
        mask = np.zeros(len(self.points), dtype=bool)
        mask[self._first_perm[: self.taken]] = True  # every point, once a pass is complete
        return mask

    @property
    def exhausted(self) -> bool:
        """Whether more points were asked for than the region has."""
        return self.taken > len(self.points)

    def draw(self, k: int) -> np.ndarray:
        """The next ``k`` points (global indices); they join the training set."""
        n = len(self.points)
        out = np.empty(k, dtype=np.int64)
        for i in range(k):
            pos, pass_id = self.taken % n, self.taken // n
            if pos == 0 and pass_id > 0:
                self._pass_order = self._order(pass_id)
            out[i] = self._pass_order[pos]
            if pass_id == 0 or self.mode == "duplicate":
                self._train.append(out[i : i + 1])
            self.taken += 1
        self._train_flat = np.concatenate([self._train_flat, *self._train])
        self._train = []
        return out

    @property
    def n_train(self) -> int:
        return len(self._train_flat)

    def training_set(self) -> np.ndarray:
        """Global indices of every point the forward model trains on, in arrival order."""
        return self._train_flat


def epoch_orders(seed: int, global_step: int, region: int, n: int, epochs: int) -> np.ndarray:
    """[epochs, n]: the order of the training set in each epoch of one training step."""
    rng = stream(seed, "shuffle", global_step, region)
    return np.stack([rng.permutation(n) for _ in range(epochs)])
