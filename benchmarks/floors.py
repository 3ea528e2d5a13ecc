"""Floors measured on the machine a benchmark runs on, in the same process run.

Each benchmark compares its time with a limit measured here, now, rather than with a
number written down on another day or machine (issue 18):

* :func:`sgemm_peak`: large square float32 GEMMs, the GEMM peak on ``threads`` in this
  process (under latentim's numeric pins once latentim is imported), and
  :func:`unpinned_sgemm_peak`, the same in a process without them: the machine's own;
* :func:`engine_gemm_rate`: the forward models' own GEMMs (units x batch x 13 -> 512 -> 5,
  forward and backward without the input gradient) back to back in ``torch.bmm``, the
  best library kernel for those shapes: the floor the lockstep engine is held to;
* :func:`conv_rate`: the autoencoder's conv layers, forward and backward, back to back
  in torch (no data loading, loss, optimiser or Python per batch beyond the layer calls);
* :func:`record_interactions` / :func:`replay`: the control sequences of real table-top
  interactions recorded, then replayed by ``mujoco.rollout`` (no Python per step): the
  physics an interaction cannot do without.

Rates are the best of several repeats: on a machine others load the best repeat is the
closest to what the machine can do. Nothing here changes library numbers: the physics
recorder only reads ``data`` before each ``mj_step`` call.
"""

from __future__ import annotations

import contextlib
import copy
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

ENGINE_N_IN, ENGINE_N_OUT = 13, 5


def _best_rate(
    work: Callable[[], object], flops: float, seconds: float, min_reps: int = 3
) -> float:
    """FLOP/s of ``work`` (``flops`` per call): the best of repeats over about ``seconds``."""
    work()  # warm-up: allocation, kernel selection
    best = 0.0
    t_end = time.perf_counter() + seconds
    reps = 0
    while reps < min_reps or time.perf_counter() < t_end:
        t0 = time.perf_counter()
        work()
        dt = time.perf_counter() - t0
        best = max(best, flops / max(dt, 1e-12))
        reps += 1
    return best


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def sgemm_peak(threads: int, n: int = 1024, seconds: float = 1.0) -> float:
    """GFLOP/s of an ``n x n`` float32 matrix product in torch on ``threads`` threads."""
    import torch

    gen = torch.Generator().manual_seed(0)
    a = torch.randn(n, n, generator=gen)
    b = torch.randn(n, n, generator=gen)
    out = torch.empty(n, n)
    with torch_threads(threads):
        return _best_rate(lambda: torch.mm(a, b, out=out), 2.0 * n**3, seconds) / 1e9


def engine_flops_per_sample(hidden: int = 512) -> int:
    """Forward (13 -> h -> 5) and backward without the input gradient, bias of layer 1
    folded into a 14th input column as the engine does."""
    h = hidden
    return 2 * (ENGINE_N_IN * h + h * ENGINE_N_OUT) + 2 * (
        h * ENGINE_N_OUT + h * ENGINE_N_OUT + (ENGINE_N_IN + 1) * h
    )


