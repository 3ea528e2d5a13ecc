"""``latentim report EXP [EXP ...] --out DIR``: Chapter 8's figures, tables, tests as HTML."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from pydantic import ValidationError

from latentim.cli.common import (
    LOG_NAME,
    LogFileOpt,
    QuietOpt,
    VerboseOpt,
    out_option,
    result,
    start_logging,
)
from latentim.config.base import ConfigError, format_validation_error

if TYPE_CHECKING:
    from latentim.analysis.report import ReportSettings


def report(
    experiments: Annotated[
        list[Path], typer.Argument(help="experiment folders written by `latentim explore`")
    ],
    out: Annotated[Path, out_option("report folder (index.html, tables/, figures/)")],
    smoothing_window: Annotated[
        int, typer.Option(help="alpha of the LP moving average (thesis: 16)")
    ] = 16,
    smoothing_mode: Annotated[
        str, typer.Option(help="centred (peaks stay in place) or trailing (causal)")
    ] = "centred",
    kruskal_from: Annotated[int, typer.Option(help="first step of the Kruskal-Wallis test")] = 0,
    kruskal_to: Annotated[int, typer.Option(help="last step of the Kruskal-Wallis test")] = 139,
    dpi: Annotated[int, typer.Option(help="resolution of the PNG figures")] = 110,
    iac: Annotated[
        Path | None,
        typer.Option("--iac", help="add Chapter 5 from a `latentim iac-compare` folder"),
    ] = None,
    variants: Annotated[
        Path | None,
        typer.Option(help="variants file (YAML): add the section 'How robust is each claim?'"),
    ] = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Write OUT/index.html (figures embedded), OUT/tables/*.csv and OUT/figures/*.png.

    Several folders (e.g. one per grid) are combined; whatever grids are present are
    reported and the missing ones listed.
    """
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    from latentim.analysis.report import build_report

    settings = report_settings(
        "report", smoothing_window, smoothing_mode, kruskal_from, kruskal_to, dpi
    )
    sensitivity = None
    if variants is not None:  # computed first: a bad variant leaves no half-written report
        from latentim.analysis.sensitivity import compute_sensitivity, load_variants

        sensitivity = compute_sensitivity(load_variants(variants), settings)
    path = build_report(list(experiments), out, settings, sensitivity, iac_dir=iac)
    result(f"report written to {path}")


def report_settings(
    command: str,
    smoothing_window: int,
    smoothing_mode: str,
    kruskal_from: int,
    kruskal_to: int,
    dpi: int,
) -> ReportSettings:
    """The report's settings from its options; ConfigError (one line) if one is refused."""
    from latentim.analysis.report import ReportSettings

    try:
        return ReportSettings(
            smoothing_window=smoothing_window,
            smoothing_mode=smoothing_mode,  # type: ignore[arg-type]  # validated here
            kruskal_interval=(kruskal_from, kruskal_to),
            dpi=dpi,
        )
    except ValidationError as err:
        raise ConfigError(f"{command} options: {format_validation_error(err)}") from None


def register(app: typer.Typer) -> None:
    """Add ``report`` to the app."""
    app.command("report")(report)
