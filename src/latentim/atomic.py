"""Writes that a kill at any moment leaves whole or absent: one file, or one folder.

* :func:`atomic_write` writes a file's content under a temporary name, fsyncs it and
  renames it into place; :func:`atomic_path` is the same for a file something else writes
  (a compiler), given the temporary path.
* :func:`staged_folder` builds a folder as ``.NAME.TAG-PID`` beside its place, fsyncs it
  and renames it into place (``install=False``: the caller moves what it wants out of it);
  on an error the staging folder is removed.
* :func:`remove_stale_staging` removes what a killed process left of a staged folder.

>>> import tempfile
>>> root = Path(tempfile.mkdtemp())
>>> atomic_write(root / "a.txt", "one")
>>> with staged_folder(root / "models") as stage:
...     atomic_write(stage / "b.txt", b"two")
>>> (root / "a.txt").read_text(), (root / "models" / "b.txt").read_text()
('one', 'two')
>>> sorted(p.name for p in root.iterdir())
['a.txt', 'models']
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_STAGING = re.compile(r"^\.(?P<name>.+)\.(?:partial|old|creating)-(?P<pid>\d+)$")


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):  # some file systems cannot sync a directory
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield ``.NAME.tmp-PID`` beside ``target`` to write; on success it replaces ``target``,
    on an error it is removed."""
    target = Path(target)
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        _fsync_file(tmp)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)


def atomic_write(target: str | Path, content: str | bytes) -> None:
    """Write ``content`` (text as UTF-8) to ``target`` in one rename: readers see the old
    file or the new one, never a part."""
    with atomic_path(target) as tmp:
        if isinstance(content, str):
            tmp.write_text(content, encoding="utf-8")
        else:
            tmp.write_bytes(content)


def staging_path(target: str | Path, tag: str = "partial") -> Path:
    """Where this process stages ``target`` (:func:`staged_folder`): ``.NAME.TAG-PID``."""
    target = Path(target)
    return target.parent / f".{target.name}.{tag}-{os.getpid()}"


@contextmanager
def staged_folder(target: str | Path, tag: str = "partial", install: bool = True) -> Iterator[Path]:
    """Yield a fresh ``.NAME.TAG-PID`` folder beside ``target``.

    On success (``install=True``) its files are fsynced and it replaces ``target`` (a folder
    already there is moved to ``.NAME.old-PID`` first, then deleted). With ``install=False``
    the caller moves what it wants into place and the staging folder is deleted at the end.
    On an error the staging folder is deleted and ``target`` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    stage = staging_path(target, tag)
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir()
    try:
        yield stage
        if install:
            _fsync_tree(stage)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    if not install:
        shutil.rmtree(stage, ignore_errors=True)
        return
    old = target.parent / f".{target.name}.old-{os.getpid()}"
    if target.exists():
        target.rename(old)
    stage.rename(target)
    _fsync_dir(target.parent)
    if old.exists():
        shutil.rmtree(old, ignore_errors=True)


def _fsync_tree(folder: Path) -> None:
    for dirpath, _, filenames in os.walk(folder):
        for name in filenames:
            path = Path(dirpath) / name
            if path.is_file() and not path.is_symlink():
                _fsync_file(path)
        _fsync_dir(Path(dirpath))


def pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_staging(target: str | Path) -> list[Path]:
    """Delete ``.NAME.partial-PID`` (and ``.old-`` / ``.creating-``) folders beside
    ``target`` whose process is gone: what a kill -9 left of a staged folder."""
    target = Path(target)
    parent = target.parent
    removed: list[Path] = []
    if not parent.is_dir():
        return removed
    for entry in parent.iterdir():
        m = _STAGING.match(entry.name)
        if m is None or m.group("name") != target.name or pid_alive(int(m.group("pid"))):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed
