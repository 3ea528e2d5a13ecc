"""An install that says the truth (issue 19): `make dist`, the wheel with ``[exact]`` in a
fresh virtualenv, the pins of ``[exact]``, and the note when MuJoCo is another version.

The fresh virtualenv sees this environment's packages through a ``.pth`` line and pip
runs with ``--no-index``: every dependency must be satisfied by what is installed, nothing
is downloaded (a PyPI torch would be the multi-GB CUDA build).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest
import yaml

import latentim
from latentim import versions
from latentim.cli import log as cli_log
from latentim.cli import main

REPO = Path(__file__).resolve().parents[1]


def _lock_pins() -> dict[str, str]:
    pins = re.findall(
        r"^([a-z0-9_.-]+)==([^ \\\n]+)", (REPO / "requirements.lock").read_text(), re.M
    )
    return dict(pins)


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def test_exact_extra_pins_the_locked_versions_of_the_deciding_libraries() -> None:
    exact = dict(p.split("==") for p in _pyproject()["project"]["optional-dependencies"]["exact"])
    assert sorted(exact) == sorted(versions.DECIDING_LIBRARIES)
    lock = _lock_pins()
    for name, version in exact.items():
        assert lock[name].split("+")[0] == version, name  # torch: 2.13.0+cpu in the lock
    assert versions.DOCUMENTED_MUJOCO == exact["mujoco"] == lock["mujoco"]


def test_dist_target_builds_both_and_runs_twine_check() -> None:
    makefile = (REPO / "Makefile").read_text()
    recipe = makefile.split("\ndist:", 1)[1].split("\n\n", 1)[0]
    assert "-m build --no-isolation --outdir dist ." in recipe
    assert "twine check --strict dist/*" in recipe


def test_one_note_when_mujoco_is_another_version(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    real = versions.library_versions
    monkeypatch.setattr(versions, "library_versions", lambda: {**real(), "mujoco": "4.1.0"})
    monkeypatch.setattr(cli_log, "_SAID", set())
    for args in (
        ["fit", "--data", str(tmp_path / "none.zarr"), "--out", str(tmp_path / "m"), "-q"],
        ["collect", "-c", "demo", "--out", str(tmp_path / "s.zarr"), "--backend", "dask", "-q"],
        ["reproduce", "--out", str(tmp_path / "r"), "--stages", "report", "-q"],
    ):
        monkeypatch.setattr(cli_log, "_SAID", set())
        with pytest.raises(SystemExit):
            main(args)
        notes = [ln for ln in capsys.readouterr().err.splitlines() if "MuJoCo" in ln]
        assert notes == [
            "warning: MuJoCo 4.1.0 is installed; the documented numbers were made with MuJoCo "
            "4.0.1, and the simulated effects differ between versions. For the same numbers: "
            'pip install "mujoco==4.0.1" (or "latentim[exact]" for every library the lock pins)'
        ], args


def test_no_note_with_the_documented_mujoco() -> None:
    assert versions.library_versions()["mujoco"] == versions.DOCUMENTED_MUJOCO  # this install
    assert versions.other_mujoco_note() is None


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> str:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{cmd}: {r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    return r.stdout + r.stderr


def _copy_of_the_tree(dst: Path, env: dict[str, str]) -> None:
    files = _run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], REPO, env)
    for name in filter(None, files.split("\0")):
        if (REPO / name).is_file():
            (dst / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, dst / name)


def test_the_wheel_installs_with_exact_into_a_fresh_venv_and_runs(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    src = tmp_path / "src"
    _copy_of_the_tree(src, env)
    # `make dist`'s recipe, with this interpreter
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", "dist", "."], src, env)
    built = sorted(str(p) for p in (src / "dist").iterdir())
    said = _run([sys.executable, "-m", "twine", "check", "--strict", *built], src, env)
    assert said.count("PASSED") == 2, said
    (wheel,) = (src / "dist").glob("latentim-*.whl")
    assert (src / "dist" / f"latentim-{latentim.__version__}.tar.gz").is_file()
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"latentim/configs/thesis.yaml", "latentim/exploration/fused_mlp.c"} <= names

    # a virtualenv inside a git clone: its latentim must still say it is a wheel's
    clone = tmp_path / "clone"
    clone.mkdir()
    _run(["git", "init", "-q"], clone, env)
    target = clone / ".venv"
    venv.create(target)  # no pip, no setuptools of its own: ours install into it
    py = target / "bin" / "python"
    purelib = _run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], clone, env
    )
    ours = [p for p in sys.path if p.endswith("site-packages")] or [
        sysconfig.get_paths()["purelib"]
    ]
    Path(purelib.strip(), "zz_deps.pth").write_text("\n".join(ours) + "\n")
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(py),
            "install",
            "-q",
            "--no-index",
            f"latentim[exact] @ {wheel.as_uri()}",
        ],
        clone,
        env,
    )
    where = _run([str(py), "-c", "import latentim; print(latentim.__file__)"], clone, env)
    assert where.startswith(str(target)), where  # the wheel's files, not the source tree

    empty = tmp_path / "empty"
    empty.mkdir()
    latentim_bin = str(target / "bin" / "latentim")
    assert _run([latentim_bin, "--version"], empty, env) == f"latentim {latentim.__version__}\n"
    small = ["-c", "demo", "--set", "tabletop.collection.n_per_combination=1", "-q"]
    said = _run([latentim_bin, "collect", "--out", "data.zarr", *small], empty, env)
    assert "MuJoCo" not in said  # the documented version came with [exact]
    said = _run([latentim_bin, "data", "check", "data.zarr"], empty, env)
    assert f"(code {latentim.__version__})" in said, said  # no commit: a wheel
    commit = _run(
        [str(py), "-c", "from latentim.versions import *; print(code_commit())"], empty, env
    )
    assert commit.strip() == versions.FROM_A_WHEEL


def test_a_checkout_records_its_commit() -> None:
    commit = versions.code_commit()
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True
    ).stdout.strip()
    assert commit.split("+")[0] == head
    assert versions.code_provenance() == {"version": latentim.__version__, "commit": commit}


def test_experiment_header_carries_latentim_version_and_commit(tmp_path: Path) -> None:
    from latentim.config import load_config
    from latentim.exploration.runner import Grid, _experiment_header
    from latentim.exploration.synthetic import write_synthetic_inputs

    config = load_config("demo")
    inputs = write_synthetic_inputs(tmp_path / "exploration_inputs.npz", n=50, region_counts=[2])
    header = _experiment_header(config, inputs, Grid.named(config, "fig8_2"), 3)
    assert header["latentim"] == versions.code_provenance()
    assert yaml.safe_load(yaml.safe_dump(header))["latentim"]["version"] == latentim.__version__
