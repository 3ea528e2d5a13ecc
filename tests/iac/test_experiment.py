"""The comparison edge: files written, runs stored and resumed, corrupted runs reported."""

from __future__ import annotations

import json

import numpy as np
import pytest

from latentim.cli import main
from latentim.config import load_config_dict
from latentim.errors import DataError
from latentim.iac import experiment
from latentim.iac.experiment import compare_methods, load_run, run_from_dict, run_to_dict

TINY = {
    "iac": {
        "n_iterations": 240,
        "split_threshold": 80,
        "training_sizes": [80, 160, 240],
        "n_test_sets": 2,
        "test_set_size": 100,
    }
}


def test_compare_writes_summary_figures_and_resumes(tmp_path, monkeypatch) -> None:
    cfg = load_config_dict(TINY)
    summary = compare_methods(cfg, n_seeds=2, out_dir=tmp_path, progress=False)
    assert summary == tmp_path / "summary.md"
    text = summary.read_text()
    assert "Mann-Whitney" in text and "| 240 |" in text
    _tables_are_well_formed(text)
    for name in (
        "fig5_3_frequency",
        "fig5_4_region_errors",
        "fig5_5_test_error",
        "fig5_2_tree_pe_seed0",
        "fig5_2_tree_v_seed1",
    ):
        png = tmp_path / "figures" / f"{name}.png"
        assert png.read_bytes()[:4] == b"\x89PNG"
        assert f"figures/{name}.png" in text
    stats = json.loads((tmp_path / "summary.json").read_text())
    assert [r["training_size"] for r in stats["test_error"]] == [80, 160, 240]
    # identical before the first split: same choices, same test sets
    first = stats["test_error"][0]
    assert first["pe"]["mean"] == pytest.approx(first["v"]["mean"])

    # a second call reuses every stored run
    def boom(*args, **kwargs):
        raise AssertionError("recomputed a stored run")

    monkeypatch.setattr(experiment, "run_with_evaluation", boom)
    compare_methods(cfg, n_seeds=2, out_dir=tmp_path, progress=False)


def test_run_round_trip(tmp_path) -> None:
    cfg = load_config_dict(TINY)
    runs = experiment.run_methods(cfg, ["v"], 1, tmp_path, progress=False)
    r = runs["v"][0]
    back = run_from_dict(json.loads(json.dumps(experiment._clean_nans(run_to_dict(r)))))
    np.testing.assert_array_equal(back.sm, r.sm)
    np.testing.assert_array_equal(back.error, r.error)  # the first NaN survives as null
    assert back.regions == r.regions


def test_other_config_is_refused_and_corrupt_run_is_reported(tmp_path, capsys) -> None:
    cfg = load_config_dict(TINY)
    experiment.run_methods(cfg, ["v"], 1, tmp_path, progress=False)
    path = tmp_path / "runs" / "v-seed0.json"
    assert load_run(path, "another-config") is None
    before = path.read_bytes()
    other = load_config_dict({"iac": {**TINY["iac"], "epsilon": 0.1}})
    with pytest.raises(DataError, match="another config"):
        experiment.run_methods(other, ["v"], 1, tmp_path, progress=False)
    assert path.read_bytes() == before
    with pytest.raises(DataError, match="not a folder"):
        experiment.run_methods(cfg, ["v"], 1, path, progress=False)
    path.write_text('{"format": "latentim.iac.run/1", "run": ')
    with pytest.raises(DataError, match=r"v-seed0\.json"):
        load_run(path)
    argv = ["iac", "--method", "v", "--out", str(tmp_path), "--seeds", "1", "-q"]
    for key, value in TINY["iac"].items():
        argv += ["--set", f"iac.{key}={json.dumps(value)}"]
    with pytest.raises(SystemExit) as ex:
        main(argv)
    assert ex.value.code == 1
    assert "delete it to recompute" in capsys.readouterr().err


def _tables_are_well_formed(text: str) -> None:
    block: list[str] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            block.append(line)
        elif block:
            assert len({row.count("|") for row in block}) == 1, block
            block = []


def test_single_method_summary(tmp_path) -> None:
    cfg = load_config_dict(TINY)
    runs = experiment.run_methods(cfg, ["pe"], 1, tmp_path, progress=False)
    text = experiment.write_outputs(cfg, runs, tmp_path).read_text()
    assert "| training size | PE-IAC mean ± sd |" in text and "Mann-Whitney" not in text
    _tables_are_well_formed(text)
