"""``latentim report EXP [EXP ...] --out DIR``: Chapter 8's figures, tables, tests as HTML."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError

from latentim.config.base import ConfigError, format_validation_error


def report(
    experiments: Annotated[
        list[Path], typer.Argument(help="experiment folders written by `latentim explore`")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="folder to write the report to")],
    smoothing_window: Annotated[
        int, typer.Option(help="alpha of the LP moving average (thesis: 16)")
    ] = 16,
    smoothing_mode: Annotated[
        str, typer.Option(help="centred (peaks stay in place) or trailing (causal)")
    ] = "centred",
    kruskal_from: Annotated[int, typer.Option(help="first step of the Kruskal-Wallis test")] = 0,
    kruskal_to: Annotated[int, typer.Option(help="last step of the Kruskal-Wallis test")] = 139,
    dpi: Annotated[int, typer.Option(help="resolution of the PNG figures")] = 110,
) -> None:
    """Write OUT/index.html (figures embedded), OUT/tables/*.csv and OUT/figures/*.png.

    Several folders (e.g. one per grid) are combined; whatever grids are present are
    reported and the missing ones listed.
    """
    from latentim.analysis.report import ReportSettings, build_report

    try:
        settings = ReportSettings(
            smoothing_window=smoothing_window,
            smoothing_mode=smoothing_mode,  # type: ignore[arg-type]  # validated here
            kruskal_interval=(kruskal_from, kruskal_to),
            dpi=dpi,
        )
    except ValidationError as err:
        raise ConfigError(f"report options: {format_validation_error(err)}") from None
    path = build_report(list(experiments), out, settings)
    typer.echo(f"report written to {path}")


def register(app: typer.Typer) -> None:
    """Add ``report`` to the app."""
    app.command("report")(report)
