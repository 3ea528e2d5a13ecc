"""The user's plug-in modules on a Dask cluster: the scheduler and every worker import them
through Dask's own plug-ins when latentim connects; a machine that cannot is named in one
line, by its address, with the module. Dask's own version check runs first.

A LocalCluster with worker processes: its scheduler runs in this process, its workers in
processes of their own, started before a module's folder is put on this process's path
(so that only this process, the scheduler, can import it), or given it on theirs.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from latentim import plugins
from latentim.config import ConfigError
from latentim.parallel import connect

distributed = pytest.importorskip("distributed")

MODULE = "latentim_cluster_probe"


def _write_module(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{MODULE}.py").write_text("LOADED = True\n")
    return folder


def _cluster(**worker_kwargs: object) -> distributed.LocalCluster:
    return distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=":0",
        **worker_kwargs,
    )


@pytest.fixture
def loaded_here(monkeypatch: pytest.MonkeyPatch) -> None:
    """The module counts as loaded by `--plugin` in this process (what connect sends)."""
    monkeypatch.setitem(plugins._loaded, MODULE, None)
    yield
    sys.modules.pop(MODULE, None)


def test_the_scheduler_and_every_worker_import_the_plugins_on_connect(
    tmp_path: Path, loaded_here: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = _write_module(tmp_path / "mods")
    monkeypatch.syspath_prepend(str(folder))
    env = {"PYTHONPATH": f"{folder}:{Path(__file__).resolve().parents[1] / 'src'}"}
    with _cluster(env=env) as cluster:
        client = connect(cluster.scheduler_address)
        try:
            imported = client.run(lambda: MODULE in sys.modules)
            assert list(imported.values()) == [True]
            assert client.run_on_scheduler(lambda: MODULE in sys.modules) is True
            # a worker that joins later imports them as it starts (a registered plug-in)
            cluster.scale(2)
            client.wait_for_workers(2, timeout=60)
            assert list(client.run(lambda: MODULE in sys.modules).values()) == [True, True]
        finally:
            client.close()


def test_a_worker_without_the_plugin_is_one_line_naming_it_by_address(
    tmp_path: Path, loaded_here: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    with _cluster() as cluster:
        # the worker started before the folder was on the path: only the scheduler has it
        monkeypatch.syspath_prepend(str(_write_module(tmp_path / "mods")))
        (worker,) = cluster.scheduler.workers
        with pytest.raises(ConfigError) as err:
            connect(cluster.scheduler_address)
    message = str(err.value)
    assert message.startswith(f"Dask worker {worker}: plug-in {MODULE!r}: no module of that name")
    assert "\n" not in message and "local process" not in message


def test_a_scheduler_without_the_plugin_is_one_line_naming_it(
    tmp_path: Path, loaded_here: None
) -> None:
    # the worker has it on its path; this process (the scheduler) does not
    env = {"PYTHONPATH": f"{_write_module(tmp_path / 'mods')}"}
    with _cluster(env=env) as cluster, pytest.raises(ConfigError) as err:
        connect(cluster.scheduler_address)
    message = str(err.value)
    expected = f"the Dask scheduler at {cluster.scheduler.address}: plug-in {MODULE!r}"
    assert message.startswith(expected) and "no module of that name" in message
    assert "\n" not in message


def test_dask_checks_its_own_versions_on_connect(monkeypatch: pytest.MonkeyPatch) -> None:
    from latentim.errors import LatentIMError

    with _cluster() as cluster:
        seen: list[bool] = []
        original = distributed.Client.get_versions

        def mismatched(self, check=False, packages=None):  # what Dask raises on a mismatch
            seen.append(check)
            original(self, check=False)
            raise ValueError("Mismatched versions found\n\n| Package | Client | Scheduler |")

        monkeypatch.setattr(distributed.Client, "get_versions", mismatched)
        with pytest.raises(LatentIMError) as err:
            connect(cluster.scheduler_address)
    assert seen == [True]
    assert "runs other versions than this machine: Mismatched versions found" in str(err.value)
    assert "\n" not in str(err.value)
