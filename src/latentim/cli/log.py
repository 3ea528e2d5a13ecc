"""The command log: stderr (info; -q warnings; -v debug), the output folder's log and
``--log-file``; and :func:`result`, what a command prints on stdout."""

from __future__ import annotations

import contextlib
import logging
import os
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

import typer

from latentim.cli.options import FlagError

LOG = logging.getLogger("latentim")
LOG.addHandler(logging.NullHandler())  # before start_logging: no "last resort" echo on stderr
LOG_NAME = "latentim.log"


def _log_failed(handler: logging.Handler, exc: BaseException | None = None) -> None:
    """A handler that cannot write: one warning line, then it stays silent. Logging's own
    handleError prints "--- Logging error ---" and a traceback for every record."""
    if isinstance(handler, FolderLog):
        if handler.broken:
            return
        handler.broken = True
        why = f" ({exc.strerror or exc})" if isinstance(exc, OSError) else ""
        text = f"warning: cannot write the log {handler.path}{why}; it stops here\n"
    else:
        text = ""  # stderr itself is gone (a closed pipe): nowhere left to say it
    with contextlib.suppress(Exception):
        if text:
            sys.stderr.write(text)


class _Stderr(logging.Handler):
    """Log lines to whatever ``sys.stderr`` is at the time (a live progress bar swaps it)."""

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(record, "file_only", False):
            return
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:
            _log_failed(self)


class _ConsoleFormat(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.levelno >= logging.WARNING:
            return f"{record.levelname.lower()}: {text}"
        return text


class FolderLog(logging.Handler):
    """Appends to ``path`` once ``ready(path)`` holds; lines logged before wait in memory.

    So a command refused on bad input leaves no folder behind, and a folder that the
    command replaces at its end still gets every line of the command. ``where`` (when
    given) says where the log goes now instead, or None for "not yet": ``fit`` writes it
    into the models folder it is building (:func:`staged_log`), so that a batch job's log
    grows as the fit runs and moves into ``OUT`` with the models.
    """

    def __init__(
        self,
        path: Path,
        ready: Callable[[Path], bool],
        level: int,
        where: Callable[[], Path | None] | None = None,
    ) -> None:
        super().__init__(level)
        self.path = path
        self.ready = ready
        self.where = where or (lambda: self.path if self.ready(self.path) else None)
        self.lines: list[str] = []
        self.written = 0
        self.folder: tuple[int, int] | None = None
        self.broken = False
        self.setFormatter(logging.Formatter("%(asctime)s %(levelname)-7s %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.lines.append(self.format(record))
            self.flush()
        except Exception:
            self.handleError(record)

    def handleError(self, record: logging.LogRecord) -> None:
        _log_failed(self)

    def flush(self) -> None:
        if self.broken or not self.lines:
            return
        try:
            path = self.where()
            if path is not None:
                self._write(path)
        except OSError as exc:
            _log_failed(self, exc)

    def _write(self, path: Path) -> None:
        st = os.stat(path.parent)
        folder = (st.st_dev, st.st_ino)
        # another folder (the old one replaced, or the log moved to the staged one), or the
        # log removed: write all again. A folder renamed into place keeps its inode: its log
        # goes on where it was.
        if self.folder is not None and (folder != self.folder or not path.exists()):
            self.written = 0
        self.folder = folder
        todo = self.lines[self.written :]
        if todo:
            with open(path, "a", encoding="utf-8") as f:
                f.write("\n".join(todo) + "\n")
            self.written = len(self.lines)


def staged_log(out_log: Path, ready: Callable[[Path], bool]) -> Callable[[], Path | None]:
    """Where the log of a command that stages its folder goes now: the staging folder while
    it exists (``.OUT.partial-PID``, :func:`latentim.atomic.staging_path`), else ``out_log``
    once ``ready`` holds, else nowhere yet."""
    from latentim.atomic import staging_path

    def where() -> Path | None:
        stage = staging_path(out_log.parent)
        if stage.is_dir():
            return stage / out_log.name
        return out_log if ready(out_log) else None

    return where


def _check_log_file(log_file: Path) -> None:
    """A --log-file that cannot be appended to is a bad value (exit 2), said before the
    command runs, not a logging traceback on every line."""
    from latentim.outputs import check_output_path

    check_output_path(log_file, flag="--log-file", kind="file")
    try:
        log_file.parent.mkdir(parents=True, exist_ok=True)
        with open(log_file, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise FlagError(
            f"--log-file {str(log_file)!r}: cannot be written ({exc.strerror})"
        ) from None


def folder_ready(path: Path) -> bool:
    return path.parent.is_dir()


_HANDLERS: list[logging.Handler] = []
COMMAND_LINE: list[str] = []  # set by main(), for the log's first line


def start_logging(
    verbose: int,
    quiet: bool,
    log_file: Path | None,
    out_log: Path | None = None,
    ready: Callable[[Path], bool] = folder_ready,
    staged: bool = False,
) -> None:
    """Route the ``latentim`` logger: stderr (info; -q warnings; -v debug), ``out_log``
    (the output folder's log, once it exists; ``staged``: in the staging folder while the
    command builds it, :func:`staged_log`) and ``log_file``."""
    stop_logging()
    root = logging.getLogger()
    level = logging.DEBUG if verbose else logging.INFO
    console = _Stderr(logging.WARNING if quiet else level)
    console.setFormatter(_ConsoleFormat())
    handlers: list[logging.Handler] = [console]
    if out_log is not None:
        where = staged_log(out_log, ready) if staged else None
        handlers.append(FolderLog(out_log, ready, level, where))
    if log_file is not None:
        _check_log_file(log_file)
        handlers.append(FolderLog(log_file, folder_ready, level))
    for h in handlers:
        root.addHandler(h)
    _HANDLERS.extend(handlers)
    LOG.setLevel(level)
    root.setLevel(logging.DEBUG if verbose > 1 else logging.WARNING)
    from latentim import __version__

    line = shlex.join(["latentim", *COMMAND_LINE])
    LOG.info(f"latentim {__version__}, in {os.getcwd()}: {line}", extra={"file_only": True})


_SAID: set[str] = set()


def note_other_mujoco() -> None:
    """Say once per process, even with -q, when MuJoCo is not the documented numbers'."""
    from latentim.versions import other_mujoco_note

    note = other_mujoco_note()
    if note is not None and note not in _SAID:
        _SAID.add(note)
        LOG.warning(note)


def stop_logging() -> None:
    """Write what waits, detach the handlers (main() calls it after every command)."""
    root = logging.getLogger()
    for h in _HANDLERS:
        h.flush()
        root.removeHandler(h)
        h.close()
    _HANDLERS.clear()


def result(text: str) -> None:
    """A result (a path, a summary line): to stdout, and to the log files."""
    typer.echo(text)
    LOG.info(text, extra={"file_only": True})
