"""A user's own parts, loaded by module name: plug-ins register them when imported.

A plug-in is a module that, on import, registers region formers
(``latentim.regions.register_former``) and selection strategies
(``latentim.exploration.strategies.register_strategy``) under names of its own. The
command line imports every module named by an installed distribution's entry point
in the group :data:`ENTRY_POINT_GROUP`, then every ``--plugin MODULE``; the worker
processes that run its jobs (loky or Dask, :mod:`latentim.parallel`) import the same
modules before their first job, so that a name means the same everywhere
(docs/plugins.md).

>>> load_plugins(["latentim_no_such_plugin"])  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
latentim.config.base.ConfigError: --plugin 'latentim_no_such_plugin': no module of that name ...
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Iterable, Sequence
from importlib.metadata import entry_points

from latentim.config.base import ConfigError

ENTRY_POINT_GROUP = "latentim.plugins"

_MODULE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_loaded: dict[str, None] = {}  # the modules loaded in this process, in order (a set that keeps it)


def load_plugins(modules: Iterable[str], source: str = "--plugin") -> tuple[str, ...]:
    """Import each of ``modules`` (which registers its parts); returns their names.

    A module that cannot be imported is a ConfigError of one line naming ``source``
    and the module. Importing a module again does nothing (Python's import cache).
    """
    names = tuple(modules)
    for name in names:
        _import(name, source)
        _loaded.setdefault(name)
    return names


def load_entry_points() -> tuple[str, ...]:
    """Import the module of every installed ``latentim.plugins`` entry point."""
    modules: list[str] = []
    for point in entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(point.dist, "name", None)
        source = f"entry point {point.name} = {point.value!r}" + (f" of {dist}" if dist else "")
        if point.attr:
            raise ConfigError(
                f"{source}: names an object; a {ENTRY_POINT_GROUP} entry point names a module,"
                f" which registers its parts on import (e.g. {point.module!r})"
            )
        modules += load_plugins([point.module], source)
    return tuple(modules)


def check_registered(field: str, names: Iterable[str], registered: Sequence[str]) -> None:
    """ConfigError (one line) naming ``field``, its unknown names and the registered ones.

    >>> check_registered("strategies", ["ime", "ucb"], ["ime", "fc"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    latentim.config.base.ConfigError: strategies ['ucb'] unknown; choose from ime, fc (or ...
    """
    unknown = [n for n in names if n not in registered]
    if unknown:
        raise ConfigError(
            f"{field} {unknown} unknown; choose from {', '.join(registered)} (or load the"
            " plug-in that registers yours: --plugin MODULE, docs/plugins.md)"
        )


def check_part_name(kind: str, name: object) -> str:
    """A name a plug-in registers (``kind``: "region former", "strategy"): it becomes part of
    file names and keys, so it follows the config's rule for them; ConfigError otherwise."""
    from latentim.config.representation import check_registry_names

    try:
        if not isinstance(name, str):
            raise ValueError(f"{name!r} is a {type(name).__name__}, not a name")
        check_registry_names([name])
    except ValueError as err:
        raise ConfigError(f"registering a {kind}: {err}") from None
    return name


def loaded_plugins() -> tuple[str, ...]:
    """The plug-in modules this process has loaded, in order: what its workers import."""
    return tuple(_loaded)


def _import(name: str, source: str) -> None:
    if not _MODULE_NAME.fullmatch(name):
        raise ConfigError(
            f"{source} {name!r}: not a module name (dotted Python names, e.g. my_package.parts)"
        )
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as err:
        missing = err.name or ""
        if name == missing or name.startswith(f"{missing}."):
            raise ConfigError(
                f"{source} {name!r}: no module of that name on the Python path; install its"
                " package or add its folder to PYTHONPATH"
            ) from None
        raise ConfigError(f"{source} {name!r}: importing it failed: {_one_line(err)}") from err
    except Exception as err:  # the plug-in's own code failed: say where, in one line
        raise ConfigError(f"{source} {name!r}: importing it failed: {_one_line(err)}") from err


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__
