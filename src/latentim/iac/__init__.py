"""Chapter 5: Intelligent Adaptive Curiosity with V-IAC and PE-IAC splits.

Core (no files, no plots): ``tree`` (region tree), ``splitting`` (variance and
potential-error rules), ``experts`` (KNN), ``learning_progress`` (Eq. 5.1-5.4),
``agent`` (the loop), ``evaluation`` (test error, run summaries). The edge that writes
runs, figures and the summary is ``experiment`` (``compare_methods``).
"""

from __future__ import annotations

from latentim.iac.agent import IACAgent, LoopParams, build_agent, seed_streams
from latentim.iac.evaluation import RunResult, make_test_sets, run_with_evaluation
from latentim.iac.experts import Expert, KNNExpert, knn_online_errors
from latentim.iac.smoothed_progress import learning_progress, prediction_error, smoothed_error
from latentim.iac.splitting import PotentialErrorSplit, Split, SplitRule, VarianceSplit
from latentim.iac.tree import Region, RegionTree

__all__ = [
    "Expert",
    "IACAgent",
    "KNNExpert",
    "LoopParams",
    "PotentialErrorSplit",
    "Region",
    "RegionTree",
    "RunResult",
    "Split",
    "SplitRule",
    "VarianceSplit",
    "build_agent",
    "knn_online_errors",
    "learning_progress",
    "make_test_sets",
    "prediction_error",
    "run_with_evaluation",
    "seed_streams",
    "smoothed_error",
]
