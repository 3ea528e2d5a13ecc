"""Parameters of the teachers that choose among the fixed regions (docs/teachers.md).

None of them is the thesis's: EXP3 / EXP3.S are Graves et al. (2017)'s bandits, the
absolute-learning-progress choosers are ALP-GMM's (Portelas et al. 2019) rule over the
regions. Defaults are those papers' values; where a paper leaves a choice, the field says
which one was made.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from latentim.config.base import StrictModel


class TeachersConfig(StrictModel):
    """EXP3 / EXP3.S (Graves et al. 2017, Sec. 2.1, 3.1) and ALP choosers (Portelas 2019)."""

    eta: float = Field(
        1e-3, gt=0, le=100, description="EXP3 / EXP3.S step size eta (Graves et al. 2017, Sec. 5)"
    )
    beta: float = Field(
        0.0, ge=0, le=1, description="EXP3.S reward bias beta (Graves et al. 2017: 0)"
    )
    epsilon: float = Field(
        0.05, ge=0, le=1, description="EXP3.S uniform share epsilon of the policy (Graves: 0.05)"
    )
    alpha: float | None = Field(
        None,
        ge=0,
        le=1,
        description="EXP3.S weight sharing alpha_t; None: alpha_t = 1/t, t the update count",
    )
    reward_low_quantile: float = Field(
        0.2, ge=0, lt=1, description="reward rescaling: below this quantile the reward is -1"
    )
    reward_high_quantile: float = Field(
        0.8, gt=0, le=1, description="reward rescaling: above this quantile the reward is +1"
    )
    reward_history: int = Field(
        1000,
        ge=1,
        le=10_000_000,
        description="rewards whose quantiles rescale the next one (the most recent ones)",
    )
    alp_random_share: float = Field(
        0.2,
        ge=0,
        le=1,
        description="ALP choosers: share of uniformly random regions (ALP-GMM's 20 %)",
    )

    @model_validator(mode="after")
    def _quantiles_ordered(self) -> TeachersConfig:
        if not self.reward_low_quantile < self.reward_high_quantile:
            raise ValueError(
                f"reward_low_quantile = {self.reward_low_quantile} is not "
                f"below reward_high_quantile = {self.reward_high_quantile}"
            )
        return self
