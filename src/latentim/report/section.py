"""The one interface of a report section, and what every section computes from.

A section says where it goes on the page (``anchor``, ``title``), whether the runs hold
what it needs (``applies``), what it computes from them (``compute``: tables, figures,
claims; no file, no HTML) and how it draws that (``render``: HTML, given the rendered
figures). The page is the sections of :data:`latentim.report.sections.SECTIONS` that
apply, in that order; a plug-in adds one with
:func:`latentim.report.sections.register_section` (docs/plugins.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import pandas as pd

from latentim.config.report import ReportConfig
from latentim.report.content import SectionContent
from latentim.report.records import Experiment

if TYPE_CHECKING:
    from latentim.report.sensitivity import SensitivityResult

C = TypeVar("C", bound=SectionContent)


@dataclass(frozen=True)
class ReportContext:
    """What the sections compute from: the runs, their weighted MSE and the settings.

    ``wmse`` is one row per run and probe step (``weighted_probe_errors`` with the run's
    method, strategy, epsilon, n_regions and grid); ``iac_dir`` is a Chapter 5 folder
    (``latentim iac-compare`` or ``iac-readings``) and ``sensitivity`` the variants'
    results, each when given.
    """

    experiment: Experiment
    wmse: pd.DataFrame
    settings: ReportConfig
    iac_dir: Path | None = None
    sensitivity: SensitivityResult | None = None


class Section(Protocol[C]):
    """One section of the report page."""

    anchor: str  # the HTML id and the navigation bar's link; a safe name
    title: str

    def applies(self, context: ReportContext) -> bool:
        """Whether the runs hold what this section needs (it is left out otherwise)."""
        ...

    def compute(self, context: ReportContext) -> C:
        """The section's content: its tables (``tables/NAME.csv``), figures and claims."""
        ...

    def render(self, content: C, png: Mapping[str, bytes]) -> str:
        """The section's inner HTML; ``png`` holds the report's figures, rendered, by name.

        Every string that comes from the runs or the user goes through
        :func:`latentim.report.html.esc` (or ``figure_html`` / ``table_html``).
        """
        ...


AnySection = Section[Any]
