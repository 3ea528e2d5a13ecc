"""Teachers that form their regions online over (S, A): RIAC, and Chapter 5's splits.

Not the thesis's LatentIM loop, and not the lockstep engine (which needs a run's regions
before it starts): one run, read top to bottom like the reference loop (reference.py).
The data set is the pool the teacher draws from. A run starts with one region, the whole
pool, bootstrapped as the thesis bootstraps a forward model (K/kappa batches of kappa
points, Section 6.6). At each step the teacher picks a leaf region by its interest, the
region's forward model takes kappa new points of its region, records its error on each
before training (the competence of RIAC), and trains 5 epochs on all its points (the
thesis's 13-512-5 MLP, Adam, Section 6.5). A leaf that holds more than ``max_points``
sampled points is cut in two along one (S, A) dimension by its split rule; each child
keeps the points on its side and starts from a copy of its parent's forward model.

* interest (Baranes & Oudeyer 2009, R-IAC; TeachMyAgent's ``compute_alp``): the
  absolute difference of the mean error over the older and the newer half of the
  region's last ``window`` points (:func:`riac_interest`);
* the choice: ALP-GMM's / R-IAC's proportional choice with a random share
  (:class:`~latentim.exploration.teachers.alp.AlpProportional`), so p ∝ interest;
* the splits: :class:`ProgressSplit` (R-IAC: the cut maximising
  ``n_left * n_right * |interest_left - interest_right|``), or Chapter 5's V-IAC and
  PE-IAC rules of :mod:`latentim.iac.splitting` through :class:`IACSplit`.

Every draw comes from the run's keyed streams (streams.py): "sample" keyed by (region id,
draw), "shuffle" by (step, region id), "select" by step.

The grid ``teachers`` runs them (latentim.online.grid, docs/teachers.md), through an
:class:`OnlineObserver`; :func:`run_online` is also the Python API.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.data_model import N_EFFECT, ExplorationData, probe_schedule
from latentim.exploration.forward_model import TorchForwardModel, denormals_flushed, init_weights
from latentim.exploration.sampling import epoch_orders
from latentim.exploration.selection import select_region
from latentim.exploration.streams import stream
from latentim.exploration.teachers.alp import AlpProportional
from latentim.iac.splitting import Split, SplitRule, candidate_cuts


def riac_interest(errors: np.ndarray, window: int) -> float:
    """R-IAC's interest of a region from its points' errors in arrival order:
    |mean(older half) - mean(newer half)| of the last ``window`` errors; 0 with <= 2.

    >>> riac_interest(np.array([4.0, 4.0, 2.0, 2.0]), window=4)
    2.0
    """
    n = len(errors)
    if n <= 2:
        return 0.0
    span = min(n, window)
    half = span // 2
    older = errors[n - span : n - half]
    newer = errors[n - half :]
    return float(abs(older.mean() - newer.mean()))


@dataclass(frozen=True)
class RegionPoints:
    """The points a region's forward model took, in arrival order."""

    x: np.ndarray  # [n, 13] (S, A)
    y: np.ndarray  # [n, 5] effect
    errors: np.ndarray  # [n] the model's squared error on each when it arrived


class OnlineSplitRule(Protocol):
    """Where to cut a region, from the points it took (None: no admissible cut)."""

    def find_split(self, points: RegionPoints) -> Split | None: ...


@dataclass(frozen=True)
class ProgressSplit:
    """R-IAC's cut: among ``n_cut_values`` quantile cuts per dimension, the one that
    maximises ``n_left * n_right * |interest_left - interest_right|`` with at least
    ``min_points`` points on each side (score = minus that, the smallest wins).

    TeachMyAgent's RIAC multiplies by ``len()`` of a two-list per child, a constant 4,
    so it maximises the interest difference alone; the counts here keep a cut from
    isolating a few points whose interest differs by chance.
    """

    window: int = 200  # R-IAC's window: TeachMyAgent's alp_window = max_region_size
    min_points: int = 10  # TeachMyAgent's minlen = max_region_size / 20
    n_cut_values: int = 10  # Chapter 5's (iac.n_cut_values)

    def find_split(self, points: RegionPoints) -> Split | None:
        best: Split | None = None
        for dim in range(points.x.shape[1]):
            for cut in candidate_cuts(points.x[:, dim], self.n_cut_values):
                left = points.x[:, dim] < cut
                n_left, n_right = int(left.sum()), int((~left).sum())
                if min(n_left, n_right) < self.min_points:
                    continue
                gap = abs(
                    riac_interest(points.errors[left], self.window)
                    - riac_interest(points.errors[~left], self.window)
                )
                score = -float(n_left * n_right * gap)
                if best is None or score < best.score:
                    best = Split(dim=dim, value=float(cut), score=score)
        return best


