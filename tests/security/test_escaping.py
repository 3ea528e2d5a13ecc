"""One escaping rule for every page and document (issue 17, class 3): HTML in any string a
user controls (folder paths, variant descriptions, captions, table cells, claims) is
shown as text, never run."""

from __future__ import annotations

import html

import pandas as pd
import yaml
from tests.robustness.conftest import run_cli
from tests.security.conftest import PAYLOAD, write_experiment

from latentim.report.claims import Claim
from latentim.report.html import claims_table, figure_html, page, section, table_html

RAW = "<img src=x onerror=alert(1)>"


def _assert_escaped(text: str) -> None:
    assert RAW not in text and "<img src=x" not in text
    assert html.escape(RAW) in text  # shown, as text


def test_html_helpers_escape_every_text_argument():
    df = pd.DataFrame({PAYLOAD: [PAYLOAD], "n": [1]})
    for text in (
        figure_html(b"png", PAYLOAD, alt=PAYLOAD),
        table_html(df, left=[PAYLOAD], headers={"n": PAYLOAD}),
        claims_table([Claim(PAYLOAD, PAYLOAD, PAYLOAD, PAYLOAD, PAYLOAD)]),
        section(PAYLOAD, PAYLOAD, ""),
        page(PAYLOAD, PAYLOAD, [(PAYLOAD, PAYLOAD)], "", ""),
    ):
        _assert_escaped(text)
        assert '"\'&"' not in text  # the quote characters come back as entities


def test_the_report_escapes_its_folder_paths(tmp_path):
    exp = write_experiment(tmp_path / PAYLOAD, "fig8_2", n_runs=2, steps=11)
    out = tmp_path / "report"
    result = run_cli(["report", exp, "--out", out, "--dpi", "50"])
    assert result.code == 0, result.err
    _assert_escaped((out / "index.html").read_text())


def test_sensitivity_escapes_variant_descriptions_in_html_and_markdown(tmp_path):
    from tests.report.test_sensitivity import _variant

    entries = []
    for seed, name in enumerate(("base", "swapped")):
        _variant(tmp_path, name, seed)
        paths = {"models": f"{name}/models", "experiments": f"{name}/experiments"}
        entries.append({"name": name, "description": f"{PAYLOAD} | {name}", **paths})
    variants = tmp_path / "variants.yaml"
    variants.write_text(yaml.safe_dump(entries))
    out = tmp_path / "sens"
    result = run_cli(["sensitivity", "--variants", variants, "--out", out, "--dpi", "50"])
    assert result.code == 0, result.err
    _assert_escaped((out / "index.html").read_text())
    markdown = (out / "sensitivity.md").read_text()
    _assert_escaped(markdown)
    assert "\\| base" in markdown  # a '|' in a description does not split the table row


def test_figure_captions_with_names_are_escaped(tmp_path):
    from latentim.report.sections import custom_grids as custom_grid

    section_ = custom_grid.CustomGrid(tables={}, figures={}, grid=PAYLOAD, last_step=pd.DataFrame())
    _assert_escaped(custom_grid.render(section_, {PAYLOAD: b"png"}))
