"""The Chapter 8 report: every figure, table and test, as HTML + CSV + PNG in one folder.

One module per section, each with ``compute`` (records in, a dataclass of tables, figures
and claims out) and ``render`` (that dataclass and the rendered figures in, HTML out):

* ``regions`` (Section 8.1), ``fig8_2`` (Section 8.2), ``developmental_order`` (8.3),
  ``table8_1`` (Table 8.1, Figure 8.5, 8.4.1), ``table8_2``, ``strategies`` (8.4.3) and
  ``custom_grid`` (any other grid);
* ``compute`` runs them (:func:`compute_report`), ``page`` assembles the page,
  ``provenance`` stamps what made it, ``build`` writes the folder (:func:`build_report`).

Usage (writes ``report/index.html``)::

    build_report([Path("exp/fig8_2"), Path("exp/table8_1")], Path("report"))
"""

from latentim.analysis.report.build import build_report, render_files
from latentim.analysis.report.compute import Chapter8Report, compute_report
from latentim.analysis.report.page import render_html

__all__ = ["Chapter8Report", "build_report", "compute_report", "render_files", "render_html"]
