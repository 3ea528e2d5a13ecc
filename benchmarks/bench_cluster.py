"""One grid on a real Dask cluster of 1 and 2 single-thread workers against the local backend.

``python -m benchmarks cluster [--shard-seconds=10] [--shards=4] [--steps=400]
[--hidden=512] [--interactions=40000] [--quick]`` (options with `=`: the runner takes
bare words for benchmark names)

Shards are sized to measure the engine, not the overhead: a calibration shard of
``--calibration-runs`` runs (default 5) is timed in this process and the shard size is
scaled so that a shard takes at least ``--shard-seconds`` (10 s by default); the grid is
then ``--shards`` such shards (4 by default: 2 per worker). ``--shard-seconds=0`` keeps
``--runs`` runs per method in shards of ``--shard-runs`` instead. ``--quick`` is a check
that it runs, in under a minute: the old sizes (20 runs of 100 steps, 128 hidden units,
8,000 interactions, shards of 2 runs, about 0.2 s each), which measure the overhead.

A ``dask scheduler`` and ``dask worker --nthreads 1`` processes are started on 127.0.0.1,
each worker in a fresh folder (its own HOME and kernel cache). Every configuration is
warmed up (imports, the kernel build) on a short grid of the same model width and is
then timed on the grid:

* local, one process (``--backend sequential``): the baseline, T1;
* local, 2 loky processes (``-j 2``);
* Dask, 1 worker: efficiency T1 / T, and Dask's overhead per shard (T - T1) / shards,
  also on a grid of 20 near-empty shards (1 run, 1 step each), where it is not hidden
  by the noise of the work;
* Dask, 2 workers: parallel efficiency T1 / (2 T), and the speed-up of 2 workers over 1.

The floor of a configuration of n workers is T1 / n, measured in the same run: the same
shards in this process, divided perfectly; the table prints it and wall / floor (the
inverse of the efficiency).

The records of every configuration are compared byte for byte with the baseline's.
On a machine that others load, the wall times (and so the efficiencies) are pessimistic.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


class _Cluster:
    def __init__(self, root: Path) -> None:
        import latentim

        self.root = root
        self.procs: list[subprocess.Popen[bytes]] = []
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
        self.env["PYTHONPATH"] = str(Path(latentim.__file__).resolve().parents[1])
        self.env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        self.address = ""

    def _dask(self, *args: str) -> list[str]:
        return [str(Path(sys.executable).parent / "dask"), *args]

    def _spawn(self, cmd: list[str], cwd: Path, env: dict[str, str], log: str) -> None:
        out = open(self.root / log, "wb")  # noqa: SIM115 - lives with the process
        self.procs.append(
            subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=out, start_new_session=True)
        )

    def start(self) -> None:
        file = self.root / "scheduler.json"
        cmd = self._dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard")
        self._spawn([*cmd, "--scheduler-file", str(file)], self.root, self.env, "scheduler.log")
        while not file.is_file():
            time.sleep(0.1)
        time.sleep(0.2)
        self.address = json.loads(file.read_text())["address"]

    def add_worker(self, name: str, n: int) -> None:
        folder = self.root / name
        folder.mkdir()
        env = {**self.env, "HOME": str(folder), "LATENTIM_CACHE_DIR": str(folder / "cache")}
        cmd = self._dask("worker", self.address, "--nthreads", "1", "--no-dashboard")
        cmd += ["--no-nanny", "--host", "127.0.0.1", "--local-directory", "."]
        self._spawn(cmd, folder, env, f"{name}.log")
        from distributed import Client

        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(n, timeout=300)

    def stop(self) -> None:
        for proc in reversed(self.procs):
            with contextlib.suppress(ProcessLookupError):  # already gone
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _same_records(a: Path, b: Path) -> bool:
    return all(
        (a / f"{n}.parquet").read_bytes() == (b / f"{n}.parquet").read_bytes()
        for n in ("runs", "steps", "probes")
    )


QUICK = {"runs": 4, "steps": 100, "hidden": 128, "shard_runs": 2, "interactions": 8000}


def _config(hidden: int, steps: int, shard_runs: int) -> Any:
    from latentim.config import load_config_dict

    return load_config_dict(
        {"exploration": {"hidden_units": hidden, "steps": steps, "shard_runs": shard_runs}}
    )


def calibrate(
    models: Path, out: Path, hidden: int, steps: int, runs: int, seconds: float
) -> tuple[int, float]:
    """(runs per method per shard, seconds of the calibration shard): one shard of ``runs``
    runs of each method timed in this process, then scaled so a shard takes ``seconds``."""
    from latentim.exploration.runner import Grid, run_grid

    methods = ("latent", "effect", "state", "action", "random")
    per_method = max(1, -(-runs // len(methods)))
    config = _config(hidden, steps, per_method * len(methods))
    grid = Grid.of(name="calibrate", methods=methods, runs=per_method)
    warm = Grid.of(name="calibrate_warm", methods=("latent",), runs=1)
    quiet: dict[str, Any] = {"progress": False, "log": lambda _: None, "backend": "sequential"}
    run_grid(_config(hidden, 1, 1), models, out / "warm", warm, **quiet)
    t0 = time.perf_counter()
    run_grid(config, models, out / "shard", grid, **quiet)
    took = time.perf_counter() - t0
    # a lockstep batch's cost grows a little less than its size: aim 10 % above
    scale = max(1.0, 1.1 * seconds / max(took, 1e-3))
    return max(per_method, int(np.ceil(per_method * scale))), took


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks cluster")
    parser.add_argument("--shard-seconds", type=float, default=10.0, help="0: no calibration")
    parser.add_argument("--shards", type=int, default=4, help="shards of the calibrated grid")
    parser.add_argument("--calibration-runs", type=int, default=5)
    parser.add_argument("--runs", type=int, default=4, help="runs per method (no calibration)")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--hidden", type=int, default=512)
    parser.add_argument("--shard-runs", type=int, default=2, help="(no calibration)")
    parser.add_argument("--interactions", type=int, default=40_000)
    parser.add_argument("--quick", action="store_true", help="a short check: the old sizes")
    args = parser.parse_args(argv)
    if args.quick:
        args.shard_seconds = 0.0
        for key, value in QUICK.items():
            setattr(args, key, value)

    from latentim.config import load_config_dict
    from latentim.exploration.runner import Grid, run_grid
    from latentim.exploration.synthetic import write_synthetic_inputs

    root = Path(tempfile.mkdtemp(prefix="bench_cluster_"))
    models = root / "client" / "models"
    write_synthetic_inputs(
        models / "exploration_inputs.npz", n=args.interactions, region_counts=[5], seed=0
    )
    methods = ("latent", "effect", "state", "action", "random")
    print(
        f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start "
        "(others' load makes wall times pessimistic)"
    )
    if args.shard_seconds > 0:
        per_method, took = calibrate(
            models,
            root / "calibration",
            args.hidden,
            args.steps,
            args.calibration_runs,
            args.shard_seconds,
        )
        args.shard_runs = per_method * len(methods)
        args.runs = per_method * max(1, args.shards)
        print(
            f"calibration: a shard of {-(-args.calibration_runs // 5) * 5} runs took "
            f"{took:.1f} s in this process; shards of {args.shard_runs} runs for "
            f">= {args.shard_seconds:.0f} s"
        )
    config = _config(args.hidden, args.steps, args.shard_runs)
    grid = Grid.of(name="bench", methods=methods, runs=args.runs)
    # warm-up (imports, the kernel of this width): 2 one-run shards, one per worker
    warm_config = _config(args.hidden, min(args.steps, 5), 1)
    warm_grid = Grid.of(name="warm", methods=("latent", "random"), runs=1)
    n_runs = len(grid.expand(config))
    n_shards = -(-n_runs // args.shard_runs)
    print(
        f"grid: {n_runs} runs ({len(methods)} methods x {args.runs}) in {n_shards} shards of "
        f"{args.shard_runs}; {args.steps} steps, {args.hidden} hidden units, "
        f"{args.interactions} synthetic interactions"
    )

    # Near-empty shards (1 run, 1 step, 16 hidden units): what Dask adds per shard.
    tiny_config = load_config_dict(
        {"exploration": {"hidden_units": 16, "steps": 1, "probe_every": 1, "shard_runs": 1}}
    )
    tiny_grid = Grid.of(name="tiny", methods=methods, runs=4)
    n_tiny = len(tiny_grid.expand(tiny_config))

    def timed(name: str, warm: bool = True, tiny: bool = False, **where: Any) -> float:
        lines: list[str] = []
        run: Callable[..., Path] = run_grid
        if warm:
            run(warm_config, models, root / f"warm-{name}", warm_grid, progress=False,
                log=lines.append, **where)  # fmt: skip
        cfg, what = (tiny_config, tiny_grid) if tiny else (config, grid)
        t0 = time.perf_counter()
        run(cfg, models, root / name, what, progress=False, log=lines.append, **where)
        seconds = time.perf_counter() - t0
        for line in dict.fromkeys(ln for ln in lines if ln.startswith("worker ")):
            print(f"  {name}: {line}")
        return seconds

    cluster = _Cluster(root)
    try:
        t_seq = timed("sequential", backend="sequential")
        t_tiny_seq = timed("tiny-sequential", warm=False, tiny=True, backend="sequential")
        t_loky = timed("loky-2", backend="loky", n_jobs=2)
        cluster.start()
        cluster.add_worker("w0", 1)
        t_d1 = timed("dask-1", backend="dask", scheduler=cluster.address)
        t_tiny_d1 = timed(
            "tiny-dask-1", warm=False, tiny=True, backend="dask", scheduler=cluster.address
        )
        cluster.add_worker("w1", 2)
        t_d2 = timed("dask-2", backend="dask", scheduler=cluster.address)
    finally:
        cluster.stop()
    same = all(
        _same_records(root / "sequential", root / n) for n in ("loky-2", "dask-1", "dask-2")
    ) and _same_records(root / "tiny-sequential", root / "tiny-dask-1")

    print(
        f"\n{'backend':<22}{'workers':>8}{'wall [s]':>10}{'floor [s]':>11}{'/ floor':>9}"
        f"{'speed-up':>10}{'efficiency':>12}"
    )
    for name, workers, t in (
        ("local, sequential", 1, t_seq),
        ("local, loky", 2, t_loky),
        ("dask", 1, t_d1),
        ("dask", 2, t_d2),
    ):
        speedup = t_seq / t
        floor = t_seq / workers  # the same work in one process, perfectly divided
        print(
            f"{name:<22}{workers:>8}{t:>10.1f}{floor:>11.1f}{t / floor:>8.2f}x"
            f"{speedup:>10.2f}{speedup / workers:>12.0%}"
        )
    print(
        f"\nDask overhead per shard, 1 worker vs local sequential: "
        f"{(t_tiny_d1 - t_tiny_seq) / n_tiny * 1000:+.0f} ms on {n_tiny} near-empty shards "
        f"({t_tiny_seq:.1f} s vs {t_tiny_d1:.1f} s); "
        f"{(t_d1 - t_seq) / n_shards * 1000:+.0f} ms on the grid's {n_shards} shards of "
        f"{t_seq / n_shards:.2f} s"
    )
    print(
        f"Dask, 2 workers over 1 worker: {t_d1 / t_d2:.2f}x speed-up "
        f"({t_d1:.1f} s against {t_d2:.1f} s; shards of {t_seq / n_shards:.1f} s in one process)"
    )
    print(f"records of every backend identical to the sequential run: {'yes' if same else 'NO'}")
    shutil.rmtree(root, ignore_errors=True)
