"""The one rule for names that become file or folder names, and the containment check.

A grid, reading, method, former, strategy, variant or experiment name ends up in a path
(``figures/{grid}.png``, ``OUT/{reading}/``, ``runs/{method}-seed1.json``). Such names come
from configs, from files latentim wrote (``runs.parquet``, ``readings.json``, a variants
file) and from plug-ins; a shared folder can carry any of them crafted. So every one is
checked here, against one safe alphabet, wherever it enters; and every path built from
stored data is resolved and must stay inside its folder (as ``tarfile``'s ``filter="data"``).

>>> name_problem("fig8_2") is None
True
>>> name_problem("../../victim/pwned")
"only letters, digits and '_.-' (not from a dot), at most 64 characters"
>>> check_stored_name("a/b", "runs.parquet", "grid")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
latentim.errors.DataError: runs.parquet: grid 'a/b' is not a safe name (only letters, ...
"""

from __future__ import annotations

import re
from pathlib import Path

from latentim.errors import DataError

MAX_NAME_CHARS = 64
_SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")
NAME_RULE = f"only letters, digits and '_.-' (not from a dot), at most {MAX_NAME_CHARS} characters"


def name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a path component, or None when it can."""
    if (
        not isinstance(name, str)
        or len(name) > MAX_NAME_CHARS
        or _SAFE_NAME.fullmatch(name) is None
    ):
        return NAME_RULE
    return None


def check_name(name: object) -> str:
    """``name`` if safe, else ValueError with the rule (for pydantic validators)."""
    problem = name_problem(name)
    if problem is not None:
        raise ValueError(problem)
    assert isinstance(name, str)
    return name


def check_stored_name(name: object, source: object, field: str) -> str:
    """A name read from a file (``source``): safe, or a DataError naming file, field, value."""
    problem = name_problem(name)
    if problem is not None:
        shown = repr(name) if len(repr(name)) <= 80 else repr(name)[:77] + "..."
        raise DataError(
            f"{source}: {field} {shown} is not a safe name ({problem}); "
            "the file is damaged or was crafted"
        )
    assert isinstance(name, str)
    return name


def contained(root: str | Path, rel: str | Path, source: object = None) -> Path:
    """``root / rel`` once resolved (links followed), refused unless it stays in ``root``."""
    root = Path(root)
    path = root / rel
    if Path(rel).is_absolute() or not path.resolve().is_relative_to(root.resolve()):
        raise DataError(
            f"{source or root}: {str(rel)!r} leads outside {str(root)!r}; "
            "the file is damaged or was crafted"
        )
    return path
