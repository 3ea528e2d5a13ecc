"""The report's analysis choices: what the thesis leaves open in Chapter 8 (docs/report.md).

Defaults are the thesis's values where it gives one (the 16-step windows, the Kruskal-Wallis
interval [0, 139], the 0.001 of Fig. 8.2(b)) and our choices where it does not.

>>> ReportConfig().kruskal_interval
(0, 139)
>>> ReportConfig(kruskal_from=10, kruskal_to=50).kruskal_interval
(10, 50)
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, ValidationInfo, field_validator

from latentim.config.base import StrictModel

SmoothingMode = Literal["centred", "trailing"]
MAX_STEP = 10_000_000  # far beyond any exploration; a larger step is a typing mistake


class ReportConfig(StrictModel):
    """How ``latentim report`` and ``latentim sensitivity`` smooth, test and draw."""

    smoothing_window: int = Field(
        16, ge=1, le=100_000, description="alpha of the LP moving average (thesis: 16)"
    )
    smoothing_mode: SmoothingMode = Field(
        "centred", description="centred (peaks stay in place) or trailing (causal) window"
    )
    levene_alpha: float = Field(
        0.05, gt=0, lt=1, description="Levene p below this: Games-Howell instead of Tukey HSD"
    )
    fig8_2b_alpha: float = Field(
        0.001, gt=0, lt=1, description="the level LatentIM must stay below EffectIM at"
    )
    kruskal_from: int = Field(
        0, ge=0, le=MAX_STEP, description="first step of Section 8.3's Kruskal-Wallis test"
    )
    kruskal_to: int = Field(
        139, ge=0, le=MAX_STEP, description="last step of Section 8.3's Kruskal-Wallis test"
    )
    min_leader_segment: int = Field(
        5, ge=1, le=100_000, description="shortest stretch of one leader that makes a point"
    )
    point_alpha: float = Field(
        0.05, gt=0, lt=1, description="'>' (p below this) or '~' in the point orderings"
    )
    dpi: int = Field(110, ge=50, le=300, description="resolution of the PNG figures")

    @field_validator("kruskal_to")
    @classmethod
    def _not_before_from(cls, v: int, info: ValidationInfo) -> int:
        low = info.data.get("kruskal_from")
        if low is not None and not v >= low:
            raise ValueError(f"must be >= kruskal_from = {low}")
        return v

    @property
    def kruskal_interval(self) -> tuple[int, int]:
        """The steps of the Kruskal-Wallis test, both included."""
        return self.kruskal_from, self.kruskal_to


# The Field above is where the default resolution is written; figure makers outside the
# report (Chapter 5's own figures) read it from here.
DEFAULT_DPI: int = ReportConfig.model_fields["dpi"].default
