"""EXP3 and EXP3.S over the fixed regions (Graves et al. 2017, "Automated curriculum
learning for neural networks", Sections 2.1 and 3.1, Algorithm 1).

The arms are a run's regions. The reward of the arm pulled at step s is the learning
progress of that region once it has taken its samples and trained (thesis Eq. 6.1,
signed: a falling error is a positive reward, as Graves's loss-driven progress signals);
the strategy reads it from ``lp`` when it is asked for step s+1. Before it enters the
bandit it is rescaled to [-1, 1] by the quantiles of the recent raw rewards (Sec. 3.1).

Choices the paper leaves open, and the ones made here (docs/teachers.md):

* the quantiles are those of the last ``reward_history`` raw rewards, the new one
  included; the paper keeps a reservoir sample of the whole history, which for the 400
  steps of a run and the default 1000 is the whole history too, and needs no draws;
* quantiles that coincide (the first reward, or a constant history) give 0 between them;
* alpha_t = 1/t (t = 1, 2, ... the update count) unless the config fixes a constant;
* an undefined reward (NaN LP, ``lp_short_history = unexplored_first``) updates nothing.

EXP3 is EXP3.S with epsilon = beta = alpha = 0: the same two functions serve both.

>>> w = exp3s_update(np.zeros(2), np.array([0.5, 0.5]), arm=0, reward=1.0,
...                  eta=0.1, beta=0.0, alpha=0.0)
>>> w.round(3).tolist(), exp3s_policy(w, 0.0).round(4).tolist()
([0.2, 0.0], [0.5498, 0.4502])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from latentim.config.teachers import TeachersConfig


def rescaled_reward(raw: float, history: np.ndarray, low_q: float, high_q: float) -> float:
    """Sec. 3.1: -1 below the ``low_q`` quantile q_lo of ``history``, +1 above the
    ``high_q`` quantile q_hi, 2 (raw - q_lo) / (q_hi - q_lo) - 1 in between.

    >>> rescaled_reward(0.5, np.array([0.0, 1.0]), 0.0, 1.0)
    0.0
    """
    lo, hi = (float(q) for q in np.quantile(history, [low_q, high_q]))
    if raw < lo:
        return -1.0
    if raw > hi:
        return 1.0
    if hi == lo:
        return 0.0
    return 2.0 * (raw - lo) / (hi - lo) - 1.0


def exp3s_policy(weights: np.ndarray, epsilon: float) -> np.ndarray:
    """Sec. 2.1: pi(i) = (1 - epsilon) exp(w_i) / sum_j exp(w_j) + epsilon / N."""
    z = np.exp(weights - weights.max())
    return (1.0 - epsilon) * z / z.sum() + epsilon / len(weights)


def exp3s_update(
    weights: np.ndarray,
    policy: np.ndarray,
    arm: int,
    reward: float,
    eta: float,
    beta: float,
    alpha: float,
) -> np.ndarray:
    """Sec. 2.1, EXP3.S's weights after arm ``arm`` (drawn with ``policy``) earned ``reward``:

    r~_i = (r 1[i = arm] + beta) / pi(i),   v_i = w_i + eta r~_i,
    w'_i = log[(1 - alpha) exp(v_i) + alpha / (N - 1) sum_{j != i} exp(v_j)].

    With beta = alpha = 0 it is EXP3's w'_i = w_i + eta r 1[i = arm] / pi(i).
    """
    gain = np.full(len(weights), float(beta))
    gain[arm] += reward
    v = weights + eta * gain / policy
    n = len(v)
    if n == 1 or alpha == 0.0:
        return v
    top = v.max()  # log-sum-exp: the update is shift-equivariant
    e = np.exp(v - top)
    return top + np.log((1.0 - alpha) * e + alpha / (n - 1) * (e.sum() - e))


@dataclass(frozen=True)
class Exp3Params:
    """EXP3.S's constants; EXP3 is ``epsilon = beta = 0``, ``alpha = 0``."""

    eta: float
    beta: float
    epsilon: float
    alpha: float | None  # None: alpha_t = 1/t
    low_quantile: float
    high_quantile: float
    history: int

    @classmethod
    def exp3s(cls, cfg: TeachersConfig) -> Exp3Params:
        return cls(
            cfg.eta,
            cfg.beta,
            cfg.epsilon,
            cfg.alpha,
            cfg.reward_low_quantile,
            cfg.reward_high_quantile,
            cfg.reward_history,
        )

    @classmethod
    def exp3(cls, cfg: TeachersConfig) -> Exp3Params:
        return cls(
            cfg.eta,
            0.0,
            0.0,
            0.0,
            cfg.reward_low_quantile,
            cfg.reward_high_quantile,
            cfg.reward_history,
        )


@dataclass
class Exp3State:
    """One run's bandit: its weights, the policy and arm of its last draw, its raw rewards."""

    weights: np.ndarray
    policy: np.ndarray | None = None
    arm: int = -1
    rewards: list[float] = field(default_factory=list)
    updates: int = 0


class Exp3Teacher:
    """EXP3 / EXP3.S as a :class:`~latentim.exploration.selection.SelectionStrategy`.

    It holds one run's history, so every run needs its own object (the engine and the
    reference loop build one per run).
    """

    def __init__(self, params: Exp3Params) -> None:
        self.params = params
        self.state: Exp3State | None = None

    def _learn(self, raw: float) -> None:
        st, p = self.state, self.params
        assert st is not None and st.policy is not None
        st.rewards.append(raw)
        del st.rewards[: -p.history]
        reward = rescaled_reward(raw, np.array(st.rewards), p.low_quantile, p.high_quantile)
        st.updates += 1
        alpha = 1.0 / st.updates if p.alpha is None else p.alpha
        st.weights = exp3s_update(st.weights, st.policy, st.arm, reward, p.eta, p.beta, alpha)

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        if self.state is None:
            self.state = Exp3State(weights=np.zeros(len(lp)))
        st = self.state
        if st.arm >= 0 and np.isfinite(lp[st.arm]):
            self._learn(float(lp[st.arm]))
        st.policy = exp3s_policy(st.weights, self.params.epsilon)
        st.arm = int(rng.choice(len(lp), p=st.policy))
        return st.arm
