"""``latentim demo``: the main job on the small embedded config, end to end, in minutes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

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
from latentim.pipeline import STAGES, PipelinePlan, run_pipeline
from latentim.stages import load_config

STAGE_CHOICE = Choice("--stages", STAGES, many=True)
StagesOpt = Annotated[Any, STAGE_CHOICE.option("--stages", help="stages to run, in this order")]


def demo(
    out: Annotated[Path, out_option("output folder (every stage's outputs; resumed)")] = Path(
        "runs/demo"
    ),
    config: ConfigOpt = "demo",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    stages: StagesOpt = ",".join(STAGES),
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Run every stage on the bundled demo config: IAC, collect, fit, explore, report."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = load_config(config, set_, seed)
    note_other_mujoco()
    plan = PipelinePlan(
        out=out,
        stages=list(stages),
        n_jobs=n_jobs,
        progress=not quiet,
        log=LOG.info,
        backend=backend,
        scheduler=scheduler,
    )
    products = run_pipeline(cfg, plan)
    LOG.info("Done. Outputs:")
    for stage, path in products.items():
        result(f"  {stage:<16} {path}")


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)