def engine_gemm_rate(
    threads: int,
    units: int = 64,
    batch: int = 32,
    hidden: int = 512,
    steps: int = 20,
    seconds: float = 1.0,
) -> float:
    """GFLOP/s of the engine's minibatch GEMMs run back to back in ``torch.bmm``.

    ``units`` models, each a minibatch of ``batch`` rows: x [u, b, 14] @ W1 [u, 14, h]
    -> ReLU -> @ W2 [u, h, 5], then dW2 = dY^T H, dH = dY W2, dW1 = X^T dH: the five
    GEMMs the engine does per minibatch (``engine._train_torch``), ``steps`` times per
    timed call, into preallocated buffers. No Adam, no gathering of the minibatch, no
    ReLU backward: the GEMMs alone."""
    import torch

    gen = torch.Generator().manual_seed(0)
    u, b, h = units, batch, hidden
    x = torch.randn(u, b, ENGINE_N_IN + 1, generator=gen)
    w1 = torch.randn(u, ENGINE_N_IN + 1, h, generator=gen)
    w2t = torch.randn(u, ENGINE_N_OUT, h, generator=gen)
    hid = torch.empty(u, b, h)
    out = torch.empty(u, b, ENGINE_N_OUT)
    g_w2t = torch.empty(u, ENGINE_N_OUT, h)
    d_hid = torch.empty(u, b, h)
    g_w1 = torch.empty(u, ENGINE_N_IN + 1, h)

    def work() -> None:
        for _ in range(steps):
            torch.bmm(x, w1, out=hid)
            torch.bmm(hid, w2t.transpose(1, 2), out=out)
            torch.bmm(out.transpose(1, 2), hid, out=g_w2t)
            torch.bmm(out, w2t, out=d_hid)
            torch.bmm(x.transpose(1, 2), d_hid, out=g_w1)

    flops = float(steps * u * b * engine_flops_per_sample(h))
    with torch_threads(threads):
        return _best_rate(work, flops, seconds) / 1e9


def unpinned_rate(name: str, threads: int, **kwargs: Any) -> float:
    """``RATES[name]`` (GFLOP/s) in a fresh process with ``LATENTIM_NUMERICS=native``: the
    machine's own rate. latentim's numeric pins (``latentim.numerics``: the BLAS libraries'
    reproducible code paths) hold torch's GEMMs to a slower kernel once latentim is
    imported (on the AVX2 machine of 2026-12-18: sgemm 28 against 95 GFLOP/s on 1 thread),
    so an in-process rate is the pinned one; the engine's native kernel does not use them."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from latentim.numerics import PINS

    code = (
        f"from benchmarks.floors import RATES; print(RATES[{name!r}]({int(threads)}, **{kwargs!r}))"
    )
    # the pins are environment switches, which a child inherits once latentim set them here
    env = {k: v for k, v in os.environ.items() if k not in PINS}
    env["LATENTIM_NUMERICS"] = "native"
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True,
        check=True, timeout=600,
    )  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


def unpinned_sgemm_peak(threads: int, seconds: float = 1.0) -> float:
    """:func:`sgemm_peak` without latentim's numeric pins (:func:`unpinned_rate`)."""
    return unpinned_rate("sgemm", threads, seconds=seconds)


def _rate_worker(barrier: Any, queue: Any, name: str, kwargs: dict[str, Any]) -> None:
    barrier.wait()  # all processes start their measurement together
    queue.put(RATES[name](1, **kwargs))


def in_processes(name: str, processes: int, **kwargs: Any) -> float:
    """Sum of ``processes`` concurrent single-thread measurements of ``RATES[name]``
    (GFLOP/s), as the engine's ``--n-jobs`` processes of one thread each run. A barrier
    starts them together, so that each contends with the others for the whole time."""
    import multiprocessing as mp

    if processes <= 1:
        return RATES[name](1, **kwargs)
    ctx = mp.get_context("fork")  # the children run 1 thread: no OpenMP pool after fork
    barrier, queue = ctx.Barrier(processes), ctx.Queue()
    procs = [
        ctx.Process(target=_rate_worker, args=(barrier, queue, name, kwargs))
        for _ in range(processes)
    ]
    for proc in procs:
        proc.start()
    total = sum(queue.get(timeout=600) for _ in procs)
    for proc in procs:
        proc.join()
    return float(total)


def engine_in_processes(processes: int, **kwargs: Any) -> float:
    """:func:`engine_gemm_rate` as :func:`in_processes` of ``processes`` (GFLOP/s in all);
    as ``RATES["engine_processes"]`` it runs under :func:`unpinned_rate` too, its forked
    processes inheriting the fresh process's environment without the pins."""
    return in_processes("engine", processes, **kwargs)


RATES: dict[str, Callable[..., float]] = {
    "sgemm": sgemm_peak,
    "engine": engine_gemm_rate,
    "engine_processes": engine_in_processes,
}


