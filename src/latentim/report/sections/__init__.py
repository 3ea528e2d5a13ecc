"""The report's sections, in page order: :data:`SECTIONS`, and :func:`register_section`.

Each module holds one section (:class:`latentim.report.section.Section`): Chapter 5,
Section 8.1 (``region_contents``), 8.2 (``fig8_2``), the probes that do not read the
effect (``probes``), 8.3 (``developmental_order``),
Table 8.1, Table 8.2, 8.4.3 (``strategy_comparison``), EffectIM's effect spaces
(``effect_spaces``, docs/preregistration.md §4), other teachers (``teachers``,
docs/teachers.md), the grids none of the thesis's
(``custom_grids``) and the claims across variants (``sensitivity``). A section is on the
page when it ``applies`` to the runs; adding one is a module and a line below, or, from a
plug-in, :func:`register_section`.

>>> [section.anchor for section in SECTIONS][:3]
['ch5', 'regions', 'sec8_2']
"""

from __future__ import annotations

from latentim.report.section import AnySection
from latentim.report.sections.chapter5 import Chapter5Section
from latentim.report.sections.custom_grids import CustomGridsSection
from latentim.report.sections.developmental_order import DevelopmentalOrderSection
from latentim.report.sections.effect_spaces import EffectSpacesSection
from latentim.report.sections.fig8_2 import OverallPerformanceSection
from latentim.report.sections.probes import ProbeDecompositionSection
from latentim.report.sections.region_contents import RegionContentsSection
from latentim.report.sections.sensitivity import SensitivitySection
from latentim.report.sections.strategy_comparison import StrategyComparisonSection
from latentim.report.sections.table8_1 import EpsilonEffectSection
from latentim.report.sections.table8_2 import ClusterCountSection
from latentim.report.sections.teachers import TeachersSection

SECTIONS: list[AnySection] = [
    Chapter5Section(),
    RegionContentsSection(),
    OverallPerformanceSection(),
    ProbeDecompositionSection(),
    DevelopmentalOrderSection(),
    EpsilonEffectSection(),
    ClusterCountSection(),
    StrategyComparisonSection(),
    EffectSpacesSection(),
    TeachersSection(),
    CustomGridsSection(),
    SensitivitySection(),
]
_BUILTIN = frozenset(section.anchor for section in SECTIONS)


def register_section(section: AnySection) -> None:
    """Put ``section`` on every report page, after the sections before it (docs/plugins.md).

    Its ``anchor`` is the page's link to it, so it follows the rule of the other names a
    plug-in registers; registering the same anchor again replaces the earlier one, but a
    built-in section's anchor is refused.
    """
    from latentim.config.base import ConfigError
    from latentim.plugins import check_part_name

    anchor = check_part_name("report section", getattr(section, "anchor", None))
    if anchor in _BUILTIN or anchor == "summary":
        raise ConfigError(f"registering a report section: anchor {anchor!r} is the report's own")
    for name in ("title", "applies", "compute", "render"):
        if not hasattr(section, name):
            raise ConfigError(f"registering a report section {anchor!r}: it has no {name!r}")
    SECTIONS[:] = [s for s in SECTIONS if s.anchor != anchor]
    SECTIONS.append(section)


def section_anchors() -> tuple[str, ...]:
    """The anchors of the sections, in page order: the built-in ones, then registered ones."""
    return tuple(section.anchor for section in SECTIONS)
