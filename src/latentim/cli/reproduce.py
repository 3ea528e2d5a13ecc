"""``latentim reproduce``: every experiment of the thesis at paper scale (hours on 2 cores)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from latentim.cli.common import BackendOpt, SchedulerOpt, check_backend_options, resolve_config
from latentim.pipeline import STAGES, THESIS_GRIDS, PipelinePlan, run_pipeline


def reproduce(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/thesis"),
    config: Annotated[str, typer.Option(help="YAML file or bundled name")] = "thesis",
    set_: Annotated[list[str] | None, typer.Option("--set", help="override KEY=VALUE")] = None,
    data: Annotated[
        Path | None, typer.Option(help="use an existing data set instead of collecting")
    ] = None,
    n_jobs: Annotated[
        int, typer.Option("--n-jobs", "-j", help="worker processes (0 = all cores)")
    ] = 0,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    stages: Annotated[str, typer.Option(help=f"comma list of {','.join(STAGES)}")] = ",".join(
        STAGES
    ),
    grids: Annotated[str, typer.Option(help="comma list of exploration grids")] = ",".join(
        THESIS_GRIDS
    ),
) -> None:
    """Run the thesis's experiments; rerun the same command to resume after an interruption."""
    check_backend_options(backend, scheduler)
    cfg = resolve_config(config, set_)
    plan = PipelinePlan(
        out=out,
        stages=[s.strip() for s in stages.split(",") if s.strip()],
        grids=[g.strip() for g in grids.split(",") if g.strip()],
        data=data,
        n_jobs=n_jobs,
        log=typer.echo,
        backend=backend,
        scheduler=scheduler,
    )
    for stage, path in run_pipeline(cfg, plan).items():
        typer.echo(f"  {stage:<16} {path}")


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce)
