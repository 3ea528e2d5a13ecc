"""The three readings of PE-IAC's pe_{j,i} (5.2.2) choose different cuts of one hand-made region."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config import load_config
from latentim.iac.agent import build_agent
from latentim.iac.splitting import PE_AGGREGATES, PotentialErrorSplit, potential_errors

# Twelve exemplars on a line, x = 0..11, collected left to right. With k = 1 and
# collection order = x order, a child's expert predicts each exemplar by the previous
# exemplar of the same child, so the online error of exemplar i is the squared step
# d_i = (y_i - y_{i-1})^2, and a child's first exemplar counts 0. A cut between i-1
# and i therefore removes exactly d_i from the children's total.
STEPS = np.array([1, 2, 3, 1, 1, 1, 1, 0, 0, 1, 1], dtype=np.float64)  # s_1..s_11
#  d_i = s_i^2: 1, 4, 9, 1, 1, 1, 1, 0, 0, 1, 1 (sum 20)
X = np.arange(12, dtype=np.float64)[:, None]
Y = np.concatenate([[0.0], np.cumsum(STEPS)])[:, None]
# n_cut_values = 3 puts the cuts at the 1/4, 2/4, 3/4 quantiles: x = 2.5, 5.5, 8.5,
# i.e. children of sizes (3, 9), (6, 6), (9, 3).
#
#   cut   sum_L                 sum_R                   |L| |R|
#   2.5   d1+d2 = 5             d4..d11 = 6              3   9
#   5.5   d1..d5 = 16           d7..d11 = 3              6   6
#   8.5   d1..d8 = 18           d10+d11 = 2              9   3
#
# sum_children  (sum_L + sum_R) / 12: 11/12, 19/12, 20/12   -> 2.5 (it drops the big d3)
# min_child     min(sum_L, sum_R) / 12: 5/12, 3/12, 2/12     -> 8.5 (the smallest sum)
# min_child_mean min(sum_L/|L|, sum_R/|R|):
#               min(5/3, 6/9) = 2/3, min(16/6, 3/6) = 1/2, min(18/9, 2/3) = 2/3 -> 5.5
EXPECTED = {
    "sum_children": (2.5, 11 / 12),
    "min_child": (8.5, 2 / 12),
    "min_child_mean": (5.5, 1 / 2),
}


@pytest.mark.parametrize("aggregate", PE_AGGREGATES)
def test_each_reading_chooses_its_own_cut(aggregate: str) -> None:
    rule = PotentialErrorSplit(k=1, n_cut_values=3, aggregate=aggregate)  # type: ignore[arg-type]
    split = rule.find_split(X, Y, np.arange(12))
    assert split is not None
    value, score = EXPECTED[aggregate]
    assert (split.dim, split.value) == (0, value)
    assert split.score == pytest.approx(score)


def test_the_three_cuts_differ() -> None:
    assert len({cut for cut, _ in EXPECTED.values()}) == 3
    assert set(EXPECTED) == set(PE_AGGREGATES)


def test_child_mean_formula_and_first_exemplar() -> None:
    e = np.array([[np.nan, 1.0, 2.0, np.nan, 4.0, 8.0, 6.0]])
    left = np.array([[True, True, True, False, False, False, False]])
    # the first exemplar of each child adds 0 to its sum and 1 to its size
    assert potential_errors(e, left, "min_child_mean")[0] == pytest.approx(min(3 / 3, 18 / 4))
    with pytest.raises(ValueError, match="aggregate"):
        potential_errors(e, left, "mean")  # type: ignore[arg-type]


def test_an_empty_child_does_not_score_zero() -> None:
    e = np.array([[0.3, 0.6, 0.9]])
    nobody_left = np.zeros((1, 3), dtype=bool)
    # the empty child counts +inf, so the score is the other child's mean, not 0 or NaN
    assert potential_errors(e, nobody_left, "min_child_mean")[0] == pytest.approx(0.6)
    assert potential_errors(e, ~nobody_left, "min_child_mean")[0] == pytest.approx(0.6)


def test_config_reaches_the_split_rule() -> None:
    cfg = load_config("thesis").iac
    assert cfg.pe_aggregate == "min_child_mean"
    for aggregate in PE_AGGREGATES:
        agent = build_agent(cfg.model_copy(update={"pe_aggregate": aggregate}), "pe", seed=0)
        assert agent.split_rule.aggregate == aggregate  # type: ignore[attr-defined]
