"""The IAC loop (5.2, 5.3.1): candidates, LP-driven epsilon-greedy choice, predict, act, learn.

One step: draw ``n_candidates`` SM vectors; before the first split (one region) or with
probability epsilon take a random one, otherwise one whose leaf has the largest LP;
the leaf's expert predicts S(t+1); the world gives the outcome; the error (Eq. 5.1)
joins the leaf's error list and the exemplar its exemplar set; a leaf holding
``split_threshold`` exemplars is split by the method's rule.

>>> from latentim.config.iac import IACConfig
>>> agent = build_agent(IACConfig(n_iterations=50, split_threshold=20,
...                               training_sizes=[50]), "pe", seed=0)
>>> agent.run(50)
>>> agent.t, agent.tree.n_splits >= 1
(50, True)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from latentim.config.iac import IACConfig
from latentim.envs.playground2d import Playground2D, SensorimotorWorld
from latentim.iac.experts import Expert, KNNExpert
from latentim.iac.smoothed_progress import learning_progress, prediction_error
from latentim.iac.splitting import PotentialErrorSplit, SplitRule, VarianceSplit
from latentim.iac.tree import Region, RegionTree

FloatArray = NDArray[np.float64]
Method = Literal["pe", "v"]
METHOD_LABEL: dict[str, str] = {"pe": "PE-IAC", "v": "V-IAC"}  # as the thesis names them
ChildErrors = Literal["inherit", "online", "empty"]


@dataclass(frozen=True)
class LoopParams:
    """The parameters of the loop itself (5.3.2); the split rule carries its own.

    Their values, defaults included, come from :class:`IACConfig` (:meth:`from_config`).
    """

    n_candidates: int
    epsilon: float
    theta: int
    tau: int
    split_threshold: int
    lp_divisor: Literal["theta", "window"]
    candidate_position: Literal["uniform", "current"]
    child_errors: ChildErrors

    @classmethod
    def from_config(cls, config: IACConfig, child_errors: ChildErrors) -> LoopParams:
        """The loop's parameters of ``config``; ``child_errors`` depends on the method."""
        return cls(
            n_candidates=config.n_candidates,
            epsilon=config.epsilon,
            theta=config.theta,
            tau=config.tau,
            split_threshold=config.split_threshold,
            lp_divisor=config.lp_divisor,
            candidate_position=config.candidate_position,
            child_errors=child_errors,
        )


