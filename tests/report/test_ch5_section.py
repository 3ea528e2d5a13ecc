"""Chapter 5's report section: built from a small IAC folder, every claim with a verdict."""

from __future__ import annotations

import ast
import copy
import json
import re
from pathlib import Path

import pytest

from latentim.config import load_config_dict
from latentim.errors import DataError
from latentim.iac.experiment import compare_methods, compare_readings
from latentim.report.chapter5 import (
    ANCHOR,
    chapter5_claims,
    load_chapter5,
)
from latentim.report.sections.chapter5 import standalone_html

TINY = {
    "iac": {
        "n_iterations": 240,
        "split_threshold": 80,
        "training_sizes": [80, 160, 240],
        "n_test_sets": 2,
        "test_set_size": 100,
    }
}
VERDICTS = {"reproduced", "differs", "untestable", "missing"}


@pytest.fixture(scope="module")
def iac_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("iac")
    compare_methods(load_config_dict(TINY), n_seeds=4, out_dir=out, progress=False)
    return out


def test_section_shows_every_claim_with_a_verdict_and_the_figures(iac_folder) -> None:
    html = standalone_html(iac_folder, dpi=40)
    assert html.startswith(f'<section id="{ANCHOR}">')
    claims = chapter5_claims(load_chapter5(iac_folder).summary)
    # 1000-analogue + one per later size, f cuts (2), border, V never f, V after 10000,
    # A3 error, V mixes A3, frequency preference
    assert len(claims) == 3 + 2 + 1 + 2 + 3
    for c in claims:
        assert c.verdict in VERDICTS
        assert c.thesis and c.ours
    claims_body = html.split("<tbody>")[1].split("</tbody>")[0]  # the first table
    rows = re.findall(r"<tr>(.*?)</tr>", claims_body)
    assert len(rows) == len(claims)
    for row, c in zip(rows, claims, strict=True):
        assert f'<span class="badge {c.verdict}">{c.verdict}</span>' in row
        assert c.claim.replace("'", "&#x27;") in row
    # Figures 5.2 (two trees per method), 5.3, 5.4, 5.5, all embedded
    assert html.count("data:image/png;base64,") == 4 + 3
    for n in ("5.2", "5.3", "5.4", "5.5"):
        assert f"Figure {n}" in html
    # the parameters the thesis states beside ours, the playground's from the config
    assert (
        '<td class="l">f bands (reverse below, keep from)</td><td class="l">0.33, 0.66</td>' in html
    )
    assert "in the 8×8 playground" in html
    # the identical runs before the first split are recognised; 10000 iterations cannot be
    first = claims[0]
    assert first.claim.startswith("No difference") and first.verdict == "reproduced"
    later = next(c for c in claims if "10000 iterations" in c.claim)
    assert later.verdict == "untestable"


def _summary(iac_folder):
    return json.loads((iac_folder / "summary.json").read_text())


def test_verdicts_follow_the_numbers(iac_folder) -> None:
    s = copy.deepcopy(_summary(iac_folder))
    s["trees"]["v"]["share_of_trees_cutting_on_f"] = 0.25
    s["trees"]["pe"]["f_cut_values"] = [0.34, 0.65, 0.9]
    for row in s["test_error"][1:]:
        row["mann_whitney"]["p_pe_less"] = 0.01
    by_claim = {c.claim: c for c in chapter5_claims(s)}
    assert by_claim["V-IAC never cuts on f"].verdict == "differs"
    assert by_claim["V-IAC never cuts on f"].ours.startswith("1 of 4")
    at = by_claim["PE-IAC cuts f where it changes the dynamics (0.33, 0.66)"]
    assert at.verdict == "reproduced" and at.ours.startswith("2 of 3")
    assert by_claim["PE-IAC's test error below V-IAC's at 240 exemplars"].verdict == "reproduced"
    # two seeds per method cannot reach p < 0.05 (smallest exact p = 1/6): untestable
    s["n_seeds"] = {"pe": 2, "v": 2}
    by_claim = {c.claim: c for c in chapter5_claims(s)}
    assert by_claim["PE-IAC's test error below V-IAC's at 240 exemplars"].verdict == "untestable"


