"""Sections 6.5, 6.6, 8.4.3: forward models, bootstrapping, learning progress, strategies, probes.

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
Values the thesis does not give (batch size, Adam constants, initialisation, what happens
with a short error history or an exhausted region) are documented in docs/exploration.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from latentim.config.base import ConfigError, StrictModel
from latentim.config.representation import check_registry_names
from latentim.config.teachers import TeachersConfig
from latentim.contract import (
    BUILTIN_METHODS,
    EFFECT_SPACES,
    EFFECT_SPACES_METHODS,
    EFFECT_SPACES_RUNS,
    FIG8_2,
    STRATEGIES,
    TABLE8_1,
    TABLE8_2,
    TEACHERS_GRID,
    TEACHERS_RUNS,
    TEACHERS_STRATEGIES,
    THESIS_RUNS,
)
from latentim.names import name_problem

KernelChoice = Literal["auto", "native", "torch"]


def check_epsilon(epsilon: float) -> float:
    """IME's epsilon (6.6) is a probability: ConfigError (a ValueError) outside [0, 1]."""
    if not 0.0 <= epsilon <= 1.0:
        raise ConfigError(f"epsilon = {epsilon} is outside [0, 1]")
    return epsilon


class GridSpec(StrictModel):
    """A named experiment grid: every combination of its lists, `runs` repetitions each."""

    # Names of region formers and strategies, built-in or registered by a plug-in
    # (docs/plugins.md); the grid checks them against the registries when it runs.
    methods: list[str] = Field(default_factory=lambda: ["latent"], min_length=1)
    strategies: list[str] = Field(default_factory=lambda: ["ime"], min_length=1)
    epsilons: list[float] | None = Field(None, description="None: exploration.epsilon")
    region_counts: list[int] | None = Field(None, description="None: exploration.n_regions")
    runs: int = Field(30, ge=1, le=1_000_000)

    @field_validator("methods", "strategies")
    @classmethod
    def _names(cls, v: list[str]) -> list[str]:
        return check_registry_names(v)

    @field_validator("epsilons")
    @classmethod
    def _epsilons_in_unit(cls, v: list[float] | None) -> list[float] | None:
        for eps in v or []:
            check_epsilon(eps)
        return v

    @field_validator("region_counts")
    @classmethod
    def _counts_positive(cls, v: list[int] | None) -> list[int] | None:
        for k in v or []:
            if not 1 <= k <= 1000:
                raise ValueError(f"{k} must lie in [1, 1000]")
        return v


def _thesis_grids() -> dict[str, GridSpec]:
    three = ["latent", "effect", "random"]
    return {
        # Fig. 8.2 / 8.3 / 8.4: five region formers.
        FIG8_2: GridSpec(methods=list(BUILTIN_METHODS), runs=THESIS_RUNS[FIG8_2]),
        # Table 8.1 and Fig. 8.5: epsilon.
        TABLE8_1: GridSpec(
            methods=three, epsilons=[0.0, 0.5, 0.7, 1.0], runs=THESIS_RUNS[TABLE8_1]
        ),
        # Table 8.2: number of regions.
        TABLE8_2: GridSpec(
            methods=three, region_counts=[2, 3, 4, 5, 6, 7], runs=THESIS_RUNS[TABLE8_2]
        ),
        # Section 8.4.3: exploration strategies in the latent space (the thesis gives no N;
        # GridSpec's default).
        STRATEGIES: GridSpec(methods=["latent"], strategies=["ime", "fc", "sgs"]),
        # Not the thesis's: EffectIM on the full effect, its position and its rotation
        # (docs/preregistration.md §4), at Fig. 8.2's region count (exploration.n_regions).
        # Its variants' labels exist once the fit asks for them
        # (representation.regions.effect_space_variants).
        EFFECT_SPACES: GridSpec(methods=list(EFFECT_SPACES_METHODS), runs=EFFECT_SPACES_RUNS),
        # Not the thesis's either (issue 20, docs/teachers.md): IME, FC, SGS and the
        # teachers of latentim.exploration.teachers on LatentIM's regions.
        TEACHERS_GRID: GridSpec(
            methods=["latent"], strategies=list(TEACHERS_STRATEGIES), runs=TEACHERS_RUNS
        ),
    }


