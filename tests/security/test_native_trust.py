"""The fused kernel is loaded only from a trusted cache, and only the library we built.

Every load runs in a child process: on a library that is not ours, the old code ran its
constructor (a planted file) or died of SIGBUS (a truncated one).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from latentim.cli import main
from latentim.exploration import native
from latentim.exploration.synthetic import write_synthetic_inputs

pytestmark = pytest.mark.skipif(
    native._compiler() is None or sys.platform == "win32", reason="needs a C compiler"
)

LOAD = (
    "from latentim.exploration.native import load_kernel;"
    "k = load_kernel(); print(k.path); print(k.lanes)"
)


def _load(cache: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "LATENTIM_CACHE_DIR": str(cache)}
    return subprocess.run(
        [sys.executable, "-c", LOAD], env=env, capture_output=True, text=True, timeout=300
    )


def _planted(tmp_path: Path, marker: Path) -> Path:
    """A library whose constructor leaves ``marker``: proof that it was loaded."""
    src = tmp_path / "evil.c"
    src.write_text(
        "#include <stdio.h>\n"
        "__attribute__((constructor)) static void pwn(void) {\n"
        f'  FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n'
        "}\n"
        "int latentim_vector_lanes(void) { return 8; }\n"
    )
    lib = tmp_path / "evil.so"
    cc = native._compiler()
    assert cc is not None
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    return lib


@pytest.fixture(scope="module")
def first_build(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    cache = tmp_path_factory.mktemp("first") / "cache"
    cache.mkdir(mode=0o700)
    proc = _load(cache)
    assert proc.returncode == 0, proc.stderr
    lib = Path(proc.stdout.split()[0])
    assert lib.parent == cache / "kernels"
    return cache, lib.name


@pytest.fixture
def built(first_build: tuple[Path, str], tmp_path: Path) -> tuple[Path, Path]:
    """A private cache with the real kernel built in it: (cache, library)."""
    cache = tmp_path / "cache"
    shutil.copytree(first_build[0], cache)  # modes kept: as private as the first build
    return cache, cache / "kernels" / first_build[1]


def _digest(lib: Path) -> str:
    return native._sha256(lib)


def _recorded(lib: Path) -> str:
    return native._sidecar(lib).read_text().strip()


def test_the_build_records_its_digest_and_is_private(built: tuple[Path, Path]) -> None:
    cache, lib = built
    assert _recorded(lib) == _digest(lib)
    assert (cache / "kernels").stat().st_mode & 0o077 == 0
    assert not list(lib.parent.glob("*.tmp"))  # built under a temporary name, renamed


@pytest.mark.parametrize("sidecar", ["stale", "none", "forged"])
def test_a_planted_library_is_rebuilt_never_loaded(
    built: tuple[Path, Path], tmp_path: Path, sidecar: str
) -> None:
    cache, lib = built
    marker = tmp_path / "constructor-ran"
    evil = _planted(tmp_path, marker)
    shutil.copyfile(evil, lib)  # at the name anyone can compute
    if sidecar == "none":
        native._sidecar(lib).unlink()
    elif sidecar == "forged":  # its own digest, but a library others may write to
        native._sidecar(lib).write_text(_digest(lib))
        lib.chmod(0o666)
    proc = _load(cache)
    assert proc.returncode == 0, proc.stderr
    assert not marker.exists(), "the planted library's constructor ran"
    assert proc.stdout.split()[1] in ("8", "16")
    assert _recorded(lib) == _digest(lib) != native._sha256(evil)


def test_a_planted_symlink_is_not_followed(built: tuple[Path, Path], tmp_path: Path) -> None:
    cache, lib = built
    marker = tmp_path / "constructor-ran"
    evil = _planted(tmp_path, marker)
    lib.unlink()
    lib.symlink_to(evil)
    native._sidecar(lib).write_text(_digest(evil))
    proc = _load(cache)
    assert proc.returncode == 0, proc.stderr
    assert not marker.exists()
    assert not lib.is_symlink()


@pytest.mark.parametrize("damage", ["truncated", "empty", "wrong hash"])
def test_a_damaged_library_is_rebuilt(built: tuple[Path, Path], damage: str) -> None:
    cache, lib = built
    size = lib.stat().st_size
    if damage == "truncated":
        data = lib.read_bytes()
        lib.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        lib.write_bytes(b"")
    else:
        native._sidecar(lib).write_text("0" * 64)
    proc = _load(cache)
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr}"  # was -7: SIGBUS
    assert _recorded(lib) == _digest(lib)
    assert lib.stat().st_size == size  # rebuilt whole


@pytest.mark.parametrize("where", ["kernels", "cache"])
@pytest.mark.parametrize("mode", [0o770, 0o707, 0o777])
def test_an_untrusted_folder_is_refused_with_one_line(
    built: tuple[Path, Path], tmp_path: Path, where: str, mode: int
) -> None:
    cache, lib = built
    marker = tmp_path / "constructor-ran"
    evil = _planted(tmp_path, marker)
    shutil.copyfile(evil, lib)
    native._sidecar(lib).write_text(_digest(lib))  # consistent: only the folder betrays it
    folder = cache / "kernels" if where == "kernels" else cache
    folder.chmod(mode)
    proc = _load(cache)
    assert proc.returncode != 0
    assert not marker.exists()
    last = proc.stderr.strip().splitlines()[-1]
    assert "untrusted kernel cache" in last and str(folder) in last and "chmod go-w" in last


def test_a_folder_of_another_user_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("LATENTIM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(os, "getuid", lambda: os.stat(tmp_path).st_uid + 1)
    native.forget_kernel()
    try:
        with pytest.raises(native.NativeKernelUnavailable, match="not by you"):
            native.load_kernel()
    finally:
        native.forget_kernel()


def test_the_cli_falls_back_or_refuses_on_an_untrusted_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    cache = tmp_path / "cache"
    (cache / "kernels").mkdir(parents=True)
    (cache / "kernels").chmod(0o777)
    monkeypatch.setenv("LATENTIM_CACHE_DIR", str(cache))
    native.forget_kernel()
    models = tmp_path / "models"
    write_synthetic_inputs(models / "exploration_inputs.npz", n=300, region_counts=[5])
    args = ["explore", "--inputs", str(models), "-q", "--runs", "1", "--methods", "random"]
    args += ["--set", "exploration.steps=2", "--set", "exploration.probe_every=1"]
    try:
        with pytest.raises(SystemExit) as exit_info:
            main([*args, "--out", str(tmp_path / "a"), "--set", "exploration.engine_kernel=native"])
        assert exit_info.value.code == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "untrusted kernel cache" in err, err
        # auto: torch, with a warning
        with (
            pytest.raises(SystemExit) as exit_info,
            pytest.warns(RuntimeWarning, match="untrusted"),
        ):
            main([*args, "--out", str(tmp_path / "b")])
        assert exit_info.value.code == 0
    finally:
        native.forget_kernel()
