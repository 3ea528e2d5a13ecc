"""The fit's thread count, pinned: its numbers depend on it, never on the machine's cores.

A convolution, a matrix product or a k-means step split over more threads adds its partial
sums in another order, so torch's default (one thread per core, or ``OMP_NUM_THREADS``)
would give other models on another machine. Every fit process (the main one and each
worker of ``latentim fit -j N``) runs under :func:`pinned_threads` of
``representation.fit_threads``.

>>> import torch
>>> before = torch.get_num_threads()
>>> with pinned_threads(1):
...     torch.get_num_threads()
1
>>> torch.get_num_threads() == before
True
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

from latentim.parallel import Pool, SequentialPool

R = TypeVar("R")


@contextmanager
def pinned_threads(n: int) -> Iterator[None]:
    """torch's intra-op threads and every BLAS / OpenMP pool (threadpoolctl) set to ``n``;
    restored afterwards. torch's inter-op pool is left alone: the fit forks no torch tasks."""
    import torch
    from threadpoolctl import threadpool_limits

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        # numpy's BLAS (the GMMs' products and Cholesky factors) and scikit-learn's OpenMP
        # (k-means, the GMMs' initialisation); torch's own OpenMP pool is set again too.
        with threadpool_limits(limits=n):
            yield
    finally:
        torch.set_num_threads(before)


@dataclass
class FitJobs:
    """Where the fit's independent jobs run (the elbow's GMMs, the formers, the VAE seeds):
    the pool of ``latentim fit -j N``, each job pinned to ``threads``.

    Each job takes its seed from its own name, and the results are collected in the order
    of ``items``, so the models are the same bytes for any N (and for the sequential pool).
    """

    pool: Pool
    threads: int
    _warming: threading.Thread | None = field(default=None, repr=False)

    @classmethod
    def here(cls, threads: int) -> FitJobs:
        """Every job in this process, one after the other."""
        return cls(SequentialPool(), threads)

    def warm_up(self) -> None:
        """Start the pool's processes and their imports (torch, scikit-learn: seconds each)
        in the background, while this process trains the autoencoder on its own threads."""
        if isinstance(self.pool, SequentialPool) or self._warming is not None:
            return
        slots = list(range(self.pool.slots))
        self._warming = threading.Thread(
            target=self._run, args=(_imported, slots), name="fit-warm-up", daemon=True
        )
        self._warming.start()

    def map(
        self,
        fn: Callable[[Any, Any], R],
        items: Sequence[Any],
        shared: Any = None,
        on_result: Callable[[], None] | None = None,
    ) -> list[R]:
        """``[fn(item, shared) for item in items]`` on the pool; ``on_result`` after each."""
        if self._warming is not None:  # one batch of jobs on the pool at a time
            self._warming.join()
            self._warming = None
        return self._run(fn, items, shared, on_result)

    def _run(
        self,
        fn: Callable[[Any, Any], R],
        items: Sequence[Any],
        shared: Any = None,
        on_result: Callable[[], None] | None = None,
    ) -> list[R]:
        out: list[R] = []
        jobs = [(fn, item) for item in items]
        for result in self.pool.imap(_pinned_job, jobs, shared=(self.threads, shared)):
            out.append(result)
            if on_result is not None:
                on_result()
        return out


def _imported(_item: int, _shared: None) -> None:
    """Nothing: unpickling this job imported the fit's modules in the worker."""


def _pinned_job(job: tuple[Callable[[Any, Any], R], Any], shared: tuple[int, Any]) -> R:
    """One job in a worker (or here), under the fit's thread count."""
    fn, item = job
    threads, extra = shared
    with pinned_threads(threads):
        return fn(item, extra)
