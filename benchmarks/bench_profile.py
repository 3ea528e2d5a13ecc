"""Where the lockstep engine's time goes (issue 18): its phases on Fig. 8.2's runs.

``python -m benchmarks profile [--runs=2] [--steps=400] [--kernel=auto|native|torch]
[--decomposed=on|off] [--check=on|off] [--markdown]`` (options with `=`: the runner
takes bare words for benchmark names)

The engine runs in this process on 1 thread, on bench_engine's inputs and specs
(:func:`benchmarks.bench_engine.synthetic_inputs`: 40,000 synthetic interactions, 5
regions, routed labels; ``_specs``: Fig. 8.2's 5 methods x ``--runs`` runs), and its
results are written as a shard (``write_shard``, as the runner does). While it runs,
:func:`profiled` replaces the methods of :data:`PHASES` at class (or module) level with
timing wrappers and puts the originals back afterwards; nothing else changes, and with
``--check=on`` (the default) the same specs are first run unwrapped and every result array
compared with ``np.array_equal`` ("identical to an unprofiled run").

How the rows count (each row is one wrapped function at one place in the call tree):

* **self s** (wall) and **CPU s**: time inside the row's function minus the time inside
  its listed sub-rows (the indented rows below it), so every second is counted once and
  the self column, with **other**, sums to the total. A parent's self time is its own
  Python around the sub-rows: ``training`` is ``_train`` less the epoch orders and the
  kernel call (the training sets gathered, ``_dirty`` set); ``native call`` is
  ``_train_native`` less the C kernel (the orders concatenated, offsets); ``thesis probe``
  is ``_probe`` less its listed parts (model selection, the float64 sums, and the inline
  part of the decomposition: per-channel and unseen sums). **incl. s** is the row's wall
  time with its sub-rows. ``torch kernel`` (``_train_torch``) holds its own Python too: the
  minibatch index and loss-weight packing and the loop over minibatches around bmm and
  fused Adam.
* **other**: the total less every listed row: the rest of ``_run`` (its per-step Python:
  the run loop, the selection streams' setup, array bookkeeping, ``snapshot_n_train``,
  ``RunRecord`` assembly) and the driver's.
* **calls**: calls of the function (a generator, ``_predictions``, counts once per call,
  not per chunk it yields). **ms/step**: self wall over the lockstep's steps (bootstrap
  rounds + exploration steps; all runs advance together in one).
* **GFLOP**, **GFLOP/s**, **GB/s**: the FLOPs and bytes of the row and its sub-rows, over
  its inclusive wall time. Training (the kernel call: ``FusedKernel.train`` or
  ``_train_torch``): ``FLOPS_PER_SAMPLE`` x samples, samples = epochs x the training set
  of every trained model (bench_engine's count); bytes = each trained model's weights and
  both Adam moments read and written once (4 B x 3 x 2 x parameters x models) plus each
  sample's input row (14 floats), target (5 floats) and index (8 B) read once per epoch:
  the least a call must move (the torch path reads the weights once per minibatch).
  Predictions (``FusedKernel.predict`` on the native path, ``_predictions`` on torch; the
  error forward likewise): ``PROBE_FLOPS_PER_POINT`` x models x points; bytes = weights
  read (4 B x parameters x models), each point's input and index read (4 B x 14 + 8 B)
  and the predictions written (4 B x 5 x models x points).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bench_engine import (
    FLOPS_PER_SAMPLE,
    PROBE_FLOPS_PER_POINT,
    _specs,
    _training_samples,
    engine_config,
    synthetic_inputs,
)
from latentim.exploration.data_model import N_EFFECT

ROW_BYTES = 4 * (13 + 1) + 8  # an input row with its bias column, and its int64 index


@dataclass
class Node:
    """One row: a function at one place in the call tree, inclusive totals."""

    label: str
    wall: float = 0.0
    cpu: float = 0.0
    calls: int = 0
    flops: float = 0.0
    bytes: float = 0.0
    children: dict[str, Node] = field(default_factory=dict)

    @property
    def self_wall(self) -> float:
        return self.wall - sum(c.wall for c in self.children.values())

    @property
    def self_cpu(self) -> float:
        return self.cpu - sum(c.cpu for c in self.children.values())

    def work(self) -> tuple[float, float]:
        """FLOPs and bytes of this row and its sub-rows."""
        f, b = self.flops, self.bytes
        for c in self.children.values():
            cf, cb = c.work()
            f, b = f + cf, b + cb
        return f, b

    def find(self, label: str) -> list[Node]:
        """Every node of this label in the tree below (and including) this one."""
        out = [self] if self.label == label else []
        for c in self.children.values():
            out += c.find(label)
        return out


class Profiler:
    """A stack of open rows; wall (perf_counter) and CPU (process_time) per row."""

    def __init__(self) -> None:
        self.root = Node("total")
        self._stack: list[tuple[Node, float, float]] = []

    def enter(self, label: str, calls: int = 1, flops: float = 0.0, nbytes: float = 0.0) -> None:
        parent = self._stack[-1][0] if self._stack else self.root
        node = parent.children.get(label)
        if node is None:
            node = parent.children[label] = Node(label)
        node.calls += calls
        node.flops += flops
        node.bytes += nbytes
        self._stack.append((node, time.perf_counter(), time.process_time()))

    def exit(self) -> None:
        node, w0, c0 = self._stack.pop()
        node.wall += time.perf_counter() - w0
        node.cpu += time.process_time() - c0

    @contextlib.contextmanager
    def phase(self, label: str, **work: float) -> Iterator[None]:
        self.enter(label, **work)
        try:
            yield
        finally:
            self.exit()

    def start(self) -> None:
        self._t0 = (time.perf_counter(), time.process_time())

    def stop(self) -> None:
        if self._stack:
            raise RuntimeError(f"rows still open: {[n.label for n, _, _ in self._stack]}")
        self.root.wall = time.perf_counter() - self._t0[0]
        self.root.cpu = time.process_time() - self._t0[1]
        self.root.calls = 1


# -------------------------------------------------------------------- the work of a call
WorkFn = Callable[..., tuple[float, float]]


def _predict_work(models: int, points: int, n_params: int) -> tuple[float, float]:
    flops = PROBE_FLOPS_PER_POINT * models * points
    nbytes = 4 * n_params * models + ROW_BYTES * points + 4 * N_EFFECT * models * points
    return flops, nbytes


def _train_work(models: int, samples: int, n_params: int) -> tuple[float, float]:
    flops = FLOPS_PER_SAMPLE * samples
    nbytes = 4 * 3 * 2 * n_params * models + samples * (ROW_BYTES + 4 * N_EFFECT)
    return flops, nbytes


def _work_kernel_train(kernel: Any, params: np.ndarray, *a: Any, **kw: Any) -> tuple[float, float]:
    # FusedKernel.train(params, exp_avg, exp_avg_sq, steps, models, x1, y, orders, ...)
    models, orders = a[3], a[6]
    return _train_work(len(models), len(orders), params.shape[1])


def _work_torch_train(
    engine: Any, models: np.ndarray, orders: list[np.ndarray]
) -> tuple[float, float]:
    return _train_work(len(models), sum(int(o.size) for o in orders), engine.n_params)


def _work_kernel_predict(
    kernel: Any, params: np.ndarray, models: np.ndarray, x1: Any, rows: np.ndarray, h: int
) -> tuple[float, float]:
    return _predict_work(len(models), int(np.shape(rows)[-1]), params.shape[1])


def _work_predictions(engine: Any, model_ids: np.ndarray, pts: np.ndarray) -> tuple[float, float]:
    if engine.kernel is not None:
        return 0.0, 0.0  # counted in FusedKernel.predict, its sub-row
    return _predict_work(len(model_ids), len(pts), engine.n_params)


def _work_errors(engine: Any, models: np.ndarray, samples: np.ndarray) -> tuple[float, float]:
    return _predict_work(len(models), int(samples.shape[1]), engine.n_params)


@dataclass(frozen=True)
class Wrapped:
    """A function to time: ``owner.attr`` (a class or a module), its row's label."""

    owner: str  # "engine", "sampler", "kernel" (classes) or "module" (engine's globals)
    attr: str
    label: str
    generator: bool = False
    work: WorkFn | None = None