# --- the autoencoder ------------------------------------------------------------------


@dataclass(frozen=True)
class ConvCost:
    """FLOPs per image of a conv autoencoder: ``train`` (forward + weight and input
    gradients, no input gradient for the first layer) and ``forward`` (encoding)."""

    train: float
    forward: float
    layers: list[tuple[Any, tuple[int, ...]]] = field(repr=False, compare=False)


def _layer_forward_flops(layer: Any, x_shape: tuple[int, ...], y_shape: tuple[int, ...]) -> float:
    import torch.nn as nn

    if isinstance(layer, nn.Linear):
        return 2.0 * layer.in_features * layer.out_features
    kh, kw = layer.kernel_size
    if isinstance(layer, nn.ConvTranspose2d):  # every input pixel scatters a kernel
        return 2.0 * int(np.prod(x_shape[1:])) * layer.out_channels * kh * kw / layer.groups
    return 2.0 * int(np.prod(y_shape[1:])) * layer.in_channels * kh * kw / layer.groups


def conv_cost(net: Any, image_size: int) -> ConvCost:
    """The GEMM-like layers (conv, transposed conv, linear) of ``net`` and their FLOPs per
    image, read from one forward pass of a single image through hooks."""
    import torch
    import torch.nn as nn

    seen: list[tuple[Any, tuple[int, ...], tuple[int, ...]]] = []

    def hook(mod: Any, inp: Any, out: Any) -> None:
        seen.append((mod, tuple(inp[0].shape), tuple(out.shape)))

    kinds = (nn.Conv2d, nn.ConvTranspose2d, nn.Linear)
    handles = [m.register_forward_hook(hook) for m in net.modules() if isinstance(m, kinds)]
    try:
        with torch.no_grad():
            net.decode_logits(net.encode(torch.zeros(2, 1, image_size, image_size)))
    finally:
        for hnd in handles:
            hnd.remove()
    forward = train = 0.0
    for i, (mod, xs, ys) in enumerate(seen):
        f = _layer_forward_flops(mod, xs, ys)
        forward += f
        train += f * (2 if i == 0 else 3)  # the first layer needs no input gradient
    return ConvCost(train, forward, [(mod, xs) for mod, xs, _ in seen])


def conv_rate(
    net: Any, image_size: int, batch: int, threads: int, seconds: float = 1.0
) -> tuple[ConvCost, float]:
    """(FLOPs per image, GFLOP/s) of ``net``'s layers' shapes at ``batch`` images run back
    to back in torch, forward and backward, on copies of the layers."""
    import torch

    cost = conv_cost(net, image_size)
    gen = torch.Generator().manual_seed(0)
    jobs = []
    for i, (mod, xs) in enumerate(cost.layers):
        layer = copy.deepcopy(mod).train()
        x = torch.randn((batch, *xs[1:]), generator=gen, requires_grad=i > 0)
        with torch.no_grad():
            grad = torch.randn(layer(x).shape, generator=gen)
        jobs.append((layer, x, grad))

    def work() -> None:
        for layer, x, grad in jobs:
            layer(x).backward(grad)

    with torch_threads(threads):
        return cost, _best_rate(work, cost.train * batch, seconds) / 1e9


# --- the table-top physics ------------------------------------------------------------


@dataclass
class Recording:
    """One interaction's physics: the model, the state before its first step, and the
    controls (ctrl, mocap pose) in force at every step; ``final_qpos`` after the last."""

    model: Any
    initial_state: np.ndarray
    initial_warmstart: np.ndarray
    controls: list[np.ndarray] = field(default_factory=list)
    counts: list[int] = field(default_factory=list)
    final_qpos: np.ndarray | None = None
    object_qpos: slice = field(default_factory=lambda: slice(0, 0))

    @property
    def n_steps(self) -> int:
        return int(sum(self.counts))

    def control_matrix(self) -> np.ndarray:
        return np.repeat(np.stack(self.controls), self.counts, axis=0)