class IACAgent:
    """An IAC learner over a world; state is the tree, its experts and the memory."""

    def __init__(
        self,
        world: SensorimotorWorld,
        split_rule: SplitRule,
        expert_factory: Callable[[], Expert],
        params: LoopParams,
        rng: np.random.Generator,
        world_rng: np.random.Generator,
        capacity: int = 0,
    ) -> None:
        self.world = world
        self.split_rule = split_rule
        self.expert_factory = expert_factory
        self.params = params
        self.rng = rng
        self.world_rng = world_rng
        self.tree = RegionTree()
        self.experts: dict[int, Expert] = {}
        self._retry_at: dict[int, int] = {}
        cap = max(capacity, 16)
        d = len(world.sm_low)
        self.sm = np.empty((cap, d))
        self.outcome = np.empty((cap, len(world.position_dims)))
        self.error = np.full(cap, np.nan)
        self.leaf = np.full(cap, -1, dtype=np.intp)
        self.t = 0
        self.position = world.sample_sm(1, rng)[0, list(world.position_dims)]

    # --- memory
    def _grow(self) -> None:
        cap = 2 * self.sm.shape[0]
        for name, fill in (("sm", 0.0), ("outcome", 0.0), ("error", np.nan), ("leaf", -1)):
            old = getattr(self, name)
            new = np.full((cap, *old.shape[1:]), fill, dtype=old.dtype)
            new[: old.shape[0]] = old
            setattr(self, name, new)

    def _fit_expert(self, region: Region) -> None:
        idx = np.asarray(region.exemplars, dtype=np.intp)
        self.experts[region.id] = self.expert_factory().fit(self.sm[idx], self.outcome[idx])

    def _update_lp(self, region: Region) -> None:
        p = self.params
        region.learning_progress = learning_progress(
            region.errors[-(p.theta + p.tau + 1) :], p.theta, p.tau, p.lp_divisor
        )

    # --- the loop
    def choose(self) -> tuple[FloatArray, int]:
        """One SM vector among random candidates (5.2.5) and the leaf it falls in."""
        p = self.params
        cands = self.world.sample_sm(p.n_candidates, self.rng)
        if p.candidate_position == "current":
            cands[:, list(self.world.position_dims)] = self.position
        if len(self.tree) == 1:
            return cands[0], 0
        leaves = self.tree.leaf_of(cands)
        if self.rng.random() < p.epsilon:
            i = int(self.rng.integers(p.n_candidates))
        else:
            lp = np.array([self.tree.regions[j].learning_progress for j in leaves])
            best = np.flatnonzero(lp == lp.max())
            i = int(best[self.rng.integers(best.size)])
        return cands[i], int(leaves[i])

    def step(self) -> None:
        # A leaf that reached the threshold splits before the next choice, so the agent
        # after exactly n = threshold exemplars has not split yet (5.4.3: "at 1000 ...
        # the first split had not yet occurred").
        for region in self.tree.leaves:
            need = self._retry_at.get(region.id, self.params.split_threshold)
            if len(region.exemplars) >= need:
                self._split(region)
        sm, leaf_id = self.choose()
        region = self.tree.regions[leaf_id]
        expert = self.experts.get(leaf_id)
        outcome = self.world.step(sm[None, :], self.world_rng)[0]
        if self.t >= self.sm.shape[0]:
            self._grow()
        t = self.t
        self.sm[t], self.outcome[t], self.leaf[t] = sm, outcome, leaf_id
        if expert is not None:
            err = float(prediction_error(outcome, expert.predict(sm[None, :])[0]))
            self.error[t] = err
            region.errors.append(err)
            region.error_times.append(t)
            self._update_lp(region)
        region.exemplars.append(t)
        self.position = outcome
        self.t += 1
        if expert is not None and hasattr(expert, "partial_fit"):
            expert.partial_fit(sm[None, :], outcome[None, :])  # same as refitting, cheaper
        else:
            self._fit_expert(region)

    def run(self, n_steps: int) -> None:
        for _ in range(n_steps):
            self.step()

    def _split(self, region: Region) -> None:
        idx = np.asarray(region.exemplars, dtype=np.intp)
        x, y = self.sm[idx], self.outcome[idx]
        split = self.split_rule.find_split(x, y, idx)
        if split is None:  # every dimension constant: retry once the leaf has doubled
            self._retry_at[region.id] = 2 * len(region.exemplars)
            return
        left, right = self.tree.split(region.id, split.dim, split.value, at=self.t)
        go_left = x[:, split.dim] < split.value
        for child, mask, online in (
            (left, go_left, split.left_errors),
            (right, ~go_left, split.right_errors),
        ):
            child.exemplars = idx[mask].tolist()
            mode = self.params.child_errors
            if mode == "inherit":
                child.errors = list(region.errors)
            elif mode == "online" and online is not None:
                child.errors = [float(e) for e in online if np.isfinite(e)]
            child.n_initial_errors = len(child.errors)
            self._update_lp(child)
            self._fit_expert(child)
        del self.experts[region.id]

    # --- using what was learnt
    def predict(self, sm: FloatArray) -> FloatArray:
        """The tree's prediction of S(t+1) for each row of ``sm`` (its leaf's expert)."""
        sm = np.atleast_2d(sm)
        leaves = self.tree.leaf_of(sm)
        out = np.full((sm.shape[0], self.outcome.shape[1]), np.nan)
        for leaf_id in np.unique(leaves):
            expert = self.experts.get(int(leaf_id))
            if expert is not None:
                rows = leaves == leaf_id
                out[rows] = expert.predict(sm[rows])
        return out


def seed_streams(root_seed: int, seed: int, n: int = 3) -> list[np.random.Generator]:
    """Independent generators for run ``seed``: agent choices, world noise, test sets.

    Both methods get the same streams for the same seed, so their runs coincide up to
    the first split and are tested on the same test sets.
    """
    ss = np.random.SeedSequence(entropy=root_seed, spawn_key=(seed,))
    return [np.random.default_rng(s) for s in ss.spawn(n)]


def build_agent(config: IACConfig, method: Method, seed: int, root_seed: int = 0) -> IACAgent:
    """An agent for ``method`` ('pe' = PE-IAC, 'v' = V-IAC) with every value from the config."""
    world = Playground2D(config.playground)
    scale = 1.0 / (world.sm_high - world.sm_low) if config.knn_scale_inputs else None
    rule: SplitRule
    if method == "pe":
        rule = PotentialErrorSplit(
            k=config.knn_k,
            scale=scale,
            n_cut_values=config.n_cut_values,
            placement=config.cut_placement,
            online_order=config.pe_online_order,
            aggregate=config.pe_aggregate,
            max_columns=config.pe_max_neighbour_columns,
        )
        child_errors: ChildErrors = config.pe_child_errors
    elif method == "v":
        rule = VarianceSplit(n_cut_values=config.n_cut_values, placement=config.cut_placement)
        child_errors = "inherit"
    else:
        raise ValueError(f"method must be 'pe' or 'v', got {method!r}")
    params = LoopParams.from_config(config, child_errors)
    agent_rng, world_rng, _ = seed_streams(root_seed, seed)
    return IACAgent(
        world,
        rule,
        lambda: KNNExpert(k=config.knn_k, scale=scale),
        params,
        agent_rng,
        world_rng,
        capacity=config.n_iterations,
    )