PHASES: tuple[Wrapped, ...] = (
    Wrapped("engine", "__init__", "set-up (__init__)"),
    Wrapped("engine", "_record_errors", "errors on new samples (_record_errors)"),
    Wrapped("sampler", "draw", "sampling (RegionSampler.draw)"),
    Wrapped("engine", "_errors", "error forward (_errors)", work=_work_errors),
    Wrapped("engine", "_train", "training (_train)"),
    Wrapped("module", "epoch_orders", "epoch orders (epoch_orders)"),
    Wrapped("engine", "_train_native", "native call (_train_native)"),
    Wrapped("kernel", "train", "C kernel (FusedKernel.train)", work=_work_kernel_train),
    Wrapped("engine", "_train_torch", "torch kernel (_train_torch)", work=_work_torch_train),
    Wrapped("engine", "_probe", "thesis probe (_probe)"),
    Wrapped("sampler", "drawn_mask", "unseen masks (drawn_mask)"),
    Wrapped("engine", "_shared_predictions", "both probes' points (_shared_predictions)"),
    Wrapped("engine", "_predictions", "predictions (_predictions)", True, work=_work_predictions),
    Wrapped("kernel", "predict", "C predict (FusedKernel.predict)", work=_work_kernel_predict),
    Wrapped("module", "probe_sums", "probe metrics (probe_sums)"),
    Wrapped("engine", "_probe_routed", "routed probe (_probe_routed)"),
    Wrapped("engine", "_decomposition_now", "decomposition (_decomposition_now)"),
    Wrapped("engine", "_lp", "learning progress (_lp)"),
    Wrapped("module", "select_region", "region selection (select_region)"),
)
WRITE_LABEL = "record writing (write_shard)"


