"""IAC (Chapter 5): one 5000-iteration run of PE-IAC and V-IAC on one core.

``python -m benchmarks iac [--seed=N] [--repeat=R]``. Target: PE-IAC under 5 s per run.
Also times the split search alone and, for the KNN experts, brute-force numpy against
refitting scikit-learn's KNeighborsRegressor at every step.
"""

from __future__ import annotations

import platform
import time

import numpy as np
from threadpoolctl import threadpool_limits

from latentim.config.iac import IACConfig
from latentim.iac.agent import Method, build_agent
from latentim.iac.experts import KNNExpert
from latentim.iac.splitting import SplitRule

TARGET_PE_S = 5.0


def _arg(argv: list[str], name: str, default: int) -> int:
    for a in argv:
        if a.startswith(f"--{name}="):
            return int(a.split("=", 1)[1])
    return default


class TimedRule:
    """Wraps a split rule and adds up the seconds spent in it."""

    def __init__(self, rule: SplitRule) -> None:
        self.rule, self.seconds = rule, 0.0

    def find_split(self, x, y, order):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        try:
            return self.rule.find_split(x, y, order)
        finally:
            self.seconds += time.perf_counter() - t0


def time_run(method: Method, seed: int) -> tuple[float, float, int]:
    """Wall time of one run, the part spent in the split search, and the number of splits."""
    agent = build_agent(IACConfig(), method, seed=seed)
    timed = TimedRule(agent.split_rule)
    agent.split_rule = timed
    t0 = time.perf_counter()
    agent.run(5000)
    return time.perf_counter() - t0, timed.seconds, agent.tree.n_splits


def time_knn(n_leaf: int = 999, n_queries: int = 2000) -> tuple[float, float]:
    """Mean seconds per step: brute-force predict vs sklearn refit + predict."""
    from sklearn.neighbors import KNeighborsRegressor

    rng = np.random.default_rng(0)
    x, y = rng.random((n_leaf, 5)), rng.random((n_leaf, 2))
    q = rng.random((n_queries, 1, 5))
    t0 = time.perf_counter()
    for i in range(n_queries):
        KNNExpert(k=5).fit(x, y).predict(q[i])
    brute = (time.perf_counter() - t0) / n_queries
    t0 = time.perf_counter()
    for i in range(n_queries // 4):
        KNeighborsRegressor(n_neighbors=5).fit(x, y).predict(q[i])
    sk = (time.perf_counter() - t0) / (n_queries // 4)
    return brute, sk


def main(argv: list[str]) -> None:
    seed, repeat = _arg(argv, "seed", 0), _arg(argv, "repeat", 3)
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, 1 thread, "
        f"best of {repeat}, seed {seed}"
    )
    print(
        f"{'run (5000 iterations)':<26}{'wall s':>9}{'split search s':>16}{'splits':>8}"
        f"{'target':>10}"
    )
    with threadpool_limits(1):
        methods: list[tuple[Method, str]] = [("pe", "PE-IAC"), ("v", "V-IAC")]
        for method, label in methods:
            best = min((time_run(method, seed) for _ in range(repeat)), key=lambda r: r[0])
            target = f"< {TARGET_PE_S:.0f} s" if method == "pe" else ""
            print(f"{label:<26}{best[0]:>9.2f}{best[1]:>16.2f}{best[2]:>8d}{target:>10}")
        brute, sk = time_knn()
    print(
        f"\nKNN expert, one step on a 999-exemplar leaf: numpy brute force "
        f"{brute * 1e6:.0f} us, sklearn refit+predict {sk * 1e6:.0f} us"
    )
