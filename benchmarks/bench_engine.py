"""Lockstep engine vs the plain reference loop, then Fig. 8.2's 200 runs and the whole grid.

``python -m benchmarks engine [--ref-runs=2] [--steps=400] [--runs=40] [--n-jobs=2]
[--threads=1] [--kernel=auto|native|torch] [--skip-ref] [--skip-fig]
[--decomposed=on|off] [--floor-seconds=1] [--floor-units=64]`` (options with `=`:
the runner takes bare words for benchmark names)

1. The reference loop (one ``nn.Module`` per region) on ``--ref-runs`` runs, and the engine
   on the same runs, in this process: per-run times and their ratio.
2. The engine on Fig. 8.2's grid (5 methods x ``--runs`` runs, synthetic inputs of 40,000
   interactions), ``--n-jobs`` processes of ``--threads`` threads over shards of runs.
3. The whole Chapter 8 grid (about 1,190 runs), extrapolated from step 2 by training
   samples (SGS runs train on far more data) plus probes.

Wall and CPU seconds are both printed: on a machine that others load, CPU time is the
stabler measure of the engine's own cost. The FLOP floor is computed from the samples the
runs actually passed through their models.

The floors are measured first, in this process (``benchmarks/floors.py``; about
``--floor-seconds`` each): the machine's sgemm peak (1024 x 1024 float32 ``torch.mm``)
on 1 and 2 threads, and the engine's own GEMMs (``--floor-units`` models x minibatch x
13 -> 512 -> 5, forward and backward) back to back in ``torch.bmm`` on 1 and 2 threads.
With ``--n-jobs`` > 1 processes of 1 thread, both floors are also measured as [2] runs:
that many processes at once, one thread each. [1], [2] and [3] print the time each
floor allows for the FLOPs the runs did and the ratio wall / floor, beside a reference
target for the engine-shape floor (never asserted).
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

FLOPS_PER_SAMPLE = 2 * (13 * 512 + 512 * 5) + 2 * (512 * 5 + 512 * 5 + 14 * 512)  # fwd+bwd
ENGINE_N_IN = 13
PROBE_FLOPS_PER_POINT = 2 * (13 * 512 + 512 * 5)
TARGET_RATIO, TARGET_FIG_S, TARGET_GRID_S = 10.0, 360.0, 45 * 60.0
TARGET_SHAPE_FLOOR_RATIO = 1.5  # issue 18: wall against the engine's GEMMs in torch.bmm


def _at(rates: dict[int, float], parallel: int) -> tuple[float, str]:
    """The floor rate for ``parallel`` cores and how it was had: measured on 1 or 2
    threads, or the 2-thread rate scaled linearly beyond 2."""
    if parallel in rates:
        return rates[parallel], f"{parallel} thread(s), measured"
    return rates[2] * parallel / 2, f"{parallel} cores, the 2-thread rate scaled"


def _floor_line(name: str, flops: float, rate: float, how: str, wall: float, target: str) -> str:
    floor = flops / (rate * 1e9)
    return (
        f"  {name:<24}{rate:7.1f} GFLOP/s ({how}): floor {floor:8.1f} s, "
        f"wall / floor {wall / floor:6.2f}x{target}"
    )


def _cpu_self() -> float:
    return time.process_time()


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _training_samples(result: Any, epochs: int) -> int:
    """Samples passed through the models: epochs x training set at every training step."""
    n_boot = result.spec.n_boot
    boot = int(result.n_train[:n_boot].sum())
    rows = np.arange(n_boot, len(result.chosen))
    explore = int(result.n_train[rows, result.chosen[n_boot:]].sum())
    return epochs * (boot + explore)


def synthetic_inputs(n: int = 40_000) -> Any:
    """The benchmark's inputs: ``n`` synthetic interactions, 5 regions, with routed labels."""
    from latentim.exploration.synthetic import synthetic_data

    data = synthetic_data(n=n, n_regions=5, seed=0)
    # A stand-in for the fit's (S, A) routing (fit/routing.py), of its cost: each label
    # array with a third of its points sent to another region, as an imperfect router does.
    rng = np.random.default_rng(0)
    data.routed = {
        key: np.where(rng.uniform(size=len(v)) < 1 / 3, rng.integers(5, size=len(v)), v)
        for key, v in data.labels.items()
    }
    return data


