"""One way to run independent jobs in parallel: in this process, on local cores, or on Dask.

>>> parallel_map(abs, [-1, -2, 3], n_jobs=1)
[1, 2, 3]

The core never imports this module: it is called by the edges (collection, the grid of
an experiment, the seeds of IAC). Each job must be a picklable top-level function;
results come back in input order unless ``ordered=False`` is asked for.

Three backends, one interface (:func:`open_pool`):

* ``sequential`` (or ``loky`` with one job): everything in this process;
* ``loky``: joblib's process pool on this machine's cores;
* ``dask``: an existing Dask cluster at ``scheduler``. Nothing assumes a shared
  filesystem: a job's arguments travel with it, a ``shared`` object (a shard's models
  and inputs) is scattered once to every worker, and results come back to the caller,
  who writes them. A worker lost mid-job is replaced by the scheduler, which runs the
  job again elsewhere; each result still arrives exactly once.

Jobs may call :func:`report` to send small messages (progress) to the caller: they
arrive in this process from the sequential and Dask backends, and are dropped by loky.

A worker imports the plug-in modules this process has loaded (:mod:`latentim.plugins`)
before it runs a job, so that a user's region formers and strategies are registered
there too. On Dask the scheduler and every worker import them when the pool connects,
through Dask's scheduler and worker plug-ins (:mod:`latentim.dask_plugins`); a machine
that cannot import one is refused then, in one line naming its address and the module.
"""

from __future__ import annotations

import os
import sys
import threading
import uuid
from collections.abc import Callable, Generator, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, Literal, Protocol, TypeVar

from latentim.config.base import ConfigError
from latentim.errors import LatentIMError
from latentim.plugins import load_plugins, loaded_plugins

T = TypeVar("T")
R = TypeVar("R")

Backend = Literal["loky", "dask", "sequential"]
BACKENDS: tuple[str, ...] = ("loky", "dask", "sequential")
Message = dict[str, Any]
_NOTHING = object()  # "no shared object" (None is a valid one)


