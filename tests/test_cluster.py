"""The heavy stages on a real Dask cluster: a `dask scheduler` and `dask worker` processes.

The workers run in fresh temporary folders with their own HOME and kernel cache, on
127.0.0.1 only, one thread each. Through them a grid and a collection give the same
bytes as the local backend, a grid resumes, a killed worker's shard is run again, and
bad options are refused with one line.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from latentim.cli import main
from latentim.config import LatentIMConfig, load_config_dict
from latentim.data.collect import collect
from latentim.data.integrity import hashes
from latentim.data.store import InteractionStore
from latentim.errors import LatentIMError
from latentim.exploration import native, runner
from latentim.exploration.runner import Grid, run_grid
from latentim.exploration.shards import GridProgress
from latentim.exploration.synthetic import write_synthetic_inputs
from latentim.parallel import open_pool
from latentim.stages import load_config as resolve_config

distributed = pytest.importorskip("distributed")

SRC = Path(__file__).resolve().parents[1] / "src"


def _dask_command(*args: str) -> list[str]:
    dask = Path(sys.executable).parent / "dask"
    if dask.is_file():
        return [str(dask), *args]
    module = {
        "scheduler": "distributed.cli.dask_scheduler",
        "worker": "distributed.cli.dask_worker",
    }
    return [sys.executable, "-m", module[args[0]], *args[1:]]


@dataclass
class Cluster:
    """A scheduler and its workers, each a process group of its own; logs under ``root``."""

    root: Path
    address: str = ""
    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    folders: dict[str, Path] = field(default_factory=dict)

    def _spawn(self, name: str, cmd: list[str], cwd: Path, env: dict[str, str]) -> None:
        log = open(self.root / f"{name}.log", "wb")  # noqa: SIM115 - lives with the process
        self.procs[name] = subprocess.Popen(
            cmd, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )

    def start_scheduler(self) -> None:
        file = self.root / "scheduler.json"
        cmd = _dask_command("scheduler", "--host", "127.0.0.1", "--port", "0")
        cmd += ["--no-dashboard", "--scheduler-file", str(file)]
        self._spawn("scheduler", cmd, self.root, _env())
        deadline = time.monotonic() + 120
        while not file.is_file():
            if time.monotonic() > deadline or self.procs["scheduler"].poll() is not None:
                raise RuntimeError(f"scheduler did not start: {self.log('scheduler')}")
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written in one go, but give it a moment
        self.address = json.loads(file.read_text())["address"]

    def start_worker(self, name: str, env: dict[str, str] | None = None) -> Path:
        """A worker in a fresh, empty folder that is also its HOME and kernel cache."""
        folder = self.root / name
        folder.mkdir()
        worker_env = {**_env(), "HOME": str(folder), "LATENTIM_CACHE_DIR": str(folder / "cache")}
        worker_env.update(env or {})
        cmd = _dask_command("worker", self.address, "--nthreads", "1", "--no-dashboard")
        cmd += ["--no-nanny", "--host", "127.0.0.1", "--name", name, "--local-directory", "."]
        self._spawn(name, cmd, folder, worker_env)
        self.folders[name] = folder
        return folder

    def wait_for_workers(self, n: int) -> None:
        with distributed.Client(self.address, timeout=60) as client:
            client.wait_for_workers(n, timeout=120)

    def worker_address(self, name: str) -> str:
        with distributed.Client(self.address, timeout=60) as client:
            info = client.scheduler_info(n_workers=-1)["workers"]
        return next(addr for addr, w in info.items() if w["name"] == name)

    def kill(self, name: str) -> None:
        proc = self.procs[name]
        with contextlib.suppress(ProcessLookupError):  # already gone
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)

    def stop(self) -> None:
        for name in [n for n in self.procs if n != "scheduler"] + ["scheduler"]:
            if name in self.procs:
                self.kill(name)

    def log(self, name: str) -> str:
        path = self.root / f"{name}.log"
        return path.read_text(errors="replace")[-3000:] if path.is_file() else ""


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    env["PYTHONPATH"] = str(SRC)  # the code is installed; no data path of the client
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return env


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    c = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        c.start_scheduler()
        c.start_worker("w0")
        c.start_worker("w1")
        c.wait_for_workers(2)
        yield c
    finally:
        c.stop()


def config(steps: int = 12, shard_runs: int = 2) -> LatentIMConfig:
    """The demo config, shrunk: seconds per grid."""
    return resolve_config(
        "demo",
        [
            "exploration.hidden_units=16",
            "exploration.K=32",
            f"exploration.steps={steps}",
            "exploration.probe_every=4",
            "exploration.n_regions=3",
            f"exploration.shard_runs={shard_runs}",
        ],
    )


GRID = Grid.of(methods=("latent", "random"), strategies=("ime", "fc"), runs=2)  # 8 runs, 4 shards


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("client") / "models"
    write_synthetic_inputs(folder / "exploration_inputs.npz", n=600, region_counts=[2, 3])
    return folder


@pytest.fixture(scope="module")
def local(models: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local") / "exp"
    return run_grid(config(), models, out, GRID, progress=False, backend="sequential")


def assert_same_files(a: Path, b: Path) -> None:
    """Every table and every shard file, byte for byte."""
    names = sorted(p.relative_to(a) for p in a.rglob("*.parquet"))
    assert names == sorted(p.relative_to(b) for p in b.rglob("*.parquet"))
    assert len(names) > 3
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def _has_compiler() -> bool:
    return any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "gcc", "clang"))


def test_grid_on_two_workers_equals_the_local_grid_bit_for_bit(
    cluster: Cluster, models: Path, local: Path, tmp_path: Path
) -> None:
    hidden = models.with_name("hidden")
    calls: list[int] = []

    def hide_inputs(done: int, total: int, seconds: float) -> None:
        # After the first shard the client's inputs are gone: the workers never read them.
        calls.append(done)
        if done == 1:
            models.rename(hidden)
        if done == total:
            hidden.rename(models)  # the client copies regions at the end

    lines: list[str] = []
    try:
        out = run_grid(
            config(),
            models,
            tmp_path / "exp",
            GRID,
            on_shard=hide_inputs,
            backend="dask",
            scheduler=cluster.address,
            log=lines.append,
        )
    finally:
        if hidden.exists():
            hidden.rename(models)
    assert calls == [1, 2, 3, 4]
    assert_same_files(local, out)
    runs = pd.read_parquet(out / "runs.parquet")
    assert sorted(runs["run_id"]) == list(range(8))
    kernel_lines = [ln for ln in lines if ln.startswith("worker tcp://127.0.0.1:")]
    assert 1 <= len(kernel_lines) <= 2, lines
    if _has_compiler():
        assert set(runs["kernel"]) == {runs["kernel"].iloc[0]}
        assert runs["kernel"].iloc[0].startswith("native C")
        assert all("native C" in ln for ln in kernel_lines)
        # Each worker built its own kernel, in its own cache, on first use.
        built = [
            list((f / "cache" / "kernels").glob("fused_mlp-*")) for f in cluster.folders.values()
        ]
        assert sum(bool(b) for b in built) == len(kernel_lines)
    for folder in cluster.folders.values():  # nothing of the experiment on the workers
        assert not list(folder.rglob("*.parquet")) and not list(folder.rglob("*.npz"))


class _Bar:
    """Records what the grid shows (rich's Progress, without a terminal)."""

    def __init__(self) -> None:
        self.fields: list[str] = []
        self.lock = threading.Lock()

    def __enter__(self) -> _Bar:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, *args: Any, **kwargs: Any) -> int:
        return 0

    def update(self, task: int, **kwargs: Any) -> None:
        with self.lock:
            if kwargs.get("runs"):
                self.fields.append(kwargs["runs"])


