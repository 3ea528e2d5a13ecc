"""The online teachers as strategies of a grid: one run -> a RunRecord over LatentIM's regions.

The grid ``teachers`` names them (``riac``, ``viac``, ``peiac``, ``alp_gmm``) beside the
fixed-region teachers; the shard worker runs each of their runs with its loop
(:func:`~latentim.online.regions.run_online`, :func:`~latentim.online.alp_gmm.run_alp_gmm`),
not in lockstep (exploration/shards.py's ``ONLINE_RUNNERS``, filled on import of
:mod:`latentim.online`). The record is written in the experiment folder's format, counted
over the regions of the run's label array (``spec.labels_key``: LatentIM's five for the
grid), so that the report reads it as it reads a fixed-region run's:

* probes: at each probe step every point is predicted by the model of the online leaf
  that holds it (the leaves are cut on (S, A): routing a point needs no effect), then the
  thesis's metrics are taken per LatentIM region (Section 8.2; ``n_points`` its size);
* the decomposed probes (``exploration.decomposed_probes``): the per-channel MSE, the
  points no leaf has taken, and the (S, A)-routed columns equal to the thesis's ones
  (for these teachers they are the same probe) where the label array has a routing,
  NaN (with ``routed_n_points`` 0) where it has none, as for a fixed-region run;
* steps: ``chosen`` is the LatentIM region that holds most of the points the step drew
  (ties: the lowest); ``error`` the mean squared error, before training, of the step's
  points in each region (NaN where it drew none); ``lp`` NaN (these teachers have no LP
  per LatentIM region); ``n_train`` the points taken so far in each region.

Every draw comes from the run's keyed streams (the loops'), so a run's record depends on
its seed only.
"""

from __future__ import annotations

import numpy as np
import torch

from latentim.config.exploration import ExplorationConfig
from latentim.contract import ONLINE_TEACHERS, PROBE_METRICS
from latentim.exploration.data_model import (
    N_EFFECT,
    ExplorationData,
    RunRecord,
    RunSpec,
    probe_schedule,
)
from latentim.exploration.decomposition import ProbeDecomposition, region_floor
from latentim.exploration.probes import probe_sums, sums_to_metrics
from latentim.exploration.shards import register_online
from latentim.iac.splitting import PotentialErrorSplit, VarianceSplit
from latentim.online.alp_gmm import AlpGmmSpec, run_alp_gmm
from latentim.online.regions import (
    IACSplit,
    OnlineRegion,
    OnlineSpec,
    OnlineSplitRule,
    ProgressSplit,
    run_online,
)

# The online teachers (contract.ONLINE_TEACHERS) that split leaves, with their rules (the
# defaults of docs/teachers.md); "alp_gmm" is ALP-GMM's loop.
SPLIT_RULES: dict[str, OnlineSplitRule] = {
    "riac": ProgressSplit(),
    "viac": IACSplit(VarianceSplit()),
    "peiac": IACSplit(PotentialErrorSplit()),
}


