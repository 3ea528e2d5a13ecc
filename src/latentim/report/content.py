"""What a report holds before anything is drawn or written: claims, tables, figures, sections.

A section's *content* is the data it computed (a dataclass deriving from
:class:`SectionContent`): the tables it writes as CSV, the figures it draws, and whatever
else its ``render`` shows (:class:`latentim.report.section.Section`). Rendering (HTML,
PNG, CSV) is a separate step that reads these.

>>> from types import SimpleNamespace
>>> intro = SimpleNamespace(anchor="intro", title="Introduction")
>>> report = Report()
>>> report.add(intro, SectionContent(tables={"t": pd.DataFrame({"x": [1]})}))
>>> [part.anchor for part in report.sections], list(report.tables)
(['intro'], ['t'])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import pandas as pd
from matplotlib.figure import Figure

from latentim.report.claims import Claim

if TYPE_CHECKING:
    from latentim.report.section import AnySection


@dataclass(kw_only=True)
class SectionContent:
    """What one section computed: the tables (``tables/NAME.csv``) and figures it adds."""

    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)
    images: dict[str, bytes] = field(default_factory=dict)  # PNGs drawn already (Chapter 5's)

    def summary_claims(self) -> list[Claim]:
        """The claims this section adds to the page's summary (``tables/claims.csv``)."""
        return []

    def counted_claims(self) -> list[Claim]:
        """The claims the summary's verdict cards count: the summary's, and those a section
        judges in its own table (Chapter 5's), which ``claims.csv`` does not hold."""
        return self.summary_claims()


@dataclass(frozen=True)
class ComputedSection:
    """One section of the page, computed: the section (anchor, title, render) and content."""

    section: AnySection
    content: SectionContent

    @property
    def anchor(self) -> str:
        return self.section.anchor

    @property
    def title(self) -> str:
        """The section's title, or the one its content computed from the numbers (a
        ``title`` field that is not empty), for a section titled by what it shows."""
        computed = getattr(self.content, "title", "")
        return computed if isinstance(computed, str) and computed else self.section.title


@dataclass
class Report:
    """Everything a report shows, before any file is written.

    ``claims`` are the claims of the page's summary (``tables/claims.csv``); a section
    may judge claims of its own in its content (Chapter 5 does).
    """

    claims: list[Claim] = field(default_factory=list)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)
    images: dict[str, bytes] = field(default_factory=dict)  # figures/NAME.png, drawn already
    sections: list[ComputedSection] = field(default_factory=list)

    def add(self, section: AnySection, content: SectionContent) -> None:
        """Add a section, its tables, figures and summary claims, after those added before."""
        self.tables.update(content.tables)
        self.figures.update(content.figures)
        self.images.update(content.images)
        self.claims += content.summary_claims()
        self.sections.append(ComputedSection(section, content))