def _owners() -> dict[str, Any]:
    from latentim.exploration import engine
    from latentim.exploration.native import FusedKernel
    from latentim.exploration.sampling import RegionSampler

    return {
        "engine": engine.LockstepEngine,
        "sampler": RegionSampler,
        "kernel": FusedKernel,
        "module": engine,
    }


def originals() -> dict[tuple[str, str], Any]:
    """The functions :data:`PHASES` wraps, as their owners hold them now (a phase the
    engine of another version lacks is left out, so the same benchmark profiles both)."""
    owners = _owners()
    return {
        (w.owner, w.attr): vars(owners[w.owner])[w.attr]
        for w in PHASES
        if w.attr in vars(owners[w.owner])
    }


def _wrap(prof: Profiler, w: Wrapped, fn: Callable[..., Any]) -> Callable[..., Any]:
    def work_of(args: tuple[Any, ...], kwargs: dict[str, Any]) -> dict[str, float]:
        if w.work is None:
            return {}
        flops, nbytes = w.work(*args, **kwargs)
        return {"flops": flops, "nbytes": nbytes}

    if w.generator:

        @functools.wraps(fn)
        def gen_wrapper(*args: Any, **kwargs: Any) -> Iterator[Any]:
            inner = fn(*args, **kwargs)
            work, calls = work_of(args, kwargs), 1
            try:
                while True:
                    prof.enter(w.label, calls=calls, **work)
                    calls, work = 0, {}
                    try:
                        item = next(inner)
                    except StopIteration:
                        return
                    finally:
                        prof.exit()
                    yield item
            finally:
                inner.close()

        return gen_wrapper

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        prof.enter(w.label, **work_of(args, kwargs))
        try:
            return fn(*args, **kwargs)
        finally:
            prof.exit()

    return wrapper


@contextlib.contextmanager
def profiled(prof: Profiler) -> Iterator[Profiler]:
    """Every function of :data:`PHASES` timed into ``prof`` for the block; restored after."""
    owners, saved = _owners(), originals()
    try:
        for w in PHASES:
            if (w.owner, w.attr) in saved:
                setattr(owners[w.owner], w.attr, _wrap(prof, w, saved[(w.owner, w.attr)]))
        yield prof
    finally:
        for (owner, attr), fn in saved.items():
            setattr(owners[owner], attr, fn)


# -------------------------------------------------------------------- running
def run_shard(data: Any, specs: list[Any], ex: Any, prof: Profiler | None = None) -> list[Any]:
    """What a shard does: the engine on ``specs``, its records written (to a temporary
    folder); timed into ``prof`` when given, at 1 torch thread."""
    import torch

    from latentim.exploration.engine import LockstepEngine, kernel_label
    from latentim.exploration.record_writer import write_shard

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    wrapped = profiled(prof) if prof is not None else contextlib.nullcontext()
    try:
        with tempfile.TemporaryDirectory() as tmp, wrapped:
            if prof is not None:
                prof.start()
            engine = LockstepEngine(data, specs, ex)
            results = engine.run()
            with prof.phase(WRITE_LABEL) if prof else contextlib.nullcontext():
                write_shard(results, Path(tmp) / "shard_0000", kernel_label(engine.kernel))
            if prof is not None:
                prof.stop()
    finally:
        torch.set_num_threads(threads)
    return results


RESULT_FIELDS = ("chosen", "errors", "lp", "n_train", "probes", "exhausted")
DECOMPOSITION_FIELDS = ("channel_mse", "n_unseen", "unseen_mse", "routed_channel_mse")


