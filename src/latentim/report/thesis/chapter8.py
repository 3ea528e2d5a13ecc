"""The numbers and claims of thesis Chapter 8, copied from the text, to set beside ours."""

from __future__ import annotations

from typing import NamedTuple


class Table81Row(NamedTuple):
    """One row of Table 8.1: the ANOVA's F and each method's mean weighted MSE."""

    f: float
    mu_latent: float
    mu_effect: float
    mu_random: float


class Table82Row(NamedTuple):
    """One row of Table 8.2: each method's mean and sd, the stars of the three pairs
    (L-E, L-R, E-R) and the method marked (italic) as the significantly lowest, or None."""

    mu_latent: float
    sd_latent: float
    mu_effect: float
    sd_effect: float
    mu_random: float
    sd_random: float
    stars_latent_effect: str
    stars_latent_random: str
    stars_effect_random: str
    lowest: str | None

    def mean(self, method: str) -> float:
        return float(getattr(self, f"mu_{method}"))

    def sd(self, method: str) -> float:
        return float(getattr(self, f"sd_{method}"))

    @property
    def stars(self) -> tuple[str, str, str]:
        """The stars of the pairs L-E, L-R, E-R, in that order."""
        return (self.stars_latent_effect, self.stars_latent_random, self.stars_effect_random)


class ThesisPoint(NamedTuple):
    """A point A-D of Figure 8.4: the region that leads there, and what the text states."""

    leader: str
    statement: str


# Table 8.1: epsilon -> its row; F(2, 87), N = 30 per method;
# "each pair is different with p < 0.001" (Tukey HSD).
TABLE8_1_DF: tuple[int, int] = (2, 87)
TABLE8_1_PAIR_P = 0.001
TABLE8_1: dict[float, Table81Row] = {
    0.0: Table81Row(1680.05, 0.007121, 0.009238, 0.011895),
    0.5: Table81Row(3635.97, 0.006753, 0.009065, 0.011748),
    0.7: Table81Row(3873.38, 0.006724, 0.009093, 0.011675),
    1.0: Table81Row(4291.49, 0.006819, 0.008934, 0.011766),
}
TABLE8_1_PAIR_STARS = "***"

# Table 8.2: clusters -> its row.
TABLE8_2: dict[int, Table82Row] = {
    2: Table82Row(
        0.009876, 0.000293, 0.009090, 0.000232, 0.010308, 0.000302, "***", "***", "***", "effect"
    ),
    3: Table82Row(
        0.009714, 0.000354, 0.008502, 0.000231, 0.011000, 0.000210, "***", "***", "***", "effect"
    ),
    4: Table82Row(
        0.008451, 0.000352, 0.008391, 0.000203, 0.011424, 0.000258, "ns", "***", "***", None
    ),
    5: Table82Row(
        0.006836, 0.000194, 0.009195, 0.000255, 0.011787, 0.000199, "***", "***", "***", "latent"
    ),
    6: Table82Row(
        0.008892, 0.000260, 0.010928, 0.000264, 0.012116, 0.000186, "***", "***", "***", "latent"
    ),
    7: Table82Row(
        0.007666, 0.000291, 0.010956, 0.000231, 0.012588, 0.000186, "***", "***", "***", "latent"
    ),
}
TABLE8_2_DIFFS: dict[int, tuple[float, float, float]] = {
    2: (0.00079, -0.00043, -0.00122),
    3: (0.00121, -0.00129, -0.00250),
    4: (0.00006, -0.00297, -0.00303),
    5: (-0.00236, -0.00495, -0.00259),
    6: (-0.00204, -0.00322, -0.00119),
    7: (-0.00329, -0.00492, -0.00163),
}

# Section 8.4.3, last step, Mann-Whitney U ("less than"): means and the thesis's p bounds.
STRATEGY_DY_CM = {"ime": 4.281, "fc": 4.437, "sgs": 17.986}
STRATEGY_DPHI_DEG = {"ime": 8.0567, "fc": 8.3312, "sgs": 8.7922}
# (a, b) -> p bound for "error of a is less than error of b"
STRATEGY_DY_P = {("ime", "fc"): 0.01, ("ime", "sgs"): 0.001, ("fc", "sgs"): 0.001}
STRATEGY_DPHI_P = {("ime", "fc"): 0.001, ("ime", "sgs"): 0.001, ("fc", "sgs"): 0.001}

# Section 8.2 / Figure 8.2(b):
# "after t = 50, LatentIM and EffectIM differ significantly, p < 0.001".
FIG8_2B_STEP = 50
FIG8_2B_ALPHA = 0.001
# Figure 8.2(a): the five methods it compares, and their ranking read from the text (lowest
# error first); "EffectIM and StateIM perform similarly", so only latent first and random
# last are claims.
FIG8_2_METHODS: tuple[str, ...] = ("latent", "effect", "state", "action", "random")
FIG8_2A_BEST = "latent"
FIG8_2A_WORST = "random"
# The number of regions (clusters) of every experiment but Table 8.2's: "5 by default".
N_REGIONS = 5
# Where Figure 8.2(a)'s curves end: the thesis gives no number in Section 8.2, but Table 8.2's
# 5-cluster row is the same setting ("the given hyper-parameters except for the number of
# clusters"; 30 runs instead of 40), last exploration step.
FIG8_2A_END: dict[str, float] = {
    "latent": TABLE8_2[N_REGIONS].mu_latent,
    "effect": TABLE8_2[N_REGIONS].mu_effect,
    "random": TABLE8_2[N_REGIONS].mu_random,
}

# Section 8.3 / Figure 8.4: the developmental order, and Kruskal-Wallis on t in [0, 139]:
# "H(4), p < 0.01" over the five regions.
DEVELOPMENTAL_ORDER: tuple[str, ...] = ("l_pinch", "l_power", "n_pinch", "n_push", "n_power")
KRUSKAL_INTERVAL: tuple[int, int] = (0, 139)
KRUSKAL_DF = len(DEVELOPMENTAL_ORDER) - 1
KRUSKAL_P = 0.01
# Points A-D of Figure 8.4 as the thesis states them: (leader, statement).
POINTS: dict[str, ThesisPoint] = {
    "A": ThesisPoint(
        "l_pinch",
        "l_pinch > l_power (p<0.05); l_power > rest (p<0.001); "
        "n_pinch ~ n_push (ns); n_push > n_power (p<0.01)",
    ),
    "B": ThesisPoint(
        "l_power",
        "l_power > l_pinch (p<0.05); l_pinch > n_push, n_pinch (p<0.001); "
        "n_push ~ n_pinch (ns); both > n_power (p<0.01)",
    ),
    "C": ThesisPoint(
        "n_pinch",
        "n_pinch > n_push (p<0.05); l_pinch < n_push (p<0.05); l_pinch > n_power (p<0.001)",
    ),
    "D": ThesisPoint("n_push", "n_push > n_pinch (p<0.05)"),
}
