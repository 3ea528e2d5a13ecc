"""``latentim demo``: the main job on the small embedded config, end to end, in minutes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from latentim.cli.common import BackendOpt, SchedulerOpt, check_backend_options, resolve_config
from latentim.pipeline import STAGES, PipelinePlan, run_pipeline


def demo(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/demo"),
    config: Annotated[str, typer.Option(help="YAML file or bundled name")] = "demo",
    set_: Annotated[list[str] | None, typer.Option("--set", help="override KEY=VALUE")] = None,
    n_jobs: Annotated[
        int, typer.Option("--n-jobs", "-j", help="worker processes (0 = all cores)")
    ] = 2,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    stages: Annotated[str, typer.Option(help=f"comma list of {','.join(STAGES)}")] = ",".join(
        STAGES
    ),
) -> None:
    """Run every stage on configs/demo.yaml: IAC, collect, fit, explore, report."""
    check_backend_options(backend, scheduler)
    cfg = resolve_config(config, set_)
    plan = PipelinePlan(
        out=out,
        stages=[s.strip() for s in stages.split(",") if s.strip()],
        n_jobs=n_jobs,
        log=typer.echo,
        backend=backend,
        scheduler=scheduler,
    )
    products = run_pipeline(cfg, plan)
    typer.echo("\nDone. Outputs:")
    for stage, path in products.items():
        typer.echo(f"  {stage:<16} {path}")


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)