def same_results(a: list[Any], b: list[Any]) -> bool:
    """Every result array of every run equal (NaN where NaN), decomposition included."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b, strict=True):
        pairs = [(getattr(ra, f), getattr(rb, f)) for f in RESULT_FIELDS]
        if (ra.decomposition is None) != (rb.decomposition is None):
            return False
        if ra.decomposition is not None:
            pairs += [
                (getattr(ra.decomposition, f), getattr(rb.decomposition, f))
                for f in DECOMPOSITION_FIELDS
            ]
        for x, y in pairs:
            nan = np.issubdtype(np.asarray(x).dtype, np.floating)
            if not np.array_equal(x, y, equal_nan=nan):
                return False
    return True


@dataclass
class Profile:
    """A profiled run: the call tree, the lockstep steps, what the runs did."""

    root: Node
    lockstep_steps: int
    results: list[Any]
    kernel: str
    training_samples: int  # bench_engine's count, from the results
    identical: bool | None = None  # against an unprofiled run; None: not checked
    unprofiled_wall: float | None = None


def profile(
    data: Any,
    specs: list[Any],
    ex: Any,
    check: bool = True,
) -> Profile:
    """Profile one shard of ``specs``; with ``check`` run them unwrapped first and compare."""
    from latentim.exploration.engine import kernel_label, select_kernel

    kernel = kernel_label(select_kernel(ex.engine_kernel, ex.hidden_units))
    # A warm-up (the kernel loaded, torch's first calls), so that neither timed run pays it.
    run_shard(data, [dataclasses.replace(specs[0], steps=2)], ex)
    plain, plain_wall = None, None
    if check:
        w0 = time.perf_counter()
        plain = run_shard(data, specs, ex)
        plain_wall = time.perf_counter() - w0
    prof = Profiler()
    results = run_shard(data, specs, ex, prof)
    return Profile(
        root=prof.root,
        lockstep_steps=specs[0].n_boot + specs[0].steps,
        results=results,
        kernel=kernel,
        training_samples=sum(_training_samples(r, ex.epochs) for r in results),
        identical=None if plain is None else same_results(plain, results),
        unprofiled_wall=plain_wall,
    )


# -------------------------------------------------------------------- the table
COLUMNS = (
    "phase",
    "self s",
    "share",
    "CPU s",
    "calls",
    "ms/step",
    "incl. s",
    "GFLOP",
    "GFLOP/s",
    "GB/s",
)
KERNEL_LABELS = ("C kernel (FusedKernel.train)", "torch kernel (_train_torch)")
PREDICT_LABELS = ("C predict (FusedKernel.predict)", "predictions (_predictions)")


def rows(p: Profile) -> list[tuple[int, list[str]]]:
    """(depth, cells) per row, the call tree in order, then ``other`` and the total."""
    total = p.root.wall
    out: list[tuple[int, list[str]]] = []

    def cells(n: Node, label: str, wall: float, cpu: float, calls: str, incl: str) -> list[str]:
        flops, nbytes = n.work()  # over the row's inclusive wall time
        return [
            label,
            f"{wall:.3f}",
            f"{100 * wall / total:.1f}%" if total > 0 else "-",
            f"{cpu:.3f}",
            calls,
            f"{1e3 * wall / p.lockstep_steps:.3f}",
            incl,
            f"{flops / 1e9:.2f}" if flops else "",
            f"{flops / n.wall / 1e9:.1f}" if flops and n.wall > 0 else "",
            f"{nbytes / n.wall / 1e9:.2f}" if nbytes and n.wall > 0 else "",
        ]

    def walk(n: Node, depth: int) -> None:
        for c in n.children.values():
            incl = f"{c.wall:.3f}" if c.children else ""
            out.append((depth, cells(c, c.label, c.self_wall, c.self_cpu, f"{c.calls:,}", incl)))
            walk(c, depth + 1)

    walk(p.root, 0)
    other = "other (rest of _run: Python per step)"
    out.append((0, cells(Node(other), other, p.root.self_wall, p.root.self_cpu, "-", "")))
    out.append((0, cells(p.root, "total", p.root.wall, p.root.cpu, "1", "")))
    return out


def summary(p: Profile) -> list[str]:
    """The training kernel against the Python around it; the probes' predictions against
    the rest of the probes."""
    total = p.root.wall
    train = sum(n.wall for n in p.root.find("training (_train)"))
    kernel = sum(n.wall for label in KERNEL_LABELS for n in p.root.find(label))
    probes = sum(n.wall for n in p.root.find("thesis probe (_probe)"))
    probes += sum(n.wall for n in p.root.find("decomposition (_decomposition_now)"))
    native = bool(p.root.find(PREDICT_LABELS[0]))
    predict = sum(n.wall for n in p.root.find(PREDICT_LABELS[0 if native else 1]))

    def pct(x: float, of: float) -> str:
        return f"{100 * x / of:.1f}%" if of > 0 else "-"

    return [
        f"training: {train:.2f} s ({pct(train, total)} of the total): the kernel call "
        f"{kernel:.2f} s, the Python around it {train - kernel:.2f} s "
        f"({pct(train - kernel, train)} of training)",
        f"probes: {probes:.2f} s ({pct(probes, total)} of the total): the predictions "
        f"{predict:.2f} s, the metrics, sums and decomposition around them "
        f"{probes - predict:.2f} s ({pct(probes - predict, probes)} of the probes)",
    ]


def table(p: Profile, markdown: bool = False) -> str:
    body = rows(p)
    if markdown:
        lines = [
            "| " + " | ".join(COLUMNS) + " |",
            "|" + "|".join([":---"] + ["---:"] * (len(COLUMNS) - 1)) + "|",
        ]
        for depth, c in body:
            label = "· " * depth + c[0]
            if c[0] == "total":
                label = "**total**"
            lines.append("| " + " | ".join([label, *c[1:]]) + " |")
        return "\n".join(lines)
    labelled = [("  " * depth + c[0], c[1:]) for depth, c in body]
    widths = [max(len(COLUMNS[0]), *(len(lab) for lab, _ in labelled))]
    widths += [
        max(len(COLUMNS[i + 1]), *(len(c[i]) for _, c in labelled)) for i in range(len(COLUMNS) - 1)
    ]
    fmt = [
        COLUMNS[0].ljust(widths[0]),
        *(h.rjust(w) for h, w in zip(COLUMNS[1:], widths[1:], strict=True)),
    ]
    lines = ["  ".join(fmt), "  ".join("-" * w for w in widths)]
    for lab, c in labelled:
        cells = [lab.ljust(widths[0]), *(v.rjust(w) for v, w in zip(c, widths[1:], strict=True))]
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks profile")
    parser.add_argument("--runs", type=int, default=2, help="runs per method of Fig. 8.2's 5")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--kernel", choices=["auto", "native", "torch"], default="auto")
    parser.add_argument(
        "--decomposed",
        choices=["on", "off"],
        default="on",
        help="exploration.decomposed_probes (probe_decomposition.parquet's probes)",
    )
    parser.add_argument(
        "--check", choices=["on", "off"], default="on", help="compare with an unprofiled run"
    )
    parser.add_argument("--markdown", action="store_true", help="the table in Markdown")
    parser.add_argument("--n", type=int, default=40_000, help="synthetic interactions")
    args = parser.parse_args(argv)

    from latentim.config import LatentIMConfig

    config = LatentIMConfig()
    ex = engine_config(config, args.steps, args.kernel, args.decomposed == "on")
    data = synthetic_inputs(args.n)
    specs = _specs(args.runs, args.steps, config)
    load = os.getloadavg()[0]
    p = profile(data, specs, ex, check=args.check == "on")
    print(
        f"machine: {os.cpu_count()} cores, load average {load:.1f} at start "
        "(others' load makes wall times pessimistic; CPU s is the stabler measure)"
    )
    print(
        f"synthetic inputs: {len(data.x)} interactions, 5 regions; {len(specs)} runs "
        f"(Fig. 8.2's 5 methods x {args.runs}) x {args.steps} steps, one lockstep shard, "
        "1 thread, this process"
    )
    print(f"engine training kernel: {p.kernel}; decomposed probes {args.decomposed}")
    print(
        f"lockstep steps: {p.lockstep_steps} ({specs[0].n_boot} bootstrap rounds + "
        f"{args.steps} exploration steps); training samples {p.training_samples:,} "
        "(bench_engine's count)"
    )
    print()
    print(table(p, markdown=args.markdown))
    print()
    print(
        "self s: the row's own time, its indented sub-rows excluded (self s + other = total); "
        "incl. s, GFLOP/s, GB/s: with its sub-rows"
    )
    for line in summary(p):
        print(line)
    total = p.root
    print(
        f"total: {total.wall:.2f} s wall, {total.cpu:.2f} s CPU; "
        f"{total.wall / len(specs):.2f} s wall per run"
    )
    if p.identical is None:
        print("identical to an unprofiled run: not checked (--check=off)")
    else:
        assert p.unprofiled_wall is not None
        print(
            f"identical to an unprofiled run: {'yes' if p.identical else 'no'} "
            f"(every result array of the {len(specs)} runs; unprofiled wall "
            f"{p.unprofiled_wall:.2f} s, the profiler's overhead "
            f"{100 * (total.wall / p.unprofiled_wall - 1):+.1f}%)"
        )
