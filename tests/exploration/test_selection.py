"""Each strategy's choice on fixed inputs; epsilon = 0 greedy, epsilon = 1 uniform."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from latentim.exploration.data_model import RunSpec
from latentim.exploration.selection import (
    STRATEGIES,
    EpsilonGreedy,
    FixedCurriculum,
    RandomSelection,
    SingleGoal,
    greedy,
    make_strategy,
    register_strategy,
    strategy_names,
)
from latentim.exploration.streams import stream

LP = np.array([0.1, 0.5, -0.2, 0.3])


def rngs(n: int) -> list[np.random.Generator]:
    return [stream(0, "select", g) for g in range(n)]


def test_epsilon_zero_is_greedy() -> None:
    assert {EpsilonGreedy(0.0).select(s, LP, r) for s, r in enumerate(rngs(200))} == {1}


def test_epsilon_one_is_uniform() -> None:
    picks = [EpsilonGreedy(1.0).select(s, LP, r) for s, r in enumerate(rngs(4000))]
    counts = np.bincount(picks, minlength=4)
    assert stats.chisquare(counts).pvalue > 1e-3
    assert counts.min() > 800


def test_epsilon_mixes_in_the_right_proportion() -> None:
    picks = np.array([EpsilonGreedy(0.3).select(0, LP, r) for r in rngs(4000)])
    # Greedy pick 1 with probability 0.7 + 0.3/4.
    assert abs((picks == 1).mean() - 0.775) < 0.03


def test_fixed_curriculum_and_single_goal() -> None:
    fc = FixedCurriculum()
    assert [fc.select(s, LP, r) for s, r in enumerate(rngs(9))] == [0, 1, 2, 3, 0, 1, 2, 3, 0]
    assert {SingleGoal(2).select(s, LP, r) for s, r in enumerate(rngs(20))} == {2}
    with pytest.raises(ValueError, match="sgs_region = 7"):
        SingleGoal(7).select(0, LP, rngs(1)[0])


def test_random_selection_covers_all_regions() -> None:
    picks = {RandomSelection().select(s, LP, r) for s, r in enumerate(rngs(100))}
    assert picks == {0, 1, 2, 3}


def test_nan_counts_as_unexplored_and_ties_are_broken() -> None:
    lp = np.array([0.2, np.nan, 0.9])
    assert greedy(lp, rngs(1)[0]) == 1
    tied = np.array([0.5, 0.1, 0.5])
    assert greedy(tied, rngs(1)[0], "lowest") == 0
    assert {greedy(tied, r) for r in rngs(50)} == {0, 2}


def test_same_stream_same_choice() -> None:
    a = [EpsilonGreedy(0.5).select(0, LP, stream(3, "select", g)) for g in range(50)]
    b = [EpsilonGreedy(0.5).select(0, LP, stream(3, "select", g)) for g in range(50)]
    assert a == b


def test_epsilon_outside_unit_interval_raises() -> None:
    with pytest.raises(ValueError, match=r"epsilon = 1\.5"):
        EpsilonGreedy(1.5)


def test_user_strategy_plugs_in() -> None:
    class Last:
        def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
            return len(lp) - 1

    register_strategy("last", lambda spec: Last())
    try:
        assert strategy_names() == (
            "ime", "fc", "sgs", "random", "exp3", "exp3s", "alp_greedy", "alp_prop", "last"
        )  # fmt: skip
        spec = RunSpec(0, "latent", "last", 0.3, 4, seed=0)
        assert make_strategy("last", spec).select(0, LP, rngs(1)[0]) == 3
    finally:
        del STRATEGIES["last"]
    with pytest.raises(ValueError, match="strategy 'nope' is unknown"):
        make_strategy("nope", spec)
