"""``iac``: PE-IAC and V-IAC in the 2D playground (Chapter 5), resumed run by run."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, cast

from latentim.config import ConfigError, LatentIMConfig
from latentim.parallel import check_backend

if TYPE_CHECKING:
    from latentim.iac.agent import Method
    from latentim.parallel import Backend


def _seeds(seeds: int | None, default: int) -> int:
    n = default if seeds is None else seeds
    if n < 1:
        raise ConfigError(f"--seeds = {n}: must be >= 1")
    return n


def run_iac(
    config: LatentIMConfig,
    out: Path,
    *,
    methods: Sequence[Method] | None = None,
    seeds: int | None = None,
    n_jobs: int = 1,
    progress: bool = True,
    backend: str = "loky",
    scheduler: str | None = None,
) -> Path:
    """Run ``methods`` (None: compare PE-IAC and V-IAC, Figures 5.2-5.5 and the
    Mann-Whitney summary) over ``seeds`` (default ``iac.n_seeds``) into ``out``; returns
    the summary it wrote. ``backend="dask"`` runs them on the cluster at ``scheduler``
    (the same bytes as a local run: each run file is written here)."""
    from latentim.iac.experiment import compare_methods, run_methods, write_outputs
    from latentim.outputs import IAC, writing_folder

    check_backend(backend, scheduler)
    pool_backend = cast("Backend", backend)
    n = _seeds(seeds, config.iac.n_seeds)
    with writing_folder(out, IAC):  # lock, never overwrite a file iac did not write
        if methods is None:
            return compare_methods(config, n, out, n_jobs, progress, pool_backend, scheduler)
        runs = run_methods(config, list(methods), n, out, n_jobs, progress, pool_backend, scheduler)
        return write_outputs(config, runs, out)


def run_iac_readings(
    config: LatentIMConfig,
    out: Path,
    readings: Sequence[str],
    *,
    seeds: int | None = None,
    n_jobs: int = 1,
    progress: bool = True,
    command: str = "",
    backend: str = "loky",
    scheduler: str | None = None,
) -> Path:
    """Compare PE-IAC and V-IAC once per reading of PE-IAC's split rule; returns the table
    (``command``, the command line that made it, is written beside it)."""
    from latentim.iac.experiment import compare_readings
    from latentim.outputs import IAC, writing_folder

    check_backend(backend, scheduler)
    n = _seeds(seeds, config.iac.n_seeds)
    with writing_folder(out, IAC):
        return compare_readings(
            config,
            n,
            out,
            readings=list(readings),
            n_jobs=n_jobs,
            progress=progress,
            command=command,
            backend=cast("Backend", backend),
            scheduler=scheduler,
        )
