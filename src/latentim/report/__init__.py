"""The report: every figure, table and claim of Chapters 5 and 8, as HTML + CSV + PNG."""

from latentim.report.build import build_report, render_files
from latentim.report.compute import Chapter8Report, compute_report
from latentim.report.page import render_html

__all__ = ["Chapter8Report", "build_report", "compute_report", "render_files", "render_html"]