def test_an_interrupted_cluster_grid_resumes_from_its_finished_shards(
    cluster: Cluster,
    models: Path,
    local: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
) -> None:
    out = tmp_path / "exp"

    def stop_after_two(done: int, total: int, seconds: float) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_grid(config(), models, out, GRID, on_shard=stop_after_two, backend="dask",
                 scheduler=cluster.address)  # fmt: skip
    finished = sorted(p.parent.name for p in (out / "shards").glob("*/done"))
    assert len(finished) == 2 and not (out / "runs.parquet").exists()
    mtimes = {
        name: (out / "shards" / name / "steps.parquet").stat().st_mtime_ns for name in finished
    }

    bar = _Bar()
    monkeypatch.setattr(runner, "_progress_bar", lambda show: bar)
    sets = [f"--set={s}" for s in _overrides(config())]
    args = ["explore", "--inputs", str(models), "--out", str(out), "--config", "demo", *sets]
    args += ["--methods", "latent,random", "--strategies", "ime,fc", "--runs", "2"]
    args += ["--backend", "dask", "--scheduler", cluster.address]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code in (0, None), capsys.readouterr().err
    err = capsys.readouterr().err
    assert "training kernel" not in err  # the client's own kernel plays no part
    assert len([ln for ln in err.splitlines() if ln.startswith("worker tcp://")]) >= 1
    assert f"Dask at {cluster.address}: 2 workers, 2 threads" in err
    for name, mtime in mtimes.items():  # kept, not run again
        assert (out / "shards" / name / "steps.parquet").stat().st_mtime_ns == mtime
    assert_same_files(local, out)  # the same grid from the CLI as from the API
    # Progress: the resumed runs counted as done, the workers' shards seen running.
    assert bar.fields[0] == "4 done, 0 running, 4 left"
    assert any(" 0 running" not in f for f in bar.fields)
    assert bar.fields[-1] == "8 done, 0 running, 0 left"


