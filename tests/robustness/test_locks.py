"""Two writers at once: the second is refused with one line naming the holder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from latentim.outputs import lock_path

from .conftest import LATENTIM, REPO, Artefacts, run_cli

HOLD = """
import sys, time
from latentim.outputs import writer_lock
with writer_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


def _hold(target: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(target)], stdout=subprocess.PIPE, text=True, env=env
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def _commands(a: Artefacts, tmp: Path) -> dict[str, tuple[Path, list[str]]]:
    """Each writing command and the folder (or store) it writes."""
    exp = tmp / "exp"
    return {
        "collect": (tmp / "s.zarr", a.collect_args(tmp / "s.zarr")),
        "fit": (tmp / "models", a.fit_args(a.store, tmp / "models")),
        "explore": (exp, a.explore_args(a.models, exp)),
        "iac": (tmp / "iac", a.iac_args(tmp / "iac")),
        "report": (tmp / "r", ["report", str(a.experiment), "--out", str(tmp / "r")]),
        "demo": (tmp / "demo", ["demo", "--out", str(tmp / "demo"), "--stages", "iac"]),
    }


@pytest.mark.parametrize("name", ["collect", "fit", "explore", "iac", "report", "demo"])
def test_a_second_writer_is_refused_naming_the_holder(
    artefacts: Artefacts, tmp_path: Path, name: str
) -> None:
    target, args = _commands(artefacts, tmp_path)[name]
    holder = _hold(target)
    try:
        result = run_cli(args)
        assert result.code == 1, result.err
        line = result.one_error_line()
        assert f"is being written by pid {holder.pid} on " in line, line
        assert not target.exists() or name in ("explore",) or not any(target.iterdir())
    finally:
        holder.kill()
        holder.wait()


def test_two_collects_into_one_new_store(artefacts: Artefacts, tmp_path: Path) -> None:
    """The real race: one collects, the other is refused while it runs, then resumes."""
    out = tmp_path / "s.zarr"
    args = artefacts.collect_args(out)
    bigger = [a.replace("n_per_combination=4", "n_per_combination=12") for a in args]
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OMP_NUM_THREADS": "1"}
    first = subprocess.Popen(
        [*LATENTIM, *bigger], cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and first.poll() is None:
            try:
                if json.loads(lock_path(out).read_text() or "{}").get("pid") == first.pid:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.05)
        second = run_cli(bigger)
        still_running = first.poll() is None
    finally:
        first.wait(timeout=300)
    assert first.returncode == 0, first.stderr
    if still_running:  # the usual case; on a very fast machine the first may be done
        assert second.code == 1
        assert f"is being written by pid {first.pid}" in second.one_error_line()
    again = run_cli(bigger)  # the lock is free again
    assert again.code == 0, again.err


def test_a_killed_holder_frees_the_lock(tmp_path: Path) -> None:
    target = tmp_path / "exp"
    holder = _hold(target)
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    from latentim.outputs import writer_lock

    with writer_lock(target):  # the kernel dropped the dead process's lock
        pass
