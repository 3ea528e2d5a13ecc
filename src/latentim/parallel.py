"""One way to run independent jobs in parallel: joblib with loky locally, Dask on a cluster.

>>> parallel_map(abs, [-1, -2, 3], n_jobs=1)
[1, 2, 3]

The core never imports this module: it is called by the edges (collection, seeds of
an experiment). Each job must be a picklable top-level function; results come back
in input order unless ``ordered=False`` is asked for by :func:`parallel_imap`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import nullcontext
from typing import Any, Literal, TypeVar

from joblib import Parallel, delayed, parallel_config

from latentim.errors import LatentIMError

T = TypeVar("T")
R = TypeVar("R")

Backend = Literal["loky", "dask", "sequential"]


def _dask_context(scheduler: str | None) -> Any:
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - depends on the install
        raise LatentIMError(
            "backend 'dask' needs dask.distributed: pip install 'latentim[distributed]'"
        ) from None
    if not scheduler:
        raise LatentIMError("backend 'dask' needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    return Client(scheduler)


def resolve_n_jobs(n_jobs: int) -> int:
    """``n_jobs <= 0`` means all cores (``os.cpu_count()``)."""
    return n_jobs if n_jobs > 0 else max(1, os.cpu_count() or 1)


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
    items = list(items)
    n = resolve_n_jobs(n_jobs)
    if backend == "sequential" or (n == 1 and backend != "dask"):
        for item in items:
            yield fn(item)
        return
    client = _dask_context(scheduler) if backend == "dask" else nullcontext()
    with client, parallel_config(backend="dask" if backend == "dask" else "loky", n_jobs=n):
        runner = Parallel(return_as="generator" if ordered else "generator_unordered")
        yield from runner(delayed(fn)(item) for item in items)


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
