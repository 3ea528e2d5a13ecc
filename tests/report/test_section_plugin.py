"""A user's own report section, in one file: tests/plugin_example/latentim_run_counts.py,
the example of docs/plugins.md (the first test checks they are the same text)."""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from latentim import plugins
from latentim.cli import main
from latentim.config.base import ConfigError
from latentim.report.sections import SECTIONS, register_section, section_anchors
from latentim.report.sections.fig8_2 import OverallPerformanceSection

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "tests" / "plugin_example"
MODULE = EXAMPLE / "latentim_run_counts.py"
DOCS = REPO / "docs" / "plugins.md"


@pytest.fixture
def sections_restored(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The example importable; the section list and loaded plug-ins as they were after."""
    monkeypatch.syspath_prepend(str(EXAMPLE))
    before, loaded = list(SECTIONS), dict(plugins._loaded)
    yield
    SECTIONS[:] = before
    plugins._loaded.clear()
    plugins._loaded.update(loaded)
    sys.modules.pop("latentim_run_counts", None)


def _report(exp: Path, out: Path, *extra: str) -> None:
    with pytest.raises(SystemExit) as done:
        main(["report", str(exp), "--out", str(out), "--dpi", "50", "-q", *extra])
    assert done.value.code in (0, None)


def test_the_docs_example_is_the_file_these_tests_run() -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), re.S)
    assert MODULE.read_text() in blocks


def test_a_plugin_section_is_on_the_page_and_changes_nothing_else(
    make_experiment, tmp_path: Path, sections_restored: None
) -> None:
    exp = make_experiment("table8_2", n_runs=3, steps=21)
    _report(exp, tmp_path / "plain")
    _report(exp, tmp_path / "with", "--plugin", "latentim_run_counts")
    assert section_anchors()[-1] == "run_counts"
    counts = pd.read_csv(tmp_path / "with" / "tables" / "run_counts.csv")
    assert list(counts.columns) == ["grid", "method", "runs"]
    assert set(counts["grid"]) == {"table8_2"} and (counts["runs"] > 0).all()
    html = (tmp_path / "with" / "index.html").read_text()
    assert 'id="run_counts"' in html and ">Runs per grid and method</a>" in html
    assert f"<p>{counts['runs'].sum()} runs in all.</p>" in html
    for table in (tmp_path / "plain" / "tables").glob("*.csv"):  # the report's own: the same
        assert (tmp_path / "with" / "tables" / table.name).read_bytes() == table.read_bytes()


def test_register_section_refuses_a_bad_or_taken_anchor(sections_restored: None) -> None:
    class Named(OverallPerformanceSection):
        def __init__(self, anchor: object) -> None:
            self.anchor = anchor  # type: ignore[assignment]

    with pytest.raises(ConfigError, match="registering a report section"):
        register_section(Named("../up"))
    with pytest.raises(ConfigError, match="the report's own"):
        register_section(Named("sec8_2"))
    with pytest.raises(ConfigError, match="the report's own"):
        register_section(Named("summary"))
    with pytest.raises(ConfigError, match="no 'render'"):
        register_section(type("NoRender", (), {"anchor": "x", "title": "X", "applies": 1,
                                               "compute": 1})())  # fmt: skip
    assert "../up" not in section_anchors()
