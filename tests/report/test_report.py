"""The HTML report and ``latentim report``: whatever grids are present, files, verdicts, errors."""

from __future__ import annotations

import pandas as pd
import pytest

from latentim.cli import main
from latentim.config.report import ReportConfig
from latentim.errors import DataError
from latentim.report import build_report, compute_report
from latentim.report.records import load_experiment


@pytest.fixture(scope="module")
def full_report(all_grids, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "rep"
    return build_report(all_grids, out, ReportConfig(dpi=60))


def test_full_report_has_every_section_figure_and_table(full_report):
    text = full_report.read_text()
    for anchor in ("summary", "sec8_2", "sec8_3", "table8_1", "table8_2", "sec8_4_3", "regions"):
        assert f'id="{anchor}"' in text
    assert text.count("data:image/png;base64,") == 6
    out = full_report.parent
    figures = {p.stem for p in (out / "figures").glob("*.png")}
    assert figures == {"fig8_2a", "fig8_2b", "fig8_3", "fig8_4", "fig8_5", "strategies"}
    for name in ("table8_1", "table8_2", "strategies_mann_whitney", "fig8_2b_significance",
                 "fig8_4_point_orderings", "region_purity", "claims"):  # fmt: skip
        assert (out / "tables" / f"{name}.csv").is_file()
    claims = pd.read_csv(out / "tables" / "claims.csv")
    assert "missing" not in set(claims["verdict"])
    # the synthetic runs plant the thesis's answers
    order = claims[claims["claim"].str.startswith("Developmental order")].iloc[0]
    assert order["verdict"] == "reproduced"
    assert order["ours"].startswith("l_pinch, l_power, n_pinch, n_push, n_power")
    t81 = claims[claims["where"].str.startswith("Table 8.1")]
    assert len(t81) == 4 and set(t81["verdict"]) == {"reproduced"}
    assert "4.281" in text and "17.986" in text and "0.007121" in text


def test_subset_of_grids_renders_and_names_what_is_missing(make_experiment, tmp_path):
    path = build_report([make_experiment("strategies", n_runs=4, steps=31)], tmp_path / "r")
    text = path.read_text()
    assert 'id="sec8_4_3"' in text and 'id="sec8_2"' not in text
    claims = pd.read_csv(tmp_path / "r" / "tables" / "claims.csv")
    assert set(claims.loc[claims["verdict"] == "missing", "claim"]) == {
        "grid fig8_2 was not run",
        "grid table8_1 was not run",
        "grid table8_2 was not run",
    }
    assert "Not in these experiment folders" in text


def test_verdict_flips_when_latent_is_not_best(make_experiment):
    exp = load_experiment(make_experiment("fig8_2", n_runs=4, steps=31))
    swap = {"latent": "effect", "effect": "latent"}
    exp.runs["method"] = exp.runs["method"].map(lambda m: swap.get(m, m))
    rep = compute_report(exp)
    best = next(c for c in rep.claims if c.claim.startswith("LatentIM gives the lowest"))
    assert best.verdict == "differs"
    sig = next(c for c in rep.claims if c.where == "Fig. 8.2(b)")
    assert sig.verdict == "differs"
    assert sig.ours.startswith("no: EffectIM is the lower one")
    assert "&lt;" not in sig.ours  # claims are plain text; the HTML writer escapes


def test_failed_report_keeps_the_previous_one(make_experiment, tmp_path):
    folder = make_experiment("fig8_2", n_runs=3, steps=21)
    out = tmp_path / "r"
    first = build_report([folder], out, ReportConfig(dpi=50)).read_text()
    probes = pd.read_parquet(folder / "probes.parquet")
    probes.loc[0, "n_points"] = float("nan")
    probes.to_parquet(folder / "probes.parquet")
    with pytest.raises(DataError, match="n_points"):
        build_report([folder], out)
    assert (out / "index.html").read_text() == first
    assert (out / "figures" / "fig8_2a.png").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".r.")]


def test_cli_exit_codes(make_experiment, tmp_path, capsys):
    folder = make_experiment("table8_2", n_runs=3, steps=21)
    with pytest.raises(SystemExit) as ok:
        main(["report", str(folder), "--out", str(tmp_path / "r"), "--dpi", "50"])
    assert ok.value.code in (0, None)
    assert (tmp_path / "r" / "index.html").is_file()
    with pytest.raises(SystemExit) as missing:
        main(["report", str(tmp_path / "nope"), "--out", str(tmp_path / "r2")])
    assert missing.value.code == 1
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as bad:
        main(["report", str(folder), "--out", str(tmp_path / "r3"), "--smoothing-mode", "ahead"])
    assert bad.value.code == 2
    err = capsys.readouterr().err
    assert "--smoothing-mode = 'ahead': choose centred or trailing" in err
    assert len(err.strip().splitlines()) == 1


def test_one_run_per_method_is_untestable_not_differs(make_experiment):
    exp = load_experiment(make_experiment("table8_1", n_runs=1, steps=11))
    rep = compute_report(exp)
    table = [c for c in rep.claims if c.where.startswith("Table 8.1")]
    assert len(table) == 4 and {c.verdict for c in table} == {"untestable"}


def test_undefined_lp_makes_section_8_3_untestable(make_experiment):
    exp = load_experiment(make_experiment("fig8_2", n_runs=3, steps=21))
    exp.steps["lp"] = float("nan")
    rep = compute_report(exp)
    sec83 = [c for c in rep.claims if c.where == "Sec. 8.3"]
    assert len(sec83) == 2 and {c.verdict for c in sec83} == {"untestable"}
