"""One grid on a real Dask cluster of 1 and 2 single-thread workers against the local backend.

``python -m benchmarks cluster [--runs=4] [--steps=100] [--hidden=128] [--shard-runs=2]
[--interactions=8000]`` (options with `=`: the runner takes bare words for benchmark names)

A ``dask scheduler`` and ``dask worker --nthreads 1`` processes are started on 127.0.0.1,
each worker in a fresh folder (its own HOME and kernel cache). Every configuration runs
the same grid (5 methods x ``--runs`` runs, shards of ``--shard-runs``) once to warm up
(imports, the kernel build) and is then timed:

* local, one process (``--backend sequential``): the baseline, T1;
* local, 2 loky processes (``-j 2``);
* Dask, 1 worker: efficiency T1 / T, and Dask's overhead per shard (T - T1) / shards,
  also on a grid of 20 near-empty shards (1 run, 1 step each), where it is not hidden
  by the noise of the work;
* Dask, 2 workers: parallel efficiency T1 / (2 T).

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


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks cluster")
    parser.add_argument("--runs", type=int, default=4, help="runs per method (5 methods)")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--hidden", type=int, default=128)
    parser.add_argument("--shard-runs", type=int, default=2)
    parser.add_argument("--interactions", type=int, default=8000)
    args = parser.parse_args(argv)

    from latentim.config import load_config_dict
    from latentim.exploration.runner import Grid, run_grid
    from latentim.exploration.synthetic import write_synthetic_inputs

    root = Path(tempfile.mkdtemp(prefix="bench_cluster_"))
    models = root / "client" / "models"
    write_synthetic_inputs(
        models / "exploration_inputs.npz", n=args.interactions, region_counts=[5], seed=0
    )
    config = load_config_dict(
        {
            "exploration": {
                "hidden_units": args.hidden,
                "steps": args.steps,
                "shard_runs": args.shard_runs,
            }
        }
    )
    methods = ("latent", "effect", "state", "action", "random")
    grid = Grid.of(name="bench", methods=methods, runs=args.runs)
    warm_grid = Grid.of(name="warm", methods=("latent", "random"), runs=args.shard_runs)
    n_runs = len(grid.expand(config))
    n_shards = -(-n_runs // args.shard_runs)
    print(
        f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start "
        "(others' load makes wall times pessimistic)"
    )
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
            run(config, models, root / f"warm-{name}", warm_grid, progress=False,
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

    print(f"\n{'backend':<22}{'workers':>8}{'wall [s]':>10}{'speed-up':>10}{'efficiency':>12}")
    for name, workers, t in (
        ("local, sequential", 1, t_seq),
        ("local, loky", 2, t_loky),
        ("dask", 1, t_d1),
        ("dask", 2, t_d2),
    ):
        speedup = t_seq / t
        print(f"{name:<22}{workers:>8}{t:>10.1f}{speedup:>10.2f}{speedup / workers:>12.0%}")
    print(
        f"\nDask overhead per shard, 1 worker vs local sequential: "
        f"{(t_tiny_d1 - t_tiny_seq) / n_tiny * 1000:+.0f} ms on {n_tiny} near-empty shards "
        f"({t_tiny_seq:.1f} s vs {t_tiny_d1:.1f} s); "
        f"{(t_d1 - t_seq) / n_shards * 1000:+.0f} ms on the grid's {n_shards} shards of "
        f"{t_seq / n_shards:.2f} s"
    )
    print(f"records of every backend identical to the sequential run: {'yes' if same else 'NO'}")
    shutil.rmtree(root, ignore_errors=True)
