"""What a newcomer met first at the command line (issue 19), one test per defect.

* 24 ``note:`` lines before a refusal, and the native kernel built before ``--out`` was
  checked; * ``--inputs data.zarr`` suggested ``latentim fit --out data.zarr``; * a refusal
  named ``latentim pipeline``, which does not exist; * ``--smoothing-mode`` (and others)
  took any string; * ``report -h`` showed ``experiments... <list[Path]>``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from latentim.cli import build_command, main
from latentim.exploration import engine
from latentim.exploration.synthetic import write_synthetic_inputs

DEMO_SMALL = ["-c", "demo", "--set", "exploration.steps=3", "--runs", "1", "-j", "1"]


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as end:
        main(list(args))
    out, err = capsys.readouterr()
    return int(end.value.code or 0), out, err


@pytest.fixture
def models(tmp_path: Path) -> Path:
    """A models folder whose every region holds fewer points than K = 128."""
    folder = tmp_path / "models"
    write_synthetic_inputs(folder / "exploration_inputs.npz", n=300, region_counts=[5])
    return folder


def test_small_regions_are_one_note_with_a_count(
    models: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _run(
        capsys, "explore", "--inputs", str(models), "--out", str(tmp_path / "exp"),
        "--methods", "latent,effect,state,action,random", *DEMO_SMALL,
    )  # fmt: skip
    assert code == 0, err
    notes = [line for line in err.splitlines() if "points than K" in line or " < K" in line]
    assert len(notes) == 1, err
    assert re.match(
        r"note: 25 regions hold fewer points than K = 128 \(labels_\w+ region 0", notes[0]
    )
    assert "(-v lists them)" in notes[0]


def test_a_refused_out_comes_before_the_kernel_build_and_any_note(
    models: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    built: list[str] = []
    monkeypatch.setattr(engine, "select_kernel", lambda *a: built.append("kernel"))
    store = tmp_path / "data.zarr"
    store.mkdir()
    (store / "zarr.json").write_text("{}")
    code, _, err = _run(
        capsys, "explore", "--inputs", str(models), "--out", str(store), *DEMO_SMALL
    )
    assert code == 2
    assert err.splitlines() == [
        f"error: --out '{store}' holds the output of `latentim collect` (zarr.json); "
        "choose another folder"
    ]
    assert built == []


def test_inputs_that_are_a_data_set_suggest_fitting_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = tmp_path / "data.zarr"
    store.mkdir()
    (store / "zarr.json").write_text("{}")
    code, _, err = _run(
        capsys, "explore", "--inputs", str(store), "--out", str(tmp_path / "exp"), *DEMO_SMALL
    )
    assert code == 1
    assert f"latentim fit --data {store} --out MODELS" in err
    assert f"--out {store}" not in err  # never fit into the data store
    assert len(err.splitlines()) == 1


def test_inputs_that_are_a_pipeline_folder_name_its_models(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "demo"
    (run / "models").mkdir(parents=True)
    (run / "config.yaml").write_text("seed: 0\n")
    _, _, err = _run(capsys, "explore", "--inputs", str(run), "--out", str(tmp_path / "exp"))
    assert f"--inputs {run / 'models'}" in err


def test_a_refusal_names_real_commands_never_latentim_pipeline(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "config.yaml").write_text("mine: 1\n")
    code, _, err = _run(capsys, "demo", "--out", str(out), "--stages", "iac", "-q")
    assert code == 1
    assert "latentim pipeline" not in err
    assert "not written by `latentim demo` or `latentim reproduce`" in err


@pytest.mark.parametrize(
    ("args", "flag", "values"),
    [
        (["report", "x", "-o", "r"], "--smoothing-mode", "centred|trailing"),
        (
            ["sensitivity", "--variants", "v.yaml", "-o", "r"],
            "--smoothing-mode",
            "centred|trailing",
        ),
        (["show", "-o", "x.png"], "--object", "cup|cylinder|sphere"),
        (["show", "-o", "x.png"], "--aperture", "closed|half_open|open"),
        (["iac-readings", "-o", "r"], "--readings", "min_child_mean|min_child|sum_children"),
    ],
)
def test_every_enumerated_option_is_a_choice(
    args: list[str], flag: str, values: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = _run(capsys, *args[:1], "-h")
    assert code == 0 and f"{flag} [{values}]" in out
    code, _, err = _run(capsys, *args, flag, "nonsense")
    assert code == 2
    assert err.startswith(f"error: {flag} = 'nonsense': ") and "choose" in err


def test_report_help_shows_no_python_annotation(capsys: pytest.CaptureFixture[str]) -> None:
    _, out, _ = _run(capsys, "report", "-h")
    assert "EXP <path>..." in out and "list[" not in out and "<list" not in out
    for _path, cmd in _all(build_command()):
        for param in getattr(cmd, "params", []):
            record = param.get_help_record(_context(cmd))
            assert record is None or "list[" not in record[0], (cmd.name, record)


def _all(command: object, path: str = "latentim"):  # type: ignore[no-untyped-def]
    yield path, command
    for name, sub in (getattr(command, "commands", None) or {}).items():
        yield from _all(sub, f"{path} {name}")


def _context(cmd: object):  # type: ignore[no-untyped-def]
    return cmd.context_class(cmd)  # type: ignore[attr-defined]
