"""Section 5.4: test error at training sizes 1000..5000, and what the trees look like.

"At training size n" means the agent after its first n iterations. A run is causal
(nothing in it depends on the total number of iterations), so the agent after n
iterations of a 5000-iteration run *is* the agent of a separate n-iteration run with
the same seed: one run per seed gives every training size exactly.

>>> from latentim.config.iac import IACConfig
>>> cfg = IACConfig(n_iterations=60, split_threshold=30, training_sizes=[30, 60],
...                 n_test_sets=2, test_set_size=50)
>>> result = run_with_evaluation(cfg, "v", seed=0)
>>> result.test_mse.shape
(2, 2)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from latentim.config.iac import IACConfig
from latentim.envs.playground2d import AREA_RANDOM, Playground2D
from latentim.iac.agent import IACAgent, Method, build_agent, seed_streams
from latentim.iac.smoothed_progress import prediction_error

FloatArray = NDArray[np.float64]
TestSet = tuple[FloatArray, FloatArray]

SM_DIM_NAMES = ("h", "v", "f", "x", "y")


def make_test_sets(
    world: Playground2D, n_sets: int, size: int, rng: np.random.Generator
) -> list[TestSet]:
    """``n_sets`` sets of ``size`` uniformly sampled SM vectors and their outcomes (5.4.3)."""
    sets = []
    for _ in range(n_sets):
        sm = world.sample_sm(size, rng)
        sets.append((sm, world.step(sm, rng)))
    return sets


def squared_errors(agent: IACAgent, test_set: TestSet) -> FloatArray:
    """Eq. 5.1 for every test exemplar under the agent's current tree and experts."""
    sm, outcome = test_set
    return prediction_error(outcome, agent.predict(sm))


@dataclass
class RunResult:
    """Everything the figures and the report need from one run (plain arrays and dicts)."""

    method: str
    seed: int
    training_sizes: list[int]
    test_mse: FloatArray  # [n_sizes, n_test_sets]
    test_mse_by_area: dict[str, float]  # final tree, all test sets pooled
    sm: FloatArray  # chosen SM vector per iteration
    outcome: FloatArray
    error: FloatArray  # live error per iteration (NaN for the very first)
    leaf: NDArray[np.intp]
    regions: list[dict[str, Any]] = field(default_factory=list)

    @property
    def cuts_on(self) -> list[str]:
        return [SM_DIM_NAMES[r["cut_dim"]] for r in self.regions if r["cut_dim"] is not None]

    def a3_leaf_errors(self, share: float) -> tuple[list[float], list[float]]:
        """Recent errors of the final leaves inside A3 (>= ``share`` of exemplars) and the rest."""
        inside: list[float] = []
        outside: list[float] = []
        for r in self.regions:
            if r["is_leaf"] and r["recent_error"] is not None:
                (inside if r["a3_share"] >= share else outside).append(r["recent_error"])
        return inside, outside


def _region_summaries(agent: IACAgent, world: Playground2D, theta: int) -> list[dict[str, Any]]:
    out = []
    for r in agent.tree.regions:
        idx = np.asarray(r.exemplars, dtype=np.intp)
        areas = world.area_of(agent.sm[idx, 3], agent.sm[idx, 4]) if idx.size else np.empty(0)
        lo, hi = agent.tree.bounds(r.id, world.sm_low, world.sm_high)
        out.append(
            {
                "id": r.id,
                "parent": r.parent,
                "depth": r.depth,
                "born_at": r.born_at,
                "split_at": r.split_at,
                "cut_dim": r.cut_dim,
                "cut_value": r.cut_value,
                "left": r.left,
                "right": r.right,
                "is_leaf": r.is_leaf,
                "n_exemplars": int(idx.size),
                "a3_share": float(np.mean(areas == AREA_RANDOM)) if idx.size else 0.0,
                "recent_error": float(np.mean(r.errors[-(theta + 1) :])) if r.errors else None,
                "learning_progress": r.learning_progress,
                "live_errors": [float(e) for e in r.live_errors],
                "error_times": list(r.error_times),
                "low": lo.tolist(),
                "high": hi.tolist(),
            }
        )
    return out


def run_with_evaluation(
    config: IACConfig, method: Method, seed: int, root_seed: int = 0
) -> RunResult:
    """One run of ``method``, tested on the seed's test sets after each training size."""
    world = Playground2D(config.playground)
    agent = build_agent(config, method, seed=seed, root_seed=root_seed)
    test_rng = seed_streams(root_seed, seed)[2]
    test_sets = make_test_sets(world, config.n_test_sets, config.test_set_size, test_rng)
    mse = np.empty((len(config.training_sizes), len(test_sets)))
    for i, size in enumerate(config.training_sizes):
        agent.run(size - agent.t)
        mse[i] = [float(np.mean(squared_errors(agent, ts))) for ts in test_sets]
    agent.run(config.n_iterations - agent.t)
    pooled_sm = np.concatenate([ts[0] for ts in test_sets])
    pooled_err = np.concatenate([squared_errors(agent, ts) for ts in test_sets])
    area = world.area_of(pooled_sm[:, 3], pooled_sm[:, 4])
    by_area = {
        f"A{a}": float(np.mean(pooled_err[area == a])) for a in (1, 2, 3) if (area == a).any()
    }
    t = agent.t
    return RunResult(
        method=method,
        seed=seed,
        training_sizes=list(config.training_sizes),
        test_mse=mse,
        test_mse_by_area=by_area,
        sm=agent.sm[:t].copy(),
        outcome=agent.outcome[:t].copy(),
        error=agent.error[:t].copy(),
        leaf=agent.leaf[:t].copy(),
        regions=_region_summaries(agent, world, config.theta),
    )