@dataclass(frozen=True)
class IACSplit:
    """Chapter 5's V-IAC or PE-IAC rule (latentim.iac.splitting) on a region's (S, A)
    points and their effects, in arrival order."""

    rule: SplitRule

    def find_split(self, points: RegionPoints) -> Split | None:
        return self.rule.find_split(points.x, points.y, np.arange(len(points.x)))


@dataclass
class OnlineRegion:
    """A leaf: its pool points, the points its model took (arrival order), their errors."""

    region_id: int
    pool: np.ndarray
    model: TorchForwardModel
    taken: list[int] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)
    draws: int = 0


class OnlineObserver(Protocol):
    """What a caller sees of an online run (latentim.online.grid writes a run's records
    from it): every batch drawn, and the leaves at every probe."""

    def drew(self, g: int, points: np.ndarray, errors: np.ndarray) -> None:
        """Global step ``g`` (bootstrap batches 0..K/kappa-1, then K/kappa + step) drew
        ``points``; ``errors``: the model's squared error on each before it trained."""

    def probe(self, p: int, leaves: list[OnlineRegion]) -> None:
        """Probe ``p`` of the schedule, with the leaves as they are then."""


@dataclass(frozen=True)
class OnlineSpec:
    """One online run: its seed, the loop's sizes and when a region splits."""

    seed: int
    steps: int
    K: int
    kappa: int
    max_points: int = 200  # TeachMyAgent's RIAC max_region_size
    rule: OnlineSplitRule = field(default_factory=ProgressSplit)
    random_share: float = 0.2  # R-IAC's random mode, ALP-GMM's random_task_ratio


@dataclass(frozen=True)
class OnlineRecord:
    """What an online run produced."""

    chosen: np.ndarray  # [steps] region id explored at each step
    n_regions: np.ndarray  # [steps] leaves after each step
    splits: list[tuple[int, int, int, float, int, int]]  # step, parent, dim, value, left, right
    probe_steps: np.ndarray
    wmse: np.ndarray  # [probes] every point predicted by its leaf's model (Section 8.2)
    leaves: list[OnlineRegion]


def _draw(region: OnlineRegion, seed: int, kappa: int) -> np.ndarray:
    """kappa pool points the region has not taken yet, at random; when too few are left,
    the rest from the whole region (the thesis's recycle)."""
    rng = stream(seed, "sample", region.region_id, region.draws)
    region.draws += 1
    fresh = region.pool[~np.isin(region.pool, region.taken)]
    if len(fresh) >= kappa:
        return rng.choice(fresh, kappa, replace=False)
    extra = rng.choice(region.pool, kappa - len(fresh), replace=len(region.pool) < kappa)
    return np.concatenate([rng.permutation(fresh), extra])


def explore_region(
    region: OnlineRegion, data: ExplorationData, seed: int, kappa: int, g: int, epochs: int
) -> tuple[np.ndarray, np.ndarray]:
    """kappa new points for ``region``'s model: their errors before it trains (new points
    only: a recycled point keeps its first), then ``epochs`` epochs on all its points.
    Returns the points drawn and the model's squared error on each (channel mean) before
    it trained on them."""
    new = _draw(region, seed, kappa)
    pred = region.model.predict(data.x[new])
    sq = ((pred - data.y[new]) ** 2).mean(axis=1)
    for point, err in zip(new, sq, strict=True):
        if point not in region.taken:  # recycled points keep their first error
            region.taken.append(int(point))
            region.errors.append(float(err))
    train = np.array(region.taken, dtype=np.int64)
    orders = epoch_orders(seed, g, region.region_id, len(train), epochs)
    region.model.train_epochs(data.x[train], data.y[train], orders)
    return new, sq


def _split(
    region: OnlineRegion, split: Split, data: ExplorationData, next_id: int
) -> tuple[OnlineRegion, OnlineRegion]:
    taken = np.array(region.taken, dtype=np.int64)
    errors = np.array(region.errors)
    children = []
    for i, side in enumerate((True, False)):
        pool_side = (data.x[region.pool, split.dim] < split.value) == side
        taken_side = (data.x[taken, split.dim] < split.value) == side
        children.append(
            OnlineRegion(
                region_id=next_id + i,
                pool=region.pool[pool_side],
                model=copy.deepcopy(region.model),  # weights and Adam's moments
                taken=taken[taken_side].tolist(),
                errors=errors[taken_side].tolist(),
            )
        )
    return children[0], children[1]