def _overrides(cfg: LatentIMConfig) -> list[str]:
    ex = cfg.exploration
    return [
        f"exploration.{k}={getattr(ex, k)}"
        for k in ("hidden_units", "K", "steps", "probe_every", "n_regions", "shard_runs")
    ]


def test_a_worker_killed_mid_grid_is_replaced_and_every_run_is_done_once(
    cluster: Cluster, models: Path, tmp_path: Path
) -> None:
    cfg = config(steps=60, shard_runs=1)
    grid = Grid.of(methods=("latent", "random"), runs=3)  # 6 shards of one run
    local = run_grid(cfg, models, tmp_path / "local", grid, progress=False, backend="sequential")
    victim = cluster.worker_address("w1")
    killed: list[int] = []

    def kill_w1(done: int, total: int, seconds: float) -> None:
        if done == 1:
            with distributed.Client(cluster.address, timeout=30) as client:
                in_flight = client.processing(workers=[victim])[victim]
            killed.append(len(in_flight))
            cluster.kill("w1")

    try:
        out = run_grid(
            cfg, models, tmp_path / "dask", grid, on_shard=kill_w1, backend="dask",
            scheduler=cluster.address,
        )  # fmt: skip
    finally:
        cluster.procs.pop("w1", None)
        cluster.folders.pop("w1", None)
        cluster.start_worker("w2")  # the next tests have two workers again
        cluster.wait_for_workers(2)
    assert killed and killed[0] >= 1  # w1 was running a shard when it died
    runs = pd.read_parquet(out / "runs.parquet")
    assert sorted(runs["run_id"]) == list(range(6))  # every run exactly once
    done = [(p / "done").read_text().strip() for p in sorted((out / "shards").iterdir())]
    assert done == [str(i) for i in range(6)]
    assert_same_files(local, out)


def test_a_collection_on_the_cluster_has_the_local_content_hash(
    cluster: Cluster, tmp_path: Path
) -> None:
    cfg = load_config_dict(
        {
            "seed": 0,
            "tabletop": {
                "carrier": "floating",
                "collection": {"n_per_combination": 1, "chunk_size": 3},
            },
        }
    )
    here = collect(cfg, tmp_path / "local.zarr", n_jobs=1, backend="sequential", progress=False)
    there = collect(
        cfg, tmp_path / "dask.zarr", n_jobs=1, backend="dask", scheduler=cluster.address,
        progress=False,
    )  # fmt: skip
    a, b = InteractionStore.open(here), InteractionStore.open(there)
    assert a.complete and b.complete
    assert a.attrs["content_hash"] == b.attrs["content_hash"] == hashes(b)[0]
    for folder in cluster.folders.values():  # the workers only simulated
        assert not list(folder.rglob("*.zarr")) and not list(folder.rglob("zarr.json"))


IAC_TINY = [
    "iac.n_iterations=240",
    "iac.split_threshold=80",
    "iac.training_sizes=[80,160,240]",
    "iac.n_test_sets=2",
    "iac.test_set_size=100",
]


