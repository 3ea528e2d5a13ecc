"""``collect``: the table-top interaction data set (Chapter 7), resumed where it stopped."""

from __future__ import annotations

from pathlib import Path

from latentim.config import LatentIMConfig
from latentim.parallel import check_backend


def run_collect(
    config: LatentIMConfig,
    out: Path,
    *,
    n_jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: bool = True,
    allow_version_mismatch: bool = False,
) -> Path:
    """Collect (or resume) the Zarr store ``out``; the store guards and records itself."""
    check_backend(backend, scheduler)
    from latentim.data.collect import collect

    return collect(
        config,
        out,
        n_jobs=n_jobs,
        backend=backend,
        scheduler=scheduler,
        progress=progress,
        allow_version_mismatch=allow_version_mismatch,
    )
