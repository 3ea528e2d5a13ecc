"""``latentim sensitivity --variants FILE --out DIR``: the section "How robust is each claim?"."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from latentim.cli.log import LOG_NAME, result, start_logging
from latentim.cli.options import ConfigOpt, LogFileOpt, QuietOpt, SetOpt, VerboseOpt, out_option
from latentim.cli.report import (
    DpiOpt,
    KruskalFromOpt,
    KruskalToOpt,
    SmoothingModeOpt,
    SmoothingWindowOpt,
)


def sensitivity(
    variants: Annotated[
        Path,
        typer.Option(help="variants file (YAML): a list of name, description, models, experiments"),
    ],
    out: Annotated[Path, out_option("the section alone (index.html, sensitivity.md, figures)")],
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    smoothing_window: SmoothingWindowOpt = None,
    smoothing_mode: SmoothingModeOpt = None,
    kruskal_from: KruskalFromOpt = None,
    kruskal_to: KruskalToOpt = None,
    dpi: DpiOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Write OUT/index.html, OUT/sensitivity.md (for docs), OUT/figures, OUT/tables.

    Each variant's Fig. 8.2 grid is analysed as its own report would; the section says which
    claims of Sections 8.1-8.3 hold in every variant and which depend on the variant. The
    analysis choices are the config's ``report:`` section; the flags override them.
    """
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    from latentim.cli.report import report_settings
    from latentim.report.sensitivity import build_sensitivity, compute_sensitivity, load_variants

    settings = report_settings(
        "sensitivity", config, set_, smoothing_window, smoothing_mode, kruskal_from, kruskal_to,
        dpi,
    )  # fmt: skip
    computed = compute_sensitivity(load_variants(variants), settings)
    path = build_sensitivity(computed, out)
    result(f"section written to {path} (markdown: {out / 'sensitivity.md'})")


def register(app: typer.Typer) -> None:
    """Add ``sensitivity`` to the app."""
    app.command("sensitivity")(sensitivity)