def test_chapter5_on_the_cluster_is_the_same_bytes_as_a_local_run(
    cluster: Cluster, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """`iac-compare` and `iac-readings` on two workers: every file a local run writes
    (runs, tables, summaries, figures), byte for byte; the workers write nothing."""
    sets = [f"--set={s}" for s in IAC_TINY]
    readings = ["--readings", "min_child_mean,sum_children"]
    dask = ["--backend", "dask", "--scheduler", cluster.address]
    for command, extra in (("iac-compare", []), ("iac-readings", readings)):
        outs = {}
        for where, backend in (("local", ["-j", "1"]), ("dask", dask)):
            out = tmp_path / command / where
            with pytest.raises(SystemExit) as exit_info:
                main([command, "--out", str(out), "--seeds", "2", *sets, *extra, "-q", *backend])
            assert exit_info.value.code in (0, None), capsys.readouterr().err
            outs[where] = out
        local, there = outs["local"], outs["dask"]
        assert f"Dask at {cluster.address}" in (there / "latentim.log").read_text()
        names = sorted(
            p.relative_to(local) for p in local.rglob("*")
            if p.is_file() and p.suffix in (".json", ".csv", ".md", ".png")
        )  # fmt: skip
        assert names == sorted(
            p.relative_to(there) for p in there.rglob("*")
            if p.is_file() and p.suffix in (".json", ".csv", ".md", ".png")
        )  # fmt: skip
        assert sum(n.parent.name == "runs" for n in names) >= 4
        for name in names:
            a, b = (local / name).read_bytes(), (there / name).read_bytes()
            if name.name.startswith("readings."):  # they quote the command, its --out
                a, b = a.replace(bytes(local), b"OUT"), b.replace(bytes(there), b"OUT")
            assert a == b, name
    for folder in cluster.folders.values():
        assert not list(folder.rglob("*-seed*.json"))  # the run files are written here


def test_demo_runs_its_grids_on_the_cluster(
    cluster: Cluster, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "demo"
    inputs = out / "models" / "exploration_inputs.npz"
    write_synthetic_inputs(inputs, n=600, region_counts=[2, 3, 4, 5])
    sets = [f"--set=exploration.{k}" for k in ("hidden_units=16", "K=32", "steps=8")]
    args = ["demo", "--out", str(out), "--stages", "explore", *sets, "-j", "1"]
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--backend", "dask", "--scheduler", cluster.address])
    captured = capsys.readouterr()
    assert exit_info.value.code in (0, None), captured.err
    log = captured.err + (out / "latentim.log").read_text()  # log lines: stderr and the log
    assert f"Dask at {cluster.address}" in log and "worker tcp://127.0.0.1:" in log
    for grid in ("fig8_2", "table8_1", "table8_2", "strategies"):
        runs = pd.read_parquet(out / "experiments" / grid / "runs.parquet")
        assert runs["run_id"].is_unique and runs["kernel"].notna().all()


def test_workers_with_other_library_versions_are_refused(
    cluster: Cluster, models: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from latentim import versions

    real = versions.library_versions()
    # This client pretends to another torch; the workers report their real one.
    monkeypatch.setattr(versions, "library_versions", lambda: {**real, "torch": "0.0"})
    with pytest.raises(LatentIMError) as err:
        run_grid(config(), models, tmp_path / "exp", GRID, backend="dask",
                 scheduler=cluster.address)  # fmt: skip
    assert "\n" not in str(err.value)
    assert f"has torch {real['torch']}, this machine 0.0" in str(err.value)
    assert not (tmp_path / "exp").exists()


# ------------------------------------------------------------------ scatter once per worker
def _counting_helpers() -> tuple[Any, Any]:
    """A shared object that counts, per process, how often it is unpickled, and a job.

    Local definitions: Dask sends them by value, as the workers cannot import this file.
    """

    def rebuild(payload: bytes) -> Any:
        loads = int(os.environ.get("LATENTIM_TEST_LOADS", "0")) + 1
        os.environ["LATENTIM_TEST_LOADS"] = str(loads)  # per process, not a global
        return Counted(payload)

    class Counted:
        def __init__(self, payload: bytes) -> None:
            self.payload = payload

        def __reduce__(self) -> tuple[Any, ...]:
            return (rebuild, (self.payload,))

    def job(item: int, shared: Any) -> tuple[int, int, int]:
        from latentim.parallel import report

        report({"item": item})
        time.sleep(0.05)
        return item, os.getpid(), int(os.environ["LATENTIM_TEST_LOADS"])

    return Counted, job


def test_shared_inputs_travel_once_per_worker_and_reports_arrive(cluster: Cluster) -> None:
    messages: list[dict[str, Any]] = []
    counted, job = _counting_helpers()
    with open_pool("dask", scheduler=cluster.address) as pool:
        results = list(
            pool.imap(
                job,
                range(12),
                shared=counted(b"x" * 1_000_000),
                ordered=True,
                on_message=messages.append,
            )
        )
    assert [r[0] for r in results] == list(range(12))
    per_worker = {pid: loads for _, pid, loads in results}
    assert len(per_worker) == 2 and set(per_worker.values()) == {1}
    deadline = time.monotonic() + 10  # events may trail the results a little
    while len(messages) < 12 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert sorted(m["item"] for m in messages) == list(range(12))


# ------------------------------------------------------------------ the kernel on a worker
def test_a_worker_without_a_compiler_trains_with_torch_and_says_so(
    models: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A thread worker in this process, whose compiler is taken away.
    monkeypatch.setenv("LATENTIM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_compiler", lambda: None)
    native.forget_kernel()
    lines: list[str] = []
    try:
        with (
            distributed.LocalCluster(
                n_workers=1,
                threads_per_worker=1,
                processes=False,
                protocol="tcp://",
                host="127.0.0.1",
                dashboard_address=":0",
            ) as local_cluster,
            pytest.warns(RuntimeWarning, match="training with torch"),
        ):
            out = run_grid(
                config(), models, tmp_path / "exp", Grid.of(methods=("latent",), runs=1),
                progress=False, backend="dask", scheduler=local_cluster.scheduler_address,
                log=lines.append,
            )  # fmt: skip
    finally:
        native.forget_kernel()
    assert set(pd.read_parquet(out / "runs.parquet")["kernel"]) == {"torch"}
    worker_lines = [ln for ln in lines if ln.startswith("worker ")]
    assert (
        len(worker_lines) == 1
        and "torch (native kernel unavailable: no C compiler" in (worker_lines[0])
    )


def test_progress_counts_runs_done_running_and_left() -> None:
    bar = _Bar()
    progress = GridProgress(bar, 0, shard_sizes=[2, 2, 1], steps_per_shard=10)
    progress.finished_before([0])
    progress.on_message({"shard": 1, "steps": 3})
    assert progress.counts() == (2, 2, 1)
    progress.finished(1)
    progress.on_message({"shard": 1, "steps": 9})  # late: the shard is already back
    progress.handed_out([2])
    assert progress.counts() == (4, 1, 0)
    assert bar.fields == [
        "2 done, 0 running, 3 left",
        "2 done, 2 running, 1 left",
        "4 done, 0 running, 1 left",
        "4 done, 1 running, 0 left",
    ]


# ------------------------------------------------------------------ bad options
COMMANDS = {
    "explore": [
        *["explore", "--inputs", "{models}", "--out", "{out}", "-q", "--runs", "1"],
        *["--methods", "latent", "--region-counts", "3"],
    ],
    "collect": ["collect", "--out", "{out}", "--config", "demo", "-q"],
    "demo": ["demo", "--out", "{out}", "--stages", "collect,explore"],
    "reproduce": ["reproduce", "--out", "{out}", "--stages", "collect,explore"],
}


def _refused(args: list[str], capsys: pytest.CaptureFixture, code: int) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    err = capsys.readouterr().err.strip()
    assert exit_info.value.code == code, err
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_bad_backend_options_are_refused_with_one_line(
    command: str, models: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "out"
    args = [a.format(models=models, out=out) for a in COMMANDS[command]]
    err = _refused([*args, "--backend", "dask"], capsys, 2)
    assert "--backend dask needs --scheduler ADDRESS" in err
    err = _refused([*args, "--backend", "spark"], capsys, 2)
    assert "--backend = 'spark': choose loky, dask or sequential" in err
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        address = "tcp://127.0.0.1:9"  # the discard port: nothing listens there
        err = _refused([*args, "--backend", "dask", "--scheduler", address], capsys, 1)
    assert f"cannot reach the Dask scheduler at {address}" in err
    assert not out.exists()  # nothing written
