"""``latentim report EXP [EXP ...] --out DIR``: Chapter 8's figures, tables, tests as HTML."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from pydantic import ValidationError

from latentim.cli.common import (
    LOG_NAME,
    ConfigOpt,
    LogFileOpt,
    QuietOpt,
    SetOpt,
    VerboseOpt,
    out_option,
    resolve_config,
    result,
    start_logging,
)
from latentim.config.base import ConfigError, format_validation_error

if TYPE_CHECKING:
    from latentim.config.report import ReportConfig

# The report's own flags override the config's ``report:`` section (their defaults).
SmoothingWindowOpt = Annotated[
    int | None,
    typer.Option(
        help="alpha of the LP moving average [default: the config's report.smoothing_window]"
    ),
]
SmoothingModeOpt = Annotated[
    str | None,
    typer.Option(
        help="centred (peaks stay in place) or trailing (causal) "
        "[default: the config's report.smoothing_mode]"
    ),
]
KruskalFromOpt = Annotated[
    int | None,
    typer.Option(
        help="first step of the Kruskal-Wallis test [default: the config's report.kruskal_from]"
    ),
]
KruskalToOpt = Annotated[
    int | None,
    typer.Option(
        help="last step of the Kruskal-Wallis test [default: the config's report.kruskal_to]"
    ),
]
DpiOpt = Annotated[
    int | None,
    typer.Option(help="resolution of the PNG figures [default: the config's report.dpi]"),
]


def report(
    experiments: Annotated[
        list[Path], typer.Argument(help="experiment folders written by `latentim explore`")
    ],
    out: Annotated[Path, out_option("report folder (index.html, tables/, figures/)")],
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    smoothing_window: SmoothingWindowOpt = None,
    smoothing_mode: SmoothingModeOpt = None,
    kruskal_from: KruskalFromOpt = None,
    kruskal_to: KruskalToOpt = None,
    dpi: DpiOpt = None,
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
    reported and the missing ones listed. The analysis choices are the config's
    ``report:`` section; the flags override them.
    """
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    from latentim.report import build_report

    settings = report_settings(
        "report", config, set_, smoothing_window, smoothing_mode, kruskal_from, kruskal_to, dpi
    )
    sensitivity = None
    if variants is not None:  # computed first: a bad variant leaves no half-written report
        from latentim.report.sensitivity import compute_sensitivity, load_variants

        sensitivity = compute_sensitivity(load_variants(variants), settings)
    path = build_report(list(experiments), out, settings, sensitivity, iac_dir=iac)
    result(f"report written to {path}")


def report_settings(
    command: str,
    config: str,
    overrides: list[str] | None,
    smoothing_window: int | None,
    smoothing_mode: str | None,
    kruskal_from: int | None,
    kruskal_to: int | None,
    dpi: int | None,
) -> ReportConfig:
    """The config's ``report:`` section (``--config``, ``--set``), then the command's flags
    over it; ConfigError (one line) if a value is refused."""
    from latentim.config.report import ReportConfig

    section = resolve_config(config, overrides).report
    flags: dict[str, Any] = {
        "smoothing_window": smoothing_window,
        "smoothing_mode": smoothing_mode,
        "kruskal_from": kruskal_from,
        "kruskal_to": kruskal_to,
        "dpi": dpi,
    }
    given = {k: v for k, v in flags.items() if v is not None}
    try:
        return ReportConfig.model_validate({**section.model_dump(), **given})
    except ValidationError as err:
        raise ConfigError(f"{command} options: {format_validation_error(err)}") from None


def register(app: typer.Typer) -> None:
    """Add ``report`` to the app."""
    app.command("report")(report)
