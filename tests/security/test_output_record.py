"""The output record is never a deletion list (issue 17, class 2): a record that names
anything but a plain file inside its folder is damaged, refused whole, nothing deleted."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.robustness.conftest import run_cli
from tests.security.conftest import write_experiment

from latentim.errors import DataError
from latentim.outputs import (
    FIT,
    RECORD_FORMAT,
    RECORD_NAME,
    OwnedFiles,
    file_sha256,
    writing_folder,
)


def _record(root: Path, owner: str, files: dict[str, str]) -> None:
    root.mkdir(parents=True, exist_ok=True)
    payload = {"format": RECORD_FORMAT, "owner": owner, "files": files, "inputs": {}}
    (root / RECORD_NAME).write_text(json.dumps(payload))


@pytest.fixture
def victim(tmp_path: Path) -> Path:
    path = tmp_path / "victim.txt"
    path.write_text("the user's file")
    return path


def _crafted(victim: Path) -> list[str]:
    # relative traversal, absolute, and dotted forms of the same file
    return ["../victim.txt", str(victim), "./../victim.txt", "a/../../victim.txt", ""]


@pytest.mark.parametrize("index", range(5))
def test_fit_refuses_a_record_naming_outside_files(tmp_path, victim, index):
    name = _crafted(victim)[index]
    for digest in ("0", file_sha256(victim)):  # the issue's "0", and a matching hash
        _record(tmp_path / "models", "fit", {name: digest})
        with (
            pytest.raises(DataError, match="damaged, nothing was deleted"),
            writing_folder(tmp_path / "models", FIT),
        ):
            pass
        assert victim.read_text() == "the user's file"


def test_fit_cli_refuses_the_issues_record(tmp_path, victim):
    _record(tmp_path / "models", "fit", {"../victim.txt": "0"})
    result = run_cli(["fit", "-c", "demo", "--data", tmp_path / "none.zarr",
                      "--out", tmp_path / "models"])  # fmt: skip
    assert result.code == 1 and "nothing was deleted" in result.one_error_line()
    assert victim.exists()


def test_report_never_deletes_an_outside_file_as_stale(tmp_path, victim):
    exp = write_experiment(tmp_path / "x", "fig8_2", n_runs=2, steps=11)
    out = tmp_path / "report"
    _record(out, "report", {"../victim.txt": file_sha256(victim)})
    result = run_cli(["report", exp, "--out", out, "--dpi", "50"])
    assert result.code == 1 and RECORD_NAME in result.one_error_line()
    assert victim.read_text() == "the user's file"


def test_a_recorded_symlink_is_not_ours_and_not_deleted(tmp_path, victim):
    root = tmp_path / "models"
    root.mkdir()
    (root / "link.txt").symlink_to(victim)
    (root / "sub").symlink_to(tmp_path, target_is_directory=True)
    _record(root, "fit", {"link.txt": file_sha256(victim), "sub/victim.txt": file_sha256(victim)})
    owned = OwnedFiles(root, "fit")
    assert not owned.is_ours("link.txt") and not owned.is_ours("sub/victim.txt")
    with pytest.raises(DataError), writing_folder(root, FIT):
        pass
    assert victim.read_text() == "the user's file" and (root / "link.txt").is_symlink()


def test_a_changed_file_is_not_deleted(tmp_path):
    root = tmp_path / "models"
    root.mkdir()
    (root / "elbow.csv").write_text("changed by the user")
    _record(root, "fit", {"elbow.csv": "a" * 64})  # no manifest: fit would clear the folder
    with pytest.raises(DataError, match=r"elbow\.csv"), writing_folder(root, FIT):
        pass
    assert (root / "elbow.csv").read_text() == "changed by the user"


def test_a_recorded_file_as_written_is_still_cleared(tmp_path):
    root = tmp_path / "models"
    root.mkdir()
    (root / "elbow.csv").write_text("ours")
    _record(root, "fit", {"elbow.csv": file_sha256(root / "elbow.csv")})
    with writing_folder(root, FIT):
        assert not (root / "elbow.csv").exists()
