"""Results on stdout; progress and log lines on stderr; one log file per output folder."""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from latentim.cli import main
from latentim.cli.log import FolderLog

REPO = Path(__file__).resolve().parents[2]
TWO_STEP_IAC = [
    "--seeds",
    "1",
    "--set",
    "iac.n_iterations=2",
    "--set",
    "iac.training_sizes=[2]",
    "--set",
    "iac.n_test_sets=1",
    "--set",
    "iac.test_set_size=10",
]


def _latentim(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "COLUMNS": "120"}
    return subprocess.run(
        [sys.executable, "-m", "latentim", *argv], capture_output=True, text=True, cwd=cwd, env=env
    )


def test_stdout_has_the_result_only_progress_and_log_go_to_stderr(tmp_path: Path) -> None:
    r = _latentim("iac", "-m", "pe", "-o", "out", *TWO_STEP_IAC, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "out/summary.md\n"  # `latentim iac ... 2>/dev/null | cat`
    assert "IAC runs" in r.stderr  # the progress bar
    log = (tmp_path / "out" / "latentim.log").read_text().splitlines()
    assert "latentim iac -m pe -o out --seeds 1" in log[0] and " INFO " in log[0]
    assert "INFO    IAC runs 1/1 (100%), done in" in log[1]  # progress, as plain lines
    assert log[2].endswith("INFO    out/summary.md")
    assert log[-1].endswith("exit 0")
    quiet = _latentim("iac", "-m", "pe", "-o", "out", *TWO_STEP_IAC, "-q", cwd=tmp_path)
    assert quiet.returncode == 0 and quiet.stdout == "out/summary.md\n" and quiet.stderr == ""
    log_again = (tmp_path / "out" / "latentim.log").read_text().splitlines()
    # appended; the -q run logs no progress line
    assert log_again[: len(log)] == log and len(log_again) == 2 * len(log) - 1


def test_verbose_and_log_file(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["config", "show", "demo", "-v", "--log-file", str(tmp_path / "logs" / "x.log")])
    assert done.value.code == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("seed: 0\n")
    assert "config demo, overrides none: seed 0" in captured.err  # a debug line, with -v
    text = (tmp_path / "logs" / "x.log").read_text()
    assert "DEBUG   config demo, overrides none" in text and "latentim config show demo" in text
    with pytest.raises(SystemExit):
        main(["config", "show", "demo"])
    assert capsys.readouterr().err == ""  # no debug lines without -v


def test_a_refused_command_writes_no_folder_and_no_log(tmp_path: Path, capsys) -> None:
    out = tmp_path / "runs"
    for argv in (
        ["iac", "-m", "pe", "-o", str(out), "--set", "iac.epsilon=2"],
        ["collect", "-o", str(tmp_path / "x.zarr"), "--set", "tabletop.apertures=[wide]"],
    ):
        with pytest.raises(SystemExit) as done:
            main(argv)
        assert done.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def _handler(path: Path, ready=lambda p: p.parent.is_dir()) -> tuple[logging.Logger, FolderLog]:
    logger = logging.getLogger(f"test-folder-log-{path}")
    logger.propagate = False
    logger.setLevel(logging.INFO)
    handler = FolderLog(path, ready, logging.INFO)
    logger.addHandler(handler)
    return logger, handler


def test_folder_log_waits_for_its_folder_and_survives_its_replacement(tmp_path: Path) -> None:
    folder = tmp_path / "models"
    logger, handler = _handler(folder / "latentim.log")
    logger.info("before the folder exists")
    assert not folder.exists()
    folder.mkdir()
    logger.info("first line inside")
    assert (folder / "latentim.log").read_text().count("\n") == 2
    # `fit` builds a new folder and swaps it in: the old log goes with the old folder
    staged = tmp_path / ".models.partial"
    staged.mkdir()
    shutil.rmtree(folder)
    staged.rename(folder)
    logger.info("after the swap")
    lines = (folder / "latentim.log").read_text().splitlines()
    assert [ln.split("INFO    ")[1] for ln in lines] == [
        "before the folder exists",
        "first line inside",
        "after the swap",
    ]
    logger.removeHandler(handler)


def test_folder_log_writes_only_when_ready(tmp_path: Path) -> None:
    folder = tmp_path / "models"
    folder.mkdir()
    logger, handler = _handler(folder / "latentim.log", ready=lambda p: (p.parent / "ok").exists())
    logger.info("waiting")
    assert list(folder.iterdir()) == []  # a non-models folder stays untouched
    (folder / "ok").write_text("")
    handler.flush()
    assert "waiting" in (folder / "latentim.log").read_text()
    logger.removeHandler(handler)


def test_a_staged_folders_log_grows_while_the_command_runs(tmp_path: Path) -> None:
    """`fit` builds its models folder as `.OUT.partial-PID` and swaps it in at the end: its
    log is written there as the fit runs (a batch job's `tail -f`), and is OUT's afterwards."""
    from latentim.atomic import staged_folder
    from latentim.cli.log import staged_log

    out = tmp_path / "models"
    log = out / "latentim.log"
    logger = logging.getLogger(f"test-staged-log-{tmp_path}")
    logger.propagate, _ = False, logger.setLevel(logging.INFO)
    handler = FolderLog(log, lambda p: (p.parent / "manifest").is_file(), logging.INFO,
                        staged_log(log, lambda p: (p.parent / "manifest").is_file()))  # fmt: skip
    logger.addHandler(handler)
    try:
        logger.info("before the fit builds anything")
        with staged_folder(out) as stage:
            logger.info("while fitting")
            text = (stage / "latentim.log").read_text()
            assert "before the fit builds anything" in text and "while fitting" in text
            (stage / "manifest").write_text("")
        logger.info("after the swap")
        lines = [ln.split("INFO    ")[1] for ln in log.read_text().splitlines()]
        assert lines == ["before the fit builds anything", "while fitting", "after the swap"]
    finally:
        logger.removeHandler(handler)


def test_batch_progress_is_a_plain_line_at_least_every_interval() -> None:
    """Without a terminal, a bar that does not move still says where it is (fake clock)."""
    from latentim.progress import PlainProgress

    now = [0.0]
    lines: list[str] = []
    with PlainProgress(interval=30, clock=lambda: now[0], say=lines.append, thread=False) as bar:
        task = bar.add_task("fit: training autoencoder", total=600)
        bar.advance(task, 60)
        assert lines == []  # not yet 30 s
        now[0] = 31.0
        bar.tick()  # what the bar's thread does while nothing advances
        assert lines == ["fit: training autoencoder 60/600 (10%), 1.94/s, 4m39s left"]
        now[0] = 45.0
        bar.tick()
        assert len(lines) == 1  # at most one line per interval
        now[0] = 62.0
        bar.update(task, completed=600)
    assert lines[-1] == "fit: training autoencoder 600/600 (100%), done in 1m02s"


def test_batch_progress_thread_reports_without_any_advance() -> None:
    import time

    from latentim.progress import PlainProgress

    lines: list[str] = []
    with PlainProgress(interval=0.05, say=lines.append) as bar:
        bar.add_task("explore fig8_2: 48 runs", total=10, runs="0 done, 2 running, 46 left")
        time.sleep(1.3)  # the thread wakes at least once a second
    assert lines and lines[0].startswith("explore fig8_2: 48 runs 0/10 (0%), 0/s")
    assert lines[0].endswith("0 done, 2 running, 46 left")


def test_a_batch_job_gets_plain_progress_lines_on_stderr(tmp_path: Path) -> None:
    r = _latentim("iac", "-m", "pe", "-o", "out", *TWO_STEP_IAC, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "IAC runs 1/1 (100%), done in" in r.stderr  # no terminal: no rich bar
    assert "IAC runs 1/1 (100%), done in" in (tmp_path / "out" / "latentim.log").read_text()
