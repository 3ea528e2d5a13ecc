"""The built wheel installs into a fresh virtualenv and runs from an empty folder (slow).

What a new machine can do: the dependencies from the project's lock
(`pip install --require-hashes -r requirements.lock`, torch being the CPU wheel), then
the wheel with `--no-deps`. Run by hand: `pytest -m slow tests/cli/test_wheel_install.py`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

import latentim

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    assert r.returncode == 0, f"{cmd}: {r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    return r


def _copy_of_the_tree(dst: Path, env: dict[str, str]) -> None:
    files = _run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], REPO, env
    ).stdout.split("\0")
    for name in filter(None, files):
        if (REPO / name).is_file():
            (dst / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, dst / name)
    _run(["git", "init", "-q"], dst, env)
    _run(["git", "add", "-A"], dst, env)


def test_wheel_installs_and_runs_from_an_empty_folder(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    src = tmp_path / "src"
    src.mkdir()
    _copy_of_the_tree(src, env)
    dist = tmp_path / "dist"
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(dist),
            ".",
        ],
        src,
        env,
    )
    # setuptools leaves build/ and src/latentim.egg-info: both are ignored, nothing is new
    status = _run(["git", "status", "--porcelain", "--ignored"], src, env).stdout.splitlines()
    assert not [line for line in status if line.startswith("??")], status
    assert {"!! build/", "!! src/latentim.egg-info/"} <= set(status), status
    (wheel,) = dist.glob("latentim-*.whl")
    assert wheel.name.startswith(f"latentim-{latentim.__version__}-")
    names = zipfile.ZipFile(wheel).namelist()
    assert {"latentim/configs/thesis.yaml", "latentim/configs/demo.yaml"} <= set(names)
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    metadata = zipfile.ZipFile(wheel).read(meta).decode()
    assert "License-Expression: MIT" in metadata
    assert "Project-URL: Repository, https://github.com/latentim/latentim" in metadata

    target = tmp_path / "venv"
    venv.create(target, with_pip=True)
    py, bin_ = target / "bin" / "python", target / "bin"
    lock = REPO / "requirements.lock"
    _run(
        [str(py), "-m", "pip", "install", "-q", "--require-hashes", "-r", str(lock)], tmp_path, env
    )
    _run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)], tmp_path, env)

    empty = tmp_path / "empty"
    empty.mkdir()
    version = _run([str(bin_ / "latentim"), "--version"], empty, env).stdout
    assert version == f"latentim {latentim.__version__}\n"
    shown = _run([str(bin_ / "latentim"), "config", "show", "thesis"], empty, env).stdout
    assert shown.startswith("seed: 0\n") and "n_iterations: 5000" in shown
    iac = [str(bin_ / "latentim"), "iac", "-m", "pe", "-o", "out", "--seeds", "1", "-q"]
    for pair in ("n_iterations=2", "training_sizes=[2]", "n_test_sets=1", "test_set_size=10"):
        iac += ["--set", f"iac.{pair}"]
    r = _run(iac, empty, env)
    assert r.stdout == "out/summary.md\n" and r.stderr == ""
    assert (empty / "out" / "summary.md").is_file() and (empty / "out" / "latentim.log").is_file()
    module = _run([str(py), "-m", "latentim", "--version"], empty, env).stdout
    assert module == version
    where = _run([str(py), "-c", "import latentim; print(latentim.__file__)"], empty, env).stdout
    assert str(target) in where  # the installed wheel, not the source tree
