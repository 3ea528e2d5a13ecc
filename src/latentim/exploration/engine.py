"""The lockstep engine: many exploration runs advanced together, one step at a time.

Every forward model of every run lives in one row of a flat parameter array
``[models, P]`` laid out as ``W1b [14, h]`` (w1's 13 rows, then b1), ``W2T [5, h]`` (w2
transposed) and ``b2 [5]``, with Adam's moments beside it. At each step every run picks a
region (its strategy, its own stream); the picked models (one per run, or every model
during bootstrapping) take their samples, their errors come from one batched forward, and
they train their 5 epochs:

* ``engine_kernel = native`` (``auto`` when a C compiler is at hand): the fused C kernel
  of ``fused_mlp.c`` trains one model at a time, forward, backward and Adam in one pass
  per minibatch, its weights and moments held in cache;
* ``engine_kernel = torch``: the models are gathered into work tensors sorted by how many
  minibatches they must do, so that minibatch ``j`` of every model that still has one is
  a prefix, and trained together with ``bmm``/``baddbmm`` written out by hand and
  PyTorch's fused Adam.

Either way no Python loop runs over minibatches of single models. Random numbers come
from the same keyed streams as the reference loop (reference.py), so a replayed selection
sequence reproduces it within float tolerance.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator, Sequence

import numpy as np
import torch

from latentim.config.exploration import ExplorationConfig, KernelChoice
from latentim.contract import PROBE_METRICS
from latentim.exploration.data_model import (
    N_EFFECT,
    ExplorationData,
    RunRecord,
    RunSpec,
    probe_schedule,
)
from latentim.exploration.decomposition import ProbeDecomposition, region_floor
from latentim.exploration.forward_model import MLPWeights, denormals_flushed, init_weights
from latentim.exploration.native import FusedKernel, NativeKernelUnavailable, load_kernel
from latentim.exploration.probes import probe_sums, sums_to_metrics
from latentim.exploration.sampling import RegionSampler, epoch_orders
from latentim.exploration.selection import SelectionStrategy, make_strategy, select_region
from latentim.exploration.streams import stream
from latentim.exploration.window_progress import learning_progress

PROBE_CACHE_FLOATS = 1 << 20  # torch: hidden activations per probe chunk (4 MB)
PROBE_NATIVE_POINTS = 8192  # native: points per predict call
# native: the most predictions [models, points, 5] held at once to share them between the
# thesis probe and the routed one (64 MB); a larger case predicts each probe's points apart
PROBE_SHARED_FLOATS = 1 << 24


def select_kernel(choice: KernelChoice, hidden_units: int) -> FusedKernel | None:
    """The fused C kernel, or None for the torch path (``auto`` falls back with a warning)."""
    if choice == "torch":
        return None
    try:
        kernel = load_kernel()
        kernel.require(hidden_units)
        return kernel
    except NativeKernelUnavailable as exc:
        if choice == "native":
            raise NativeKernelUnavailable(
                f"exploration.engine_kernel = native: {exc}; "
                "install a C compiler or set exploration.engine_kernel=torch"
            ) from exc
        warnings.warn(
            f"the fused C training kernel is unavailable ({exc}); training with torch, "
            "about 2.5x slower (docs/exploration.md, Speed)",
            RuntimeWarning,
            stacklevel=3,
        )
        return None


def kernel_label(kernel: FusedKernel | None) -> str:
    """How logs and ``runs.parquet`` name a training path: ``torch``, or
    ``native C (16 float lanes, fused_mlp-<build>)`` with the build that trained the run."""
    if kernel is None:
        return "torch"
    return f"native C ({kernel.lanes} float lanes, {kernel.build})"


def layout_offsets(n_in: int, hidden: int) -> tuple[int, int, int, int]:
    """Where b1, w2t and b2 start in a model's flat engine row, and the row's length."""
    o_b1 = n_in * hidden
    o_w2 = o_b1 + hidden
    o_b2 = o_w2 + N_EFFECT * hidden
    return o_b1, o_w2, o_b2, o_b2 + N_EFFECT


def to_engine_layout(w: MLPWeights) -> np.ndarray:
    """One model's flat engine row: W1b (w1 then b1), W2T, b2."""
    return np.concatenate([w.w1.ravel(), w.b1, w.w2.T.ravel(), w.b2])