class ExplorationConfig(StrictModel):
    """Forward models, bootstrapping, learning progress, strategies and probes."""

    # Forward model (6.5): 13 -> hidden (ReLU) -> 5, MSE, Adam.
    hidden_units: int = Field(
        512, ge=1, le=65_536, description="hidden layer of every forward model"
    )
    epochs: int = Field(
        5, ge=1, le=10_000, description="epochs on all the FM's data at each step (6.5)"
    )
    batch_size: int = Field(
        32, ge=1, le=1_000_000, description="FM minibatch size (thesis silent; Keras's)"
    )
    learning_rate: float = Field(1e-3, gt=0, le=10, description="Adam lr (thesis silent; Keras's)")
    adam_beta1: float = Field(0.9, ge=0, lt=1)
    adam_beta2: float = Field(0.999, ge=0, lt=1)
    adam_eps: float = Field(1e-7, gt=0, le=1, description="Keras's default epsilon")

    # Bootstrapping (6.6) and the exploration loop (6.6, 8).
    K: int = Field(128, ge=1, le=1_000_000, description="bootstrap samples per forward model")
    kappa: int = Field(
        16, ge=1, le=1_000_000, description="samples per bootstrap batch / exploration step"
    )
    theta: int = Field(16, ge=1, le=100_000, description="LP window (Eq. 6.1-6.2)")
    epsilon: float = Field(0.3, ge=0.0, le=1.0, description="IME epsilon-greedy")
    steps: int = Field(400, ge=1, le=1_000_000, description="exploration steps per run")
    n_regions: int = Field(
        5, ge=1, le=1000, description="regions per run unless a grid says otherwise"
    )
    probe_every: int = Field(
        10, ge=1, le=1_000_000, description="probe all regions every this many steps"
    )

    # Choices where the thesis is silent (docs/exploration.md).
    lp_short_history: Literal["truncate", "unexplored_first"] = Field(
        "truncate",
        description="fewer than 2*theta+1 errors: truncate the windows at the first record, "
        "or leave LP undefined (NaN), which the greedy choice treats as +inf",
    )
    exhausted_sampling: Literal["recycle", "duplicate"] = Field(
        "recycle",
        description="a region whose points are all taken starts a new random pass; "
        "recycle: the training set stays the distinct points; duplicate: repeats are appended",
    )
    tie_break: Literal["random", "lowest"] = Field("random", description="ties of the LP argmax")
    sgs_region: int | None = Field(
        None, ge=0, le=999, description="the region SGS explores; None: drawn per run from its seed"
    )

    # Engine.
    engine_kernel: KernelChoice = Field(
        "auto",
        description="how the engine trains: native (the fused C kernel, compiled on first use), "
        "torch (batched matmuls), auto (native when a C compiler is at hand, else torch)",
    )
    shard_runs: int = Field(
        50, ge=1, le=1_000_000, description="runs per lockstep shard (the unit of resume)"
    )
    engine_chunk: int = Field(
        64,
        ge=0,
        le=1_000_000,
        description="torch kernel: models per batched matmul (fits L2; 0: all active at once)",
    )
    flush_denormals: bool = Field(
        True,
        description="flush float denormals to zero while training (Adam moments of dead ReLU "
        "units decay into denormals, which cost ~100x per operation on x86)",
    )
    torch_threads: int = Field(1, ge=1, le=1024, description="torch threads per process")
    decomposed_probes: bool = Field(
        True,
        description="also record probe_decomposition.parquet: the thesis probe per channel,"
        " over unseen points, (S, A)-routed, and the region-mean floor (docs/exploration.md)",
    )

    # Region choosers that are not the thesis's (docs/teachers.md): their parameters.
    teachers: TeachersConfig = Field(default_factory=TeachersConfig)

    grids: dict[str, GridSpec] = Field(default_factory=_thesis_grids)

    @field_validator("grids")
    @classmethod
    def _grid_names(cls, v: dict[str, GridSpec]) -> dict[str, GridSpec]:
        # a grid's name becomes the report's figures/{grid}.png and tables/{grid}_*.csv
        for name in v:
            problem = name_problem(name)
            if problem is not None:
                raise ValueError(f"grid name {name!r}: {problem}")
        return v

    @model_validator(mode="after")
    def _check_bootstrap(self) -> ExplorationConfig:
        if self.K % self.kappa != 0:
            raise ValueError(
                f"K = {self.K} is not a multiple of kappa = {self.kappa}: bootstrapping records "
                "K/kappa errors per forward model; choose K = n * kappa"
            )
        if self.sgs_region is not None:
            counts = {self.n_regions}
            for spec in self.grids.values():
                if "sgs" in spec.strategies:
                    counts.update(spec.region_counts or [self.n_regions])
            if self.sgs_region >= min(counts):
                raise ValueError(
                    f"sgs_region = {self.sgs_region} is not a region of every SGS run "
                    f"(the smallest region count is {min(counts)}; regions are 0..k-1)"
                )
        return self