class RecordObserver:
    """Counts an online run's draws and probes over the regions of a label array."""

    def __init__(
        self, data: ExplorationData, spec: RunSpec, config: ExplorationConfig, n_probes: int
    ) -> None:
        self.data, self.spec, self.config = data, spec, config
        k, n_global = spec.n_regions, spec.n_boot + spec.steps
        self.region_points = data.region_points(spec.labels_key, k)
        self.labels = np.asarray(data.labels[spec.labels_key])
        routed = data.routed_points(spec.labels_key, k)
        self.routed = routed is not None
        self.taken = np.zeros(len(data.x), dtype=bool)
        self.chosen = np.full(n_global, -1, dtype=np.int64)
        self.errors = np.full((n_global, k), np.nan)
        self.n_train = np.zeros((n_global, k), dtype=np.int64)
        self.probes = np.full((n_probes, k, len(PROBE_METRICS)), np.nan)
        self.channel_mse = np.full((n_probes, k, N_EFFECT), np.nan)
        self.n_unseen = np.zeros((n_probes, k), dtype=np.int64)
        self.unseen_mse = np.full((n_probes, k), np.nan)

    def drew(self, g: int, points: np.ndarray, errors: np.ndarray) -> None:
        k = self.spec.n_regions
        region = self.labels[points]
        counts = np.bincount(region, minlength=k)
        for m in np.flatnonzero(counts):
            self.errors[g, m] = float(errors[region == m].mean())
        if g >= self.spec.n_boot:
            self.chosen[g] = int(counts.argmax())  # the region most of its points lie in
        self.taken[points] = True
        self.n_train[g] = [int(self.taken[p].sum()) for p in self.region_points]

    def probe(self, p: int, leaves: list[OnlineRegion]) -> None:
        pred = np.full_like(self.data.y, np.nan)  # a point in no leaf would show as NaN
        for leaf in leaves:  # the leaves' pools partition the data set
            pred[leaf.pool] = leaf.model.predict(self.data.x[leaf.pool])
        e_min = torch.from_numpy(self.data.effect_min).float()
        e_span = torch.from_numpy(self.data.effect_max - self.data.effect_min).float()
        for m, pts in enumerate(self.region_points):
            sums = probe_sums(
                torch.from_numpy(pred[pts]), torch.from_numpy(self.data.y[pts]), e_min, e_span
            )
            self.probes[p, m] = sums_to_metrics(sums.double(), len(pts)).numpy()
            sq = (pred[pts].astype(np.float64) - self.data.y[pts].astype(np.float64)) ** 2
            self.channel_mse[p, m] = sq.mean(axis=0)
            unseen = ~self.taken[pts]
            self.n_unseen[p, m] = unseen.sum()
            if unseen.any():
                self.unseen_mse[p, m] = sq[unseen].mean()

    def record(self, probe_steps: np.ndarray) -> RunRecord:
        n_points = np.array([len(p) for p in self.region_points])
        decomposition = None
        if self.config.decomposed_probes:
            k = self.spec.n_regions
            decomposition = ProbeDecomposition(
                channel_mse=self.channel_mse,
                n_unseen=self.n_unseen,
                unseen_mse=self.unseen_mse,
                routed_n_points=n_points.astype(np.int64) if self.routed else np.zeros(k, "i8"),
                routed_channel_mse=self.channel_mse.copy()
                if self.routed
                else np.full_like(self.channel_mse, np.nan),
                floor_channel_mse=region_floor(self.data.y, self.region_points),
            )
        return RunRecord(
            spec=self.spec,
            chosen=self.chosen,
            errors=self.errors,
            lp=np.full_like(self.errors, np.nan),
            n_train=self.n_train,
            probe_steps=probe_steps,
            probes=self.probes,
            n_points=n_points,
            exhausted=np.array([bool(self.taken[p].all()) for p in self.region_points]),
            decomposition=decomposition,
        )


def run_online_teacher(
    data: ExplorationData, spec: RunSpec, config: ExplorationConfig
) -> RunRecord:
    """One run of the online teacher ``spec.strategy`` (shards.OnlineRunner): its loop over
    the whole data set, recorded over the regions of ``spec.labels_key``.

    >>> from latentim.exploration.synthetic import synthetic_data
    >>> cfg = ExplorationConfig(hidden_units=8, K=32, steps=4, probe_every=2)
    >>> data = synthetic_data(n=300, n_regions=2, seed=0)
    >>> spec = RunSpec(0, "latent", "riac", 0.3, 2, seed=1, K=32, kappa=16, steps=4)
    >>> rec = run_online_teacher(data, spec, cfg)
    >>> rec.probes.shape, rec.probe_steps.tolist()
    ((3, 2, 5), [0, 2, 4])
    """
    n_probes = len(probe_schedule(spec.steps, config.probe_every))
    observer = RecordObserver(data, spec, config, n_probes)
    if spec.strategy == "alp_gmm":
        gmm = AlpGmmSpec(seed=spec.seed, steps=spec.steps, K=spec.K, kappa=spec.kappa)
        probe_steps = run_alp_gmm(data, gmm, config, observer).probe_steps
    else:
        online = OnlineSpec(
            seed=spec.seed,
            steps=spec.steps,
            K=spec.K,
            kappa=spec.kappa,
            rule=SPLIT_RULES[spec.strategy],
        )
        probe_steps = run_online(data, online, config, observer).probe_steps
    return observer.record(np.asarray(probe_steps, dtype=np.int64))


for _name in ONLINE_TEACHERS:
    register_online(_name, run_online_teacher)
