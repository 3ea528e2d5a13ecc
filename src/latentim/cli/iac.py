"""``latentim iac`` and ``latentim iac-compare`` (Chapter 5). Owned by the IAC stage."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, cast

import typer

from latentim.cli.common import resolve_config
from latentim.config import ConfigError

if TYPE_CHECKING:
    from latentim.iac.agent import Method

ConfigOpt = Annotated[
    str, typer.Option("--config", "-c", help="YAML file or bundled name (demo, thesis)")
]
SetOpt = Annotated[
    list[str] | None, typer.Option("--set", help="override KEY=VALUE, e.g. iac.epsilon=0.2")
]
SeedsOpt = Annotated[
    int | None, typer.Option("--seeds", help="runs per method (default: iac.n_seeds)")
]
JobsOpt = Annotated[int, typer.Option("--n-jobs", "-j", help="parallel runs (<= 0: all cores)")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar")]


def _seeds(seeds: int | None, default: int) -> int:
    n = default if seeds is None else seeds
    if n < 1:
        raise ConfigError(f"--seeds = {n}: must be >= 1")
    return n


def iac(
    method: Annotated[str, typer.Option("--method", "-m", help="pe (PE-IAC) or v (V-IAC)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")],
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    n_jobs: JobsOpt = 1,
    quiet: QuietOpt = False,
) -> None:
    """Run one IAC method (Chapter 5) over seeds; write its runs, figures and summary."""
    if method not in ("pe", "v"):
        raise ConfigError(f"--method = {method!r}: expected 'pe' or 'v'")
    cfg = resolve_config(config, set_)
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
        typer.echo(str(write_outputs(cfg, runs, out)))


def iac_compare(
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")],
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    n_jobs: JobsOpt = 1,
    quiet: QuietOpt = False,
) -> None:
    """Run PE-IAC and V-IAC over seeds; write Figures 5.2-5.5 and the Mann-Whitney summary."""
    cfg = resolve_config(config, set_)
    from latentim.iac.experiment import compare_methods
    from latentim.outputs import IAC, writing_folder

    with writing_folder(out, IAC):
        summary = compare_methods(
            cfg, _seeds(seeds, cfg.iac.n_seeds), out, n_jobs=n_jobs, progress=not quiet
        )
    typer.echo(str(summary))


def register(app: typer.Typer) -> None:
    """Add the Chapter 5 commands to the app."""
    app.command("iac")(iac)
    app.command("iac-compare")(iac_compare)
