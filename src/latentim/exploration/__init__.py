"""Active exploration (Sections 6.5, 6.6, 8): per-region forward models, learning progress,
selection strategies, a plain one-run reference loop and the lockstep engine.

>>> from latentim.exploration import learning_progress
>>> import numpy as np
>>> learning_progress(np.array([1.0, 0.5]), theta=16)
0.25
"""

from latentim.contract import labels_key
from latentim.exploration.data_model import ExplorationData, RunRecord, RunSpec
from latentim.exploration.decomposition import (
    ProbeDecomposition,
    weighted_by_count,
    weighted_channel_mse,
    weighted_decomposition,
    weighted_floor_mse,
    weighted_routed_mse,
    weighted_unseen_mse,
)
from latentim.exploration.engine import LockstepEngine, run_lockstep
from latentim.exploration.reference import run_reference
from latentim.exploration.selection import (
    EpsilonGreedy,
    FixedCurriculum,
    RandomSelection,
    SelectionStrategy,
    SingleGoal,
    make_strategy,
    register_strategy,
)
from latentim.exploration.window_progress import learning_progress, mean_error

__all__ = [
    "EpsilonGreedy",
    "ExplorationData",
    "FixedCurriculum",
    "LockstepEngine",
    "ProbeDecomposition",
    "RandomSelection",
    "RunRecord",
    "RunSpec",
    "SelectionStrategy",
    "SingleGoal",
    "labels_key",
    "learning_progress",
    "make_strategy",
    "mean_error",
    "register_strategy",
    "run_lockstep",
    "run_reference",
    "weighted_by_count",
    "weighted_channel_mse",
    "weighted_decomposition",
    "weighted_floor_mse",
    "weighted_routed_mse",
    "weighted_unseen_mse",
]
