"""``report``: Chapter 8's figures, tables and tests (and Chapter 5's) as one HTML page."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from latentim.config.report import ReportConfig


def run_report(
    experiments: Sequence[Path],
    out: Path,
    settings: ReportConfig,
    *,
    iac_dir: Path | None = None,
    variants: Path | None = None,
) -> Path:
    """Write the report of ``experiments`` into ``out``; returns its index.html.

    ``variants`` adds "How robust is each claim?"; it is computed first, so that a bad
    variant leaves no half-written report.
    """
    from latentim.report import build_report

    sensitivity = None
    if variants is not None:
        from latentim.report.sensitivity import compute_sensitivity, load_variants

        sensitivity = compute_sensitivity(load_variants(variants), settings)
    return build_report(list(experiments), out, settings, sensitivity, iac_dir=iac_dir)
