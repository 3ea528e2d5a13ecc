"""Names from files and configs never become paths outside their folder (issue 17, class 1).

Each test feeds one way a name enters (a stored table, a config, readings.json, a variants
file, a plug-in) with traversal, absolute and separator names, and checks the one-line
refusal and that nothing was written outside the folder.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.robustness.conftest import run_cli
from tests.security.conftest import (
    readings_payload,
    set_runs_column,
    write_experiment,
    write_readings,
)

from latentim.config import load_config_dict
from latentim.config.base import ConfigError
from latentim.errors import DataError
from latentim.names import MAX_NAME_CHARS, check_stored_name, contained, name_problem
from latentim.outputs import LOCK_DIR

TRAVERSALS = ["../../victim/pwned", "/tmp/latentim-abs/pwned", "a/b", "..", ".hidden", "a\\b"]


def _files(root: Path) -> set[Path]:
    """Every file under ``root`` but latentim's lock files (a reader's lock is not output)."""
    return {p for p in root.rglob("*") if p.is_file() and LOCK_DIR not in p.parts}


@pytest.mark.parametrize("column", ["grid", "method", "strategy"])
@pytest.mark.parametrize("name", TRAVERSALS)
def test_a_stored_name_in_runs_parquet_is_refused(tmp_path, column, name):
    exp = write_experiment(tmp_path / "shared", "fig8_2", n_runs=2, steps=11)
    set_runs_column(exp, column, name)
    before = _files(tmp_path)
    result = run_cli(["report", exp, "--out", tmp_path / "a" / "b" / "report", "--dpi", "50"])
    line = result.one_error_line()
    assert result.code == 1 and column in line and repr(name) in line
    assert _files(tmp_path) == before  # nothing written, inside or outside --out
    assert not Path("/tmp/latentim-abs").exists()


@pytest.mark.parametrize("name", ["../../../escaped", "/abs", "a/b", ".x", "x" * 65, ""])
def test_a_config_grid_name_is_refused_when_the_config_is_read(tmp_path, name):
    with pytest.raises(ConfigError) as err:
        load_config_dict({"exploration": {"grids": {name: {"methods": ["latent"]}}}})
    assert "exploration.grids" in str(err.value) and "\n" not in str(err.value)
    grids = "{" + repr(name) + ": {methods: [latent]}}"
    args = ["-c", "demo", "--set", f"exploration.grids={grids}", "--inputs", tmp_path / "m"]
    result = run_cli(["explore", *args, "--grid", name, "--out", tmp_path / "e"])
    assert result.code == 2 and "exploration.grids" in result.one_error_line()
    assert not (tmp_path / "e").exists()


@pytest.mark.parametrize("name", ["../../x", "/etc", "a/b", ".."])
def test_a_reading_name_in_readings_json_is_refused(tmp_path, name):
    exp = write_experiment(tmp_path / "x", "fig8_2", n_runs=2, steps=11)
    iac = write_readings(tmp_path / "iac", readings_payload([name]))
    result = run_cli(["report", exp, "--out", tmp_path / "r", "--iac", iac, "--dpi", "50"])
    line = result.one_error_line()
    assert result.code == 1 and "readings.json" in line and "reading" in line
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "payload, field",
    [
        ([], "list of readings"),
        ({"readings": []}, "list of readings"),
        ({"readings": [{"reading": "min_child"}]}, "splits_per_tree"),
        ({"readings": ["min_child"]}, "readings[0]"),
        (readings_payload(["min_child", "min_child"]), "twice"),
    ],
)
def test_a_malformed_readings_json_is_one_data_error(tmp_path, payload, field):
    exp = write_experiment(tmp_path / "x", "fig8_2", n_runs=2, steps=11)
    iac = write_readings(tmp_path / "iac", payload)
    result = run_cli(["report", exp, "--out", tmp_path / "r", "--iac", iac, "--dpi", "50"])
    assert result.code == 1 and field in result.one_error_line()


@pytest.mark.parametrize("name", ["../x", "/abs", "a/b", ".x", "<b>x</b>"])
def test_a_variant_name_is_refused(tmp_path, name):
    from latentim.report.sensitivity import load_variants

    path = tmp_path / "variants.yaml"
    path.write_text(yaml.safe_dump([{"name": name, "models": ".", "experiments": "."}]))
    with pytest.raises(ConfigError) as err:
        load_variants(path)
    assert "name" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("name", ["../x", "/abs", "a/b", "", "x" * 65, 3])
def test_a_plugin_cannot_register_an_unsafe_name(name):
    from latentim.exploration.selection import STRATEGIES, register_strategy
    from latentim.regions.formers import REGION_FORMERS, register_former

    with pytest.raises(ConfigError, match="registering a region former"):
        register_former(name, lambda n, ctx: None)  # type: ignore[arg-type, return-value]
    with pytest.raises(ConfigError, match="registering a strategy"):
        register_strategy(name, lambda spec: None)  # type: ignore[arg-type, return-value]
    assert name not in REGION_FORMERS and name not in STRATEGIES


def test_a_symlink_in_out_is_not_followed(tmp_path):
    exp = write_experiment(tmp_path / "x", "fig8_2", n_runs=2, steps=11)
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "report"
    out.mkdir()
    (out / "figures").symlink_to(outside, target_is_directory=True)
    result = run_cli(["report", exp, "--out", out, "--dpi", "50"])
    assert result.code == 1 and "figures" in result.one_error_line()
    assert list(outside.iterdir()) == []


def test_contained_refuses_what_resolves_outside(tmp_path):
    (tmp_path / "root").mkdir()
    (tmp_path / "root" / "link").symlink_to(tmp_path, target_is_directory=True)
    for rel in ("../x", "/etc/passwd", "link/x"):
        with pytest.raises(DataError):
            contained(tmp_path / "root", rel)
    assert contained(tmp_path / "root", "ok.png") == tmp_path / "root" / "ok.png"
    with pytest.raises(DataError, match=r"grid '\.\./x' is not a safe name"):
        check_stored_name("../x", "runs.parquet", "grid")


@settings(max_examples=400, deadline=None)
@given(st.text(max_size=80) | st.sampled_from(["..", ".", "../a", "a/..", "~", "a\x00b"]))
def test_any_name_is_refused_or_stays_inside(tmp_path_factory, name):
    root = tmp_path_factory.getbasetemp() / "names-root"
    root.mkdir(exist_ok=True)
    if name_problem(name) is not None:
        return
    assert 0 < len(name) <= MAX_NAME_CHARS
    for path in (root / name, root / f"{name}.png", root / "tables" / f"{name}_last_step.csv"):
        assert path.resolve().is_relative_to(root.resolve())
        assert path.resolve().parent in (root.resolve(), (root / "tables").resolve())
    contained(root, name)
