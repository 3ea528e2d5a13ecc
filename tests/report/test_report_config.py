"""The report's settings are the config's ``report:`` section: defaults, checks, CLI, use."""

from __future__ import annotations

import pandas as pd
import pytest

from latentim.cli import main
from latentim.cli.report import report_settings
from latentim.config import ConfigError, LatentIMConfig, load_config, load_config_dict
from latentim.config.report import ReportConfig
from latentim.report import compute_report, render_files
from latentim.report.content import SectionContent
from latentim.report.records import load_experiment
from latentim.report.sections import SECTIONS
from latentim.report.thesis import chapter8 as thesis_values
from latentim.smoothing import THESIS_WINDOW


def test_defaults_are_the_thesis_values_and_survive_a_dump() -> None:
    report = LatentIMConfig().report
    assert report.smoothing_window == THESIS_WINDOW
    assert report.kruskal_interval == thesis_values.KRUSKAL_INTERVAL
    assert report.fig8_2b_alpha == thesis_values.FIG8_2B_ALPHA
    assert load_config("demo").report == report  # the bundled configs keep the defaults
    dumped = LatentIMConfig().model_dump(mode="json")
    assert load_config_dict(dumped).report == report


@pytest.mark.parametrize(
    ("values", "named"),
    [
        ({"kruskal_from": 50, "kruskal_to": 10}, "report.kruskal_to"),
        ({"levene_alpha": 1.0}, "report.levene_alpha"),
        ({"point_alpha": float("nan")}, "report.point_alpha"),
        ({"smoothing_mode": "ahead"}, "report.smoothing_mode"),
        ({"dpi": 12}, "report.dpi"),
        ({"smoothing_window": True}, "report.smoothing_window"),
    ],
)
def test_a_bad_value_is_one_line_naming_the_field(values, named) -> None:
    with pytest.raises(ConfigError, match=named) as refused:
        load_config_dict({"report": values})
    assert "\n" not in str(refused.value)


def test_flags_override_the_config_section() -> None:
    def settings(overrides: list[str], **flags: int | None) -> ReportConfig:
        given = {k: flags.get(k) for k in ("kruskal_from", "kruskal_to", "dpi")}
        return report_settings("report", "thesis", overrides, None, None, **given)

    assert settings([]) == ReportConfig()
    assert settings(["report.kruskal_to=20"]).kruskal_interval == (0, 20)
    assert settings(["report.kruskal_to=20"], kruskal_from=10).kruskal_interval == (10, 20)
    assert settings(["report.kruskal_to=20"], kruskal_to=30).kruskal_interval == (0, 30)
    assert settings(["report.dpi=60"], dpi=70).dpi == 70
    with pytest.raises(ConfigError, match=r"report options: kruskal_to = 5: .*kruskal_from"):
        settings([], kruskal_from=10, kruskal_to=5)


def test_set_reaches_the_report(make_experiment, tmp_path, capsys) -> None:
    folder = make_experiment("fig8_2", n_runs=2, steps=41)
    args = ["report", str(folder), "--dpi", "50", "-q", "--set", "report.kruskal_to=20"]
    with pytest.raises(SystemExit) as done:
        main([*args, "--out", str(tmp_path / "r")])
    assert done.value.code in (0, None), capsys.readouterr().err
    kruskal = pd.read_csv(tmp_path / "r" / "tables" / "fig8_4_kruskal.csv")
    assert set(kruskal["interval"]) == {"[0, 20]"}
    with pytest.raises(SystemExit) as bad:
        main([*args, "--set", "report.dpi=5", "--out", str(tmp_path / "x")])
    assert bad.value.code == 2
    assert "report.dpi = 5" in capsys.readouterr().err


def test_levene_alpha_decides_the_post_hoc_test_of_fig8_2b(make_experiment) -> None:
    exp = load_experiment(make_experiment("fig8_2", n_runs=4, steps=31))
    tests = {
        alpha: set(
            compute_report(exp, ReportConfig(levene_alpha=alpha)).tables["fig8_2b_significance"][
                "test"
            ]
        )
        for alpha in (1e-12, 0.999999)
    }
    assert tests[1e-12] == {"tukey"}  # no Levene p is that small: Tukey everywhere
    assert "games-howell" in tests[0.999999]


def test_compute_gives_data_and_render_gives_the_files(make_experiment) -> None:
    report = compute_report(load_experiment(make_experiment("table8_2", n_runs=3, steps=21)))
    for section in report.sections:
        assert isinstance(section.content, SectionContent)
        assert section.section in SECTIONS  # drawn by its own render
        assert isinstance(section.section.render(section.content, {}), str)
    files = render_files(report, ["EXP"], dpi=50)
    assert {"index.html", "tables/claims.csv", "tables/table8_2.csv"} <= set(files)
    assert not any(name.startswith("figures/") for name in files)  # Table 8.2 draws none
    assert files["index.html"].decode().count('id="table8_2"') == 1