def engine_config(config: Any, steps: int, kernel: str, decomposed: bool) -> Any:
    """``config.exploration`` with the benchmark's steps, kernel and decomposed probes."""
    return config.exploration.model_copy(
        update={"steps": steps, "engine_kernel": kernel, "decomposed_probes": decomposed}
    )


def _specs(runs_per_method: int, steps: int, config: Any) -> list[Any]:
    from latentim.exploration.runner import Grid

    grid = Grid.of(
        name="fig8_2",
        methods=("latent", "effect", "state", "action", "random"),
        runs=runs_per_method,
    )
    cfg = config.model_copy(
        update={"exploration": config.exploration.model_copy(update={"steps": steps})}
    )
    return grid.expand(cfg)


def _shard_job(job: tuple[Any, Any, list[Any], int]) -> tuple[list[int], int, float]:
    import torch

    from latentim.exploration.engine import run_lockstep

    data, ex_config, specs, threads = job
    torch.set_num_threads(threads)
    start = time.perf_counter()
    results = run_lockstep(data, specs, ex_config)
    return (
        [_training_samples(r, ex_config.epochs) for r in results],
        sum(int(r.probes.shape[0] * r.n_points.sum()) for r in results),
        time.perf_counter() - start,
    )


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks engine")
    parser.add_argument("--ref-runs", type=int, default=2)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--runs", type=int, default=40, help="runs per method (Fig. 8.2: 40)")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--kernel", choices=["auto", "native", "torch"], default="auto")
    parser.add_argument("--skip-ref", action="store_true")
    parser.add_argument("--floor-seconds", type=float, default=1.0, help="per floor measured")
    parser.add_argument(
        "--floor-units", type=int, default=64, help="models per bmm in the engine-shape floor"
    )
    parser.add_argument("--skip-fig", action="store_true")
    parser.add_argument(
        "--decomposed",
        choices=["on", "off"],
        default="on",
        help="exploration.decomposed_probes (probe_decomposition.parquet's probes)",
    )
    args = parser.parse_args(argv)

    import torch

    from latentim.config import LatentIMConfig
    from latentim.exploration.engine import kernel_label, run_lockstep, select_kernel
    from latentim.exploration.reference import run_reference

    config = LatentIMConfig()
    ex = engine_config(config, args.steps, args.kernel, args.decomposed == "on")
    kernel = select_kernel(ex.engine_kernel, ex.hidden_units)
    data = synthetic_inputs()
    load = os.getloadavg()[0]
    print(
        f"machine: {os.cpu_count()} cores, load average {load:.1f} at start "
        "(others' load makes wall times pessimistic)"
    )
    print(f"synthetic inputs: {len(data.x)} interactions, 5 regions; steps = {args.steps}")
    print(f"engine training kernel: {kernel_label(kernel)}; decomposed probes {args.decomposed}")

    from benchmarks.floors import (
        engine_gemm_rate,
        in_processes,
        sgemm_peak,
        unpinned_rate,
        unpinned_sgemm_peak,
    )

    shape_kw = {
        "units": args.floor_units,
        "batch": ex.batch_size,
        "hidden": ex.hidden_units,
        "seconds": args.floor_seconds,
    }
    peak = {t: sgemm_peak(t, seconds=args.floor_seconds) for t in (1, 2)}
    machine = {t: unpinned_sgemm_peak(t, seconds=args.floor_seconds) for t in (1, 2)}
    machine_shape = {t: unpinned_rate("engine", t, **shape_kw) for t in (1, 2)}
    shape = {t: engine_gemm_rate(t, **shape_kw) for t in (1, 2)}
    jobs = max(1, args.n_jobs)
    by_process = jobs > 1 and args.threads == 1  # the floors as [2] runs: processes
    if by_process:
        peak_jobs = in_processes("sgemm", jobs, seconds=args.floor_seconds)
        shape_jobs = in_processes("engine", jobs, **shape_kw)
    print("\n[0] floors, measured now in this run (best of repeats)")
    procs = f"; {peak_jobs:7.1f} in {jobs} processes x 1 thread" if by_process else ""
    print(
        f"  sgemm peak (1024^3 torch.mm)   : {peak[1]:7.1f} GFLOP/s on 1 thread, "
        f"{peak[2]:7.1f} on 2{procs}"
    )
    print(
        f"  sgemm peak, no numeric pins    : {machine[1]:7.1f} GFLOP/s on 1 thread, "
        f"{machine[2]:7.1f} on 2 (the machine's own: a fresh process, LATENTIM_NUMERICS=native)"
    )
    procs = f"; {shape_jobs:7.1f} in {jobs} processes x 1 thread" if by_process else ""
    print(
        f"  engine GEMMs in torch.bmm      : {shape[1]:7.1f} GFLOP/s on 1 thread, "
        f"{shape[2]:7.1f} on 2{procs}"
    )
    print(
        f"  engine GEMMs, no numeric pins  : {machine_shape[1]:7.1f} GFLOP/s on 1 thread, "
        f"{machine_shape[2]:7.1f} on 2 (a fresh process, LATENTIM_NUMERICS=native)"
    )
    print(
        f"  (engine GEMMs: {args.floor_units} models x {ex.batch_size} rows x "
        f"{ENGINE_N_IN} -> {ex.hidden_units} -> 5, forward + backward without input gradient)"
    )

    if not args.skip_ref:
        torch.set_num_threads(1)
        specs = _specs(1, args.steps, config)[: args.ref_runs]
        w0, c0 = time.perf_counter(), _cpu_self()
        for spec in specs:
            run_reference(data, spec, ex)
        ref_wall, ref_cpu = time.perf_counter() - w0, _cpu_self() - c0
        w0, c0 = time.perf_counter(), _cpu_self()
        results = run_lockstep(data, specs, ex)
        eng_wall, eng_cpu = time.perf_counter() - w0, _cpu_self() - c0
        n = len(specs)
        ref_per_run = ref_wall / n
        print(f"\n[1] same {n} runs, 1 thread, this process")
        print(f"  reference : {ref_wall / n:7.1f} s/run wall  {ref_cpu / n:7.1f} s/run CPU")
        print(f"  engine    : {eng_wall / n:7.1f} s/run wall  {eng_cpu / n:7.1f} s/run CPU")
        print(
            f"  ratio     : {ref_wall / eng_wall:5.1f}x wall  {ref_cpu / eng_cpu:5.1f}x CPU "
            f"(only {n} runs in the batch; see [2] for the per-run cost at scale)"
        )
        samples = np.mean([_training_samples(r, ex.epochs) for r in results])
        print(f"  training samples per run: {samples:,.0f}")
        flops_1 = sum(
            _training_samples(r, ex.epochs) * FLOPS_PER_SAMPLE
            + int(r.probes.shape[0] * r.n_points.sum()) * PROBE_FLOPS_PER_POINT
            for r in results
        )
        print(_floor_line("sgemm peak", flops_1, peak[1], "1 thread", eng_wall, ""))
        print(_floor_line("machine sgemm peak", flops_1, machine[1], "1 thread", eng_wall, ""))
        print(
            _floor_line(
                "machine engine GEMMs",
                flops_1,
                machine_shape[1],
                "1 thread",
                eng_wall,
                f"  (reference <= {TARGET_SHAPE_FLOOR_RATIO}x)",
            )
        )
        print(
            _floor_line(
                "engine GEMMs, torch.bmm",
                flops_1,
                shape[1],
                "1 thread",
                eng_wall,
                f"  (reference <= {TARGET_SHAPE_FLOOR_RATIO}x)",
            )
        )

    if args.skip_fig:
        return
    specs = _specs(args.runs, args.steps, config)
    n_shards = max(1, args.n_jobs)
    order = np.argsort([s.run_id % n_shards for s in specs], kind="stable")
    shards = [[specs[i] for i in order if specs[i].run_id % n_shards == k] for k in range(n_shards)]
    w0, c_self0, c_child0 = time.perf_counter(), _cpu_self(), _cpu_children()
    if args.n_jobs <= 1:
        outs = [_shard_job((data, ex, shards[0], args.threads))]
    else:
        with ProcessPoolExecutor(max_workers=args.n_jobs) as pool:
            outs = list(pool.map(_shard_job, [(data, ex, sh, args.threads) for sh in shards]))
    wall = time.perf_counter() - w0
    cpu = (_cpu_self() - c_self0) + (_cpu_children() - c_child0)
    samples = np.array([s for o in outs for s in o[0]])
    probe_points = sum(o[1] for o in outs)
    flops = samples.sum() * FLOPS_PER_SAMPLE + probe_points * PROBE_FLOPS_PER_POINT
    n_runs = len(specs)
    print(
        f"\n[2] Fig. 8.2 grid: {n_runs} runs x {args.steps} steps, {args.n_jobs} process(es) "
        f"x {args.threads} thread(s)"
    )
    print(
        f"  wall {wall:7.1f} s (target < {TARGET_FIG_S:.0f} s at 400 steps x 200 runs)   "
        f"CPU {cpu:7.1f} s   per run {wall / n_runs:.2f} s wall, {cpu / n_runs:.2f} s CPU"
    )
    print(f"  shard wall times: {', '.join(f'{o[2]:.0f} s' for o in outs)}")
    print(
        f"  training samples per run: mean {samples.mean():,.0f} "
        f"(min {samples.min():,.0f}, max {samples.max():,.0f})"
    )
    print(
        f"  FLOPs {flops:.3g} ({flops / n_runs:.3g} per run): "
        f"{flops / wall / 1e9:.1f} GFLOP/s wall, {flops / cpu / 1e9:.1f} GFLOP/s per CPU-second"
    )
    parallel = max(1, args.n_jobs) * args.threads
    if by_process:
        how = f"{jobs} processes x 1 thread, measured"
        (peak_p, peak_how), (shape_p, shape_how) = (peak_jobs, how), (shape_jobs, how)
    else:
        (peak_p, peak_how), (shape_p, shape_how) = _at(peak, parallel), _at(shape, parallel)
    print(_floor_line("sgemm peak", flops, peak_p, peak_how, wall, ""))
    machine_p, machine_how = _at(machine, parallel)
    print(_floor_line("machine sgemm peak", flops, machine_p, machine_how, wall, ""))
    mshape_p, mshape_how = _at(machine_shape, parallel)
    print(
        _floor_line(
            "machine engine GEMMs",
            flops,
            mshape_p,
            mshape_how,
            wall,
            f"  (reference <= {TARGET_SHAPE_FLOOR_RATIO}x)",
        )
    )
    print(
        _floor_line(
            "engine GEMMs, torch.bmm",
            flops,
            shape_p,
            shape_how,
            wall,
            f"  (reference <= {TARGET_SHAPE_FLOOR_RATIO}x)",
        )
    )
    if not args.skip_ref:
        print(
            f"  engine at scale vs reference per run: {ref_per_run / (wall / n_runs):.1f}x wall "
            f"(target >= {TARGET_RATIO:.0f}x)"
        )

    # [3] the whole grid: 200 (fig8_2) + 360 (table8_1) + 540 (table8_2) + 90 (strategies),
    # of which 30 SGS runs train one model on 128 + 16 s points at every step s.
    steps = args.steps
    sgs_samples = ex.epochs * (
        sum(16 * (b + 1) for b in range(8)) * 5 + sum(128 + 16 * (s + 1) for s in range(steps))
    )
    per_sample = cpu / flops  # CPU seconds per FLOP, probes included
    probe_flops_run = probe_points / n_runs * PROBE_FLOPS_PER_POINT
    ime_flops_run = samples.mean() * FLOPS_PER_SAMPLE + probe_flops_run
    sgs_flops_run = sgs_samples * FLOPS_PER_SAMPLE + probe_flops_run / 5  # probes cached
    grid_flops = (1190 - 30) * ime_flops_run + 30 * sgs_flops_run
    grid_cpu = grid_flops * per_sample
    print("\n[3] whole grid (1,190 runs, 30 of them SGS), extrapolated by FLOPs from [2]")
    print(
        f"  FLOPs {grid_flops:.3g}; CPU {grid_cpu / 60:.1f} min; wall at the same "
        f"parallelism and efficiency {grid_cpu / 60 / (cpu / wall):.1f} min "
        f"(target < {TARGET_GRID_S / 60:.0f} min)"
    )
    grid_wall = grid_cpu / (cpu / wall)
    for name, rate, how in (
        ("sgemm peak", peak_p, peak_how),
        ("machine sgemm peak", machine_p, machine_how),
        ("machine engine GEMMs", mshape_p, mshape_how),
        ("engine GEMMs, torch.bmm", shape_p, shape_how),
    ):
        floor = grid_flops / (rate * 1e9)
        print(
            f"  floor at {name} ({rate:.1f} GFLOP/s, {how}): grid {floor / 60:.1f} min, "
            f"wall / floor {grid_wall / floor:.2f}x"
        )
