"""``latentim iac`` and ``latentim iac-compare`` (Chapter 5). Owned by the IAC stage."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, cast

import typer

from latentim.cli.common import (
    DEFAULT_JOBS,
    LOG_NAME,
    Choice,
    ConfigOpt,
    JobsOpt,
    LogFileOpt,
    QuietOpt,
    SeedOpt,
    SetOpt,
    VerboseOpt,
    out_option,
    resolve_config,
    result,
    start_logging,
)
from latentim.config import ConfigError
from latentim.config.iac import PE_AGGREGATES

if TYPE_CHECKING:
    from latentim.iac.agent import Method

METHOD = Choice("--method", ("pe", "v"))
OutOpt = Annotated[Path, out_option("output folder (runs, figures, summary.md; resumed)")]
SeedsOpt = Annotated[
    int | None, typer.Option("--seeds", help="runs per method (default: iac.n_seeds)")
]


def _seeds(seeds: int | None, default: int) -> int:
    n = default if seeds is None else seeds
    if n < 1:
        raise ConfigError(f"--seeds = {n}: must be >= 1")
    return n


def iac(
    method: Annotated[str, METHOD.option("--method", "-m", help="pe (PE-IAC) or v (V-IAC)")],
    out: OutOpt,
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Run one IAC method (Chapter 5) over seeds; write its runs, figures and summary."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = resolve_config(config, set_, seed)
    from latentim.iac.experiment import run_methods, write_outputs
    from latentim.outputs import IAC, writing_folder

    with writing_folder(out, IAC):  # lock, never overwrite a file iac did not write
        runs = run_methods(
            cfg,
            [cast("Method", method)],
            _seeds(seeds, cfg.iac.n_seeds),
            out,
            n_jobs=n_jobs,
            progress=not quiet,
        )
        result(str(write_outputs(cfg, runs, out)))


def iac_compare(
    out: OutOpt,
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Run PE-IAC and V-IAC over seeds; write Figures 5.2-5.5 and the Mann-Whitney summary."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = resolve_config(config, set_, seed)
    from latentim.iac.experiment import compare_methods
    from latentim.outputs import IAC, writing_folder

    with writing_folder(out, IAC):
        summary = compare_methods(
            cfg, _seeds(seeds, cfg.iac.n_seeds), out, n_jobs=n_jobs, progress=not quiet
        )
    result(str(summary))


def iac_readings(
    out: OutOpt,
    readings: Annotated[
        str,
        typer.Option(
            "--readings", help="comma-separated pe_aggregate readings (default: all three)"
        ),
    ] = ",".join(PE_AGGREGATES),
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Compare PE-IAC and V-IAC once per reading of PE-IAC's split rule; write the table."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = resolve_config(config, set_, seed)
    from latentim.iac.experiment import compare_readings
    from latentim.outputs import IAC, writing_folder

    n = _seeds(seeds, cfg.iac.n_seeds)
    with writing_folder(out, IAC):
        path = compare_readings(
            cfg,
            n,
            out,
            readings=[r.strip() for r in readings.split(",") if r.strip()],
            n_jobs=n_jobs,
            progress=not quiet,
            command=f"latentim iac-readings --seeds {n} --config {config} --out {out}",
        )
    result(str(path))


def register(app: typer.Typer) -> None:
    """Add the Chapter 5 commands to the app."""
    app.command("iac")(iac)
    app.command("iac-compare")(iac_compare)
    app.command("iac-readings")(iac_readings)