def check_backend(backend: str, scheduler: str | None) -> None:
    """ConfigError (one line) for an unknown backend or ``dask`` without a scheduler."""
    if backend not in BACKENDS:
        raise ConfigError(f"--backend = {backend!r}: choose loky, dask or sequential")
    if backend == "dask" and not scheduler:
        raise ConfigError("--backend dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    if scheduler and backend != "dask":  # silently running locally would surprise
        raise ConfigError(
            f"--scheduler {scheduler} is used only with --backend dask (the backend is "
            f"{backend!r}); add --backend dask, or drop --scheduler"
        )


def resolve_n_jobs(n_jobs: int) -> int:
    """``n_jobs <= 0`` means all cores (``os.cpu_count()``)."""
    return n_jobs if n_jobs > 0 else max(1, os.cpu_count() or 1)


# ------------------------------------------------------------------ messages from jobs
_sink = threading.local()  # .send: where report() delivers, in the thread running a job


def report(message: Message) -> None:
    """Send ``message`` (a dict of plain values) from a job to the caller of ``imap``.

    Delivered to ``on_message`` by the sequential and Dask backends; a no-op elsewhere.
    """
    send = getattr(_sink, "send", None)
    if send is not None:
        send(message)


def worker_name() -> str:
    """The Dask worker running the current job (its address), or this process's id."""
    if "distributed" in sys.modules:  # never imported just to ask (a loky process)
        from distributed import get_worker

        try:
            return str(get_worker().address)
        except ValueError:  # not in a Dask task
            pass
    return f"local process {os.getpid()}"


# ------------------------------------------------------------------ pools
class Pool(Protocol):
    """Where jobs run. ``remote``: on other machines; ``reports``: report() arrives."""

    remote: bool
    reports: bool

    @property
    def slots(self) -> int:
        """How many jobs run at once."""
        ...

    def imap(
        self,
        fn: Callable[..., R],
        items: Iterable[Any],
        *,
        shared: Any = _NOTHING,
        ordered: bool = True,
        on_message: Callable[[Message], None] | None = None,
    ) -> Generator[R, None, None]:
        """Yield ``fn(item)`` (``fn(item, shared)`` when ``shared`` is given) as they finish."""
        ...


def _call(
    fn: Callable[..., R], item: Any, has_shared: bool, shared: Any, plugins: tuple[str, ...] = ()
) -> R:
    # A flag, not the sentinel: the sentinel is another object once unpickled in a worker.
    if plugins:  # in a worker process; a module already imported costs nothing
        import_plugins_here(plugins)
    return fn(item, shared) if has_shared else fn(item)


def import_plugins_here(plugins: tuple[str, ...]) -> tuple[str, ...]:
    """Import the caller's plug-in modules in this worker (ConfigError naming it if one fails)."""
    return load_plugins(plugins, source=f"{worker_name()}: plug-in")


class SequentialPool:
    """Every job in this process, one after the other."""

    slots, remote, reports = 1, False, True

    def imap(
        self,
        fn: Callable[..., R],
        items: Iterable[Any],
        *,
        shared: Any = _NOTHING,
        ordered: bool = True,
        on_message: Callable[[Message], None] | None = None,
    ) -> Generator[R, None, None]:
        for item in items:
            _sink.send = on_message
            try:
                result = _call(fn, item, shared is not _NOTHING, shared)
            finally:
                _sink.send = None
            yield result


class LokyPool:
    """joblib's loky processes on this machine; ``shared`` is pickled with every job."""

    remote, reports = False, False

    def __init__(self, n_jobs: int) -> None:
        self.slots = n_jobs

    def imap(
        self,
        fn: Callable[..., R],
        items: Iterable[Any],
        *,
        shared: Any = _NOTHING,
        ordered: bool = True,
        on_message: Callable[[Message], None] | None = None,
    ) -> Generator[R, None, None]:
        from joblib import Parallel, delayed, parallel_config

        # No memmapping of a shared object's arrays: jobs get plain, writable copies.
        extra = {} if shared is _NOTHING else {"max_nbytes": None}
        plugins = loaded_plugins()
        with parallel_config(backend="loky", n_jobs=self.slots, **extra):
            runner = Parallel(return_as="generator" if ordered else "generator_unordered")
            has_shared = shared is not _NOTHING
            yield from runner(
                delayed(_call)(fn, item, has_shared, shared, plugins) for item in items
            )


def _dask_job(
    fn: Callable[..., R],
    item: Any,
    has_shared: bool,
    shared: Any,
    topic: str | None,
    plugins: tuple[str, ...],
) -> R:
    """A job on a Dask worker: its report() messages become events under ``topic``."""
    if topic is not None:
        from distributed import get_worker

        worker = get_worker()
        _sink.send = lambda message: worker.log_event(topic, message)
    try:
        return _call(fn, item, has_shared, shared, plugins)
    finally:
        _sink.send = None


class DaskPool:
    """The workers of a Dask cluster, reached through ``client``."""

    remote, reports = True, True

    def __init__(self, client: Any, address: str) -> None:
        self.client, self.address = client, address

    @property
    def slots(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def describe(self) -> str:
        threads = self.client.nthreads()
        return f"Dask at {self.address}: {len(threads)} workers, {sum(threads.values())} threads"

    def imap(
        self,
        fn: Callable[..., R],
        items: Iterable[Any],
        *,
        shared: Any = _NOTHING,
        ordered: bool = True,
        on_message: Callable[[Message], None] | None = None,
    ) -> Generator[R, None, None]:
        from distributed import as_completed

        client, token = self.client, uuid.uuid4().hex[:12]
        items = list(items)
        if not items:
            return
        topic = f"latentim-{token}" if on_message is not None else None
        if topic is not None:
            assert on_message is not None
            client.subscribe_topic(topic, lambda event: on_message(event[1]))
        # Once to every worker now (workers that join later fetch it from a peer),
        # instead of once inside every job.
        has_shared = shared is not _NOTHING
        remote_shared = client.scatter(shared, broadcast=True, hash=False) if has_shared else None
        name = getattr(fn, "__name__", "job")
        futures = [
            client.submit(
                _dask_job,
                fn,
                item,
                has_shared,
                remote_shared,
                topic,
                loaded_plugins(),
                key=f"{name}-{i}-{token}",
                pure=False,
            )
            for i, item in enumerate(items)
        ]
        done = 0
        try:
            try:
                if ordered:
                    for future in futures:
                        result = future.result()
                        done += 1
                        yield result
                else:
                    for future in as_completed(futures, loop=client.loop):
                        result = future.result()
                        done += 1
                        yield result
            except Exception as exc:
                lost = self._lost(exc)
                if lost is None:
                    raise  # the job's own error
                raise LatentIMError(
                    f"lost the Dask scheduler at {self.address} ({lost}) after {done} of "
                    f"{len(items)} jobs had finished; what they wrote is kept: rerun the "
                    "command (with a scheduler up) to resume"
                ) from None
        finally:
            # Interrupted (Ctrl-C, an error, the caller stopped): nothing keeps running.
            if client.status == "running":
                client.cancel(futures)
                if topic is not None:
                    client.unsubscribe_topic(topic)
                if remote_shared is not None:
                    client.cancel(remote_shared)

    def _lost(self, exc: BaseException) -> str | None:
        """Why the cluster went away, if ``exc`` says it did (a cancelled future, a closed
        connection, a client that is no longer running); None for a job's own error."""
        from distributed.comm.core import CommClosedError

        names = {type(exc).__name__, *(t.__name__ for t in type(exc).__mro__)}
        gone = self.client.status not in ("running", "connecting") or bool(
            names & {"FutureCancelledError", "CancelledError"}
        )
        if not gone and not isinstance(exc, CommClosedError | TimeoutError):
            return None
        text = _first_line(exc)
        return text if text and text != type(exc).__name__ else type(exc).__name__


def connect(scheduler: str, timeout: float | None = None) -> Any:
    """A Dask client of ``scheduler``; LatentIMError (one line naming it) if unreachable.

    ``timeout`` defaults to Dask's ``distributed.comm.timeouts.connect`` (30 s).
    The workers must run the same latentim and the same deciding libraries (they make
    the numbers); a worker that does not is refused here, before anything is written.
    """
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - depends on the install
        raise LatentIMError(
            "backend 'dask' needs dask.distributed: pip install 'latentim[distributed]'"
        ) from None
    reason = _unreachable(scheduler, timeout)
    if reason is None:
        try:
            client = Client(scheduler, set_as_default=False, timeout=_connect_seconds(timeout))
        except (OSError, TimeoutError, ValueError) as exc:  # went away since the probe
            reason = _first_line(exc)
    if reason is not None:
        raise LatentIMError(
            f"cannot reach the Dask scheduler at {scheduler} ({reason}); "
            "start one (`dask scheduler`) or check --scheduler"
        )
    try:
        _check_dask_versions(client, scheduler)
        _check_worker_versions(client)
        _load_cluster_plugins(client, scheduler)
    except BaseException:
        client.close()
        raise
    return client


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else exc.__class__.__name__


def _unreachable(scheduler: str, timeout: float | None) -> str | None:
    """Why ``scheduler`` cannot be reached, or None: one plain connection, no Client.

    A Client that fails to connect complains again when it is garbage-collected; this
    probe does not, so that the user reads one line.
    """
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    from distributed.comm import connect as open_comm

    seconds = _connect_seconds(timeout)

    async def probe() -> Any:
        comm = await open_comm(scheduler, timeout=seconds)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            await comm.close()

    async def bounded() -> Any:
        # The whole exchange, handshake included, within the connect timeout: something
        # that accepts TCP but never answers (an HTTP server) would hang here for ever.
        return await asyncio.wait_for(probe(), seconds)

    try:  # in a thread of its own: the caller may already run an event loop
        with ThreadPoolExecutor(1) as pool:
            answer = pool.submit(asyncio.run, bounded()).result()
    except TimeoutError:
        return f"no Dask answer within {seconds:g} s (distributed.comm.timeouts.connect)"
    except Exception as exc:  # any failed exchange: not a scheduler we can use
        return _first_line(exc)
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        kind = answer.get("type") if isinstance(answer, dict) else type(answer).__name__
        return f"it answered as {kind!r}, not as a Dask scheduler"
    return None


def _connect_seconds(timeout: float | None) -> float:
    """``timeout``, else Dask's ``distributed.comm.timeouts.connect`` (30 s by default)."""
    if timeout is not None:
        return timeout
    from dask.config import get as dask_config
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask_config("distributed.comm.timeouts.connect"), "s"))


