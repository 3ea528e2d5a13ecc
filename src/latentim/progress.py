"""Progress of the long commands: a live bar on a terminal, plain lines in a batch job.

On a terminal :func:`progress_bar` is rich's live bar. When stderr is not one (a SLURM or
nohup log, a pipe), rich draws nothing until the end, so a long fit looked dead for
minutes; there it is a :class:`PlainProgress` instead, which logs one line per unfinished
task at least every ``interval`` seconds (30 by default), and one when a task finishes:

    fit: training autoencoder 1200/6000 (20%), 41.3/s, 1m56s left

The lines go through the ``latentim`` logger, so they reach stderr and the command's log
file (``OUT/latentim.log``) alike. Both kinds of bar take the same calls
(``add_task``, ``update``, ``advance``), the subset of rich's interface the stages use.

>>> import itertools
>>> clock = itertools.count(0.0, 10.0).__next__  # 10 s pass at each look at the clock:
>>> # one line once 30 s have passed since the bar began, none again before another 30
>>> lines = []
>>> with PlainProgress(interval=30, clock=clock, say=lines.append, thread=False) as bar:
...     task = bar.add_task("fit: encoding", total=100)
...     for _ in range(4):
...         bar.advance(task, 10)
>>> lines
['fit: encoding 20/100 (20%), 1/s, 1m20s left']
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, TypeVar

T = TypeVar("T")
INTERVAL = 30.0  # seconds between two lines of a batch job's progress, at most
LOG = logging.getLogger("latentim")


def stderr_is_terminal() -> bool:
    """Whether rich would draw a live bar: its console (stderr, ``latentim.cli``) is a
    terminal, as rich itself decides (``FORCE_TERMINAL`` / ``TTY_COMPATIBLE`` honoured)."""
    import rich

    return bool(rich.get_console().is_terminal)


def duration(seconds: float) -> str:
    """``1h02m``, ``3m05s``, ``42s``.

    >>> duration(3725), duration(185), duration(42.4)
    ('1h02m', '3m05s', '42s')
    """
    s = max(0, round(seconds))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


@dataclass
class _Task:
    description: str
    total: float | None
    completed: float
    started: float
    start_count: float
    fields: dict[str, Any] = field(default_factory=dict)
    finished: bool = False


class PlainProgress:
    """Rich's bar interface, as plain lines: each unfinished task's line at least every
    ``interval`` seconds (a thread wakes for it while nothing advances), a line when one
    finishes. ``clock`` and ``thread=False`` are for tests; ``say`` gets each line."""

    def __init__(
        self,
        interval: float = INTERVAL,
        clock: Callable[[], float] = time.monotonic,
        say: Callable[[str], None] | None = None,
        thread: bool = True,
    ) -> None:
        self.interval = interval
        self.clock = clock
        self.say = say or LOG.info
        self.tasks: dict[int, _Task] = {}
        self._last = clock()
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = (
            threading.Thread(target=self._wake, name="latentim-progress", daemon=True)
            if thread
            else None
        )

    def __enter__(self) -> PlainProgress:
        if self._thread is not None:
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _wake(self) -> None:
        while not self._stop.wait(min(self.interval, 1.0)):
            self.tick()

    def add_task(
        self, description: str, total: float | None = None, completed: float = 0, **fields: Any
    ) -> int:
        with self._lock:
            now = self.clock()
            task = len(self.tasks)
            self.tasks[task] = _Task(description, total, completed, now, completed, fields)
            return task

    def update(
        self,
        task: int,
        *,
        completed: float | None = None,
        advance: float | None = None,
        total: float | None = None,
        description: str | None = None,
        **fields: Any,
    ) -> None:
        with self._lock:
            t = self.tasks[task]
            if total is not None:
                t.total = total
            if description is not None:
                t.description = description
            if completed is not None:
                t.completed = completed
            if advance is not None:
                t.completed += advance
            t.fields.update(fields)
            if t.total is not None and t.completed >= t.total and not t.finished:
                t.finished = True
                self.say(self.line(t, self.clock()))
                return
        self.tick()

    def advance(self, task: int, advance: float = 1) -> None:
        self.update(task, advance=advance)

    def tick(self) -> None:
        """A line for each unfinished task, if ``interval`` has passed since the last ones."""
        with self._lock:
            now = self.clock()
            if now - self._last < self.interval:
                return
            self._last = now
            lines = [self.line(t, now) for t in self.tasks.values() if not t.finished]
        for text in lines:
            self.say(text)

    @staticmethod
    def line(t: _Task, now: float) -> str:
        """``description done/total (percent), rate/s, time left`` (and the task's fields)."""
        elapsed = max(now - t.started, 1e-9)
        rate = (t.completed - t.start_count) / elapsed
        done = f"{t.completed:g}" + (f"/{t.total:g}" if t.total else "")
        parts = [f"{t.description} {done}"]
        if t.total:
            parts[0] += f" ({100 * t.completed / t.total:.0f}%)"
        # a "rate" field is the live bar's own rate column: this line computes its own
        extra = [str(v) for k, v in t.fields.items() if k != "rate" and v not in ("", None)]
        if t.finished:
            parts.append(f"done in {duration(elapsed)}")
        else:
            parts.append(f"{rate:.3g}/s")
            if t.total and rate > 0:
                parts.append(f"{duration((t.total - t.completed) / rate)} left")
        return ", ".join(parts + extra)


def progress_bar(*columns: Any, interval: float = INTERVAL) -> Any:
    """Rich's live ``Progress(*columns)`` on a terminal, else a :class:`PlainProgress`."""
    if not stderr_is_terminal():
        return PlainProgress(interval)
    from rich.progress import Progress

    return Progress(*columns, transient=False)


def track(items: Iterable[T], total: int, description: str) -> Iterator[T]:
    """``items``, advancing a bar of ``total`` steps (rich's ``track``, or plain lines)."""
    with progress_bar(*_default_columns()) as bar:
        task = bar.add_task(description, total=total)
        for item in items:
            yield item
            bar.advance(task, 1)


def _default_columns() -> tuple[Any, ...]:
    if not stderr_is_terminal():
        return ()
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
