"""A user's own parts, loaded by module name: plug-ins register them when imported.

A plug-in is a module that, on import, registers region formers
(``latentim.regions.register_former``), selection strategies
(``latentim.exploration.selection.register_strategy``) and report sections
(``latentim.report.sections.register_section``) under names of its own. The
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
from numbers import Integral
from typing import Any

from latentim.config.base import ConfigError
from latentim.errors import LatentIMError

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
    """A name a plug-in registers (``kind``: "region former", "strategy", "report section"):
    it becomes part of file names, keys and anchors, so it follows the config's rule for
    them; ConfigError otherwise."""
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


# ----------------------------------------------------------------------------- outputs
# What a plug-in's function returns is checked where the package receives it: a region
# index of -1 would silently train the last region (numpy's negative indexing), 1.7 would
# be truncated, and labels 1..k would fit a folder that every explore then refuses.


class PluginError(LatentIMError):
    """A plug-in's function raised, or returned something unusable (exit code 1)."""


def _part(what: str, obj: object) -> str:
    """``strategy 'greedy' (mymod.Greedy)``: the registered name and the class."""
    cls = type(obj)
    return f"{what} ({cls.__module__}.{cls.__qualname__})"


def _raising_function(obj: object, exc: BaseException) -> str | None:
    """The innermost function of ``obj``'s module on the traceback: the plug-in's own."""
    module, name = type(obj).__module__, None
    tb = exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_globals.get("__name__") == module:
            name = tb.tb_frame.f_code.co_name
        tb = tb.tb_next
    return name


def plugin_raised(what: str, obj: object, function: str, exc: Exception) -> PluginError:
    """The one line for an exception raised inside a plug-in's ``function``."""
    inner = _raising_function(obj, exc) or function
    text = " ".join(str(exc).split())[:200]
    return PluginError(
        f"{_part(what, obj)}: {inner} raised {type(exc).__name__}" + (f": {text}" if text else "")
    )


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


def checked_choice(what: str, obj: object, value: object, k: int) -> int:
    """A strategy's ``select`` result as a region index; PluginError unless an int in 0..k-1."""
    # numbers.Integral covers numpy's ints, not numpy's bool (nor Python's, refused below)
    if isinstance(value, Integral) and not isinstance(value, bool) and 0 <= int(value) < k:
        return int(value)
    return _refuse_choice(what, obj, value, k)


def _refuse_choice(what: str, obj: object, value: object, k: int) -> int:
    raise PluginError(
        f"{_part(what, obj)}: select returned {_shown(value)} "
        f"({type(value).__name__}); it must be an int region index in 0..{k - 1}"
    )


def checked_labels(what: str, obj: object, function: str, value: object, n: int, k: int) -> Any:
    """A former's labels as an int64 array; PluginError unless ``n`` ints in 0..k-1."""
    import numpy as np  # lazily: see checked_choice

    where = f"{_part(what, obj)}: {function} returned"
    try:
        labels = np.asarray(value)
    except Exception:  # a ragged list, an object numpy cannot hold
        raise PluginError(f"{where} {_shown(value)}, not an array of labels") from None
    if labels.ndim != 1 or len(labels) != n:
        raise PluginError(
            f"{where} labels of shape {labels.shape}; expected ({n},), one per interaction"
        )
    if labels.dtype.kind not in "iu":
        bad = labels[~np.isfinite(labels)] if labels.dtype.kind == "f" else labels[:1]
        first = (bad if len(bad) else labels).ravel()[:1].tolist() or [None]
        raise PluginError(
            f"{where} {labels.dtype} labels (e.g. {_shown(first[0])}); "
            f"they must be ints in 0..{k - 1}"
        )
    if n and (labels.min() < 0 or labels.max() >= k):
        low, high = int(labels.min()), int(labels.max())
        raise PluginError(
            f"{where} labels in {low}..{high}; with {k} regions they must lie in 0..{k - 1}"
        )
    return labels.astype(np.int64, copy=False)
