"""The five region formers of Section 8: LatentIM and the Effect/State/Action/Random baselines.

``latent`` clusters the VAE's latent space mu(z) of (S, A, E), given as an encoder
callable (:data:`LatentEncoding`); ``effect``, ``state`` and ``action`` cluster that space
alone with the same GMM and the same parameters;
``random`` assigns regions at random. Two analysis variants of EffectIM
(docs/preregistration.md §4) cluster some columns of the effect alone, with the same GMM:
``effect_position`` (dx, dy, dz) and ``effect_rotation`` (sin, cos of dphi_z).
:func:`make_former` builds one by name and :func:`register_former` adds a user's own.

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> u = lambda d: rng.uniform(size=(60, d))
>>> s = RegionSpaces(u(8), u(5), u(5))
>>> labels = make_former("random", 3, FormerContext(seed=1)).fit_predict(s)
>>> np.bincount(labels).tolist()
[20, 20, 20]
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from sklearn.mixture import GaussianMixture

from latentim.config.representation import RegionsConfig
from latentim.contract import EFFECT_POSITION, EFFECT_ROTATION
from latentim.envs.tabletop.names import EFFECT_NAMES
from latentim.errors import DataError
from latentim.plugins import checked_labels, plugin_raised
from latentim.regions.base import RegionFormer, RegionSpaces, SpaceName
from latentim.regions.gmm import GMMParams, fit_gmm

# The trained VAE's encoding: the scaled (S, A, E) [N, 18] -> the latent mean mu(z) [N, d].
LatentEncoding = Callable[[np.ndarray], np.ndarray]


class GMMFormer(RegionFormer):
    """GMM regions (Section 6.4) of some feature space; subclasses say which features.

    The fitted state is the mixture's arrays (``weights_``, ``means_``, ``covariances_``,
    ``precisions_cholesky_``, scikit-learn's names), all that predicting needs.
    """

    name = "gmm"
    weights_: np.ndarray
    means_: np.ndarray
    covariances_: np.ndarray
    precisions_cholesky_: np.ndarray

    def __init__(self, n_regions: int, params: GMMParams, seed: int) -> None:
        super().__init__(n_regions)
        self.params, self.seed = params, seed

    @abstractmethod
    def features(self, spaces: RegionSpaces) -> np.ndarray:
        """The points [N, D] that are clustered."""

    def fit(self, spaces: RegionSpaces) -> GMMFormer:
        self.check_enough_points(len(spaces))
        gmm = fit_gmm(self.features(spaces), self.n_regions, self.params, self.seed)
        self.weights_, self.means_ = gmm.weights_, gmm.means_
        self.covariances_, self.precisions_cholesky_ = gmm.covariances_, gmm.precisions_cholesky_
        return self

    @property
    def gmm(self) -> GaussianMixture:
        """The fitted mixture, rebuilt from the fitted state (it predicts the same labels)."""
        self.check_is_fitted()
        p = self.params
        gmm = GaussianMixture(
            n_components=self.n_regions,
            covariance_type=p.covariance_type,
            n_init=p.n_init,
            max_iter=p.max_iter,
            tol=p.tol,
            reg_covar=p.reg_covar,
            random_state=self.seed,
        )
        gmm.weights_, gmm.means_ = self.weights_, self.means_
        gmm.covariances_, gmm.precisions_cholesky_ = self.covariances_, self.precisions_cholesky_
        return gmm

    def predict(self, spaces: RegionSpaces) -> np.ndarray:
        return self.gmm.predict(self.features(spaces)).astype(np.int64)


# What each space former clusters: a space, and the columns of it (None: all of them).
# EffectIM's effect-space variants (docs/preregistration.md §4) take some columns of
# E = (dx, dy, dz, sin dphi_z, cos dphi_z) (Section 7.1.3); the GMM is the same.
GMM_SPACES: dict[str, tuple[SpaceName, tuple[int, ...] | None]] = {
    "effect": ("effect", None),
    "state": ("state", None),
    "action": ("action", None),
    EFFECT_POSITION: ("effect", tuple(EFFECT_NAMES.index(c) for c in ("dx", "dy", "dz"))),
    EFFECT_ROTATION: ("effect", tuple(EFFECT_NAMES.index(c) for c in ("sin_dphi_z", "cos_dphi_z"))),
}


def _columns(spaces: RegionSpaces, space: SpaceName, columns: tuple[int, ...] | None) -> np.ndarray:
    x = spaces.space(space)
    return x if columns is None else x[:, list(columns)]


def space_features(method: str, spaces: RegionSpaces) -> np.ndarray:
    """The points the space former ``method`` (a name of :data:`GMM_SPACES`) clusters:
    the elbow scan (Section 6.4) scores the same points.

    >>> s = RegionSpaces(np.zeros((2, 8)), np.zeros((2, 5)), np.arange(10.0).reshape(2, 5))
    >>> space_features("effect_rotation", s).tolist()
    [[3.0, 4.0], [8.0, 9.0]]
    """
    if method not in GMM_SPACES:
        raise DataError(f"{method!r} is no space former; choose from {', '.join(GMM_SPACES)}")
    return _columns(spaces, *GMM_SPACES[method])


class SpaceGMMFormer(GMMFormer):
    """GMM regions of one space alone (EffectIM, StateIM, ActionIM), or of some of its
    columns (``columns``: EffectIM's effect-space variants); ``name`` names it."""

    def __init__(
        self,
        space: SpaceName,
        n_regions: int,
        params: GMMParams,
        seed: int,
        columns: tuple[int, ...] | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(n_regions, params, seed)
        if columns is not None and (not columns or min(columns) < 0):
            raise DataError(f"{name or space} region former: columns {columns} of {space}")
        self.space, self.columns = space, columns
        self.name = name or space

    def features(self, spaces: RegionSpaces) -> np.ndarray:
        return _columns(spaces, self.space, self.columns)


class LatentGMMFormer(GMMFormer):
    """LatentIM (Sections 6.3-6.4): GMM regions of the VAE latent points mu(z) of (S, A, E).

    The VAE is trained beforehand (it is shared by every region count); this former
    only encodes, with ``encode`` (e.g. ``LatentVAE.encode``), and clusters.
    """

    name = "latent"

    def __init__(
        self, encode: LatentEncoding, n_regions: int, params: GMMParams, seed: int
    ) -> None:
        super().__init__(n_regions, params, seed)
        self.encode = encode

    def features(self, spaces: RegionSpaces) -> np.ndarray:
        return np.asarray(self.encode(spaces.concatenated())).astype(np.float64)


class RandomFormer(RegionFormer):
    """RandomIM: every interaction gets a region at random, whatever its features.

    ``balanced`` deals the labels round-robin and shuffles them (equal region sizes,
    no empty region); otherwise each label is drawn independently and uniformly.
    The labels depend only on the seed and N, so predicting again gives the same labels.
    """

    def __init__(self, n_regions: int, seed: int, balanced: bool = True) -> None:
        super().__init__(n_regions)
        self.seed, self.balanced = seed, balanced

    def is_fitted(self) -> bool:
        return True  # it learns nothing: its labels depend on the seed and N alone

    def fit(self, spaces: RegionSpaces) -> RandomFormer:
        self.check_enough_points(len(spaces))
        return self

    def predict(self, spaces: RegionSpaces) -> np.ndarray:
        rng = np.random.default_rng(self.seed)
        n = len(spaces)
        if self.balanced:
            return rng.permutation(np.arange(n, dtype=np.int64) % self.n_regions)
        return rng.integers(0, self.n_regions, size=n, dtype=np.int64)


def empty_regions(labels: np.ndarray, n_regions: int) -> list[int]:
    """The regions 0..n_regions-1 that no interaction falls in."""
    sizes = np.bincount(np.asarray(labels, dtype=np.int64), minlength=n_regions)[:n_regions]
    return [int(r) for r in np.flatnonzero(sizes == 0)]


def empty_region_reason(former: RegionFormer, regions: list[int]) -> str:
    """Why ``regions`` of a fitted former hold no interaction, in one line for the records."""
    if isinstance(former, GMMFormer) and former.is_fitted():
        weights = ", ".join(f"R{r + 1} {float(former.weights_[r]):.3g}" for r in regions)
        return (
            f"GMM component(s) with weight {weights} are the most probable component of no"
            f" interaction (best of n_init = {former.params.n_init} fits)"
        )
    if isinstance(former, RandomFormer) and not former.balanced:
        return "independent random labels: no interaction drew these regions"
    return f"{type(former).__name__} left these regions without interactions"


@dataclass(frozen=True)
class FormerContext:
    """What a former factory may use: clustering parameters, a seed, the VAE's encoding.

    ``gmm`` defaults to the parameters of a default ``representation.regions``.
    """

    seed: int
    gmm: GMMParams = field(default_factory=lambda: GMMParams.from_config(RegionsConfig()))
    latent_encoder: LatentEncoding | None = None
    random_balanced: bool = True


FormerFactory = Callable[[int, FormerContext], RegionFormer]


def _latent(n_regions: int, ctx: FormerContext) -> RegionFormer:
    if ctx.latent_encoder is None:
        raise DataError(
            "the latent region former needs a trained VAE's encoding (FormerContext.latent_encoder)"
        )
    return LatentGMMFormer(ctx.latent_encoder, n_regions, ctx.gmm, ctx.seed)


def _space(method: str) -> FormerFactory:
    space, columns = GMM_SPACES[method]
    name = None if columns is None else method  # a whole space's former is named after it

    def factory(n_regions: int, ctx: FormerContext) -> RegionFormer:
        return SpaceGMMFormer(space, n_regions, ctx.gmm, ctx.seed, columns, name)

    return factory


REGION_FORMERS: dict[str, FormerFactory] = {
    "latent": _latent,
    "effect": _space("effect"),
    "state": _space("state"),
    "action": _space("action"),
    "random": lambda n, ctx: RandomFormer(n, ctx.seed, ctx.random_balanced),
    EFFECT_POSITION: _space(EFFECT_POSITION),
    EFFECT_ROTATION: _space(EFFECT_ROTATION),
}


def register_former(name: str, factory: FormerFactory) -> None:
    """Add (or replace) a region former under ``name``."""
    from latentim.plugins import check_part_name

    check_part_name("region former", name)
    REGION_FORMERS[name] = factory


def former_names() -> tuple[str, ...]:
    """The names :func:`make_former` knows: the built-in formers, then the registered ones."""
    return tuple(REGION_FORMERS)


BUILTIN_FORMERS = frozenset(REGION_FORMERS)


def former_labels(
    method: str, former: RegionFormer, spaces: RegionSpaces, k: int, *, fit: bool = True
) -> np.ndarray:
    """``former.fit_predict(spaces)`` (or ``predict``), checked where the package receives
    it: ``len(spaces)`` int labels in 0..k-1, or a PluginError naming the former, the
    function and the value (or what it raised), before anything is written."""
    function = "fit_predict" if fit else "predict"
    try:
        value = former.fit_predict(spaces) if fit else former.predict(spaces)
    except Exception as exc:
        if method in BUILTIN_FORMERS:
            raise  # ours: a bug, with its traceback under LATENTIM_DEBUG
        raise plugin_raised(f"region former {method!r}", former, function, exc) from exc
    n = len(spaces.state)
    return checked_labels(f"region former {method!r}", former, function, value, n, k)


def make_former(method: str, n_regions: int, context: FormerContext) -> RegionFormer:
    """A fresh, unfitted former of ``method`` with ``n_regions`` regions."""
    try:
        factory = REGION_FORMERS[method]
    except KeyError:
        raise DataError(
            f"unknown region former {method!r}; available: {', '.join(sorted(REGION_FORMERS))}"
        ) from None
    return factory(n_regions, context)
