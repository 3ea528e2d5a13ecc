"""``latentim report EXP [EXP ...] --out DIR``: Chapter 8's figures, tables, tests as HTML."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, get_args

import typer

from latentim.cli.log import LOG_NAME, result, start_logging
from latentim.cli.options import (
    Choice,
    ConfigOpt,
    LogFileOpt,
    QuietOpt,
    SetOpt,
    VerboseOpt,
    out_option,
)
from latentim.config.overrides import with_values
from latentim.config.report import SmoothingMode
from latentim.stages import load_config, run_report

if TYPE_CHECKING:
    from latentim.config.report import ReportConfig

# The report's own flags override the config's ``report:`` section (their defaults).
SmoothingWindowOpt = Annotated[
    int | None,
    typer.Option(
        help="alpha of the LP moving average [default: the config's report.smoothing_window]"
    ),
]
SMOOTHING_MODE = Choice("--smoothing-mode", get_args(SmoothingMode))
SmoothingModeOpt = Annotated[
    str | None,
    SMOOTHING_MODE.option(
        "--smoothing-mode",
        help="centred (peaks stay in place) or trailing (causal) "
        "[default: the config's report.smoothing_mode]",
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
        list[Path],
        typer.Argument(metavar="EXP", help="experiment folders written by `latentim explore`"),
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
    settings = report_settings(
        "report", config, set_, smoothing_window, smoothing_mode, kruskal_from, kruskal_to, dpi
    )
    path = run_report(experiments, out, settings, iac_dir=iac, variants=variants)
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
    flags: dict[str, Any] = {
        "smoothing_window": smoothing_window,
        "smoothing_mode": smoothing_mode,
        "kruskal_from": kruskal_from,
        "kruskal_to": kruskal_to,
        "dpi": dpi,
    }
    return with_values(load_config(config, overrides).report, flags, f"{command} options")


def register(app: typer.Typer) -> None:
    """Add ``report`` to the app."""
    app.command("report")(report)
