"""The Chapter 5 section inside the HTML report: `build_report(..., iac_dir)` and `--iac`."""

from __future__ import annotations

import pandas as pd
import pytest

from latentim.cli import main
from latentim.config import load_config_dict
from latentim.config.report import ReportConfig
from latentim.iac.experiment import compare_methods
from latentim.report import build_report

TINY = {
    "iac": {
        "n_iterations": 160,
        "split_threshold": 80,
        "training_sizes": [80, 160],
        "n_test_sets": 2,
        "test_set_size": 100,
    }
}


@pytest.fixture(scope="module")
def iac_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("iac")
    compare_methods(load_config_dict(TINY), n_seeds=2, out_dir=out, progress=False)
    return out


def test_report_gets_a_chapter5_section_and_its_tables(make_experiment, iac_folder, tmp_path):
    folder = make_experiment("strategies", n_runs=3, steps=21)
    path = build_report([folder], tmp_path / "r", ReportConfig(dpi=50), iac_dir=iac_folder)
    text = path.read_text()
    assert 'id="ch5"' in text and 'href="#ch5">Chapter 5<' in text
    assert text.index('id="ch5"') < text.index('id="sec8_4_3"')  # chapters in order
    claims = pd.read_csv(tmp_path / "r" / "tables" / "ch5_claims.csv")
    assert len(claims) > 5
    assert set(claims["verdict"]) <= {"reproduced", "differs", "untestable", "missing"}
    for verdict in claims["verdict"]:
        assert f'<span class="badge {verdict}">' in text
    # Chapter 8's claims table is untouched by Chapter 5's
    ch8 = pd.read_csv(tmp_path / "r" / "tables" / "claims.csv")
    assert not ch8["where"].str.startswith("Sec. 5").any()
    assert (tmp_path / "r" / "tables" / "ch5_test_error.csv").is_file()


def test_cli_report_with_iac(make_experiment, iac_folder, tmp_path, capsys):
    folder = make_experiment("strategies", n_runs=3, steps=21)
    args = ["report", str(folder), "--out", str(tmp_path / "r"), "--dpi", "50"]
    with pytest.raises(SystemExit) as ok:
        main([*args, "--iac", str(iac_folder)])
    assert ok.value.code in (0, None)
    assert 'id="ch5"' in (tmp_path / "r" / "index.html").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit) as ex:
        main([*args, "--iac", str(tmp_path / "nothing")])
    assert ex.value.code == 1
    err = capsys.readouterr().err.strip()
    assert "no summary.json or readings.json" in err and "\n" not in err


def test_pipeline_passes_its_iac_folder_to_the_report(tmp_path):
    from latentim.pipeline import PipelinePlan, run_pipeline

    from .conftest import write_experiment

    out = tmp_path / "demo"
    write_experiment(out / "experiments", "strategies", n_runs=3, steps=21)
    plan = PipelinePlan(
        out, stages=("iac", "report"), grids=("strategies",), iac_seeds=2, progress=False
    )
    products = run_pipeline(load_config_dict(TINY), plan)
    text = products["report"].read_text()
    assert 'id="ch5"' in text and 'id="sec8_4_3"' in text