def probe_leaves(leaves: list[OnlineRegion], data: ExplorationData) -> float:
    """Section 8.2's weighted MSE over the leaves: sum n_r mse_r / sum n_r."""
    total = 0.0
    for leaf in leaves:
        pred = leaf.model.predict(data.x[leaf.pool])
        total += float(((pred - data.y[leaf.pool]) ** 2).mean(axis=1).sum())
    return total / sum(len(leaf.pool) for leaf in leaves)


def run_online(
    data: ExplorationData,
    spec: OnlineSpec,
    config: ExplorationConfig,
    observer: OnlineObserver | None = None,
) -> OnlineRecord:
    """One run of an online teacher over the whole data set (see the module's docstring).

    >>> from latentim.exploration.synthetic import synthetic_data
    >>> cfg = ExplorationConfig(hidden_units=8, K=32, steps=4, probe_every=2)
    >>> spec = OnlineSpec(seed=0, steps=4, K=32, kappa=16, max_points=40,
    ...                   rule=ProgressSplit(window=40, min_points=4))
    >>> rec = run_online(synthetic_data(n=300, n_regions=2, seed=0), spec, cfg)
    >>> rec.chosen.shape, rec.probe_steps.tolist()
    ((4,), [0, 2, 4])
    """
    with denormals_flushed(config.flush_denormals):
        return _run_online(data, spec, config, observer)


def root_region(data: ExplorationData, seed: int, config: ExplorationConfig) -> OnlineRegion:
    """The region a run starts from: the whole pool, one thesis forward model (13-512-5,
    Adam, Section 6.5) initialised from the run's seed as the engine initialises region 0."""
    return OnlineRegion(
        region_id=0,
        pool=np.arange(len(data.x), dtype=np.int64),
        model=TorchForwardModel(
            init_weights(seed, 0, data.x.shape[1], config.hidden_units, N_EFFECT),
            lr=config.learning_rate,
            betas=(config.adam_beta1, config.adam_beta2),
            eps=config.adam_eps,
            batch_size=config.batch_size,
        ),
    )


def _run_online(
    data: ExplorationData,
    spec: OnlineSpec,
    config: ExplorationConfig,
    observer: OnlineObserver | None,
) -> OnlineRecord:
    if spec.kappa < 1 or spec.K % spec.kappa:
        raise ValueError(f"K = {spec.K} is not a multiple of kappa = {spec.kappa}")
    root = root_region(data, spec.seed, config)
    leaves = [root]
    n_boot = spec.K // spec.kappa
    for b in range(n_boot):
        drawn = explore_region(root, data, spec.seed, spec.kappa, b, config.epochs)
        if observer is not None:
            observer.drew(b, *drawn)
    chooser = AlpProportional(spec.random_share)
    next_id = 1
    chosen = np.empty(spec.steps, dtype=np.int64)
    n_regions = np.empty(spec.steps, dtype=np.int64)
    splits: list[tuple[int, int, int, float, int, int]] = []
    probe_steps = probe_schedule(spec.steps, config.probe_every)
    wmse = np.full(len(probe_steps), np.nan)
    for s in range(spec.steps + 1):
        if s in probe_steps:
            p = int(np.searchsorted(probe_steps, s))
            wmse[p] = probe_leaves(leaves, data)
            if observer is not None:
                observer.probe(p, leaves)
        if s == spec.steps:
            break
        g = n_boot + s
        interest = np.array([riac_interest(np.array(r.errors), spec.max_points) for r in leaves])
        pick = select_region("alp_prop", chooser, s, interest, stream(spec.seed, "select", g))
        region = leaves[pick]
        chosen[s] = region.region_id
        drawn = explore_region(region, data, spec.seed, spec.kappa, g, config.epochs)
        if observer is not None:
            observer.drew(g, *drawn)
        if len(region.taken) > spec.max_points:
            points = RegionPoints(
                data.x[region.taken], data.y[region.taken], np.array(region.errors)
            )
            cut = spec.rule.find_split(points)
            if cut is not None:
                left, right = _split(region, cut, data, next_id)
                if len(left.pool) and len(right.pool):
                    leaves[pick : pick + 1] = [left, right]
                    splits.append(
                        (s, region.region_id, cut.dim, cut.value, left.region_id, right.region_id)
                    )
                    next_id += 2
        n_regions[s] = len(leaves)
    return OnlineRecord(chosen, n_regions, splits, probe_steps, wmse, leaves)
