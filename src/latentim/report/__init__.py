"""The report: every figure, table and claim of Chapters 5 and 8, as HTML + CSV + PNG.

``records`` reads the experiment folders; ``section`` is the one interface of a section
and ``sections`` the sections in page order (``SECTIONS``, ``register_section``);
``compute`` runs those that apply (:func:`compute_report`), ``page`` draws the page,
``header`` stamps what made it and ``build`` writes the folder (:func:`build_report`).
``sensitivity`` computes the claims across variants and writes them alone
(:func:`build_sensitivity`); in a report they are a section like the others.

Usage (writes ``report/index.html``)::

    build_report([Path("exp/fig8_2"), Path("exp/table8_1")], Path("report"))
"""

from latentim.report.build import build_report, render_files
from latentim.report.compute import Chapter8Report, compute_report
from latentim.report.page import render_html
from latentim.report.sensitivity import build_sensitivity, compute_sensitivity, load_variants

__all__ = [
    "Chapter8Report",
    "build_report",
    "build_sensitivity",
    "compute_report",
    "compute_sensitivity",
    "load_variants",
    "render_files",
    "render_html",
]
