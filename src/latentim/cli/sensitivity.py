"""``latentim sensitivity --variants FILE --out DIR``: the section "How robust is each claim?"."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from latentim.cli.common import (
    LOG_NAME,
    LogFileOpt,
    QuietOpt,
    VerboseOpt,
    out_option,
    result,
    start_logging,
)


def sensitivity(
    variants: Annotated[
        Path,
        typer.Option(help="variants file (YAML): a list of name, description, models, experiments"),
    ],
    out: Annotated[Path, out_option("the section alone (index.html, sensitivity.md, figures)")],
    smoothing_window: Annotated[
        int, typer.Option(help="alpha of the LP moving average (thesis: 16)")
    ] = 16,
    smoothing_mode: Annotated[
        str, typer.Option(help="centred (peaks stay in place) or trailing (causal)")
    ] = "centred",
    kruskal_from: Annotated[int, typer.Option(help="first step of the Kruskal-Wallis test")] = 0,
    kruskal_to: Annotated[int, typer.Option(help="last step of the Kruskal-Wallis test")] = 139,
    dpi: Annotated[int, typer.Option(help="resolution of the PNG figure")] = 110,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Write OUT/index.html, OUT/sensitivity.md (for docs), OUT/figures, OUT/tables.

    Each variant's Fig. 8.2 grid is analysed as its own report would; the section says which
    claims of Sections 8.1-8.3 hold in every variant and which depend on the variant.
    """
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    from latentim.analysis.sensitivity import build_sensitivity, compute_sensitivity, load_variants
    from latentim.cli.report import report_settings

    settings = report_settings(
        "sensitivity", smoothing_window, smoothing_mode, kruskal_from, kruskal_to, dpi
    )
    computed = compute_sensitivity(load_variants(variants), settings)
    path = build_sensitivity(computed, out)
    result(f"section written to {path} (markdown: {out / 'sensitivity.md'})")


def register(app: typer.Typer) -> None:
    """Add ``sensitivity`` to the app."""
    app.command("sensitivity")(sensitivity)
