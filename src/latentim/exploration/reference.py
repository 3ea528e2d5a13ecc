"""The plain reference: one run, one ``nn.Module`` per region, read top to bottom.

The lockstep engine (engine.py) is held to this loop: given the same run seed (and, with
``replay``, the same selection sequence) both produce the same errors, LPs and weights
within float tolerance, because every random draw comes from the same keyed stream.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from latentim.config.exploration import ExplorationConfig
from latentim.contract import PROBE_METRICS
from latentim.exploration.data_model import (
    N_EFFECT,
    ExplorationData,
    RunRecord,
    RunSpec,
    probe_schedule,
)
from latentim.exploration.decomposition import ProbeDecomposition, region_floor
from latentim.exploration.forward_model import (
    TorchForwardModel,
    denormals_flushed,
    init_weights,
)
from latentim.exploration.probes import probe_sums, sums_to_metrics
from latentim.exploration.sampling import RegionSampler, epoch_orders
from latentim.exploration.selection import make_strategy, select_region
from latentim.exploration.streams import stream
from latentim.exploration.window_progress import learning_progress


def run_reference(
    data: ExplorationData,
    spec: RunSpec,
    config: ExplorationConfig,
    replay: Sequence[int] | None = None,
) -> RunRecord:
    """Run one exploration (bootstrapping, ``spec.steps`` steps, probes).

    ``replay``: a selection sequence to follow instead of the strategy's choices.

    >>> from latentim.exploration.synthetic import synthetic_data
    >>> from latentim.config.exploration import ExplorationConfig
    >>> cfg = ExplorationConfig(hidden_units=16, K=32, steps=3, probe_every=3)
    >>> data = synthetic_data(n=400, n_regions=2, seed=0)
    >>> spec = RunSpec(0, "latent", "ime", 0.3, 2, seed=1, K=32, steps=3)
    >>> run_reference(data, spec, cfg).probes.shape
    (2, 2, 5)
    """
    with denormals_flushed(config.flush_denormals):
        return _run_reference(data, spec, config, replay)


def _run_reference(
    data: ExplorationData,
    spec: RunSpec,
    config: ExplorationConfig,
    replay: Sequence[int] | None,
) -> RunRecord:
    n_regions, n_boot = spec.n_regions, spec.n_boot
    n_global = n_boot + spec.steps
    region_points = data.region_points(spec.labels_key, n_regions)
    samplers = [
        RegionSampler(p, spec.seed, m, config.exhausted_sampling)
        for m, p in enumerate(region_points)
    ]
    models = [
        TorchForwardModel(
            init_weights(spec.seed, m, data.x.shape[1], config.hidden_units, N_EFFECT),
            lr=config.learning_rate,
            betas=(config.adam_beta1, config.adam_beta2),
            eps=config.adam_eps,
            batch_size=config.batch_size,
        )
        for m in range(n_regions)
    ]
    strategy = make_strategy(spec.strategy, spec, config.tie_break, config.teachers)
    history: list[list[float]] = [[] for _ in range(n_regions)]

    chosen = np.full(n_global, -1, dtype=np.int64)
    errors = np.full((n_global, n_regions), np.nan)
    lp = np.full((n_global, n_regions), np.nan)
    n_train = np.zeros((n_global, n_regions), dtype=np.int64)
    probe_steps = probe_schedule(spec.steps, config.probe_every)
    probes = np.full((len(probe_steps), n_regions, len(PROBE_METRICS)), np.nan)
    # The decomposed probes (decomposition.py), in float64 numpy from each FM's predictions.
    routed_points = data.routed_points(spec.labels_key, n_regions)
    n_probes = len(probe_steps)
    channel_mse = np.full((n_probes, n_regions, N_EFFECT), np.nan)
    n_unseen = np.zeros((n_probes, n_regions), dtype=np.int64)
    unseen_mse = np.full((n_probes, n_regions), np.nan)
    routed_mse = np.full((n_probes, n_regions, N_EFFECT), np.nan)

    def explore_region(g: int, m: int) -> None:
        """Region m takes kappa samples, records its error on them, trains on all its data."""
        new = samplers[m].draw(spec.kappa)
        pred = models[m].predict(data.x[new])
        errors[g, m] = float(np.mean((pred - data.y[new]) ** 2))
        history[m].append(errors[g, m])
        train = samplers[m].training_set()
        orders = epoch_orders(spec.seed, g, m, len(train), config.epochs)
        models[m].train_epochs(data.x[train], data.y[train], orders)

    def current_lp() -> np.ndarray:
        return np.array(
            [learning_progress(np.array(h), spec.theta, config.lp_short_history) for h in history]
        )

    def probe(p: int) -> None:
        for m in range(n_regions):
            pts = region_points[m]
            with torch.no_grad():
                pred = models[m](torch.from_numpy(data.x[pts]))
            sums = probe_sums(
                pred,
                torch.from_numpy(data.y[pts]),
                torch.from_numpy(data.effect_min).float(),
                torch.from_numpy(data.effect_max - data.effect_min).float(),
            )
            probes[p, m] = sums_to_metrics(sums.double(), len(pts)).numpy()
            if not config.decomposed_probes:
                continue
            sq = (pred.double().numpy() - data.y[pts].astype(np.float64)) ** 2  # [n, 5]
            channel_mse[p, m] = sq.mean(axis=0)
            unseen = ~samplers[m].drawn_mask()
            n_unseen[p, m] = unseen.sum()
            if unseen.any():
                unseen_mse[p, m] = sq[unseen].mean()
            if routed_points is not None and len(routed_points[m]):
                routed = routed_points[m]
                routed_pred = models[m].predict(data.x[routed]).astype(np.float64)
                routed_mse[p, m] = ((routed_pred - data.y[routed]) ** 2).mean(axis=0)

    # Bootstrapping (6.6): every FM takes K samples in K/kappa batches; each batch's
    # error is recorded before the FM trains on it.
    for b in range(n_boot):
        for m in range(n_regions):
            explore_region(b, m)
        n_train[b] = [s.n_train for s in samplers]

    next_probe = 0
    for s in range(spec.steps + 1):
        if next_probe < len(probe_steps) and probe_steps[next_probe] == s:
            probe(next_probe)
            next_probe += 1
        if s == spec.steps:
            break
        g = n_boot + s
        lp[g] = current_lp()
        if replay is not None:
            region = int(replay[s])
        else:
            region = select_region(
                spec.strategy, strategy, s, lp[g].copy(), stream(spec.seed, "select", g)
            )
        chosen[g] = region
        explore_region(g, region)
        n_train[g] = [sm.n_train for sm in samplers]

    return RunRecord(
        spec=spec,
        chosen=chosen,
        errors=errors,
        lp=lp,
        n_train=n_train,
        probe_steps=probe_steps,
        probes=probes,
        n_points=np.array([len(p) for p in region_points]),
        exhausted=np.array([s.exhausted for s in samplers]),
        decomposition=None
        if not config.decomposed_probes
        else ProbeDecomposition(
            channel_mse=channel_mse,
            n_unseen=n_unseen,
            unseen_mse=unseen_mse,
            routed_n_points=np.array(
                [0] * n_regions if routed_points is None else [len(p) for p in routed_points],
                dtype=np.int64,
            ),
            routed_channel_mse=routed_mse,
            floor_channel_mse=region_floor(data.y, region_points),
        ),
    )
