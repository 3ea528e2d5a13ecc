"""Bundled config names and paths follow one rule; YAML that would hang is refused; the
smaller gaps of issue 9 (stages, grids) are one line with exit 2; fit says when the store
was collected with another world than --config."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest
import yaml

from .conftest import Artefacts, run_cli


@pytest.fixture
def in_tmp(tmp_path: Path) -> Path:
    old = Path.cwd()
    os.chdir(tmp_path)
    yield tmp_path
    os.chdir(old)


def _seed(args: list[str]) -> int:
    result = run_cli(["config", "show", *args])
    assert result.code == 0, result.err
    return int(yaml.safe_load(result.out)["seed"])


def test_a_bare_name_is_always_bundled_whatever_the_folder_holds(in_tmp: Path) -> None:
    (in_tmp / "demo").mkdir()  # a folder named demo used to break every -c demo
    (in_tmp / "thesis").write_text("seed: 5\n")  # and a file named thesis replaced it
    assert _seed(["demo"]) == 0
    assert _seed(["thesis"]) == 0
    assert _seed(["./thesis"]) == 5  # a path: it has a '/'
    (in_tmp / "mine.yaml").write_text("seed: 7\n")
    assert _seed(["mine.yaml"]) == 7  # a path: it has a suffix
    result = run_cli(["config", "show", "./demo"])
    assert result.code == 2 and "is a folder" in result.one_error_line()


def test_the_errors_say_the_rule(in_tmp: Path) -> None:
    line = run_cli(["config", "show", "mine"]).one_error_line()
    assert "not a bundled config (bundled: demo, thesis)" in line and "./mine" in line
    line = run_cli(["config", "show", "demo.yaml"]).one_error_line()
    assert "does not exist" in line and "write 'demo'" in line


def _bomb(levels: int = 9) -> str:
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, levels):
        refs = ", ".join([f"*a{i - 1}"] * 9)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


def test_a_billion_laughs_is_refused_quickly(in_tmp: Path) -> None:
    (in_tmp / "bomb.yaml").write_text(_bomb())
    start = time.monotonic()
    result = run_cli(["config", "show", "bomb.yaml"])
    assert result.code == 2 and "aliases" in result.one_error_line()
    flow = "[" + ", ".join(["&a [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]"] + ["*a"] * 20000) + "]"
    result = run_cli(["config", "show", "demo", "--set", f"seed={flow}"])
    assert result.code == 2 and "aliases" in result.one_error_line()
    (in_tmp / "deep.yaml").write_text("seed: " + "[" * 5000 + "]" * 5000 + "\n")
    result = run_cli(["config", "show", "deep.yaml"])
    assert result.code == 2
    result.one_error_line()
    (in_tmp / "huge.yaml").write_text("seed: 1\n" + "#" * (2 << 20) + "\n")
    assert run_cli(["config", "show", "huge.yaml"]).code == 2
    (in_tmp / "binary.yaml").write_bytes(b"\xff\xfe\x00garbage")
    assert "not a text file" in run_cli(["config", "show", "binary.yaml"]).one_error_line()
    assert time.monotonic() - start < 30


def test_unknown_stages_and_grids_are_bad_values(tmp_path: Path) -> None:
    result = run_cli(["demo", "--out", str(tmp_path / "d"), "--stages", "bogus"])
    line = result.one_error_line()
    assert result.code == 2 and "--stages = 'bogus'" in line and "unknown bogus" in line
    result = run_cli(["reproduce", "--out", str(tmp_path / "r"), "--grids", "bogus"])
    assert result.code == 2 and "unknown grid bogus" in result.one_error_line()
    assert not (tmp_path / "d").exists() and not (tmp_path / "r").exists()


def test_fit_says_when_the_store_was_collected_with_another_world(
    artefacts: Artefacts, tmp_path: Path
) -> None:
    models = tmp_path / "models"
    shutil.copytree(artefacts.models, models)  # already fitted: fit only checks and notes
    args = artefacts.fit_args(artefacts.store, models)
    assert "note:" not in run_cli(args).err
    result = run_cli([*args, "--set", "tabletop.object_model.friction=0.9"])
    assert result.code == 0, result.err
    notes = [ln for ln in result.err_lines if ln.startswith("note:")]
    assert len(notes) == 1, result.err
    assert str(artefacts.store) in notes[0] and "tabletop.object_model" in notes[0], notes[0]
