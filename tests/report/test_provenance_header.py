"""The report says what made it: version, commit, config, seed, runs per cell, libraries."""

from __future__ import annotations

import json

import pytest

from latentim import __version__
from latentim.config import LatentIMConfig, load_config
from latentim.report.header import (
    GridScale,
    config_name,
    grid_scales,
    provenance_html,
    report_provenance,
)
from latentim.report.records import load_experiment
from latentim.versions import code_version, library_versions


def _header(text: str) -> str:
    return text[text.index("<header>") : text.index("</header>")]


def test_demo_report_header_stamps_its_provenance(demo_report):
    text = demo_report.read_text()
    header = _header(text)
    version, _, commit = code_version().partition("+")
    assert f"latentim {version}, commit" in header
    assert (f"<code>{commit}</code>" if commit else "not a git checkout") in header
    assert "<dt>config</dt><dd>demo</dd>" in header
    assert "<dt>seed</dt><dd>0</dd>" in header
    assert "Fig. 8.2 N = 3 per method, 100 steps" in header
    assert "Sec. 8.4.3 N = 2 per strategy, 100 steps" in header
    for name, v in library_versions().items():
        assert f"{name} {v}" in header
    # the visible warning, in the words
    assert "<div class='warn' role='alert'>" in header
    assert "Fig. 8.2: N = 3 per method: not thesis scale (thesis: 40)" in header
    assert "Table 8.1: N = 2 per method: not thesis scale (thesis: 30)" in header
    assert "Sec. 8.4.3: N = 2 per strategy: not thesis scale (thesis config: 30)" in header
    assert "100 exploration steps (thesis: 400)" in header
    # the title says what the page is, not what it found
    assert "<title>LatentIM — Chapters 5 and 8, rerun</title>" in text  # with --iac
    assert "reproduced</title>" not in text and "reproduced" not in text.split("<h1>")[1][:60]
    footer = text[text.index("<footer") :]
    assert f"<code>latentim report</code> {__version__}" in footer


def test_provenance_json_matches_the_header(demo_report):
    prov = json.loads((demo_report.parent / "provenance.json").read_text())
    assert prov["package_version"] == __version__
    assert set(prov["configs"].values()) == {"demo"}
    assert set(prov["seeds"].values()) == {0}
    assert prov["libraries"] == library_versions()
    scales = {s["grid"]: s for s in prov["scales"]}
    assert scales["fig8_2"]["runs_min"] == 3 and scales["fig8_2"]["thesis_runs"] == 40
    assert scales["table8_2"]["runs_min"] == 2 and scales["table8_2"]["steps"] == 100
    assert len(prov["warnings"]) == 4


def test_config_name_recognises_the_bundled_configs():
    assert config_name({"config": load_config("demo").model_dump(mode="json")}) == "demo"
    assert config_name({"config": load_config("thesis").model_dump(mode="json")}) == "thesis"
    changed = load_config("demo").model_dump(mode="json")
    changed["seed"] = 7
    assert config_name({"config": changed}) == "custom"
    assert config_name({"grid": "fig8_2"}) == "not recorded"
    assert config_name({"config": {"nonsense": 1}}).startswith("custom (not valid")


def test_thesis_scale_runs_carry_no_warning(make_experiment):
    at_scale = GridScale("table8_1", 30, 30, 30, "thesis text", 400, 400)
    assert not at_scale.demo_sized and at_scale.warning == ""
    fewer_steps = GridScale("table8_1", 30, 30, 30, "thesis text", 100, 400)
    assert fewer_steps.warning == "Table 8.1: 100 exploration steps (thesis: 400)"
    exp = load_experiment(make_experiment("fig8_2", n_runs=40, steps=11))
    exp.runs["steps"] = LatentIMConfig().exploration.steps
    (scale,) = grid_scales(exp)
    assert (scale.runs_min, scale.thesis_runs, scale.demo_sized) == (40, 40, False)
    prov = report_provenance(exp)
    assert prov.warnings == [] and "class='warn'" not in provenance_html(prov)
    # the conftest's experiment.yaml holds a seed but no config
    assert set(prov.configs.values()) == {"not recorded"}


@pytest.mark.parametrize(("runs", "expected"), [((2, 2), "N = 2"), ((2, 3), "N = 2-3")])
def test_runs_text_gives_the_range_when_cells_differ(runs, expected):
    assert GridScale("fig8_2", *runs, 40, "thesis text", 400, 400).runs_text == (
        f"{expected} per method"
    )
