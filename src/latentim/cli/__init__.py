"""The ``latentim`` command line: one Typer app; each stage registers its commands.

Streams: results and paths go to stdout; progress bars and log lines to stderr
(docs/cli.md). Every failure a user can fix is one line on stderr and exit code 2
(a bad value) or 1 (bad data), never a traceback.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import importlib
import inspect
import logging
import math
import os
import signal
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from types import UnionType
from typing import Annotated, Any, Union, get_args, get_origin, get_type_hints

import typer
from pydantic import BaseModel

from latentim import __version__
from latentim.cli.log import COMMAND_LINE, LOG, stop_logging
from latentim.cli.options import FlagError, load_user_parts, plugin_option
from latentim.config import ConfigError
from latentim.config.exploration import GridSpec
from latentim.config.iac import IACConfig
from latentim.config.report import ReportConfig
from latentim.config.tabletop import CollectionConfig
from latentim.errors import LatentIMError

app = typer.Typer(
    name="latentim",
    help="Intrinsically motivated exploration: IAC (Chapter 5) and LatentIM (Chapters 6-8).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are literal: "[m]" and "[default: x]" stay visible
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"latentim {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            "-V",
            callback=_print_version,
            is_eager=True,
            help="print the version and exit",
        ),
    ] = False,
) -> None:
    import rich

    # Progress bars draw on rich's global console: stderr, so stdout holds only results.
    rich.reconfigure(stderr=True)


def _register_commands() -> None:
    # Each module imports its heavy dependencies inside its commands: `--help` stays fast.
    from latentim.cli import (
        config_commands,
        data,
        demo,
        explore,
        fit,
        iac,
        report,
        reproduce,
        sensitivity,
    )

    for module in (config_commands, iac, demo, data, fit, explore, report, reproduce, sensitivity):
        module.register(app)


_register_commands()


def field_range(model: type[BaseModel], name: str) -> tuple[float | None, float | None]:
    """The ``ge``/``le`` bounds of a pydantic Field: a flag that sets it takes the same range.

    >>> from latentim.config.report import ReportConfig
    >>> field_range(ReportConfig, "dpi")
    (50, 300)
    """
    low = high = None
    for bound in model.model_fields[name].metadata:
        low = getattr(bound, "ge", low)
        high = getattr(bound, "le", high)
    return low, high


# Numeric options by name: the same name means the same thing in every command. An option
# with no range of its own gets this one; ``None`` bounds: any finite value, the command
# checks it against the config (e.g. --r-path against tabletop.path.r_path). An option that
# stands for a config value takes that Field's range.
NUMERIC_OPTIONS: dict[str, tuple[float | None, float | None]] = {
    "--n-jobs": field_range(CollectionConfig, "n_jobs"),  # <= 0: all cores
    "--seeds": field_range(IACConfig, "n_seeds"),
    "--runs": field_range(GridSpec, "runs"),
    "--seed": (0, 2**32 - 1),  # narrower than the config field seed (up to 2**63 - 1)
    "--vae-seeds": (0, 1000),
    "--index": (0, 2**63 - 1),
    "--folds": (2, None),  # at most the interactions: checked by data predictability
    "--per-cell": (1, 100_000),  # data poses: interactions re-simulated per cell
    "--dpi": field_range(ReportConfig, "dpi"),
    "--smoothing-window": field_range(ReportConfig, "smoothing_window"),
    "--kruskal-from": field_range(ReportConfig, "kruskal_from"),
    "--kruskal-to": field_range(ReportConfig, "kruskal_to"),
    "--lift-threshold": (0, 1),  # (0, 1] m
    "--r-path": (None, None),
    "--phi-path": (None, None),
    "--yaw": (None, None),
}
_OPEN_BELOW = {"--lift-threshold"}


@dataclass(frozen=True)
class NumericOption:
    """A number-valued option of one command, with the range it is checked against."""

    command: str  # e.g. "latentim data check"
    param: str  # the callback's parameter name
    flag: str  # e.g. "--lift-threshold"
    kind: type  # int or float
    low: float | None
    high: float | None
    low_open: bool


def _number_kind(hint: Any) -> type | None:
    """int / float for ``int``, ``float | None``, ``Annotated[int | None, ...]``; else None."""
    if get_origin(hint) is Annotated:
        hint = get_args(hint)[0]
    if get_origin(hint) in (Union, UnionType):
        kinds = [a for a in get_args(hint) if a is not type(None)]
        hint = kinds[0] if len(kinds) == 1 else None
    return hint if hint in (int, float) else None


def _commands(command: Any, path: str) -> Iterator[tuple[str, Any]]:
    yield path, command
    for name, sub in sorted((getattr(command, "commands", None) or {}).items()):
        yield from _commands(sub, f"{path} {name}")


def numeric_options(command: Any) -> list[NumericOption]:
    """Every option of the command tree whose value is a number, with its range."""
    out = []
    for path, cmd in _commands(command, "latentim"):
        callback = getattr(cmd, "callback", None)
        if callback is None:
            continue
        hints = get_type_hints(inspect.unwrap(callback), include_extras=True)
        for param in cmd.params:
            if getattr(param, "count", False):  # -v, -vv: a counter, never given a value
                continue
            kind = _number_kind(hints.get(param.name))
            if kind is None:
                continue
            longs = [o for o in param.opts if o.startswith("--")]
            flag = longs[0] if longs else f"--{param.name}"
            low, high = NUMERIC_OPTIONS.get(flag, (None, None))
            out.append(NumericOption(path, param.name, flag, kind, low, high, flag in _OPEN_BELOW))
        # the options of the same command share one callback
    return out


def _check_number(opt: NumericOption, value: Any) -> None:
    if value is None or isinstance(value, bool):
        return
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{opt.flag} = {value}: must be a finite number")
    low_ok = opt.low is None or (value > opt.low if opt.low_open else value >= opt.low)
    if not low_ok or (opt.high is not None and value > opt.high):
        low = "-inf" if opt.low is None else str(opt.low)
        high = "inf" if opt.high is None else str(opt.high)
        bracket = "(" if opt.low_open else "["
        raise ConfigError(f"{opt.flag} = {value}: must lie in {bracket}{low}, {high}]")


# Output options: checked (writable, a folder or a file of the right kind) before the
# command does any work. (command, flag) -> (kind, suffixes); any other --out is a folder.
OUTPUT_OPTIONS: dict[tuple[str, str], tuple[str, tuple[str, ...]]] = {
    ("latentim show", "--out"): ("file", (".png",)),
    ("latentim show", "--gif"): ("file", (".gif",)),
    ("latentim data predictability", "--out"): ("file", (".csv",)),
    ("latentim data poses", "--out"): ("file", (".csv",)),
}


def output_options(command: Any) -> list[tuple[str, str, str, str, tuple[str, ...]]]:
    """(command path, parameter, flag, kind, suffixes) of every output option."""
    out = []
    for path, cmd in _commands(command, "latentim"):
        for param in getattr(cmd, "params", []):
            for flag in (o for o in param.opts if o.startswith("--")):
                if flag == "--out" or (path, flag) in OUTPUT_OPTIONS:
                    kind, suffixes = OUTPUT_OPTIONS.get((path, flag), ("folder", ()))
                    out.append((path, str(param.name), flag, kind, suffixes))
    return out


def _checked(
    callback: Callable[..., Any],
    options: list[NumericOption],
    outputs: list[tuple[str, str, str, str, tuple[str, ...]]],
) -> Callable[..., Any]:
    @functools.wraps(callback)
    def run(*args: Any, **kwargs: Any) -> Any:
        from latentim.outputs import check_output_path

        for opt in options:
            _check_number(opt, kwargs.get(opt.param))
        for _path, param, flag, kind, suffixes in outputs:
            if kwargs.get(param) is not None:
                check_output_path(kwargs[param], flag=flag, kind=kind, suffixes=suffixes)
        return callback(*args, **kwargs)

    return run


def takes_plugins(command: Any) -> bool:
    """A command that reads a config or runs a stage (it has --config or --out) takes
    ``--plugin MODULE``: a user's region formers and strategies may be named there."""
    flags = {o for p in getattr(command, "params", []) for o in p.opts}
    return command.callback is not None and bool(flags & {"--config", "--out"})


