"""latentim_run_counts: a latentim plug-in that adds one section to the report.

The section counts the runs behind every number of the page, per grid and method, and
shows the table (``tables/run_counts.csv``) after the report's own sections.
"""

from collections.abc import Mapping

from latentim.report.content import SectionContent
from latentim.report.html import esc, table_html
from latentim.report.section import ReportContext
from latentim.report.sections import register_section


class RunCounts:
    anchor = "run_counts"
    title = "Runs per grid and method"

    def applies(self, context: ReportContext) -> bool:
        return not context.experiment.runs.empty

    def compute(self, context: ReportContext) -> SectionContent:
        runs = context.experiment.runs
        counts = runs.groupby(["grid", "method"]).size().reset_index(name="runs")
        return SectionContent(tables={"run_counts": counts})

    def render(self, content: SectionContent, png: Mapping[str, bytes]) -> str:
        total = int(content.tables["run_counts"]["runs"].sum())
        # strings from the runs (grid and method names) are escaped: esc, table_html
        return f"<p>{esc(total)} runs in all.</p>" + table_html(content.tables["run_counts"])


register_section(RunCounts())
