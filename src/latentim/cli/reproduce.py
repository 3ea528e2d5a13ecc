"""``latentim reproduce``: every experiment of the thesis at paper scale (hours on 2 cores)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from latentim.cli.demo import StagesOpt
from latentim.cli.log import LOG, LOG_NAME, note_other_mujoco, result, start_logging
from latentim.cli.options import (
    DEFAULT_JOBS,
    BackendOpt,
    Choice,
    ConfigOpt,
    JobsOpt,
    LogFileOpt,
    QuietOpt,
    SchedulerOpt,
    SeedOpt,
    SetOpt,
    VerboseOpt,
    out_option,
)
from latentim.contract import ANALYSIS_GRIDS, THESIS_GRIDS
from latentim.pipeline import STAGES, PipelinePlan, run_pipeline
from latentim.stages import load_config

GRIDS_CHOICE = Choice("--grids", (*THESIS_GRIDS, *ANALYSIS_GRIDS), many=True, open_=True)


def reproduce(
    out: Annotated[Path, out_option("output folder (every stage's outputs; resumed)")] = Path(
        "runs/thesis"
    ),
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    data: Annotated[
        Path | None, typer.Option(help="use an existing data set instead of collecting")
    ] = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    stages: StagesOpt = ",".join(STAGES),
    grids: Annotated[
        Any,
        GRIDS_CHOICE.option(
            "--grids", help="exploration grids: the thesis's, or others your config defines"
        ),
    ] = ",".join(THESIS_GRIDS),
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Run the thesis's experiments; rerun the same command to resume after an interruption."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = load_config(config, set_, seed)
    note_other_mujoco()
    plan = PipelinePlan(
        out=out,
        stages=list(stages),
        grids=list(grids),
        data=data,
        n_jobs=n_jobs,
        progress=not quiet,
        log=LOG.info,
        backend=backend,
        scheduler=scheduler,
    )
    for stage, path in run_pipeline(cfg, plan).items():
        result(f"  {stage:<16} {path}")


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce)
