"""What a report holds before anything is drawn or written: claims, tables, figures, sections.

A section's *content* is the data it computed (a dataclass deriving from
:class:`SectionContent`): the tables it writes as CSV, the figures it draws, and whatever
else its renderer shows. Rendering (HTML, PNG, CSV) is a separate step that reads these.

>>> report = Report()
>>> report.add("intro", "Introduction", SectionContent(tables={"t": pd.DataFrame({"x": [1]})}))
>>> [section.anchor for section in report.sections], list(report.tables)
(['intro'], ['t'])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd
from matplotlib.figure import Figure

from latentim.report.claims import Claim


@dataclass(kw_only=True)
class SectionContent:
    """What one section computed: the tables (``tables/NAME.csv``) and figures it adds."""

    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)


@dataclass(frozen=True)
class Section:
    """One section of the page: its anchor (for the navigation bar), title and content."""

    anchor: str
    title: str
    content: SectionContent


@dataclass
class Report:
    """Everything a report shows, before any file is written.

    ``claims`` are the claims of the page's summary (``tables/claims.csv``); a section
    may judge claims of its own in its content (Chapter 5 does).
    """

    claims: list[Claim] = field(default_factory=list)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)
    sections: list[Section] = field(default_factory=list)

    def add(self, anchor: str, title: str, content: SectionContent, first: bool = False) -> None:
        """Add a section and its tables and figures (``first``: before every other section)."""
        self.tables.update(content.tables)
        self.figures.update(content.figures)
        section = Section(anchor, title, content)
        if first:
            self.sections.insert(0, section)
        else:
            self.sections.append(section)