def test_border_claim_needs_a_root_x_cut_then_a_y_cut(iac_folder) -> None:
    s = copy.deepcopy(_summary(iac_folder))

    def border_claim():
        return next(c for c in chapter5_claims(s) if c.where == "Sec. 5.4.1, Fig. 5.2(b)")

    for other in s["trees"]["pe"]["per_seed"]:
        other["root_cut"] = {"dim": "y", "value": 0.8}
        other["root_children_cuts"] = [None, None]
    seed = s["trees"]["pe"]["per_seed"][0]
    seed["root_cut"] = {"dim": "x", "value": 0.805}  # Fig. 5.2(b)
    seed["root_children_cuts"] = [None, {"dim": "y", "value": 1.147}]
    claim = border_claim()
    assert claim.verdict == "reproduced"
    assert "in 1 of 4" in claim.ours and "y = 1 in 1 " in claim.ours
    # a y cut in the x-below child (inside A2) is not the A1/A3 border
    seed["root_children_cuts"] = [{"dim": "y", "value": 1.147}, {"dim": "f", "value": 0.64}]
    assert border_claim().verdict == "differs"
    # a root cut on x far from the border does not count (tolerance 8 / 11 / 2 = 0.36)
    seed["root_cut"] = {"dim": "x", "value": 1.4}
    seed["root_children_cuts"] = [None, {"dim": "y", "value": 1.147}]
    claim = border_claim()
    assert claim.verdict == "differs" and "in 0 of 4" in claim.ours


def test_one_method_only_marks_the_comparisons_missing(tmp_path) -> None:
    from latentim.iac.experiment import run_methods, write_outputs

    cfg = load_config_dict(TINY)
    write_outputs(cfg, run_methods(cfg, ["pe"], 2, tmp_path, progress=False), tmp_path)
    claims = chapter5_claims(load_chapter5(tmp_path).summary)
    assert {c.verdict for c in claims if "V-IAC" in c.claim} == {"missing"}
    assert "PE-IAC's trees cut on f" in {c.claim for c in claims}


def test_readings_folder_shows_the_readings_side_by_side(tmp_path) -> None:
    out = tmp_path / "readings"
    compare_readings(load_config_dict(TINY), 2, out, progress=False)
    ch5 = load_chapter5(out)
    assert ch5.summary["config"]["pe_aggregate"] == "min_child_mean"  # the configured one
    html = standalone_html(out, dpi=40)
    assert "The three readings" in html
    for name in ("min_child_mean", "min_child", "sum_children"):
        assert f'<td class="l">{name}</td>' in html
    # the per-reading verdict matrix: one badge per claim and reading
    matrix = html.split("Verdicts under each reading")[1]
    n_claims = len(chapter5_claims(ch5.summary))
    assert matrix.count('<span class="badge') == 3 * n_claims
    assert html.count("data:image/png;base64,") == 4 + 3 + 1  # + the readings figure
    table = json.loads((out / "readings.json").read_text())
    assert [r["reading"] for r in table["readings"]] == [
        "min_child_mean",
        "min_child",
        "sum_children",
    ]
    # V-IAC does not depend on the reading
    v = [[row["v"]["mean"] for row in r["test_error"]] for r in table["readings"]]
    assert v[0] == v[1] == v[2]


def test_folder_without_results_is_one_clear_error(tmp_path) -> None:
    with pytest.raises(DataError, match=r"no summary\.json or readings\.json"):
        load_chapter5(tmp_path)
    (tmp_path / "summary.json").write_text(json.dumps({"n_seeds": {}, "trees": {"pe": {}}}))
    with pytest.raises(DataError, match="older latentim"):
        load_chapter5(tmp_path)


def test_chapter5_section_needs_nothing_of_chapter8() -> None:
    """Chapter 5 comes before Chapter 8 in the data flow: its section and its reading of the
    IAC folder import none of Chapter 8's modules (records, tables, figures, values)."""
    chapter8 = (
        "latentim.report.records",
        "latentim.report.ch8_",
        "latentim.report.thesis.chapter8",
    )
    src = Path(__file__).resolve().parents[2] / "src" / "latentim" / "report"
    for path in (src / "chapter5.py", src / "ch5_figures.py", src / "sections" / "chapter5.py"):
        imported = [
            node.module or ""
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.ImportFrom)
        ]
        assert imported, path
        assert not [m for m in imported if m.startswith(chapter8)], path
