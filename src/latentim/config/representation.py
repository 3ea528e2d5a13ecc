"""Sections 6.1, 6.3, 6.4: depth autoencoder, scaling, VAE and region formers.

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
Where the thesis is silent (the autoencoder's layers, epochs, learning rates) the
defaults are the choices documented in docs/representation.md.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from latentim.config.base import StrictModel
from latentim.contract import BUILTIN_METHODS, EFFECT_SPACE_VARIANTS
from latentim.names import MAX_NAME_CHARS, name_problem

VAEVariant = Literal["keras", "torch_default"]
EffectSpaceVariant = Literal["effect_position", "effect_rotation"]  # contract.EFFECT_SPACE_VARIANTS
# The spaces the elbow scan can score: the GMM formers' (Section 6.4), random has none.
_SCANNED_SPACES: tuple[str, ...] = (
    *(m for m in BUILTIN_METHODS if m != "random"),
    *EFFECT_SPACE_VARIANTS,
)

# What a region former or a strategy may be called: it becomes part of file keys
# (labels_<method>_k<K>) and of table cells, so letters, digits and '_' only.
_REGISTRY_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def check_registry_names(names: list[str]) -> list[str]:
    """Names of registered parts (region formers, strategies): well-formed, none twice.

    Whether each is registered is checked when it is used, once the plug-ins are loaded.
    """
    for name in names:
        # a subset of the path-safe names (latentim/names.py), which also bounds the length
        if not _REGISTRY_NAME.fullmatch(name):
            raise ValueError(f"{name!r} is not a name (letters, digits and '_', from a letter)")
        if name_problem(name) is not None:
            raise ValueError(f"{name[:20]!r}... is longer than {MAX_NAME_CHARS} characters")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{', '.join(map(repr, twice))} listed twice")
    return names


class AutoencoderConfig(StrictModel):
    """Section 6.1: convolutional autoencoder 128x128 depth -> 8D -> 128x128."""

    latent_dim: int = Field(8, ge=1, le=1024, description="size of the state S (thesis: 8)")
    channels: list[int] = Field(
        default_factory=lambda: [8, 16, 32, 32],
        min_length=1,
        max_length=6,
        description="output channels of the encoder's conv layers (decoder mirrors them)",
    )
    strides: list[int] = Field(
        default_factory=lambda: [4, 2, 2, 2],
        min_length=1,
        max_length=6,
        description="stride of each conv layer (kernel = 2 x stride); product must divide 128",
    )
    epochs: int = Field(5, ge=1, le=100_000, description="passes over the training images")
    batch_norm: bool = Field(
        True, description="batch normalisation after every hidden conv layer (learns faster)"
    )
    batch_size: int = Field(128, ge=1, le=1_000_000)
    learning_rate: float = Field(1e-3, gt=0, le=10)
    loss: Literal["bce", "mse"] = Field(
        "bce", description="training loss on the [0, 1]-scaled depth (sigmoid output)"
    )
    max_train_images: int = Field(
        0, ge=0, description="train on at most this many images (random subset); 0 = all"
    )
    encode_batch_size: int = Field(
        1024, ge=1, le=1_000_000, description="images per batch when encoding"
    )
    n_figure_images: int = Field(8, ge=1, le=64, description="originals/reconstructions drawn")

    @field_validator("channels", "strides")
    @classmethod
    def _positive(cls, v: list[int]) -> list[int]:
        if any(not 1 <= c <= 1024 for c in v):
            raise ValueError(f"every entry must be >= 1 and <= 1024, got {v}")
        return v

    @model_validator(mode="after")
    def _one_stride_per_layer(self) -> AutoencoderConfig:
        if len(self.strides) != len(self.channels):
            raise ValueError(
                f"strides {self.strides} and channels {self.channels} must have the same length"
            )
        return self


class ScalingConfig(StrictModel):
    """Per-feature min-max scaling of S, A, E to [0, 1] (needed by the VAE's sigmoid + BCE)."""

    fit_on: Literal["all", "vae_train"] = Field(
        "all",
        description="fit min/max on all valid interactions ('all') or on the VAE's 10 % subset",
    )
    clip: bool = Field(True, description="clip values outside the fitted range to [0, 1]")


class VAEConfig(StrictModel):
    """Section 6.3: 18 -> 9 (ReLU) -> 3 (mu, spread), symmetric decoder, sigmoid, BCE + KL."""

    variant: VAEVariant = Field(
        "keras",
        description=(
            "keras: the Keras VAE example of 2019 (Glorot-uniform weights, zero biases,"
            " log-variance head, Keras Adam with epsilon 1e-7, Keras BCE); torch_default:"
            " PyTorch's initialisation, log-sigma head, torch Adam (the fits before issue 11)"
        ),
    )
    seed_index: int = Field(
        0,
        ge=0,
        le=1_000_000,
        description=(
            "which VAE seed: 0 = streams vae.init / vae.train of the root seed,"
            " k > 0 = vae.init.k / vae.train.k (same data subset and scaling)"
        ),
    )
    active_kl_nats: float = Field(
        0.01, gt=0, le=1000, description="a latent dimension whose mean KL exceeds this is active"
    )
    hidden_dim: int = Field(9, ge=1, le=100_000)
    latent_dim: int = Field(3, ge=1, le=1024)
    train_fraction: float = Field(0.1, gt=0, le=1, description="share of interactions trained on")
    batch_size: int = Field(100, ge=1, le=1_000_000)
    epochs: int = Field(
        300, ge=1, le=1_000_000, description="thesis silent; see docs/representation.md"
    )
    learning_rate: float = Field(1e-3, gt=0, le=10, description="Adam; Keras default")


class RegionsConfig(StrictModel):
    """Section 6.4 and 8: GMM regions (tied covariance), elbow, baselines, characterisation."""

    n_regions: int = Field(5, ge=2, le=1000, description="regions used by default (thesis: 5)")
    region_counts: list[int] = Field(
        default_factory=lambda: [2, 3, 4, 5, 6, 7],
        min_length=1,
        description="region counts fitted for Table 8.2 (n_regions is always added)",
    )
    methods: list[str] = Field(
        default_factory=lambda: list(BUILTIN_METHODS),
        min_length=1,
        description="region formers: built-in or registered by a plug-in (docs/plugins.md)",
    )
    covariance_type: Literal["full", "tied", "diag", "spherical"] = "tied"
    n_init: int = Field(
        10,
        ge=1,
        le=1000,
        description=(
            "GMM initialisations (k-means starts) per fit, the best log-likelihood kept;"
            " scikit-learn's default is 1"
        ),
    )
    elbow_n_init: int = Field(
        1,
        ge=1,
        le=1000,
        description=(
            "GMM initialisations per fit of the elbow scan (its cost grows linearly with"
            " it; the elbow is only reported)"
        ),
    )
    max_iter: int = Field(
        100, ge=1, le=1_000_000, description="GMM EM iterations (scikit-learn default)"
    )
    tol: float = Field(1e-3, gt=0, le=1000)
    reg_covar: float = Field(1e-6, ge=0, le=1000, description="added to the covariance diagonal")
    elbow_min: int = Field(
        2, ge=1, le=1000, description="smallest component count of the elbow scan"
    )
    elbow_max: int = Field(
        20, ge=2, le=1000, description="largest component count of the elbow scan"
    )
    elbow_methods: list[str] = Field(
        default_factory=lambda: [m for m in BUILTIN_METHODS if m != "random"],
        description=(
            "spaces whose log-likelihood curve is scanned for the elbow (built-in; the"
            " effect-space variants are scanned whenever they are fitted)"
        ),
    )
    effect_space_variants: list[EffectSpaceVariant] = Field(
        default_factory=list,
        description=(
            "EffectIM's effect-space variants to fit beside `methods`, with their elbow scans"
            " (docs/preregistration.md §4): effect_position clusters (dx, dy, dz),"
            " effect_rotation (sin, cos of dphi_z); grid effect_spaces explores them."
            " None by default: the thesis has them not, and Fig. 8.2's EffectIM is `effect`"
        ),
    )
    random_balanced: bool = Field(
        True, description="random regions of equal size (a shuffled round robin) vs iid labels"
    )
    lifted_threshold_m: float = Field(
        0.05, gt=0, le=1, description="dz above this counts as lifted"
    )
    label_share: float = Field(
        0.6, gt=0.34, le=1, description="share of an aperture needed to name a region after it"
    )

    @field_validator("region_counts")
    @classmethod
    def _counts_at_least_two(cls, v: list[int]) -> list[int]:
        if any(not 2 <= k <= 1000 for k in v):
            raise ValueError(f"every region count must be >= 2 and <= 1000, got {v}")
        return v

    @field_validator("methods")
    @classmethod
    def _method_names(cls, v: list[str]) -> list[str]:
        return check_registry_names(v)

    @field_validator("elbow_methods")
    @classmethod
    def _builtin_spaces(cls, v: list[str]) -> list[str]:
        unknown = [m for m in v if m not in (*BUILTIN_METHODS, *EFFECT_SPACE_VARIANTS)]
        if unknown:
            raise ValueError(
                f"{', '.join(map(repr, unknown))}: the elbow scans the spaces of the built-in"
                f" formers only ({', '.join(BUILTIN_METHODS)})"
            )
        return v

    @field_validator("effect_space_variants")
    @classmethod
    def _variants_once(cls, v: list[str]) -> list[str]:
        return check_registry_names(v)

    @model_validator(mode="after")
    def _elbow_range(self) -> RegionsConfig:
        if self.elbow_max <= self.elbow_min:
            raise ValueError(
                f"elbow_max ({self.elbow_max}) must be larger than elbow_min ({self.elbow_min})"
            )
        return self

    def all_counts(self) -> list[int]:
        """Every region count to fit: ``region_counts`` plus ``n_regions``, sorted."""
        return sorted({*self.region_counts, self.n_regions})

    def fitted_methods(self) -> list[str]:
        """Every region former to fit: ``methods``, then the effect-space variants asked for.

        >>> RegionsConfig(effect_space_variants=["effect_rotation"]).fitted_methods()[-2:]
        ['random', 'effect_rotation']
        """
        return [*self.methods, *(m for m in self.effect_space_variants if m not in self.methods)]

    def scanned_spaces(self) -> list[str]:
        """The spaces of the elbow scan: ``elbow_methods`` and every fitted variant's."""
        variants = [m for m in self.fitted_methods() if m in EFFECT_SPACE_VARIANTS]
        spaces = [*self.elbow_methods, *(m for m in variants if m not in self.elbow_methods)]
        return [m for m in spaces if m in _SCANNED_SPACES]


class RepresentationConfig(StrictModel):
    """Sections 6.1, 6.3, 6.4: depth autoencoder, scaling, VAE and region formers."""

    autoencoder: AutoencoderConfig = Field(default_factory=AutoencoderConfig)
    scaling: ScalingConfig = Field(default_factory=ScalingConfig)
    vae: VAEConfig = Field(default_factory=VAEConfig)
    regions: RegionsConfig = Field(default_factory=RegionsConfig)
    fit_threads: int = Field(
        1,
        ge=1,
        le=1024,
        description=(
            "torch and BLAS/OpenMP threads of every fit process, whatever OMP_NUM_THREADS"
            " says: a sum split over more threads is added in another order, so the models"
            " depend on it (1: the documented numbers); `latentim fit -j N` gives the speed"
        ),
    )
    predictability_folds: int = Field(
        5,
        ge=0,
        le=1000,
        description=(
            "folds of the (S, A) predictability bound the fit writes as predictability.csv"
            " (latentim.data.predictability, seeded by the root seed); 0: not computed"
        ),
    )

    @field_validator("predictability_folds")
    @classmethod
    def _zero_or_two_folds(cls, v: int) -> int:
        if v == 1:
            raise ValueError("1 fold has no held-out points: give 0 (skip) or at least 2")
        return v
