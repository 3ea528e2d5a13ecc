"""Chapter 5: the 2D playground, IAC (V-IAC / PE-IAC) and its evaluation (5.3, 5.4).

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
Where the thesis is silent the choice and its reason are in docs/iac.md.
"""

from __future__ import annotations

from typing import Literal, get_args

from pydantic import Field, ValidationInfo, field_validator

from latentim.config.base import StrictModel

#: The three readings of 5.2.2's pe_{j,i} (``iac.splitting.potential_errors``, docs/iac.md).
PEAggregate = Literal["min_child_mean", "min_child", "sum_children"]
PE_AGGREGATES: tuple[str, ...] = get_args(PEAggregate)


class AreaRect(StrictModel):
    """An axis-aligned area ``x_min <= x < x_max, y_min <= y < y_max`` of the world.

    An upper edge equal to the world size also holds positions on that wall.
    """

    x_min: float = Field(ge=0)
    x_max: float = Field(gt=0)
    y_min: float = Field(ge=0)
    y_max: float = Field(gt=0)

    @field_validator("x_max", "y_max")
    @classmethod
    def _above_min(cls, v: float, info: ValidationInfo) -> float:
        axis = (info.field_name or "x")[0]
        low = info.data.get(f"{axis}_min")
        if low is not None and not v > low:
            raise ValueError(f"must be > {axis}_min = {low}")
        return v


class PlaygroundConfig(StrictModel):
    """Section 5.3: the 8x8 world; A2 sticky and A3 random, A1 (slippery) is the rest.

    The thesis's Figure 5.1 is lost; the default layout is inferred from the cut values
    reported in 5.4.1 (x = 0.805 near the A1/A2 border, y = 1.147 near the A1/A3 border).
    """

    size: float = Field(8.0, gt=0, le=1000, description="side of the square world")
    reverse_below: float = Field(
        0.33, gt=0, lt=1, description="f below this reverses the motor command"
    )
    keep_from: float = Field(
        0.66, gt=0, lt=1, description="f at or above this keeps the command; between: zero"
    )
    slippery_factor: float = Field(3.0, gt=0, le=100, description="A1 multiplies h, v by this")
    sticky_divisor: float = Field(2.0, gt=0, le=100, description="A2 divides h, v by this")
    random_move_scale: float = Field(
        1.0,
        gt=0,
        le=100,
        description="A3 replaces (h, v) by a uniform draw in [-scale, scale)^2",
    )
    sticky_area: AreaRect = Field(
        default_factory=lambda: AreaRect(x_min=0.0, x_max=1.0, y_min=0.0, y_max=8.0)
    )
    random_area: AreaRect = Field(
        default_factory=lambda: AreaRect(x_min=1.0, x_max=8.0, y_min=0.0, y_max=1.0)
    )

    @field_validator("keep_from")
    @classmethod
    def _above_reverse(cls, v: float, info: ValidationInfo) -> float:
        low = info.data.get("reverse_below")
        if low is not None and not v > low:
            raise ValueError(f"must be > reverse_below = {low}")
        return v

    @field_validator("sticky_area", "random_area")
    @classmethod
    def _inside(cls, v: AreaRect, info: ValidationInfo) -> AreaRect:
        size = info.data.get("size")
        if size is not None and (v.x_max > size or v.y_max > size):
            raise ValueError(f"reaches past the world size {size} (x_max, y_max <= size)")
        return v


