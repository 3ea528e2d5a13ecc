"""Teachers that are not the thesis's, choosing among a run's fixed regions (docs/teachers.md).

* ``exp3``, ``exp3s`` (:mod:`.exp3`): Graves et al. (2017)'s adversarial bandits with
  learning progress as the reward;
* ``alp_greedy``, ``alp_prop`` (:mod:`.alp`): absolute learning progress (Portelas et al.
  2019), epsilon-greedy or proportional.

Each is a :class:`~latentim.exploration.selection.SelectionStrategy` registered under its
name in :data:`latentim.exploration.selection.STRATEGIES`; their parameters are
``exploration.teachers`` (:class:`latentim.config.teachers.TeachersConfig`).
"""

from latentim.exploration.teachers.alp import AlpGreedy, AlpProportional, absolute_lp
from latentim.exploration.teachers.exp3 import (
    Exp3Params,
    Exp3State,
    Exp3Teacher,
    exp3s_policy,
    exp3s_update,
    rescaled_reward,
)

__all__ = [
    "AlpGreedy",
    "AlpProportional",
    "Exp3Params",
    "Exp3State",
    "Exp3Teacher",
    "absolute_lp",
    "exp3s_policy",
    "exp3s_update",
    "rescaled_reward",
]