def _loading_plugins(callback: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(callback)
    def run(*args: Any, plugin: Sequence[str] | None = None, **kwargs: Any) -> Any:
        load_user_parts(plugin)  # before the config is read: it may name their parts
        return callback(*args, **kwargs)

    return run


def _plain_many_argument(param: Any) -> None:
    """An argument that takes several values reads ``EXP <path>...`` in --help (as typer
    shows an option's), not ``EXP <list[Path]>``, a Python annotation."""
    if getattr(param, "param_type_name", "") != "argument" or param.nargs == 1:
        return
    (element,) = get_args(param.type_descriptor.annotation) or (str,)
    kind = "path" if isinstance(element, type) and issubclass(element, os.PathLike) else "value"
    param.display_type_rich = lambda ctx: f"<{kind}>..."


@functools.cache
def build_command() -> Any:
    """The command tree of ``app``; every numeric option is checked (finite, in range) and
    every output option (writable, of the right kind) before its command runs, whichever
    module declared it, and every command that reads a config or runs a stage takes
    ``--plugin MODULE`` (:func:`takes_plugins`)."""
    command = typer.main.get_command(app)
    options = numeric_options(command)
    outputs = output_options(command)
    for path, cmd in _commands(command, "latentim"):
        for param in getattr(cmd, "params", []):
            _plain_many_argument(param)
        if takes_plugins(cmd):
            cmd.params.append(plugin_option())
            cmd.callback = _loading_plugins(cmd.callback)
        mine = [o for o in options if o.command == path]
        my_outputs = [o for o in outputs if o[0] == path]
        if (mine or my_outputs) and cmd.callback is not None:
            cmd.callback = _checked(cmd.callback, mine, my_outputs)
    return command


def _exception_types(name: str) -> tuple[type[BaseException], ...]:
    """``name`` from typer and from click: typer >= 0.2x vendors its own click."""
    found: list[type[BaseException]] = []
    for module in ("typer._click.exceptions", "typer.exceptions", "click.exceptions"):
        try:
            cls = getattr(importlib.import_module(module), name, None)
        except ImportError:
            continue
        if isinstance(cls, type) and cls not in found:
            found.append(cls)
    return tuple(found)


_EXIT: Any = _exception_types("Exit")
_USAGE: Any = _exception_types("UsageError")
_ABORT: Any = _exception_types("Abort")


def _one_line_warning(
    message: Warning | str, category: type[Warning], *args: Any, **kw: Any
) -> str:
    return f"warning: {message}\n"


def _fail(message: str, code: int) -> int:
    """Say ``message`` as one line on stderr (and in the log file); return ``code``."""
    if message:
        typer.echo(f"error: {message}", err=True)
        LOG.error(message, extra={"file_only": True})
    return code


INTERRUPTED = "interrupted: everything written so far is kept; rerun the command to resume"


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP: unwound like Ctrl-C (a KeyboardInterrupt, so every ``except
    KeyboardInterrupt`` that cancels workers and drops staging runs), exit 128 + signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum: int, _frame: Any) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def _signals_as_interrupts() -> Iterator[None]:
    """SIGTERM (a scheduler's kill, `timeout`) and SIGHUP (a closed terminal) would end
    the process silently, without the resume line; route them through KeyboardInterrupt."""
    previous = {}
    for name in ("SIGTERM", "SIGHUP"):
        signum = getattr(signal, name, None)
        if signum is None:  # Windows has no SIGHUP
            continue
        try:
            previous[signum] = signal.signal(signum, _raise_terminated)
        except ValueError:  # not the main thread: leave the signals alone
            continue
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point: user errors become one line on stderr and a non-zero exit.

    Exit codes: 0 done, 1 a data error (DataError, LatentIMError, an unwritable file),
    2 a bad value (ConfigError, a bad option), 130 interrupted (Ctrl-C), 143 and 129
    terminated (SIGTERM, SIGHUP: the same resume line).
    """
    if "_LATENTIM_COMPLETE" in os.environ:  # shell completion: click's own entry point
        app(prog_name="latentim")
        return
    args = sys.argv[1:] if argv is None else list(argv)
    COMMAND_LINE[:] = args
    warnings.formatwarning = _one_line_warning
    command = build_command()
    start = time.perf_counter()
    code: int = 0
    try:
        # Not click's standalone main: it turns Ctrl-C into a silent exit 130 (typer) or
        # "Aborted!" (click), and usage errors into a box of several lines.
        with _signals_as_interrupts(), command.make_context("latentim", args) as ctx:
            command.invoke(ctx)
    except _EXIT as err:
        code = int(err.exit_code or 0)
    except _USAGE as err:
        if type(err).__name__ == "NoArgsIsHelpError":
            typer.echo(err.format_message(), err=True)
            code = 2
        else:
            where = err.ctx.command_path if getattr(err, "ctx", None) is not None else "latentim"
            message = " ".join(err.format_message().split())
            code = _fail(f"{message} (`{where} -h` lists the options)", 2)
    except (ConfigError, FlagError) as err:
        code = _fail(_one_line(err), 2)
    except LatentIMError as err:
        code = _fail(_one_line(err), 1)
    except (KeyboardInterrupt, *_ABORT) as err:
        # zarr's I/O runs on an asyncio loop in a thread; tasks the interrupt cut short are
        # destroyed at exit, and asyncio would log "Task was destroyed but it is pending!"
        # with the task's repr after the resume line, which must stay the last line.
        logging.getLogger("asyncio").setLevel(logging.CRITICAL + 1)
        with contextlib.suppress(OSError):  # SIGHUP: the terminal may be gone
            typer.echo(f"\n{INTERRUPTED}", err=True)
        LOG.error(INTERRUPTED, extra={"file_only": True})
        code = 128 + err.signum if isinstance(err, Terminated) else 130
    except OSError as err:
        if err.errno == errno.EPIPE:  # `latentim ... | head`: not an error
            code = 1
        else:
            where = f"{err.filename}: " if err.filename else ""
            code = _fail(f"{where}{err.strerror or err}", 1)
    except Exception as err:
        if os.environ.get("LATENTIM_DEBUG"):
            raise
        # A bug, not the user's fault; still one line, and the way to the traceback.
        code = _fail(
            f"internal error {type(err).__name__}: {_one_line(err)} (a bug in latentim; "
            "rerun with LATENTIM_DEBUG=1 for the traceback)",
            1,
        )
    finally:
        seconds = time.perf_counter() - start
        LOG.info(f"finished in {seconds:.1f} s, exit {code}", extra={"file_only": True})
        stop_logging()
    sys.exit(code)


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())
