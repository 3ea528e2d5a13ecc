"""What every command that writes a file or folder shares: check it first, never clobber.

Four promises, one place each:

* :func:`check_output_path` refuses, before any work, an output that cannot be written:
  ``--out`` that is a file (or lies under one), a folder that is not writable, a file
  with the wrong suffix (``show --out x.txt``).
* :class:`OwnedFiles` records (in ``OUT/.latentim-outputs.json``) every file a command
  wrote, with its hash; a command overwrites or deletes only files on that record, so a
  user's file in ``OUT`` survives, and a file the user changed is never replaced.
* :func:`writer_lock` is a real lock (``filelock``) beside a store or folder, so a second
  writer is refused with one line naming the holder (pid, host, command).
* :func:`latentim.atomic.remove_stale_staging` removes ``.NAME.partial-PID`` folders whose
  process died.

>>> import tempfile
>>> root = Path(tempfile.mkdtemp())
>>> (root / "notes.txt").write_text("mine")
4
>>> owned = OwnedFiles(root, "report")
>>> owned.foreign(["notes.txt", "index.html"])
['notes.txt']
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import itertools
import json
import os
import re
import socket
import sys
import time
from collections.abc import Collection, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from latentim.atomic import atomic_write, pid_alive, remove_stale_staging
from latentim.config.base import ConfigError
from latentim.contract import (
    EXPERIMENT_FILE,
    MANIFEST_FILE,
    PROBE_DECOMPOSITION_FILE,
    PROBES_FILE,
    REGIONS_FILE,
    RUNS_FILE,
    SHARDS_DIR,
    STEPS_FILE,
)
from latentim.errors import DataError

RECORD_NAME = ".latentim-outputs.json"
RECORD_FORMAT = "latentim.outputs/1"
# the record, and the command log that every command appends to (cli/common.py)
_INTERNAL = {RECORD_NAME, ".latentim-files.json", "latentim.log"}  # .json: FILES_RECORD


# ----------------------------------------------------------------------------- checks


# The owner a record names is the command that wrote it, but for the pipeline's:
# `latentim demo` and `latentim reproduce` share that folder ("pipeline" is no command).
_PIPELINE = "pipeline"


def command_of(owner: str) -> str:
    """The command a user would type for the writer ``owner`` of an output record.

    >>> command_of("fit"), command_of("pipeline")
    ('`latentim fit`', '`latentim demo` or `latentim reproduce`')
    """
    return (
        "`latentim demo` or `latentim reproduce`" if owner == _PIPELINE else f"`latentim {owner}`"
    )


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(path.anchor or ".")


def check_output_path(
    path: str | Path,
    *,
    flag: str = "--out",
    kind: str = "folder",
    suffixes: Collection[str] = (),
) -> Path:
    """Refuse an output that cannot be written, in one line naming ``flag`` (ConfigError).

    ``kind`` is ``folder`` or ``file``; ``suffixes`` (e.g. ``(".png",)``) are the file
    suffixes the command can write.
    """
    path = Path(path)
    _check_name_lengths(path, flag)
    if kind == "file" and suffixes and path.suffix.lower() not in suffixes:
        raise ConfigError(
            f"{flag} {str(path)!r}: the file must end in {' or '.join(sorted(suffixes))}"
        )
    existing = _nearest_existing(path)
    if existing != path and not existing.is_dir():
        raise ConfigError(f"{flag} {str(path)!r}: {str(existing)!r} is a file, not a folder")
    if existing == path:
        if kind == "folder" and not path.is_dir():
            raise ConfigError(f"{flag} {str(path)!r}: exists and is a file; give a folder")
        if kind == "file" and path.is_dir():
            raise ConfigError(f"{flag} {str(path)!r}: is a folder; give a file name")
    folder = existing if existing.is_dir() else existing.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {str(path)!r}: cannot write into {str(folder)!r}")
    return path


NAME_MAX, PATH_MAX = 255, 4095  # bytes: Linux and macOS file systems


def _check_name_lengths(path: Path, flag: str) -> None:
    """A name the file system cannot hold fails late, in the log handler or halfway
    through writing (ENAMETOOLONG): refuse it before any work, as a bad value."""
    short = str(path) if len(str(path)) <= 80 else f"{str(path)[:77]}..."
    if len(os.fsencode(path)) > PATH_MAX:
        raise ConfigError(f"{flag} {short!r}: the path is longer than {PATH_MAX} bytes")
    for part in path.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise ConfigError(
                f"{flag} {short!r}: the name {part[:20]!r}... is {len(os.fsencode(part))} "
                f"bytes long; a file system holds at most {NAME_MAX}"
            )


# ----------------------------------------------------------------------------- ownership


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


_SHA256 = re.compile(r"[0-9a-f]{64}")


def _plain_relative(rel: str) -> bool:
    """A name the record may hold: relative, POSIX, no '..', '.', empty part or backslash."""
    parts = rel.split("/")
    return (
        bool(rel)
        and not rel.startswith("/")
        and "\\" not in rel
        and "\0" not in rel
        and all(p not in ("", ".", "..") for p in parts)
        and not Path(rel).is_absolute()
    )


def _linked(root: Path, rel: str) -> bool:
    """True if ``root/rel`` or a folder between root and it is a symlink (or not contained)."""
    path = root
    for part in rel.split("/"):
        path = path / part
        if path.is_symlink():
            return True
    return not (root / rel).resolve().is_relative_to(root.resolve())


def _files_under(root: Path, names: Iterable[str] | None = None) -> list[str]:
    """Relative paths of the files under ``root`` (or under its entries ``names``)."""
    tops = [root / n for n in names] if names is not None else [root]
    out = []
    for top in tops:
        if top.is_file():
            out.append(top.relative_to(root).as_posix())
        elif top.is_dir():
            for p in sorted(top.rglob("*")):
                if p.is_file() and p.name not in _INTERNAL:
                    out.append(p.relative_to(root).as_posix())
    return sorted(set(out))


class OwnedFiles:
    """The files a command (``owner``) wrote into ``root``, with their sha256.

    The record is ``root/.latentim-outputs.json``; a corrupted record is a DataError
    naming it (never silently taken as "nothing is ours").
    """

    def __init__(self, root: str | Path, owner: str, record: str = RECORD_NAME) -> None:
        self.root = Path(root)
        self.owner = owner
        self.path = self.root / record
        self.files: dict[str, str] = {}
        self.inputs: dict[str, Any] = {}  # what the files were made from (a resume compares)
        self.exists = self.path.is_file()
        if self.exists:
            self.files = self._read()

    def _read(self) -> dict[str, str]:
        try:
            data = json.loads(self.path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise DataError(
                f"{self.path}: the record of the files latentim wrote here is unreadable "
                f"({type(err).__name__}); delete it only if nothing here is yours"
            ) from None
        files = data.get("files") if isinstance(data, dict) else None
        if (
            not isinstance(data, dict)
            or data.get("format") != RECORD_FORMAT
            or not isinstance(files, dict)
            or not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items())
        ):
            raise DataError(f"{self.path}: not a latentim output record (format or files)")
        # the record is a list of files a command may replace or delete: one that names
        # anything but a plain relative name inside root, or no sha256, is damaged (or
        # crafted), and is refused whole, before anything is deleted
        bad = next(
            (k for k, v in files.items() if not _plain_relative(k) or not _SHA256.fullmatch(v)),
            None,
        )
        if bad is not None:
            shown = repr(bad) if len(bad) <= 80 else repr(bad[:77]) + "..."
            raise DataError(
                f"{self.path}: names {shown} (with hash {str(files[bad])[:16]!r}), not a file "
                "latentim writes here; the record is damaged, nothing was deleted"
            )
        inputs = data.get("inputs", {})
        self.inputs = dict(inputs) if isinstance(inputs, dict) else {}
        if data.get("owner") != self.owner:
            raise DataError(
                f"{self.root}: holds the output of {command_of(str(data.get('owner')))}, not of "
                f"{command_of(self.owner)}; choose another --out"
            )
        return dict(files)

    def all_ours(self) -> bool:
        """Every recorded file is there, as written."""
        return self.exists and all(self.is_ours(rel) for rel in self.files)

    def is_ours(self, rel: str) -> bool:
        """True if ``rel`` is on the record and unchanged since it was written (reached
        without a symlink: a link in root is never ours, nor what it points to)."""
        recorded = self.files.get(rel)
        path = self.root / rel
        return (
            recorded is not None
            and not _linked(self.root, rel)
            and path.is_file()
            and file_sha256(path) == recorded
        )

    def foreign(self, rels: Iterable[str]) -> list[str]:
        """Those of ``rels`` that exist under root and were not written (as they are) by us."""
        out = []
        for rel in rels:
            path = self.root / rel
            if (path.exists() or path.is_symlink()) and not (path.is_file() and self.is_ours(rel)):
                out.append(rel)
        return sorted(out)

    def refuse_foreign(self, rels: Iterable[str], why: str) -> None:
        bad = self.foreign(rels)
        if bad:
            more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
            raise DataError(
                f"{self.root}: {', '.join(bad[:3])}{more} not written by "
                f"{command_of(self.owner)} (or changed since) would be {why}; move them or "
                "choose another --out"
            )

    def write(self, rels: Iterable[str]) -> None:
        """Record ``rels`` (their current content) as written by us; atomic."""
        self.files = {rel: file_sha256(self.root / rel) for rel in sorted(set(rels))}
        payload = {
            "format": RECORD_FORMAT,
            "owner": self.owner,
            "files": self.files,
            "inputs": self.inputs,
        }
        atomic_write(self.path, json.dumps(payload, indent=1))
        self.exists = True

    def record_tree(self, names: Iterable[str] | None = None) -> None:
        """Record every file now under root (or under its entries ``names``)."""
        self.write(_files_under(self.root, names))

    def missing_or_changed(self, rels: Iterable[str]) -> list[str]:
        """Those of ``rels`` on the record that are gone or no longer as written."""
        return [r for r in rels if r in self.files and not self.is_ours(r)]

    def install(self, staging: Path, rels: list[str]) -> None:
        """Move ``staging/rel`` to ``root/rel`` for each rel, then delete the files of the
        previous run that this one did not rewrite; never touches a file not ours.

        Refuses (before moving anything) when a target exists that is not ours.
        """
        self.refuse_foreign(rels, "overwritten")
        linked = [r for r in rels if not _plain_relative(r) or _linked(self.root, r)]
        if linked:  # a link in root would carry the write outside it
            raise DataError(
                f"{self.root}: {linked[0]!r} lies under a symlink (or outside the folder); "
                "latentim writes only plain folders; remove the link or choose another --out"
            )
        stale = [r for r in self.files if r not in set(rels) and self.is_ours(r)]
        self.root.mkdir(parents=True, exist_ok=True)
        for rel in rels:
            target = self.root / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / rel, target)
        for rel in stale:
            (self.root / rel).unlink(missing_ok=True)
            with contextlib.suppress(OSError):  # only if empty: a user's file may be there
                (self.root / rel).parent.rmdir()
        self.write(rels)


# The record of single files a command wrote into a folder it does not own (``show -o``),
# kept apart from the folder's own record, which belongs to the command that made it.
FILES_RECORD = ".latentim-files.json"


def check_new_file(path: str | Path, owner: str, flag: str, force: bool = False) -> None:
    """Before writing the file ``path``: refuse one that exists unless latentim's record says
    ``owner`` wrote it (unchanged since), or ``force`` (ConfigError, one line)."""
    path = Path(path)
    if force or not (path.exists() or path.is_symlink()):
        return
    if not OwnedFiles(path.parent, owner, FILES_RECORD).is_ours(path.name):
        raise ConfigError(
            f"{flag} {str(path)!r}: exists and was not written by {command_of(owner)} (or was "
            "changed since); choose another file, or give --force to replace it"
        )


def record_new_files(paths: Iterable[str | Path], owner: str) -> None:
    """Record files ``owner`` just wrote (see :func:`check_new_file`), beside each."""
    for path in (Path(p) for p in paths):
        owned = OwnedFiles(path.parent, owner, FILES_RECORD)
        kept = [r for r in owned.files if r != path.name and owned.is_ours(r)]
        owned.write([*kept, path.name])


def guard_folder(
    root: str | Path,
    owner: str,
    *,
    products: Collection[str] | None,
    marker: str | None = None,
) -> OwnedFiles:
    """Before a command writes into ``root``: refuse if it would clobber a file not its own.

    ``products is None``: the command replaces the whole folder (``fit``), so every file
    in it must be on its record; a folder with its ``marker`` but no record is refused
    naming the missing record. A folder without its ``marker`` whose files are all on the record, or
    that holds only latentim's log, is cleared for the command to write afresh.

    Otherwise the command writes only the top-level ``products`` and resumes from them
    (``explore``, ``iac``): a folder with its ``marker`` is its own; in any other folder
    an existing product is refused.
    """
    root = Path(root)
    owned = OwnedFiles(root, owner)
    if not root.is_dir():
        return owned
    entries = sorted(p.name for p in root.iterdir() if p.name not in _INTERNAL)
    has_marker = marker is not None and (root / marker).exists()
    if products is not None:
        if not has_marker:
            present = [e for e in entries if e in set(products)]
            if present and marker is not None:
                raise DataError(
                    f"{root / marker}: missing, but {', '.join(present[:3])} "
                    f"{'is' if len(present) == 1 else 'are'} there: not a `latentim "
                    f"{owner}` folder, or its {marker} was deleted; choose another --out"
                )
        return owned
    if not owned.exists and has_marker:
        # a folder this command wrote (its marker is there) whose record is gone: the
        # record, not these files, is what is at fault
        more = f" and {len(entries) - 3} more" if len(entries) > 3 else ""
        raise DataError(
            f"{owned.path}: missing, so {command_of(owner)} cannot tell whether "
            f"{', '.join(entries[:3])}{more} in {root} "
            f"{'is' if len(entries) == 1 else 'are'} its own; move "
            f"{'it' if len(entries) == 1 else 'them'} or choose another --out"
        )
    owned.refuse_foreign(_files_under(root) + _odd_entries(root), "deleted")
    if marker is not None and not has_marker:
        # every file left is this command's, as it wrote it, or latentim's log, but its
        # marker is gone (a damaged folder, or one that holds only a log): clear them, so
        # that the command writes the folder afresh
        # only files still as recorded (the record's names were checked when it was read)
        for rel in [r for r in owned.files if owned.is_ours(r)]:
            (root / rel).unlink(missing_ok=True)
        for rel in ("latentim.log",):
            if not (root / rel).is_symlink():
                (root / rel).unlink(missing_ok=True)
        for folder in sorted((p for p in root.rglob("*") if p.is_dir()), reverse=True):
            with contextlib.suppress(OSError):
                folder.rmdir()
        owned.path.unlink(missing_ok=True)
    return owned


def _odd_entries(root: Path) -> list[str]:
    """Entries that are neither files nor folders (links, sockets): never ours."""
    return sorted(
        p.relative_to(root).as_posix()
        for p in root.rglob("*")
        if p.is_symlink() or not (p.is_file() or p.is_dir())
    )


def read_yaml_mapping(path: Path, keys: Collection[tuple[str, type]]) -> dict[str, Any]:
    """A YAML file a command wrote (a header): a mapping with ``keys`` of their types."""
    import yaml

    from latentim.config.yaml_io import safe_load, yaml_problem

    try:
        data = safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise DataError(f"{path}: not valid YAML {yaml_problem(err)}; it is damaged") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"{path}: cannot be read ({type(err).__name__}); it is damaged") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: not a mapping ({type(data).__name__}); it is damaged")
    missing = [k for k, _t in keys if k not in data]
    if missing:
        raise DataError(f"{path}: key(s) {', '.join(missing)} missing; it is damaged")
    for key, kind in keys:
        if not isinstance(data[key], kind) or isinstance(data[key], bool):
            raise DataError(
                f"{path}: {key} is a {type(data[key]).__name__}, not a {kind.__name__}; "
                "it is damaged"
            )
    return data


EXPERIMENT_HEADER_KEYS: tuple[tuple[str, type], ...] = (
    ("grid", dict),
    ("n_runs", int),
    ("inputs", dict),
    ("config", dict),
)


@dataclass(frozen=True)
class FolderSpec:
    """What a command writes into its output folder (see :func:`guard_folder`)."""

    owner: str
    products: tuple[str, ...] | None
    marker: str | None
    record: bool = False  # record every file written, so that a rerun knows them
    marker_keys: tuple[tuple[str, type], ...] = ()  # a YAML marker: a mapping with these


FIT = FolderSpec(
    "fit",
    products=None,
    marker=MANIFEST_FILE,
    record=True,
)
EXPLORE = FolderSpec(
    "explore",
    products=(
        EXPERIMENT_FILE,
        SHARDS_DIR,
        RUNS_FILE,
        STEPS_FILE,
        PROBES_FILE,
        PROBE_DECOMPOSITION_FILE,
        REGIONS_FILE,
    ),
    marker=EXPERIMENT_FILE,
    record=True,
    marker_keys=EXPERIMENT_HEADER_KEYS,
)
IAC = FolderSpec(
    "iac",
    products=("runs", "figures", "summary.md", "summary.json", "test_errors.csv"),
    marker="runs",
)


# What marks a folder as another command's output (besides an output record).
OUTPUT_MARKERS: dict[str, str] = {
    MANIFEST_FILE: "fit",
    EXPERIMENT_FILE: "explore",
    "zarr.json": "collect",
    "summary.md": "iac",
    "index.html": "report",
}


def refuse_other_outputs(root: str | Path, owner: str, flag: str = "--out") -> None:
    """A folder that holds another command's output is not this command's to write into."""
    root = Path(root)
    if not root.is_dir():
        return
    for name, other in OUTPUT_MARKERS.items():
        if other != owner and (root / name).is_file():
            raise ConfigError(
                f"{flag} {str(root)!r} holds the output of {command_of(other)} ({name}); "
                "choose another folder"
            )


@contextlib.contextmanager
def writing_folder(
    root: str | Path, spec: FolderSpec, *, flag: str = "--out"
) -> Iterator[OwnedFiles]:
    """Everything a command does around writing its output folder ``root``:

    check it can be written, take its lock (a second writer is refused), remove what a
    killed run left of its staging folders, refuse to clobber a file not its own, and,
    once the command succeeded, record what it wrote.
    """
    root = check_output_path(root, flag=flag)
    refuse_other_outputs(root, spec.owner, flag)
    with writer_lock(root, f"{flag} {root}"):
        remove_stale_staging(root)
        owned = guard_folder(root, spec.owner, products=spec.products, marker=spec.marker)
        if spec.marker_keys and spec.marker and (root / spec.marker).is_file():
            read_yaml_mapping(root / spec.marker, spec.marker_keys)
        yield owned
        if spec.record and root.is_dir():
            owned.record_tree(spec.products)


# ----------------------------------------------------------------------------- locks


LOCK_DIR = ".latentim-locks"  # beside the outputs: one entry, whatever is locked


def lock_path(target: str | Path) -> Path:
    """The lock file of ``target``: beside it, so it survives the target's atomic rename."""
    target = Path(target)
    return target.parent / LOCK_DIR / f"{target.name}.lock"


