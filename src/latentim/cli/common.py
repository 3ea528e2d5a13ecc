"""What every command shares: the shared flags, config loading, choices and the log.

The flag rule (docs/cli.md): a flag that two commands have means the same thing on
both, with the same short name, help and default. The Annotated aliases below are
the only definitions of the shared flags; a command takes the ones that apply to it.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
import typer.main

from latentim.config import (
    ConfigError,
    LatentIMConfig,
    load_config,
    load_config_dict,
    load_yaml_text,
)
from latentim.errors import LatentIMError
from latentim.parallel import BACKENDS, check_backend
from latentim.pipeline import check_region_formers

LOG = logging.getLogger("latentim")
LOG.addHandler(logging.NullHandler())  # before start_logging: no "last resort" echo on stderr
LOG_NAME = "latentim.log"

# ------------------------------------------------------------------ the shared flags
CONFIG_HELP = (
    "config: a YAML file or a bundled name (demo, thesis); `latentim config show NAME` prints it"
)
SET_HELP = "override one config value, KEY=VALUE (repeatable), e.g. --set iac.epsilon=0.2"
SEED_HELP = "root seed of every random stream (the same as --set seed=N)"
JOBS_HELP = "worker processes; 0 = one per CPU core"
QUIET_HELP = "no progress bars, no info lines; warnings, errors and results still print"
VERBOSE_HELP = "more log lines on stderr: -v debug lines of latentim, -vv of every library too"
LOG_FILE_HELP = "also append the log to FILE (a command that writes OUT logs to OUT/latentim.log)"
PLUGIN_HELP = (
    "import MODULE first, which registers your region formers and strategies (repeatable;"
    " installed latentim.plugins entry points are always imported; docs/plugins.md)"
)

ConfigOpt = Annotated[str, typer.Option("--config", "-c", help=CONFIG_HELP)]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help=SET_HELP, metavar="KEY=VALUE")]
SeedOpt = Annotated[int | None, typer.Option("--seed", help=SEED_HELP, metavar="N")]
JobsOpt = Annotated[int, typer.Option("--n-jobs", "-j", help=JOBS_HELP, metavar="N")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)]
VerboseOpt = Annotated[
    int, typer.Option("--verbose", "-v", count=True, help=VERBOSE_HELP, show_default=False)
]
LogFileOpt = Annotated[Path | None, typer.Option("--log-file", help=LOG_FILE_HELP, metavar="FILE")]
PluginOpt = Annotated[
    list[str] | None, typer.Option("--plugin", help=PLUGIN_HELP, metavar="MODULE")
]
DEFAULT_JOBS = 1


def out_option(what: str) -> Any:
    """``-o/--out``: where the command writes (``what`` says which kind of thing)."""
    return typer.Option("--out", "-o", help=f"where to write: {what}")


# ------------------------------------------------------------------------- choices
class FlagError(LatentIMError):
    """A flag's value was refused (exit code 2, like ConfigError).

    Not a ValueError on purpose: raised from a Typer ``parser``, it must pass through
    pydantic's validation unwrapped so that the user sees our one line.
    """


class Choice:
    """A flag whose value is one of ``choices`` (or, ``many=True``, a comma-separated
    list of them, e.g. ``fit,explore,report``). ``open_=True`` lets other names pass,
    to be checked where they are looked up (a config's own grid, a user's strategy).

    ``metavar`` lists the choices in --help; ``complete`` completes them in the shell.
    A refused value is one line: ``--method = 'x': choose pe or v``.
    """

    def __init__(
        self, flag: str, choices: Sequence[str], many: bool = False, open_: bool = False
    ) -> None:
        self.flag = flag
        self.choices = tuple(choices)
        self.many = many
        self.open = open_
        names = "|".join(self.choices) + ("|NAME" if open_ else "")
        self.metavar = f"[{names}]" + (",..." if many else "")

    def __call__(self, value: Any) -> Any:
        if value is None or isinstance(value, tuple):
            return value
        text = str(value)
        items = tuple(v.strip() for v in text.split(",") if v.strip()) if self.many else (text,)
        if not items:
            raise FlagError(f"{self.flag} = {text!r}: empty list")
        unknown = [v for v in items if v not in self.choices]
        if unknown and not self.open:
            listed = ", ".join(self.choices[:-1]) + f" or {self.choices[-1]}"
            what = f"unknown {', '.join(unknown)}; choose from" if self.many else "choose"
            raise FlagError(f"{self.flag} = {text!r}: {what} {listed}")
        return items if self.many else items[0]

    def complete(self, incomplete: str) -> list[str]:
        head, _, last = incomplete.rpartition(",") if self.many else ("", "", incomplete)
        prefix = f"{head}," if head else ""
        return [prefix + c for c in self.choices if c.startswith(last)]

    def option(self, *names: str, help: str, **kwargs: Any) -> Any:
        """The ``typer.Option`` that parses, lists and completes this choice."""
        return typer.Option(
            *names,
            parser=self,
            metavar=self.metavar,
            autocompletion=self.complete,
            help=help,
            **kwargs,
        )


# ------------------------------------------------------------- where heavy stages run
BACKEND = Choice("--backend", BACKENDS)
BackendOpt = Annotated[
    str, BACKEND.option("--backend", help="loky (local cores), dask (a cluster) or sequential")
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        help="Dask scheduler address, e.g. tcp://host:8786 (with --backend dask only; "
        "the connection and handshake time out after distributed.comm.timeouts.connect)",
    ),
]


def check_backend_options(backend: str, scheduler: str | None) -> None:
    """``--backend`` / ``--scheduler``: ConfigError (one line, exit 2) unless usable."""
    check_backend(backend, scheduler)


# ------------------------------------------------------------------------- plug-ins
def plugin_option() -> Any:
    """``--plugin MODULE`` as a click parameter, for the commands that run a stage.

    latentim.cli.build_command adds it to each of them (with :func:`load_user_parts`
    run before the command), so that no command has to declare it.
    """
    probe = typer.Typer(add_completion=False)

    @probe.command()
    def _probe(plugin: PluginOpt = None) -> None:
        """Only its parameter is used."""

    (param,) = typer.main.get_command(probe).params
    return param


def load_user_parts(modules: Sequence[str] | None) -> None:
    """Import the installed entry points' plug-ins, then each ``--plugin MODULE``."""
    from latentim.plugins import load_entry_points, load_plugins

    load_entry_points()
    load_plugins(modules or ())


