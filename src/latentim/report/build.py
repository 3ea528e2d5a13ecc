"""``build_report``: load the experiment folders, compute, render, write the report folder."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from latentim.atomic import staged_folder
from latentim.config.report import ReportConfig
from latentim.names import check_stored_name
from latentim.outputs import (
    OwnedFiles,
    check_output_path,
    reader_lock,
    refuse_other_outputs,
    remove_stale_staging,
    writer_lock,
)
from latentim.report.claims import claims_frame
from latentim.report.compute import Chapter8Report, compute_report
from latentim.report.html import FigurePNG, figure_png
from latentim.report.page import render_html
from latentim.report.records import load_experiments

if TYPE_CHECKING:
    from latentim.report.sensitivity import SensitivityResult


def render_files(report: Chapter8Report, sources: Sequence[str], dpi: int) -> dict[str, bytes]:
    """Every file of the report folder (relative path -> bytes), rendered from ``report``:
    ``index.html``, ``tables/*.csv`` (with ``claims.csv``), ``figures/*.png`` (every
    figure of the page, Chapter 5's too) and ``provenance.json``."""
    # table and figure names become file names: the last check before they are written
    for name in [*report.tables, *report.figures, *report.images]:
        check_stored_name(name, "the report", "table or figure name")
    png = {name: FigurePNG(figure_png(fig, dpi), name) for name, fig in report.figures.items()}
    # Chapter 5's figures, drawn by iac-compare: copied, so that every figure is in figures/
    png.update({name: FigurePNG(data, name) for name, data in report.images.items()})
    files = {
        f"tables/{name}.csv": df.to_csv(index=False).encode() for name, df in report.tables.items()
    }
    files["tables/claims.csv"] = claims_frame(report.claims).to_csv(index=False).encode()
    files.update({f"figures/{name}.png": data for name, data in png.items()})
    if report.provenance is not None:
        text = json.dumps(report.provenance.to_dict(), indent=2) + "\n"
        files["provenance.json"] = text.encode("utf-8")
    files["index.html"] = render_html(report, png, sources).encode("utf-8")
    return files


def build_report(
    experiment_dirs: Sequence[Path],
    out_dir: Path,
    settings: ReportConfig | None = None,
    sensitivity: SensitivityResult | None = None,
    iac_dir: Path | None = None,
) -> Path:
    """Load the experiment folders, compute everything, write the report; return the HTML path.

    Writes ``out_dir/index.html``, ``out_dir/tables/*.csv`` (including ``claims.csv``),
    ``out_dir/figures/*.png`` and ``out_dir/provenance.json`` (what made the report). Files
    are first written to a temporary folder beside ``out_dir`` and moved in at the end, so a
    failure leaves an earlier report intact. ``iac_dir`` (a folder of ``latentim
    iac-compare`` or ``iac-readings``) adds Chapter 5.
    """
    settings = settings or ReportConfig()
    out_dir = check_output_path(out_dir)
    refuse_other_outputs(out_dir, "report")
    with contextlib.ExitStack() as reading:  # an explore into them meanwhile is refused
        for folder in [*experiment_dirs, *([iac_dir] if iac_dir is not None else [])]:
            reading.enter_context(reader_lock(folder, str(folder)))
        report = compute_report(
            load_experiments([Path(p) for p in experiment_dirs]),
            settings,
            iac_dir=None if iac_dir is None else Path(iac_dir),
            sensitivity=sensitivity,
        )
    files = render_files(report, [str(p) for p in experiment_dirs], settings.dpi)
    install_files(out_dir, "report", files)
    return out_dir / "index.html"


def install_files(out_dir: Path, owner: str, files: dict[str, bytes]) -> None:
    """Write ``files`` ({relative path: bytes}) into ``out_dir`` as ``owner``'s, all at once.

    They are written to a staging folder beside ``out_dir`` and moved in at the end, so a
    failure leaves the earlier files intact; only the files ``owner`` wrote before are
    replaced or removed, a user's file in the folder stays, and one in the way is refused.
    """
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    with writer_lock(out_dir, f"--out {out_dir}"):
        remove_stale_staging(out_dir)
        owned = OwnedFiles(out_dir, owner)
        with staged_folder(out_dir, install=False) as tmp:
            for rel, data in files.items():
                (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                (tmp / rel).write_bytes(data)
            owned.install(tmp, sorted(files))