def control_spec() -> int:
    import mujoco

    s = mujoco.mjtState
    return int(s.mjSTATE_CTRL | s.mjSTATE_MOCAP_POS | s.mjSTATE_MOCAP_QUAT)


@contextlib.contextmanager
def recording_mj_step() -> Iterator[list[Recording]]:
    """Within the block every ``mujoco.mj_step`` call also records, before it steps, the
    controls in force (a new model starts a new :class:`Recording`, as the simulator's
    retry at half the time step does). The step itself is the real one, unchanged."""
    import mujoco

    real = mujoco.mj_step
    recordings: list[Recording] = []
    full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    spec = control_spec()
    last: dict[str, Any] = {}

    def size(m: Any, what: int) -> int:
        return int(mujoco.mj_stateSize(m, what))

    def step(m: Any, d: Any, nstep: int = 1) -> None:
        if last.get("model") is not m:
            state = np.empty(size(m, full))
            mujoco.mj_getState(m, d, state, full)
            recordings.append(Recording(m, state, d.qacc_warmstart.copy()))
            last["model"] = m
        rec = recordings[-1]
        ctrl = np.empty(size(m, spec))
        mujoco.mj_getState(m, d, ctrl, spec)
        if rec.controls and np.array_equal(rec.controls[-1], ctrl):
            rec.counts[-1] += nstep
        else:
            rec.controls.append(ctrl)
            rec.counts.append(nstep)
        real(m, d, nstep=nstep)
        rec.final_qpos = d.qpos  # the live array; copied when the recording ends

    mujoco.mj_step = step
    try:
        yield recordings
    finally:
        mujoco.mj_step = real
        for rec in recordings:
            if rec.final_qpos is not None:
                rec.final_qpos = np.array(rec.final_qpos, copy=True)


def record_interactions(cfg: Any, specs: list[Any]) -> tuple[list[Recording], list[Any]]:
    """Run ``specs`` in the table-top world with :func:`recording_mj_step`; one recording
    per interaction (its last attempt) and the results, as ``TableTopSimulator.run``
    returns them."""
    from latentim.envs.tabletop import TableTopSimulator
    from latentim.envs.tabletop.objects import OBJECT_BODY

    sim = TableTopSimulator(cfg)
    recs, results = [], []
    for spec in specs:
        with recording_mj_step() as got:
            results.append(sim.run(spec))
        rec = got[-1]  # the last attempt (an unstable one is retried at half the step)
        body = rec.model.body(OBJECT_BODY)
        adr = int(rec.model.jnt_qposadr[body.jntadr[0]])
        rec.object_qpos = slice(adr, adr + 7)  # the object's free joint: pos, quat
        recs.append(rec)
    return recs, results


def replay(rec: Recording) -> tuple[float, float, np.ndarray]:
    """(wall s, CPU s, final qpos) of ``mujoco.rollout`` of ``rec``'s controls from its
    initial state: every step in C, no Python between steps."""
    import mujoco
    from mujoco import rollout

    control = rec.control_matrix()
    data = mujoco.MjData(rec.model)
    w0, c0 = time.perf_counter(), time.process_time()
    state, _ = rollout.rollout(
        rec.model,
        data,
        rec.initial_state,
        control,
        control_spec=control_spec(),
        initial_warmstart=rec.initial_warmstart,
    )
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    nq = rec.model.nq
    final_qpos = state[0, -1, 1 : 1 + nq]  # FULLPHYSICS: time, qpos, qvel, ...
    return wall, cpu, final_qpos


def pose_mismatch(rec: Recording, replayed_qpos: np.ndarray) -> float:
    """Largest absolute difference of the object's (pos, quat) between the interaction
    and its replay (metres / quaternion units)."""
    assert rec.final_qpos is not None
    sl = rec.object_qpos
    return float(np.max(np.abs(rec.final_qpos[sl] - replayed_qpos[sl])))