# ------------------------------------------------------------------------- configs
def parse_overrides(pairs: list[str] | None) -> dict[str, Any]:
    """Turn ``["exploration.epsilon=0.5", ...]`` into a nested dict (values parsed as YAML)."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise ConfigError(f"--set {pair!r}: expected KEY=VALUE, e.g. exploration.epsilon=0.5")
        key, raw = pair.split("=", 1)
        parts = key.strip().split(".")
        if not all(p.strip() for p in parts):
            raise ConfigError(f"--set {pair!r}: KEY must be dotted names, e.g. exploration.epsilon")
        node = out
        for i, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(
                    f"--set {pair!r}: {'.'.join(parts[: i + 1])} was set to a value by an "
                    "earlier --set, it cannot also hold keys"
                )
            node = child
        node[parts[-1]] = load_yaml_text(raw, f"--set {key.strip()}")
    return out


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(merged.get(k), dict):
            merged[k] = _merge(merged[k], v)
        else:
            merged[k] = v
    return merged


def resolve_config(
    path: str | Path | None, overrides: list[str] | None = None, seed: int | None = None
) -> LatentIMConfig:
    """Load a config file (or a bundled name such as ``demo``), apply ``--set`` overrides,
    then ``--seed``; its region formers must be registered (built-in or a plug-in's)."""
    cfg = load_config(path)
    source = str(path or "thesis")
    extra = parse_overrides([*(overrides or []), *([] if seed is None else [f"seed={seed}"])])
    if extra:
        source = f"{path or 'thesis'} + {'--set' if overrides else '--seed'}"
        cfg = load_config_dict(_merge(cfg.model_dump(), extra), source=source)
    check_region_formers(cfg, source)
    LOG.debug(f"config {path or 'thesis'}, overrides {extra or 'none'}: seed {cfg.seed}")
    return cfg


# ----------------------------------------------------------------------------- log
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
    command replaces at its end (``fit`` swaps in the new models folder) still gets
    every line of the command.
    """

    def __init__(self, path: Path, ready: Callable[[Path], bool], level: int) -> None:
        super().__init__(level)
        self.path = path
        self.ready = ready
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
        if self.broken or not self.lines or not self.ready(self.path):
            return
        try:
            self._write()
        except OSError as exc:
            _log_failed(self, exc)

    def _write(self) -> None:
        st = os.stat(self.path.parent)
        folder = (st.st_dev, st.st_ino)
        if self.folder is not None and (folder != self.folder or not self.path.exists()):
            self.written = 0  # the folder was replaced, or the log removed: write all again
        self.folder = folder
        todo = self.lines[self.written :]
        if todo:
            with open(self.path, "a", encoding="utf-8") as f:
                f.write("\n".join(todo) + "\n")
            self.written = len(self.lines)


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
) -> None:
    """Route the ``latentim`` logger: stderr (info; -q warnings; -v debug), ``out_log``
    (the output folder's log, once it exists) and ``log_file``."""
    stop_logging()
    root = logging.getLogger()
    level = logging.DEBUG if verbose else logging.INFO
    console = _Stderr(logging.WARNING if quiet else level)
    console.setFormatter(_ConsoleFormat())
    handlers: list[logging.Handler] = [console]
    if out_log is not None:
        handlers.append(FolderLog(out_log, ready, level))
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
