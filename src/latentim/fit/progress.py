"""The fit's progress bar at the edge (:func:`latentim.progress.progress_bar`: rich's live bar
on a terminal, plain lines in a batch job); a no-op when disabled."""

from __future__ import annotations

from typing import Any


class Progress:
    """A progress bar of named tasks; every call does nothing when disabled.

    >>> with Progress(enabled=False) as bar:
    ...     task = bar.task("reading depth images", 10)
    ...     bar.advance(task, 10)
    >>> task is None
    True
    """

    def __init__(self, enabled: bool) -> None:
        self.bar: Any = None
        if enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            from latentim.progress import progress_bar

            self.bar = progress_bar(
                TextColumn("{task.description:<26}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
            )

    def __enter__(self) -> Progress:
        if self.bar is not None:
            self.bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)

    def task(self, description: str, total: int) -> Any:
        """A new task of ``total`` steps (None when disabled)."""
        if self.bar is None:
            return None
        return self.bar.add_task(f"fit: {description}", total=total)

    def advance(self, task: Any, n: float = 1) -> None:
        """``n`` more steps of ``task`` done."""
        if self.bar is not None and task is not None:
            self.bar.advance(task, n)
