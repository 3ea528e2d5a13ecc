"""The house's layering: a stage imports only from stages before it in the data flow.

The contracts live in pyproject.toml (``[tool.importlinter]``); ``make lint`` and this test
check them. The second test shows the check can fail: a copy of the package with one
backward import (the data set importing Chapter 8's analysis) is refused.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LINT_IMPORTS = [
    sys.executable,
    "-c",
    "from importlinter.cli import lint_imports_command as run; run()",
]


def _lint(cwd: Path, src: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.run(
        [*LINT_IMPORTS, "--no-cache"], cwd=cwd, env=env, capture_output=True, text=True
    )


def _contracts_only(pyproject: str) -> str:
    start = pyproject.index("[tool.importlinter]")
    end = pyproject.index("\n[tool.", start + 1)
    return pyproject[start:end]


def test_the_package_keeps_its_layers() -> None:
    run = _lint(REPO, REPO / "src")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "0 broken" in run.stdout


def test_a_backward_import_breaks_the_contract(tmp_path: Path) -> None:
    shutil.copytree(REPO / "src" / "latentim", tmp_path / "src" / "latentim",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    (tmp_path / "src" / "latentim" / "data" / "backward.py").write_text(
        "from latentim.report import records  # the data set reading Chapter 8\n"
    )
    (tmp_path / "pyproject.toml").write_text(_contracts_only((REPO / "pyproject.toml").read_text()))
    run = _lint(tmp_path, tmp_path / "src")
    assert run.returncode != 0
    assert "latentim.data is not allowed to import latentim.report" in run.stdout
    assert "latentim.data.backward -> latentim.report.records" in run.stdout