def from_engine_layout(row: np.ndarray, n_in: int, hidden: int) -> MLPWeights:
    o_b1, o_w2, o_b2, _ = layout_offsets(n_in, hidden)
    return MLPWeights(
        row[:o_b1].reshape(n_in, hidden).copy(),
        row[o_b1:o_w2].copy(),
        row[o_w2:o_b2].reshape(N_EFFECT, hidden).T.copy(),
        row[o_b2:].copy(),
    )


class LockstepEngine:
    """Advance ``specs`` (runs of any methods, strategies, epsilons, region counts) together.

    All runs must share K, kappa and steps (they set the lockstep's schedule).

    >>> from latentim.exploration.synthetic import synthetic_data
    >>> cfg = ExplorationConfig(hidden_units=16, K=32, steps=3, probe_every=3)
    >>> data = synthetic_data(n=400, n_regions=2, seed=0)
    >>> specs = [RunSpec(i, "latent", "ime", 0.3, 2, seed=i, K=32, steps=3) for i in range(3)]
    >>> [r.chosen.shape for r in LockstepEngine(data, specs, cfg).run()]
    [(5,), (5,), (5,)]
    """

    def __init__(
        self, data: ExplorationData, specs: Sequence[RunSpec], config: ExplorationConfig
    ) -> None:
        if not specs:
            raise ValueError("no runs to advance")
        schedule = {(s.K, s.kappa, s.steps) for s in specs}
        if len(schedule) != 1:
            raise ValueError(f"runs in one lockstep batch must share (K, kappa, steps): {schedule}")
        ids = [s.run_id for s in specs]
        if len(set(ids)) != len(ids):
            raise ValueError("run ids in one batch must be unique")
        self.data, self.specs, self.cfg = data, list(specs), config
        first = self.specs[0]
        self.K, self.kappa, self.steps, self.n_boot = (
            first.K,
            first.kappa,
            first.steps,
            first.n_boot,
        )
        self.n_in, self.hidden = data.x.shape[1], config.hidden_units
        self.kernel = select_kernel(config.engine_kernel, config.hidden_units)
        h, n_in = self.hidden, self.n_in
        self.o_b1, self.o_w2, self.o_b2, self.n_params = layout_offsets(n_in, h)

        points_by_key: dict[str, list[np.ndarray]] = {}
        for s in self.specs:
            if s.labels_key not in points_by_key:
                points_by_key[s.labels_key] = data.region_points(s.labels_key, s.n_regions)
        self.points_by_key = points_by_key
        self.n_regions = np.array([s.n_regions for s in self.specs])
        self.offsets = np.r_[0, np.cumsum(self.n_regions)[:-1]]
        self.n_models = int(self.n_regions.sum())
        self.max_regions = int(self.n_regions.max())

        flat = np.stack(
            [
                to_engine_layout(init_weights(s.seed, m, n_in, h, N_EFFECT))
                for s in self.specs
                for m in range(s.n_regions)
            ]
        )
        self.params = torch.from_numpy(flat)
        self.exp_avg = torch.zeros_like(self.params)
        self.exp_avg_sq = torch.zeros_like(self.params)
        self.adam_steps = np.zeros(self.n_models, dtype=np.int64)
        self.samplers = [
            RegionSampler(p, s.seed, m, config.exhausted_sampling)
            for s in self.specs
            for m, p in enumerate(points_by_key[s.labels_key])
        ]
        self.model_seed = np.repeat([s.seed for s in self.specs], self.n_regions)
        self.model_region = np.concatenate([np.arange(k) for k in self.n_regions])
        self.strategies: list[SelectionStrategy] = [
            make_strategy(s.strategy, s, config.tie_break, config.teachers) for s in self.specs
        ]
        self.x = torch.from_numpy(data.x)
        self.x1 = torch.cat([self.x, torch.ones(len(data.x), 1)], dim=1)  # x and a bias column
        self.y = torch.from_numpy(data.y)
        self._dirty = np.ones(self.n_models, dtype=bool)  # trained since the last probe
        self._probe_cache = np.full((self.n_models, len(PROBE_METRICS)), np.nan)
        # The probes beside the thesis's (decomposition.py), cached like it per model.
        self.decomposed = config.decomposed_probes
        self.routed_by_key: dict[str, list[np.ndarray] | None] = {}
        self.floor_by_key: dict[str, np.ndarray] = {}
        if self.decomposed:
            for s in self.specs:
                if s.labels_key not in self.routed_by_key:
                    self.routed_by_key[s.labels_key] = data.routed_points(s.labels_key, s.n_regions)
                    self.floor_by_key[s.labels_key] = region_floor(
                        data.y, points_by_key[s.labels_key]
                    )
        self._channel_cache = np.full((self.n_models, N_EFFECT), np.nan)
        self._unseen_n_cache = np.zeros(self.n_models, dtype=np.int64)
        self._unseen_cache = np.full(self.n_models, np.nan)
        self._routed_cache = np.full((self.n_models, N_EFFECT), np.nan)
        self.history: list[list[float]] = [[] for _ in range(self.n_models)]

    # ---------------------------------------------------------------- model maths
    def _views(self, flat: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(w1 [n,13,h], b1 [n,1,h], w2t [n,5,h], b2 [n,1,5]) views of flat rows [n, P]."""
        n, h = flat.shape[0], self.hidden
        return (
            flat[:, : self.o_b1].view(n, self.n_in, h),
            flat[:, self.o_b1 : self.o_w2].view(n, 1, h),
            flat[:, self.o_w2 : self.o_b2].view(n, N_EFFECT, h),
            flat[:, self.o_b2 :].view(n, 1, N_EFFECT),
        )

    def _w1_with_bias(self, flat: torch.Tensor) -> torch.Tensor:
        """[n, 14, h]: w1 with b1 as its last row (they are adjacent in a flat row)."""
        return flat[:, : self.o_w2].view(flat.shape[0], self.n_in + 1, self.hidden)

    def _errors(self, models: np.ndarray, samples: np.ndarray) -> np.ndarray:
        """MSE of each model on its new samples [n_models, kappa] (before it trains)."""
        w1, b1, w2t, b2 = self._views(self.params[torch.from_numpy(models)])
        idx = torch.from_numpy(samples)
        x, y = self.x[idx], self.y[idx]
        with torch.no_grad():
            pred = torch.baddbmm(b2, torch.baddbmm(b1, x, w1).relu_(), w2t.transpose(1, 2))
        return (pred - y).square().mean(dim=(1, 2)).double().numpy()

    def _train(self, models: np.ndarray, global_step: int) -> None:
        """Train each model ``epochs`` epochs on its whole training set."""
        cfg = self.cfg
        orders = []  # [epochs, n]: global point indices of each epoch, per model
        for m in models:
            train_set = self.samplers[m].training_set()
            perm = epoch_orders(
                int(self.model_seed[m]),
                global_step,
                int(self.model_region[m]),
                len(train_set),
                cfg.epochs,
            )
            orders.append(train_set[perm])
        if self.kernel is not None:
            self._train_native(models, orders)
        else:
            self._train_torch(models, orders)
        self._dirty[models] = True

    def _train_native(self, models: np.ndarray, orders: list[np.ndarray]) -> None:
        assert self.kernel is not None
        cfg = self.cfg
        sizes = np.array([o.shape[1] for o in orders], dtype=np.int64)
        offsets = np.r_[0, np.cumsum(sizes * cfg.epochs)[:-1]].astype(np.int64)
        self.kernel.train(
            self.params.numpy(),
            self.exp_avg.numpy(),
            self.exp_avg_sq.numpy(),
            self.adam_steps,
            models,
            self.x1.numpy(),
            self.y.numpy(),
            np.concatenate([o.ravel() for o in orders]),
            offsets,
            sizes,
            epochs=cfg.epochs,
            batch_size=cfg.batch_size,
            hidden_units=self.hidden,
            lr=cfg.learning_rate,
            beta1=cfg.adam_beta1,
            beta2=cfg.adam_beta2,
            eps=cfg.adam_eps,
        )

    def _train_torch(self, models: np.ndarray, orders: list[np.ndarray]) -> None:
        """All models at once: minibatch j of every model that still has one is a prefix."""
        cfg, bsz = self.cfg, self.cfg.batch_size
        sizes = np.array([o.shape[1] for o in orders])
        per_epoch = -(-sizes // bsz)
        n_batches = cfg.epochs * per_epoch
        order = np.argsort(-n_batches, kind="stable")
        models, sizes, per_epoch, n_batches = (
            models[order],
            sizes[order],
            per_epoch[order],
            n_batches[order],
        )
        orders = [orders[i] for i in order]
        n_units, longest = len(models), int(n_batches[0])

        # [batch j, unit, slot]: global point index and loss weight (2 / (5 * batch count),
        # 0 on padding), so that minibatch j of the active units is a contiguous prefix.
        index = np.zeros((n_units, longest * bsz), dtype=np.int64)
        weight = np.zeros((n_units, longest * bsz), dtype=np.float32)
        for u in range(n_units):
            n, nb = int(sizes[u]), int(per_epoch[u])
            padded = np.zeros((cfg.epochs, nb * bsz), dtype=np.int64)
            padded[:, :n] = orders[u]
            index[u, : nb * bsz * cfg.epochs] = padded.ravel()
            w = np.zeros(nb * bsz, dtype=np.float32)
            w[:n] = 2.0 / (N_EFFECT * bsz)
            last = n - (nb - 1) * bsz
            w[(nb - 1) * bsz : n] = 2.0 / (N_EFFECT * last)
            weight[u, : nb * bsz * cfg.epochs] = np.tile(w, cfg.epochs)
        index_t = torch.from_numpy(index.reshape(n_units, longest, bsz).transpose(1, 0, 2).copy())
        weight_t = torch.from_numpy(
            weight.reshape(n_units, longest, bsz).transpose(1, 0, 2)[..., None].copy()
        )
        active = (n_batches[None, :] > np.arange(longest)[:, None]).sum(axis=1)

        sel = torch.from_numpy(models)
        params = self.params[sel]
        exp_avg = self.exp_avg[sel]
        exp_avg_sq = self.exp_avg_sq[sel]
        grads = torch.empty_like(params)
        steps = torch.from_numpy(self.adam_steps[models].astype(np.float32))
        # Row views for the fused Adam kernel: each model keeps its own step count.
        rows = [list(t.unbind(0)) for t in (params, grads, exp_avg, exp_avg_sq, steps)]
        _, _, w2t, b2 = self._views(params)
        w1b = self._w1_with_bias(params)
        g_w1b = self._w1_with_bias(grads)
        _, _, g_w2t, g_b2 = self._views(grads)
        chunk = self.cfg.engine_chunk or n_units
        hidden_buf = torch.empty(min(chunk, n_units), bsz, self.hidden)
        d_hidden_buf = torch.empty_like(hidden_buf)
        out_buf = torch.empty(min(chunk, n_units), bsz, N_EFFECT)
        x_buf = torch.empty(min(chunk, n_units) * bsz, self.n_in + 1)
        y_buf = torch.empty(min(chunk, n_units) * bsz, N_EFFECT)
        x_all, y_all = self.x1, self.y
        threshold_backward = torch.ops.aten.threshold_backward.grad_input
        for j in range(longest):
            active_j = int(active[j])
            for c0 in range(0, active_j, chunk):
                c1 = min(active_j, c0 + chunk)
                a = c1 - c0
                idx = index_t[j, c0:c1].reshape(-1)
                x = torch.index_select(x_all, 0, idx, out=x_buf[: a * bsz]).view(a, bsz, -1)
                y = torch.index_select(y_all, 0, idx, out=y_buf[: a * bsz]).view(a, bsz, -1)
                # Forward: bias of layer 1 folded in by the column of ones of x.
                hidden = torch.bmm(x, w1b[c0:c1], out=hidden_buf[:a]).relu_()
                d_out = torch.baddbmm(
                    b2[c0:c1], hidden, w2t[c0:c1].transpose(1, 2), out=out_buf[:a]
                )
                d_out.sub_(y).mul_(weight_t[j, c0:c1])  # d(batch MSE)/d(output)
                # Backward, no input gradient.
                torch.bmm(d_out.transpose(1, 2), hidden, out=g_w2t[c0:c1])
                torch.sum(d_out, dim=1, keepdim=True, out=g_b2[c0:c1])
                d_hidden = torch.bmm(d_out, w2t[c0:c1], out=d_hidden_buf[:a])
                threshold_backward(d_hidden, hidden, 0.0, grad_input=d_hidden)
                torch.bmm(x.transpose(1, 2), d_hidden, out=g_w1b[c0:c1])
            steps[:active_j].add_(1.0)
            torch._fused_adam_(
                rows[0][:active_j],
                rows[1][:active_j],
                rows[2][:active_j],
                rows[3][:active_j],
                [],
                rows[4][:active_j],
                lr=cfg.learning_rate,
                beta1=cfg.adam_beta1,
                beta2=cfg.adam_beta2,
                weight_decay=0.0,
                eps=cfg.adam_eps,
                amsgrad=False,
                maximize=False,
            )
        self.params[sel] = params
        self.exp_avg[sel] = exp_avg
        self.exp_avg_sq[sel] = exp_avg_sq
        self.adam_steps[models] += n_batches

    def _probe(self) -> np.ndarray:
        """[runs, max_regions, 5] metrics of every model on every point of its region.

        Models not trained since the last probe keep their cached metrics (same weights,
        same numbers), so an SGS run only pays for the one model it trains.
        """
        e_min = torch.from_numpy(self.data.effect_min).float()
        e_span = torch.from_numpy(self.data.effect_max - self.data.effect_min).float()
        keys = np.array([s.labels_key for s in self.specs])
        for key, points in self.points_by_key.items():
            runs_with_key = np.flatnonzero(keys == key)
            for m, pts in enumerate(points):
                model_ids = self.offsets[runs_with_key] + m
                model_ids = model_ids[self._dirty[model_ids]]
                if len(model_ids) == 0:
                    continue
                sums = torch.zeros(len(model_ids), len(PROBE_METRICS), dtype=torch.float64)
                if self.decomposed:
                    unseen = torch.from_numpy(
                        np.stack([~self.samplers[i].drawn_mask() for i in model_ids])
                    )
                    channel_sums = torch.zeros(len(model_ids), N_EFFECT, dtype=torch.float64)
                    unseen_sums = torch.zeros(len(model_ids), dtype=torch.float64)
                routed_pts = self._routed_points(key, m)
                shared = self._shared_predictions(model_ids, pts, routed_pts)
                own = self._predictions(model_ids, pts) if shared is None else shared[0]
                for start, pred in own:
                    y = self.y[torch.from_numpy(pts[start : start + pred.shape[1]])]
                    sums += probe_sums(pred, y, e_min, e_span).double()
                    if self.decomposed:
                        sq = (pred - y).square()  # [g, chunk, 5]
                        channel_sums += sq.sum(dim=1).double()
                        chunk_unseen = unseen[:, start : start + pred.shape[1]]
                        unseen_sums += (sq.sum(dim=2) * chunk_unseen).sum(dim=1).double()
                self._probe_cache[model_ids] = sums_to_metrics(sums, len(pts)).numpy()
                if self.decomposed:
                    self._channel_cache[model_ids] = (channel_sums / len(pts)).numpy()
                    n_unseen = unseen.sum(dim=1).numpy()
                    self._unseen_n_cache[model_ids] = n_unseen
                    with np.errstate(invalid="ignore", divide="ignore"):
                        self._unseen_cache[model_ids] = np.where(
                            n_unseen > 0, unseen_sums.numpy() / (N_EFFECT * n_unseen), np.nan
                        )
                    routed = None if shared is None else shared[1]
                    self._probe_routed(model_ids, routed_pts, routed)
        self._dirty[:] = False
        out = np.full((len(self.specs), self.max_regions, len(PROBE_METRICS)), np.nan)
        run_of_model = np.repeat(np.arange(len(self.specs)), self.n_regions)
        out[run_of_model, self.model_region] = self._probe_cache
        return out

    def _routed_points(self, key: str, region: int) -> np.ndarray | None:
        """The points the (S, A) router sends to ``region`` (None: no routing, or none)."""
        if not self.decomposed:
            return None
        routed = self.routed_by_key.get(key)
        if routed is None or len(routed[region]) == 0:
            return None
        return routed[region]

    def _probe_routed(
        self,
        model_ids: np.ndarray,
        pts: np.ndarray | None,
        predictions: Iterator[tuple[int, torch.Tensor]] | None = None,
    ) -> None:
        """Per channel MSE of models ``model_ids`` over the points ``pts`` the (S, A) router
        sends to their region; NaN for none or no routing. ``predictions``: the models'
        predictions for ``pts`` as :meth:`_predictions` yields them, if already made."""
        if pts is None:
            self._routed_cache[model_ids] = np.nan
            return
        channel_sums = torch.zeros(len(model_ids), N_EFFECT, dtype=torch.float64)
        chunks = self._predictions(model_ids, pts) if predictions is None else predictions
        for start, pred in chunks:
            y = self.y[torch.from_numpy(pts[start : start + pred.shape[1]])]
            channel_sums += (pred - y).square().sum(dim=1).double()
        self._routed_cache[model_ids] = (channel_sums / len(pts)).numpy()

    def _shared_predictions(
        self, model_ids: np.ndarray, pts: np.ndarray, routed: np.ndarray | None
    ) -> tuple[Iterator[tuple[int, torch.Tensor]], Iterator[tuple[int, torch.Tensor]]] | None:
        """The thesis probe's and the routed probe's predictions from one kernel call over
        the union of their points (a point in both is predicted once), chunked as
        :meth:`_predictions` chunks each: the kernel predicts every point on its own, so
        the values, and the sums made of them, are the same bytes. None where the
        kernel is torch's, there is no routed probe, or the union would not fit."""
        if self.kernel is None or routed is None:
            return None
        union, at = np.unique(np.concatenate([pts, routed]), return_inverse=True)
        if len(model_ids) * len(union) * N_EFFECT > PROBE_SHARED_FLOATS:
            return None
        pred = self.kernel.predict(
            self.params.numpy(), model_ids, self.x1.numpy(), union, self.hidden
        )

        def chunks(pos: np.ndarray) -> Iterator[tuple[int, torch.Tensor]]:
            for start in range(0, len(pos), PROBE_NATIVE_POINTS):
                rows = pos[start : start + PROBE_NATIVE_POINTS]
                # C order, as the kernel writes it: numpy's pred[:, rows] is laid out
                # rows-first, and torch would sum the metrics in another order
                yield start, torch.from_numpy(np.ascontiguousarray(pred[:, rows]))

        return chunks(at[: len(pts)]), chunks(at[len(pts) :])

    def _decomposition_now(self) -> tuple[np.ndarray, ...]:
        """The cached decomposed probes as [runs, max_regions, ...] arrays (NaN / 0 padded):
        (channel MSE [.., 5], unseen count, unseen MSE, routed channel MSE [.., 5])."""
        runs = len(self.specs)
        run_of_model = np.repeat(np.arange(runs), self.n_regions)
        at = (run_of_model, self.model_region)
        channel = np.full((runs, self.max_regions, N_EFFECT), np.nan)
        channel[at] = self._channel_cache
        n_unseen = np.zeros((runs, self.max_regions), dtype=np.int64)
        n_unseen[at] = self._unseen_n_cache
        unseen = np.full((runs, self.max_regions), np.nan)
        unseen[at] = self._unseen_cache
        routed = np.full((runs, self.max_regions, N_EFFECT), np.nan)
        routed[at] = self._routed_cache
        return channel, n_unseen, unseen, routed

    def _predictions(
        self, model_ids: np.ndarray, pts: np.ndarray
    ) -> Iterator[tuple[int, torch.Tensor]]:
        """(start, [g, chunk, 5] predictions of models ``model_ids`` for pts[start:...])."""
        g, h = len(model_ids), self.hidden
        if self.kernel is not None:
            # Model by model inside the kernel, each over many points: its weights stay in
            # cache; the chunk only bounds the [g, chunk, 5] output.
            params, x1 = self.params.numpy(), self.x1.numpy()
            for start in range(0, len(pts), PROBE_NATIVE_POINTS):
                rows = pts[start : start + PROBE_NATIVE_POINTS]
                yield start, torch.from_numpy(self.kernel.predict(params, model_ids, x1, rows, h))
            return
        chunk = max(32, PROBE_CACHE_FLOATS // (g * h))
        w1, b1, w2t, b2 = self._views(self.params[torch.from_numpy(model_ids)])
        # One wide matmul for the hidden layer of all g models: [n, 13] @ [13, g*h], in
        # chunks of points small enough for the hidden activations to stay in cache.
        w1_cat = w1.permute(1, 0, 2).reshape(self.n_in, g * h)
        b1_cat = b1.reshape(1, g * h)
        for start in range(0, len(pts), chunk):
            idx = torch.from_numpy(pts[start : start + chunk])
            hidden = torch.addmm(b1_cat, self.x[idx], w1_cat).relu_()
            hidden_g = hidden.view(len(idx), g, h).transpose(0, 1)
            yield start, torch.baddbmm(b2, hidden_g, w2t.transpose(1, 2))

    # ---------------------------------------------------------------- the loop
    def _record_errors(self, models: np.ndarray, global_step: int) -> np.ndarray:
        samples = np.stack([self.samplers[m].draw(self.kappa) for m in models])
        errs = self._errors(models, samples)
        for m, e in zip(models, errs, strict=True):
            self.history[m].append(float(e))
        return errs

    def _lp(self, model: int, theta: int) -> float:
        return learning_progress(np.array(self.history[model]), theta, self.cfg.lp_short_history)

    def run(
        self,
        replay: dict[int, Sequence[int]] | None = None,
        on_step: Callable[[int], None] | None = None,
    ) -> list[RunRecord]:
        """Bootstrapping, ``steps`` exploration steps and probes for every run.

        ``replay`` maps run ids to selection sequences to follow instead of the strategy;
        ``on_step(global_step)`` is called after each bootstrap round and step (progress).
        """
        with denormals_flushed(self.cfg.flush_denormals):
            return self._run(replay, on_step)

    def _run(
        self,
        replay: dict[int, Sequence[int]] | None,
        on_step: Callable[[int], None] | None,
    ) -> list[RunRecord]:
        n_runs, n_global, kmax = len(self.specs), self.n_boot + self.steps, self.max_regions
        run_of_model = np.repeat(np.arange(n_runs), self.n_regions)
        chosen = np.full((n_runs, n_global), -1, dtype=np.int64)
        errors = np.full((n_runs, n_global, kmax), np.nan)
        lp_rec = np.full((n_runs, n_global, kmax), np.nan)
        n_train = np.zeros((n_runs, n_global, kmax), dtype=np.int64)
        probe_steps = probe_schedule(self.steps, self.cfg.probe_every)
        probes = np.full((n_runs, len(probe_steps), kmax, len(PROBE_METRICS)), np.nan)
        n_probes = len(probe_steps)
        channel_mse = np.full((n_runs, n_probes, kmax, N_EFFECT), np.nan)
        n_unseen = np.zeros((n_runs, n_probes, kmax), dtype=np.int64)
        unseen_mse = np.full((n_runs, n_probes, kmax), np.nan)
        routed_mse = np.full((n_runs, n_probes, kmax, N_EFFECT), np.nan)
        lp_now = np.full((n_runs, kmax), np.nan)
        all_models = np.arange(self.n_models)

        def snapshot_n_train(g: int) -> None:
            sizes = np.array([s.n_train for s in self.samplers])
            n_train[run_of_model, g, self.model_region] = sizes

        for b in range(self.n_boot):
            errs = self._record_errors(all_models, b)
            errors[run_of_model, b, self.model_region] = errs
            self._train(all_models, b)
            snapshot_n_train(b)
            if on_step is not None:
                on_step(b)
        for model in all_models:
            r = run_of_model[model]
            lp_now[r, self.model_region[model]] = self._lp(int(model), self.specs[r].theta)

        next_probe = 0
        for s in range(self.steps + 1):
            if next_probe < len(probe_steps) and probe_steps[next_probe] == s:
                probes[:, next_probe] = self._probe()
                if self.decomposed:
                    (
                        channel_mse[:, next_probe],
                        n_unseen[:, next_probe],
                        unseen_mse[:, next_probe],
                        routed_mse[:, next_probe],
                    ) = self._decomposition_now()
                next_probe += 1
            if s == self.steps:
                break
            g = self.n_boot + s
            lp_rec[:, g] = lp_now
            picks = np.empty(n_runs, dtype=np.int64)
            for r, spec in enumerate(self.specs):
                if replay is not None and spec.run_id in replay:
                    picks[r] = int(replay[spec.run_id][s])
                else:
                    lp = lp_now[r, : spec.n_regions].copy()
                    picks[r] = select_region(
                        spec.strategy, self.strategies[r], s, lp, stream(spec.seed, "select", g)
                    )
            chosen[:, g] = picks
            models = self.offsets + picks
            errors[np.arange(n_runs), g, picks] = self._record_errors(models, g)
            self._train(models, g)
            snapshot_n_train(g)
            for r, model in enumerate(models):
                lp_now[r, picks[r]] = self._lp(int(model), self.specs[r].theta)
            if on_step is not None:
                on_step(g)

        results = []
        for r, spec in enumerate(self.specs):
            k = spec.n_regions
            first = self.offsets[r]
            decomposition = None
            if self.decomposed:
                routed_points = self.routed_by_key[spec.labels_key]
                decomposition = ProbeDecomposition(
                    channel_mse=channel_mse[r, :, :k],
                    n_unseen=n_unseen[r, :, :k],
                    unseen_mse=unseen_mse[r, :, :k],
                    routed_n_points=np.array(
                        [0] * k if routed_points is None else [len(p) for p in routed_points],
                        dtype=np.int64,
                    ),
                    routed_channel_mse=routed_mse[r, :, :k],
                    floor_channel_mse=self.floor_by_key[spec.labels_key],
                )
            results.append(
                RunRecord(
                    spec=spec,
                    chosen=chosen[r],
                    errors=errors[r, :, :k],
                    lp=lp_rec[r, :, :k],
                    n_train=n_train[r, :, :k],
                    probe_steps=probe_steps,
                    probes=probes[r, :, :k],
                    n_points=np.array([len(p) for p in self.points_by_key[spec.labels_key]]),
                    exhausted=np.array([self.samplers[first + m].exhausted for m in range(k)]),
                    decomposition=decomposition,
                )
            )
        return results

    def weights(self, run_index: int, region: int) -> np.ndarray:
        """Flat weights (w1, b1, w2, b2 in Keras layout) of one model, for comparisons."""
        row = self.params[self.offsets[run_index] + region].numpy()
        return from_engine_layout(row, self.n_in, self.hidden).flat()


def run_lockstep(
    data: ExplorationData,
    specs: Sequence[RunSpec],
    config: ExplorationConfig,
    replay: dict[int, Sequence[int]] | None = None,
) -> list[RunRecord]:
    """Run ``specs`` together; results in the order of ``specs``."""
    return LockstepEngine(data, specs, config).run(replay)