def _versions() -> dict[str, str]:
    """What decides the numbers on this machine (runs on every worker)."""
    from latentim import __version__
    from latentim.versions import library_versions

    return {"latentim": __version__, **library_versions()}


def _check_worker_versions(client: Any) -> None:
    ours = _versions()
    try:
        theirs = client.run(_versions)
    except ImportError as exc:
        raise LatentIMError(
            f"a Dask worker cannot import latentim ({exc}); install it on every worker"
        ) from None
    for worker, versions in sorted(theirs.items()):
        for lib, version in ours.items():
            if versions.get(lib) != version:
                raise LatentIMError(
                    f"Dask worker {worker} has {lib} {versions.get(lib)}, this machine "
                    f"{version}: its results would differ; install the same versions "
                    "on every worker (requirements.lock)"
                )


def _check_dask_versions(client: Any, scheduler: str) -> None:
    """Dask's own check that the client, scheduler and workers run the same Python, Dask
    and serialisation libraries (``get_versions(check=True)``), as one line."""
    try:
        client.get_versions(check=True)
    except ValueError as exc:  # "Mismatched versions found" and a table of them
        text = " ".join(str(exc).split())
        raise LatentIMError(
            f"the Dask cluster at {scheduler} runs other versions than this machine: {text}"
        ) from None


