"""Dask faults: something that is not a scheduler, a scheduler killed mid-grid, and
--scheduler without --backend dask: each one line, never a hang or an "internal error"."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import pytest

from latentim.errors import LatentIMError
from latentim.exploration.runner import run_grid

distributed = pytest.importorskip("distributed")

from test_cluster import COMMANDS, GRID, Cluster, _refused, config  # noqa: E402


class _Quiet(BaseHTTPRequestHandler):
    def log_message(self, *args: object) -> None:  # its own lines would be on stderr
        pass


@pytest.fixture
def not_a_scheduler() -> Iterator[str]:
    """tcp://127.0.0.1:PORT of a plain HTTP server: it accepts and never speaks Dask."""
    server = HTTPServer(("127.0.0.1", 0), _Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()


@pytest.fixture
def silent_server() -> Iterator[str]:
    """A TCP server that accepts connections and never reads or writes."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(8)
    yield f"tcp://127.0.0.1:{sock.getsockname()[1]}"
    sock.close()


@pytest.mark.parametrize("server", ["not_a_scheduler", "silent_server"])
@pytest.mark.parametrize("command", ["explore", "collect"])
def test_something_that_is_not_a_scheduler_is_one_line_within_seconds(
    request: pytest.FixtureRequest,
    server: str,
    command: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture,
) -> None:
    import dask

    from latentim.exploration.synthetic import write_synthetic_inputs

    address = request.getfixturevalue(server)
    models, out = tmp_path / "models", tmp_path / "out"
    write_synthetic_inputs(models / "exploration_inputs.npz", n=300, region_counts=[3])
    args = [a.format(models=models, out=out) for a in COMMANDS[command]]
    start = time.monotonic()
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        err = _refused([*args, "--backend", "dask", "--scheduler", address], capsys, 1)
    assert time.monotonic() - start < 20
    assert f"cannot reach the Dask scheduler at {address}" in err
    assert not out.exists()


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("backend", [None, "loky", "sequential"])
def test_scheduler_without_backend_dask_is_refused(
    command: str, backend: str | None, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "out"
    args = [a.format(models=tmp_path / "models", out=out) for a in COMMANDS[command]]
    args += ["--scheduler", "tcp://127.0.0.1:9"] + (["--backend", backend] if backend else [])
    err = _refused(args, capsys, 2)
    assert "--scheduler tcp://127.0.0.1:9 is used only with --backend dask" in err
    assert not out.exists()


def test_a_scheduler_killed_mid_grid_is_one_line_saying_how_to_resume(
    tmp_path: Path, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from latentim.exploration.synthetic import write_synthetic_inputs

    models = tmp_path / "models"
    write_synthetic_inputs(models / "exploration_inputs.npz", n=600, region_counts=[2, 3])
    cluster = Cluster(tmp_path_factory.mktemp("lost"))
    out = tmp_path / "exp"
    try:
        cluster.start_scheduler()
        cluster.start_worker("w0")
        cluster.wait_for_workers(1)

        def kill_scheduler(done: int, total: int, seconds: float) -> None:
            if done == 1:
                cluster.kill("scheduler")

        with pytest.raises(LatentIMError) as err:
            run_grid(config(), models, out, GRID, on_shard=kill_scheduler, backend="dask",
                     scheduler=cluster.address, progress=False)  # fmt: skip
    finally:
        cluster.stop()
    message = str(err.value)
    assert "\n" not in message
    assert f"lost the Dask scheduler at {cluster.address}" in message, message
    assert "of 4 jobs had finished" in message and "rerun the command" in message
    assert len(list((out / "shards").glob("*/done"))) >= 1  # kept for the resume
