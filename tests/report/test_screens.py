"""The page's layer for people: a plug-in report without "grids missing", a line per
condition in another grid's figure, headers for people over unchanged CSV columns, the
summary's sentence on Fig. 8.2(b), the title and cards of a Chapter 8-only page."""

from __future__ import annotations

import dataclasses

import pandas as pd

from latentim.report import compute_report
from latentim.report.build import render_files
from latentim.report.page import summary_html, verdict_cards
from latentim.report.records import load_experiment


def _as_other_grid(folder, name: str = "mine"):
    """The strategies grid's records under a grid name that is none of the thesis's."""
    exp = load_experiment(folder)
    return dataclasses.replace(exp, runs=exp.runs.assign(grid=name))


def test_a_report_of_other_grids_only_misses_no_thesis_grid(make_experiment):
    rep = compute_report(_as_other_grid(make_experiment("strategies", n_runs=3, steps=31)))
    assert rep.missing == [] and all(c.verdict != "missing" for c in rep.claims)
    assert "grids missing" not in summary_html(rep)
    # a rerun of some thesis grids still lists the others
    rerun = compute_report(load_experiment(make_experiment("strategies", n_runs=3, steps=31)))
    assert len(rerun.missing) == 3 and "3</b>grids missing" in verdict_cards(rerun)


def test_other_grids_draw_one_line_per_strategy(make_experiment):
    rep = compute_report(_as_other_grid(make_experiment("strategies", n_runs=3, steps=31)))
    labels = [t.get_text() for t in rep.figures["mine"].axes[0].get_legend().get_texts()]
    assert labels == ["LatentIM, fc (N=3)", "LatentIM, ime (N=3)", "LatentIM, sgs (N=3)"]
    assert set(rep.tables["mine_wmse_over_steps"]["condition"]) == {
        "LatentIM, fc", "LatentIM, ime", "LatentIM, sgs",
    }  # fmt: skip


def test_headers_are_for_people_and_the_csv_keeps_its_columns(make_experiment):
    rep = compute_report(load_experiment(make_experiment("strategies", n_runs=3, steps=31)))
    files = render_files(rep, ["exp"], dpi=40)
    html = files["index.html"].decode()
    csv = pd.read_csv(pd.io.common.BytesIO(files["tables/strategies_mann_whitney.csv"]))
    assert "p_less" in csv.columns and "min_p_less" in csv.columns  # the bytes scripts read
    assert '<th class="">p (a &lt; b)</th>' in html and ">p_less<" not in html
    # a figure opens at full size: its PNG, beside the page
    assert 'href="figures/strategies.png"' in html and "figures/strategies.png" in files


def test_the_fig8_2b_sentence_reads_when_no_step_is_significant(make_experiment):
    from latentim.report.sections import fig8_2

    rep = compute_report(load_experiment(make_experiment("fig8_2", n_runs=3, steps=31)))
    part = next(p for p in rep.sections if p.anchor == "sec8_2")
    content = dataclasses.replace(part.content, first_significant=None)
    html = fig8_2.render(content, {"fig8_2b": b"png"})
    assert "at no step to the end" not in html
    assert "There is no step from which LatentIM is significantly better than EffectIM" in html
    html = fig8_2.render(dataclasses.replace(content, first_significant=20), {"fig8_2b": b"x"})
    assert "significantly better than EffectIM (p &lt; 0.001) from step 20 to the end" in html


def test_a_chapter8_page_is_titled_chapter8_and_its_cards_count_chapter8(make_experiment):
    rep = compute_report(load_experiment(make_experiment("strategies", n_runs=2, steps=31)))
    html = render_files(rep, ["exp"], dpi=40)["index.html"].decode()
    assert "<title>LatentIM — Chapter 8, rerun</title>" in html
    assert "Ch. 5" not in verdict_cards(rep)
    indicative = sum(c.verdict == "indicative" for c in rep.claims)
    assert indicative == 6 and f"<b>{indicative}</b>claims indicative" in verdict_cards(rep)
