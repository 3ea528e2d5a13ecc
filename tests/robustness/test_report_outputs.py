"""No command deletes or overwrites a file it did not write; every bad --out is one line.

The report: the same folder twice is refused (by path and by run identity), a user's
file in --out survives, a file in the way is refused, another command's folder is
refused. fit, explore and iac: a user's file in the folder they write is never lost; a
models folder that lost its record is refused naming the record, one that lost only its
manifest (every file fit's own) is cleared for a fresh fit.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path
from typing import Any

import pytest
from tests.report.conftest import write_experiment

from latentim.cli import build_command, output_options
from latentim.errors import DataError
from latentim.outputs import FIT, RECORD_NAME, OwnedFiles, guard_folder

from .conftest import Artefacts, run_cli


def _tree(root: Path) -> dict[str, str]:
    """Every file under root with its sha256: what must not change. The command log
    (latentim.log, appended by every command, a refused one too) is the exception."""
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != "latentim.log"
    }


@pytest.fixture(scope="module")
def experiments(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("exp")
    fig = write_experiment(root, "fig8_2", n_runs=3, steps=31)
    eps = write_experiment(root, "table8_1", n_runs=3, steps=31, seed=1)
    return fig, eps


def _report(*args: object) -> Any:
    return run_cli(["report", *map(str, args), "--dpi", "50"])


def test_the_same_folder_twice_is_refused(experiments: tuple[Path, Path], tmp_path: Path) -> None:
    fig, _ = experiments
    for second in (fig, Path(os.path.relpath(fig)), fig / ".." / fig.name):
        result = _report(fig, second, "--out", tmp_path / "r")
        assert result.code == 2
        assert "given twice" in result.one_error_line()
    copy = tmp_path / "copy"
    shutil.copytree(fig, copy)
    result = _report(fig, copy, "--out", tmp_path / "r")
    assert result.code == 2
    assert "hold the same run" in result.one_error_line()
    assert not (tmp_path / "r").exists()


def test_a_users_files_in_out_survive_a_report_and_its_rerun(
    artefacts: Artefacts, tmp_path: Path
) -> None:
    out = tmp_path / "report"
    (out / "figures").mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    (out / "figures" / "my_plot.png").write_bytes(b"my picture")
    mine = {k: v for k, v in _tree(out).items()}
    assert _report(artefacts.experiment, "--out", out).code == 0
    first = _tree(out)
    assert "index.html" in first and any(n.startswith("figures/") for n in set(first) - set(mine))
    (out / "tables" / "claims.csv").write_text("edited by hand")
    result = _report(artefacts.experiment, "--out", out)  # a file the user changed: refused
    assert result.code == 1 and "claims.csv" in result.one_error_line()
    assert (out / "tables" / "claims.csv").read_text() == "edited by hand"
    (out / "tables" / "claims.csv").unlink()
    assert _report(artefacts.experiment, "--out", out).code == 0
    after = _tree(out)
    assert all(after[k] == v for k, v in mine.items()), "a user's file changed"
    assert set(after) == set(first)


def test_a_file_in_the_way_is_refused(artefacts: Artefacts, tmp_path: Path) -> None:
    out = tmp_path / "r"
    out.mkdir()
    (out / "index.html").write_text("my page")
    result = _report(artefacts.experiment, "--out", out)
    assert result.code == 1 and "index.html" in result.one_error_line()
    assert (out / "index.html").read_text() == "my page"


def test_install_replaces_and_removes_only_its_own_files(tmp_path: Path) -> None:
    root, stage = tmp_path / "out", tmp_path / "stage"
    for rel, text in (("index.html", "v1"), ("figures/a.png", "a1"), ("figures/b.png", "b1")):
        (stage / rel).parent.mkdir(parents=True, exist_ok=True)
        (stage / rel).write_text(text)
    OwnedFiles(root, "report").install(stage, ["index.html", "figures/a.png", "figures/b.png"])
    (root / "figures" / "mine.png").write_text("mine")
    (stage / "figures").mkdir(parents=True, exist_ok=True)
    (stage / "index.html").write_text("v2")
    (stage / "figures" / "a.png").write_text("a2")
    OwnedFiles(root, "report").install(stage, ["index.html", "figures/a.png"])
    assert (root / "index.html").read_text() == "v2"
    assert (root / "figures" / "a.png").read_text() == "a2"
    assert not (root / "figures" / "b.png").exists()  # stale, ours: removed
    assert (root / "figures" / "mine.png").read_text() == "mine"


def _fit_folder(root: Path) -> None:
    """A models folder as fit leaves it: its files, its record, its log."""
    root.mkdir()
    for name in ("manifest.json", "state_codes.npz", "figures/elbow.png"):
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(name)
    OwnedFiles(root, "fit").record_tree()
    (root / "latentim.log").write_text("the last fit\n")


def _guard_fit(root: Path) -> OwnedFiles:
    return guard_folder(root, "fit", products=None, marker=FIT.marker)


def test_a_models_folder_without_its_record_is_refused_naming_the_record(tmp_path: Path) -> None:
    root = tmp_path / "models"
    _fit_folder(root)
    (root / RECORD_NAME).unlink()
    before = _tree(root)
    with pytest.raises(DataError) as err:
        _guard_fit(root)
    line = str(err.value)
    assert line.startswith(f"{root / RECORD_NAME}: missing"), line
    assert "state_codes.npz" in line and "\n" not in line
    assert _tree(root) == before  # whose they are is unknown: nothing is deleted


def test_a_models_folder_without_its_manifest_is_cleared_for_a_fresh_fit(tmp_path: Path) -> None:
    root = tmp_path / "models"
    _fit_folder(root)
    (root / "manifest.json").unlink()
    _guard_fit(root)
    assert list(root.iterdir()) == []  # all of it fit's own, as written, its log included


def test_a_folder_holding_only_a_log_is_fit_into(artefacts: Artefacts, tmp_path: Path) -> None:
    models = tmp_path / "models"
    models.mkdir()
    (models / "latentim.log").write_text("a command that failed here\n")
    result = run_cli(artefacts.fit_args(artefacts.store, models))
    assert result.code == 0, result.err
    assert (models / "manifest.json").is_file()


def test_another_commands_folder_is_refused_untouched(
    artefacts: Artefacts, experiments: tuple[Path, Path], tmp_path: Path
) -> None:
    fig, _ = experiments
    for folder in (artefacts.models, artefacts.experiment, artefacts.iac, artefacts.store):
        before = _tree(folder)
        result = _report(fig, "--out", folder)
        assert result.code == 2, result.err
        assert "holds the output of" in result.one_error_line()
        assert _tree(folder) == before


def test_fit_never_deletes_a_file_it_did_not_write(artefacts: Artefacts, tmp_path: Path) -> None:
    models = tmp_path / "models"
    shutil.copytree(artefacts.models, models)
    (models / "notes.txt").write_text("mine")
    before = _tree(models)
    result = run_cli(artefacts.fit_args(artefacts.store, models))
    assert result.code == 1 and "notes.txt" in result.one_error_line()
    assert _tree(models) == before
    (models / "notes.txt").unlink()
    assert run_cli(artefacts.fit_args(artefacts.store, models)).code == 0  # its own: refit


def test_explore_and_iac_never_overwrite_a_users_file(artefacts: Artefacts, tmp_path: Path) -> None:
    for name, args in (
        ("runs.parquet", artefacts.explore_args(artefacts.models, tmp_path / "e")),
        ("summary.md", artefacts.iac_args(tmp_path / "i")),
    ):
        folder = Path(args[args.index("--out") + 1])
        folder.mkdir()
        (folder / name).write_bytes(b"mine")
        result = run_cli(args)
        assert result.code == 1 and name in result.one_error_line()
        assert _tree(folder) == {name: hashlib.sha256(b"mine").hexdigest()}


OUTPUTS = output_options(build_command())


def _required_dummies(command_path: str, skip: str, tmp: Path) -> list[str]:
    command = build_command()
    for w in command_path.split()[1:]:
        command = command.commands[w]
    args = command_path.split()[1:]
    for param in command.params:
        if param.required and param.name != skip:
            suffix = next((o[4][0] for o in OUTPUTS if o[:2] == (command_path, param.name)
                           and o[4]), "")  # fmt: skip
            metavar = str(getattr(param, "metavar", None) or "")  # listed choices: "[pe|v]"
            listed = metavar.startswith("[") and "|" in metavar
            first = metavar.strip("[]").split("|")[0]
            dummy = first if listed else str(tmp / f"dummy-{param.name}{suffix}")
            args += [dummy] if not param.opts[0].startswith("-") else [param.opts[0], dummy]
    return args


@pytest.mark.parametrize(
    "case", ["a file", "under a file", "wrong suffix", "read-only"], ids=lambda c: c
)
@pytest.mark.parametrize("option", OUTPUTS, ids=[f"{o[0][9:]}{o[2]}" for o in OUTPUTS])
def test_an_unwritable_output_is_refused_before_any_work(
    option: tuple[str, str, str, str, tuple[str, ...]], case: str, tmp_path: Path
) -> None:
    command, param, flag, kind, suffixes = option
    suffix = suffixes[0] if suffixes else ""
    blocker = tmp_path / f"blocker{suffix}"
    blocker.write_text("mine")
    if case == "a file":
        if kind == "file":
            blocker.unlink()
            blocker.mkdir()  # a folder where a file is wanted
        target = blocker
    elif case == "under a file":
        target = blocker / f"x{suffix}"
    elif case == "wrong suffix":
        if kind != "file":
            pytest.skip("a folder has no suffix")
        target = tmp_path / "x.txt"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = ro / f"x{suffix}"
    before = sorted(p.name for p in tmp_path.iterdir())
    result = run_cli([*_required_dummies(command, param, tmp_path), flag, str(target)])
    assert result.code == 2, result.err
    assert flag in result.one_error_line()
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_read_only_folder_is_named_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """As root a read-only folder is writable, so the refusal is shown with os.access."""
    real_access = os.access
    monkeypatch.setattr(
        os, "access", lambda p, mode: False if Path(p) == tmp_path else real_access(p, mode)
    )
    result = run_cli(["iac", "--method", "pe", "--out", str(tmp_path / "o")])
    assert result.code == 2
    assert "cannot write into" in result.one_error_line()
