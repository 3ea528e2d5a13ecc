"""Paper-scale checks (``pytest -m slow tests/iac``): the fast split search on a real region."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config.iac import IACConfig
from latentim.iac.agent import build_agent
from latentim.iac.experts import KNNExpert
from latentim.iac.splitting import candidate_cuts, potential_errors


@pytest.mark.slow
def test_first_pe_split_of_a_thesis_run_matches_brute_force() -> None:
    cfg = IACConfig()
    agent = build_agent(cfg, "pe", seed=0)
    agent.run(1000)
    root = agent.tree.regions[0]
    idx = np.asarray(root.exemplars)
    x, y = agent.sm[idx], agent.outcome[idx]
    rule = agent.split_rule
    split = rule.find_split(x, y, idx)
    scale = rule.scale  # type: ignore[attr-defined]
    best = (np.inf, -1, 0.0)
    for dim in range(5):
        for cut in candidate_cuts(x[:, dim], cfg.n_cut_values):
            left = x[:, dim] < cut
            errors = np.full(len(x), np.nan)
            for i in range(len(x)):  # one KNN per exemplar: the definition of 5.2.2
                m = (left == left[i]) & (idx < idx[i])
                if m.any():
                    p = KNNExpert(k=cfg.knn_k, scale=scale).fit(x[m], y[m]).predict(x[i : i + 1])
                    errors[i] = ((y[i] - p[0]) ** 2).sum()
            pe = potential_errors(errors[None], left[None], cfg.pe_aggregate)[0]
            if pe < best[0]:
                best = (pe, dim, cut)
    assert split is not None
    assert (split.dim, split.value) == (best[1], pytest.approx(best[2]))
    assert split.score == pytest.approx(best[0])