def _holder_text(info: dict[str, Any]) -> str:
    if not info:
        return "another process"
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(info.get("since", 0)))
    return (
        f"pid {info.get('pid')} on {info.get('host')} since {since} (`{info.get('command', '?')}`)"
    )


def _lock_info(file: Path) -> dict[str, Any]:
    try:
        info = json.loads(file.read_text() or "{}")
    except (OSError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def _holder_info() -> dict[str, Any]:
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "since": time.time(),
        "command": " ".join(["latentim", *sys.argv[1:]])[:200],
    }


_READER = ".reader-"


def _readers(lock_file: Path) -> list[dict[str, Any]]:
    """Who holds the shared lock of ``lock_file`` (its live ``NAME.lock.reader-*`` notes)."""
    found = []
    for note in sorted(lock_file.parent.glob(f"{glob.escape(lock_file.name)}{_READER}*")):
        info = _lock_info(note)
        if isinstance(info.get("pid"), int) and pid_alive(info["pid"]):
            found.append(info)
    return found


@contextlib.contextmanager
def reader_lock(target: str | Path, what: str = "") -> Iterator[None]:
    """Hold a shared lock on ``target`` (a folder or store) while reading it.

    Readers share it; :func:`writer_lock` on the same target is refused while any reader
    holds it, naming the reader, and a reader is refused while a writer holds it: a fit
    into the models folder that an explore is reading would mix old runs with new
    regions. The same ``flock`` as the writer's, taken ``LOCK_SH``; each reader leaves a
    note (``NAME.lock.reader-PID-N``) so that a refused writer can say who reads. Where the
    lock cannot be taken (no ``fcntl``, a read-only parent) nobody can write through us
    either, so reading goes on unlocked.
    """
    try:
        import fcntl
    except ImportError:  # Windows: no shared flock
        yield
        return
    target = Path(target)
    lock_file = lock_path(target)
    if not target.exists():  # nothing to protect: the reader fails on its own
        yield
        return
    try:
        lock_file.parent.mkdir(exist_ok=True)  # beside an existing target: no new parents
        fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    note = lock_file.with_name(f"{lock_file.name}{_READER}{os.getpid()}-{next(_NOTES)}")
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            raise DataError(
                f"{what or target} is being written by {_holder_text(_lock_info(lock_file))}"
                f"; wait for it to finish, or stop it (its lock is {lock_file})"
            ) from None
        with contextlib.suppress(OSError):
            note.write_text(json.dumps(_holder_info()))
        try:
            yield
        finally:
            note.unlink(missing_ok=True)
    finally:
        os.close(fd)  # drops the flock


_NOTES = itertools.count()


@contextlib.contextmanager
def writer_lock(target: str | Path, what: str = "") -> Iterator[None]:
    """Hold the lock of ``target`` (a store or folder) while writing into it.

    A second writer gets a DataError naming the holder; the lock is a ``filelock`` on
    ``.latentim-locks/NAME.lock`` beside the target (it survives the target's rename).
    """
    from filelock import FileLock, Timeout

    target = Path(target)
    lock_file = lock_path(target)
    lock_file.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(lock_file), timeout=0)
    try:
        lock.acquire()
    except Timeout:
        info = _lock_info(lock_file)
        readers = [] if info else _readers(lock_file)
        doing = "read" if readers else "written"
        raise DataError(
            f"{what or target} is being {doing} by {_holder_text(readers[0] if readers else info)}"
            f"; wait for it to finish, or stop it (its lock is {lock_file})"
        ) from None
    try:
        with contextlib.suppress(OSError), open(lock_file, "r+") as f:
            f.truncate(0)
            f.write(json.dumps(_holder_info()))
        yield
    finally:
        with contextlib.suppress(OSError), open(lock_file, "r+") as f:
            f.truncate(0)
        lock.release()