def _load_cluster_plugins(client: Any, scheduler: str) -> None:
    """The scheduler and every worker import this process's plug-in modules now, before
    anything is written, with Dask's plug-ins (:mod:`latentim.dask_plugins`); a worker that
    joins later imports them as it starts."""
    plugins = loaded_plugins()
    if not plugins:
        return
    from latentim.dask_plugins import SchedulerModules, WorkerModules

    for plugin, where in (
        (SchedulerModules(plugins), f"the Dask scheduler at {scheduler}"),
        (WorkerModules(plugins), "a Dask worker"),
    ):
        try:
            client.register_plugin(plugin)
        except ConfigError:
            raise  # one line, naming the machine and the module
        except Exception as exc:  # it could not even unpickle the plug-in: no latentim there
            raise LatentIMError(
                f"{where} cannot load latentim's plug-ins {list(plugins)} "
                f"({_first_line(exc)}); install latentim and the plug-ins there"
            ) from None


@contextmanager
def open_pool(
    backend: str = "loky", n_jobs: int = 1, scheduler: str | None = None
) -> Iterator[Pool]:
    """The pool of ``backend``; with ``dask``, connected (or failed) before it is entered.

    ``n_jobs`` is the number of local processes (``<= 0``: all cores); the Dask cluster
    runs as many jobs at once as its workers have threads.
    """
    check_backend(backend, scheduler)
    if backend == "dask":
        assert scheduler is not None
        client = connect(scheduler)
        try:
            yield DaskPool(client, scheduler)
        finally:
            client.close()
        return
    n = resolve_n_jobs(n_jobs)
    yield SequentialPool() if backend == "sequential" or n == 1 else LokyPool(n)


def check_scheduler(scheduler: str) -> None:
    """Connect to ``scheduler`` and leave (LatentIMError if unreachable): fail early."""
    connect(scheduler).close()


def parallel_imap(
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    n_jobs: int = 1,
    backend: Backend = "loky",
    scheduler: str | None = None,
    ordered: bool = True,
) -> Iterator[R]:
    """Yield ``fn(item)`` as results arrive, so that callers can write them at once.

    ``backend='dask'`` sends the jobs to an existing Dask cluster at ``scheduler``.
    With ``n_jobs == 1`` or ``backend='sequential'`` everything runs in this process.
    """
    with open_pool(backend, n_jobs, scheduler) as pool:
        yield from pool.imap(fn, items, ordered=ordered)


def parallel_map(
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    n_jobs: int = 1,
    backend: Backend = "loky",
    scheduler: str | None = None,
) -> list[R]:
    """``[fn(x) for x in items]`` in parallel, results in input order."""
    return list(parallel_imap(fn, items, n_jobs=n_jobs, backend=backend, scheduler=scheduler))
