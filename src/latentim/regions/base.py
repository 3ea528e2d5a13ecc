"""The region-former interface: fit on the scaled state/action/effect spaces, give labels.

A region former cuts the interactions into ``n_regions`` exploration regions
(Section 6.4 and the baselines of Section 8). Add your own by subclassing
:class:`RegionFormer` and registering a factory with
:func:`latentim.regions.formers.register_former`.

>>> import numpy as np
>>> class Halves(RegionFormer):
...     def fit(self, spaces): return self
...     def predict(self, spaces): return (spaces.effect[:, 2] > 0.5).astype(np.int64)
>>> effect = np.array([[0, 0, .1, 0, 0], [0, 0, .9, 0, 0]])
>>> s = RegionSpaces(np.zeros((2, 8)), np.zeros((2, 5)), effect)
>>> Halves(n_regions=2).fit_predict(s).tolist()
[0, 1]
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, Self

import numpy as np

from latentim.errors import DataError, NotFittedError

SpaceName = Literal["state", "action", "effect"]
SPACE_NAMES: tuple[SpaceName, ...] = ("state", "action", "effect")


def check_finite_2d(name: str, x: np.ndarray, n_cols: int | None = None) -> np.ndarray:
    """Return ``x`` as float64 [N, D] or raise DataError naming ``name`` and what is wrong."""
    arr = np.asarray(x)
    if arr.ndim != 2 or (n_cols is not None and arr.shape[1] != n_cols):
        want = f"[N, {n_cols}]" if n_cols is not None else "[N, D]"
        raise DataError(f"{name} must have shape {want}, got {list(arr.shape)}")
    arr = arr.astype(np.float64, copy=False)
    bad = ~np.isfinite(arr)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise DataError(f"{name} contains {int(bad.sum())} NaN/inf values (first in row {row})")
    return arr


@dataclass(frozen=True)
class RegionSpaces:
    """Scaled features of N interactions, rows aligned: state [N,8], action [N,5], effect [N,5]."""

    state: np.ndarray
    action: np.ndarray
    effect: np.ndarray

    def __post_init__(self) -> None:
        n = {len(self.state), len(self.action), len(self.effect)}
        if len(n) != 1:
            raise DataError(
                f"state, action and effect must have the same number of rows, got"
                f" {len(self.state)}, {len(self.action)}, {len(self.effect)}"
            )
        for name in SPACE_NAMES:
            check_finite_2d(name, getattr(self, name))

    def __len__(self) -> int:
        return len(self.state)

    def space(self, name: SpaceName) -> np.ndarray:
        """One space alone, as float64."""
        return np.asarray(getattr(self, name), dtype=np.float64)

    def concatenated(self) -> np.ndarray:
        """(S, A, E) side by side: the VAE's 18D input (Section 6.3)."""
        return np.concatenate([self.state, self.action, self.effect], axis=1).astype(np.float32)


class RegionFormer(ABC):
    """Cuts the interactions into ``n_regions`` regions; like scikit-learn's fit / predict."""

    def __init__(self, n_regions: int) -> None:
        if n_regions < 1:
            raise DataError(f"n_regions must be >= 1, got {n_regions}")
        self.n_regions = n_regions

    @abstractmethod
    def fit(self, spaces: RegionSpaces) -> RegionFormer:
        """Learn the regions from the interactions; returns self."""

    @abstractmethod
    def predict(self, spaces: RegionSpaces) -> np.ndarray:
        """[N] int64 region label in 0..n_regions-1 of every interaction."""

    def fit_predict(self, spaces: RegionSpaces) -> np.ndarray:
        return self.fit(spaces).predict(spaces)

    # ------------------------------------------------------------------ fitted state

    def is_fitted(self) -> bool:
        """True once ``fit`` has set an attribute ending in ``_`` (scikit-learn's rule).

        A former that learns nothing from the data (its labels depend only on its
        parameters) overrides this to return True.
        """
        return any(_is_state_name(name) for name in vars(self))

    def check_is_fitted(self) -> None:
        """Raise NotFittedError, in one line naming the former, unless it is fitted."""
        if not self.is_fitted():
            raise NotFittedError(
                f"{type(self).__name__} region former is not fitted: call fit before predict"
            )

    def fitted_state(self) -> dict[str, np.ndarray]:
        """What ``fit`` learned: every attribute ending in ``_``, as a numpy array.

        Arrays and scalars only (a models folder stores them in an npz, without pickles);
        anything else is refused, naming the former and the attribute.
        """
        self.check_is_fitted()
        state: dict[str, np.ndarray] = {}
        for name, value in vars(self).items():
            if not _is_state_name(name):
                continue
            numeric = isinstance(value, np.ndarray | np.generic | bool | int | float)
            if not numeric or np.asarray(value).dtype.hasobject:
                what = "an array of objects" if numeric else f"a {type(value).__name__}"
                raise DataError(
                    f"{type(self).__name__} region former: fitted attribute {name!r} is"
                    f" {what}; a former's fitted state (its attributes ending in '_') must be"
                    " numpy arrays or numbers, which a models folder stores without pickles"
                )
            state[name] = np.asarray(value)
        return state

    def load_state(self, state: Mapping[str, np.ndarray]) -> Self:
        """Set the fitted state :meth:`fitted_state` gave (no fitting); returns self."""
        for name, value in state.items():
            if not (_is_state_name(name) and name.isidentifier()):
                raise DataError(
                    f"{type(self).__name__} region former: {name!r} is no fitted attribute"
                    " (a name ending in '_')"
                )
            arr = np.asarray(value)
            setattr(self, name, arr[()] if arr.ndim == 0 else arr)  # a number comes back one
        return self

    def check_enough_points(self, n_points: int) -> None:
        if n_points < self.n_regions:
            raise DataError(
                f"{type(self).__name__}: {n_points} valid interactions are too few for"
                f" {self.n_regions} regions (need at least one per region)"
            )


def _is_state_name(name: str) -> bool:
    """scikit-learn's fitted attributes: ``name_``, not a dunder."""
    return name.endswith("_") and not name.startswith("__")