class IACConfig(StrictModel):
    """Chapter 5: the 2D playground, IAC (V-IAC / PE-IAC) and its evaluation (5.3, 5.4)."""

    playground: PlaygroundConfig = Field(default_factory=PlaygroundConfig)

    # --- the IAC loop (5.2, 5.3.2)
    n_iterations: int = Field(5000, ge=1, le=1_000_000, description="exemplars per run")
    split_threshold: int = Field(
        1000, ge=4, le=100_000, description="a leaf splits when it holds this many exemplars"
    )
    n_candidates: int = Field(100, ge=1, le=100_000, description="candidate SM vectors per step")
    epsilon: float = Field(0.3, ge=0, le=1, description="probability of a random candidate")
    theta: int = Field(30, ge=1, le=10_000, description="LP smoothing parameter (Eq. 5.2-5.3)")
    tau: int = Field(5, ge=1, le=10_000, description="LP time window (Eq. 5.3-5.4)")
    lp_divisor: Literal["theta", "window"] = Field(
        "theta",
        description="Eq. 5.2 sums theta+1 errors; 'theta' divides by theta as written, "
        "'window' by theta+1 (a plain mean); LP ranks regions the same either way",
    )
    n_cut_values: int = Field(10, ge=1, le=1000, description="cut values tried per dimension")
    cut_placement: Literal["quantile", "uniform"] = Field(
        "quantile",
        description="cuts at the i/(n+1) quantiles of the region's exemplars, or evenly "
        "spaced between their min and max",
    )
    candidate_position: Literal["uniform", "current"] = Field(
        "uniform",
        description="x, y of candidate SM vectors: sampled uniformly with h, v, f (5.2.5), "
        "or the robot's current position (its previous outcome)",
    )

    # --- KNN experts (5.2.3; k is not given in the thesis)
    knn_k: int = Field(5, ge=1, le=1000, description="neighbours of the KNN experts")
    knn_scale_inputs: bool = Field(
        True, description="scale each SM dimension to [0, 1] by its range before distances"
    )

    # --- PE-IAC (5.2.2)
    pe_online_order: Literal["time", "sorted"] = Field(
        "time",
        description="order in which a hypothetical child's expert sees its exemplars: "
        "the order they were collected, or sorted along the cut dimension",
    )
    pe_aggregate: PEAggregate = Field(
        "min_child_mean",
        description="pe_{j,i} of 5.2.2: min over the two children of the child's mean "
        "error (its error sum / its own size), or of its error sum / |parent| "
        "('min_child'), or the sum of both children's errors / |parent| ('sum_children', "
        "'total potential error'); why the default, in docs/iac.md",
    )
    pe_child_errors: Literal["online", "empty"] = Field(
        "online",
        description="a PE-IAC child's error list starts with its online errors from the "
        "split search (in collection order), or empty",
    )
    pe_max_neighbour_columns: int = Field(
        64,
        ge=1,
        le=100_000,
        description="speed only: nearest parent neighbours scanned before the exact fallback",
    )

    # --- evaluation (5.4.3)
    training_sizes: list[int] = Field(
        default_factory=lambda: [1000, 2000, 3000, 4000, 5000],
        description="evaluate the tree after this many iterations",
    )
    n_test_sets: int = Field(10, ge=1, le=1000)
    test_set_size: int = Field(2000, ge=1, le=1_000_000)
    n_seeds: int = Field(20, ge=1, le=10_000, description="runs per method in a comparison")

    # --- figures (5.4.1, 5.4.2)
    frequency_smoothing_window: int = Field(
        100, ge=1, le=100_000, description="moving-average window of Fig. 5.3"
    )
    error_smoothing_window: int = Field(
        30, ge=1, le=100_000, description="moving-average window of Fig. 5.4"
    )
    a3_leaf_share: float = Field(
        0.5,
        gt=0,
        le=1,
        description="a leaf counts as an A3 leaf when at least this share of its "
        "exemplars lie in A3",
    )

    @field_validator("training_sizes")
    @classmethod
    def _sizes(cls, v: list[int], info: ValidationInfo) -> list[int]:
        if not v or any(s < 1 for s in v) or sorted(set(v)) != v:
            raise ValueError("must be a non-empty increasing list of positive ints")
        n = info.data.get("n_iterations")
        if n is not None and v[-1] > n:
            raise ValueError(f"sizes must be <= n_iterations = {n}")
        return v
