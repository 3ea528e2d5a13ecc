"""ALP-GMM over (S, A) of the interactions (Portelas et al. 2019, Section 4, Algorithm 1).

The online loop of :mod:`latentim.online.regions` (one region at first, one forward
model per region, kappa points a step, 5 epochs), with ALP-GMM's regions: every
``fit_points`` sampled points a Gaussian mixture is fitted on (S, A, ALP) of the last
``fit_points`` points, its number of components (2..``max_components``) chosen by AIC
(ALP-GMM's ``potential_ks`` and ``gmm_fitness_func``), and the pool is cut into one cell
per component: each point to the component of highest (S, A) density. A step picks a
component proportionally to its mean ALP (the ALP coordinate of its mean), or one at
random with probability ``random_share`` (ALP-GMM's 20 %), and draws kappa points of its
cell. A point's ALP is |e_new - e_old|, the model's error on it against the error on the
nearest point taken before it (ALP-GMM's nearest earlier task; here in (S, A)).

Where this differs from ALP-GMM (docs/teachers.md): the data set is the pool, so a step
draws points of the chosen cell instead of sampling the Gaussian; a cell's forward model
starts, after a refit, from a copy of the model of the old cell that held most of its
points, and keeps the points taken so far that fall in it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.stats import multivariate_normal
from sklearn.mixture import GaussianMixture

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.data_model import ExplorationData, probe_schedule
from latentim.exploration.forward_model import denormals_flushed
from latentim.exploration.selection import select_region
from latentim.exploration.streams import stream
from latentim.exploration.teachers.alp import AlpProportional
from latentim.online.regions import (
    OnlineObserver,
    OnlineRegion,
    explore_region,
    probe_leaves,
    root_region,
)


def point_alp(
    x_new: np.ndarray, e_new: np.ndarray, x_old: np.ndarray, e_old: np.ndarray
) -> np.ndarray:
    """ALP of new points (Portelas et al. 2019, Sec. 4): |e_new - e of the nearest earlier
    point| in (S, A); 0 where no point came before.

    >>> point_alp(np.array([[0.0], [5.0]]), np.array([1.0, 1.0]),
    ...           np.array([[0.1], [4.0]]), np.array([0.5, 3.0])).tolist()
    [0.5, 2.0]
    """
    if len(x_old) == 0:
        return np.zeros(len(x_new))
    d = ((x_new[:, None, :] - x_old[None, :, :]) ** 2).sum(axis=2)
    return np.abs(e_new - e_old[d.argmin(axis=1)])


def assign_cells(gmm: GaussianMixture, x: np.ndarray) -> np.ndarray:
    """The component of highest weighted (S, A) density of each point (the mixture's
    marginal over all but its last, ALP, coordinate).

    >>> g = GaussianMixture(2).fit(np.array([[0, 0.0], [0.1, 0.0], [5, 1.0], [5.1, 1.0]]))
    >>> a = assign_cells(g, np.array([[0.05], [5.05]]))
    >>> bool(a[0] != a[1])
    True
    """
    d = x.shape[1]
    scores = np.stack(
        [
            np.log(w) + multivariate_normal(m[:d], c[:d, :d], allow_singular=True).logpdf(x)
            for w, m, c in zip(gmm.weights_, gmm.means_, gmm.covariances_, strict=True)
        ]
    ).reshape(len(gmm.weights_), len(x))
    return scores.argmax(axis=0)


def fit_gmm(z: np.ndarray, max_components: int, seed: int) -> GaussianMixture:
    """ALP-GMM's fit: full-covariance mixtures of 2..``max_components`` components on
    ``z`` = (S, A, ALP), the one of lowest AIC."""
    best, best_aic = None, np.inf
    for k in range(2, max_components + 1):
        if k > len(z):
            break
        gmm = GaussianMixture(k, covariance_type="full", random_state=seed).fit(z)
        aic = gmm.aic(z)
        if aic < best_aic:
            best, best_aic = gmm, aic
    assert best is not None
    return best


@dataclass(frozen=True)
class AlpGmmSpec:
    """One ALP-GMM run: seed, the loop's sizes, ALP-GMM's constants."""

    seed: int
    steps: int
    K: int
    kappa: int
    fit_points: int = 250  # ALP-GMM's fit_rate (episodes; here sampled points)
    max_components: int = 10  # ALP-GMM's potential_ks = 2..10
    random_share: float = 0.2  # ALP-GMM's random_task_ratio


@dataclass(frozen=True)
class AlpGmmRecord:
    """What an ALP-GMM run produced."""

    chosen: np.ndarray  # [steps] region id explored at each step
    n_regions: np.ndarray  # [steps] cells after each step
    refits: list[tuple[int, int]]  # (step, components kept)
    probe_steps: np.ndarray
    wmse: np.ndarray  # [probes] every point predicted by its cell's model (Section 8.2)
    cells: list[OnlineRegion]


def _recut(
    cells: list[OnlineRegion], gmm: GaussianMixture, data: ExplorationData, next_id: int
) -> tuple[list[OnlineRegion], np.ndarray]:
    """One cell per component that receives pool points; their mean ALPs."""
    owner = np.empty(len(data.x), dtype=np.int64)  # old cell of every pool point
    taken_error: dict[int, float] = {}
    for i, cell in enumerate(cells):
        owner[cell.pool] = i
        taken_error.update(zip(cell.taken, cell.errors, strict=True))
    component = assign_cells(gmm, data.x)
    taken_order = [p for cell in cells for p in cell.taken]
    new: list[OnlineRegion] = []
    alp: list[float] = []
    for c in range(len(gmm.weights_)):
        pool = np.flatnonzero(component == c)
        if len(pool) == 0:
            continue
        in_cell = [p for p in taken_order if component[p] == c]
        source = np.bincount(owner[in_cell] if in_cell else owner[pool]).argmax()
        new.append(
            OnlineRegion(
                region_id=next_id + len(new),
                pool=pool,
                model=copy.deepcopy(cells[int(source)].model),
                taken=in_cell,
                errors=[taken_error[p] for p in in_cell],
            )
        )
        alp.append(max(float(gmm.means_[c, -1]), 0.0))
    return new, np.array(alp)


def run_alp_gmm(
    data: ExplorationData,
    spec: AlpGmmSpec,
    config: ExplorationConfig,
    observer: OnlineObserver | None = None,
) -> AlpGmmRecord:
    """One ALP-GMM run over the whole data set (see the module's docstring); ``observer``
    sees every batch drawn and the cells at every probe (regions.OnlineObserver)."""
    with denormals_flushed(config.flush_denormals):
        return _run(data, spec, config, observer)


def _run(
    data: ExplorationData,
    spec: AlpGmmSpec,
    config: ExplorationConfig,
    observer: OnlineObserver | None,
) -> AlpGmmRecord:
    if spec.kappa < 1 or spec.K % spec.kappa:
        raise ValueError(f"K = {spec.K} is not a multiple of kappa = {spec.kappa}")
    root = root_region(data, spec.seed, config)
    cells = [root]
    cell_alp = np.zeros(1)
    sampled: list[int] = []  # every point taken, in order, and its ALP
    alps: list[float] = []

    def take(cell: OnlineRegion, g: int) -> None:
        before = len(cell.taken)
        drawn = explore_region(cell, data, spec.seed, spec.kappa, g, config.epochs)
        if observer is not None:
            observer.drew(g, *drawn)
        new = np.array(cell.taken[before:], dtype=np.int64)
        earlier = _errors_of(cells, sampled)
        alp = point_alp(data.x[new], np.array(cell.errors[before:]), data.x[sampled], earlier)
        sampled.extend(new.tolist())
        alps.extend(alp.tolist())

    n_boot = spec.K // spec.kappa
    for b in range(n_boot):
        take(root, b)
    chooser = AlpProportional(spec.random_share)
    next_id, last_fit = 1, 0
    chosen = np.empty(spec.steps, dtype=np.int64)
    n_regions = np.empty(spec.steps, dtype=np.int64)
    refits: list[tuple[int, int]] = []
    probe_steps = probe_schedule(spec.steps, config.probe_every)
    wmse = np.full(len(probe_steps), np.nan)
    for s in range(spec.steps + 1):
        if s in probe_steps:
            p = int(np.searchsorted(probe_steps, s))
            wmse[p] = probe_leaves(cells, data)
            if observer is not None:
                observer.probe(p, cells)
        if s == spec.steps:
            break
        g = n_boot + s
        if len(sampled) - last_fit >= spec.fit_points:
            recent = np.array(sampled[-spec.fit_points :])
            z = np.column_stack([data.x[recent], np.array(alps[-spec.fit_points :])])
            gmm_seed = int(stream(spec.seed, "select", g, 1).integers(2**31))
            cells, cell_alp = _recut(
                cells, fit_gmm(z, spec.max_components, gmm_seed), data, next_id
            )
            next_id += len(cells)
            last_fit = len(sampled)
            refits.append((s, len(cells)))
        pick = select_region("alp_prop", chooser, s, cell_alp, stream(spec.seed, "select", g))
        chosen[s] = cells[pick].region_id
        take(cells[pick], g)
        n_regions[s] = len(cells)
    return AlpGmmRecord(chosen, n_regions, refits, probe_steps, wmse, cells)


def _errors_of(cells: list[OnlineRegion], points: list[int]) -> np.ndarray:
    """The recorded error of each of ``points`` (each is in exactly one cell's taken)."""
    error = {p: e for c in cells for p, e in zip(c.taken, c.errors, strict=True)}
    return np.array([error[p] for p in points])
