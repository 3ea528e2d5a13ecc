"""Shared pieces of every config model: strictness and one-line error messages."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from latentim.errors import LatentIMError


class StrictModel(BaseModel):
    """A config section: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


class ConfigError(LatentIMError, ValueError):
    """A config value was refused; the message is one line naming field, value and rule.

    The CLI exits with code 2 on it (a usage error), like a bad command-line flag.
    """


def _format_loc(loc: tuple[Any, ...], prefix: str) -> str:
    parts = [str(p) for p in loc]
    dotted = ".".join(parts)
    return f"{prefix}.{dotted}" if prefix and dotted else (dotted or prefix or "<root>")


def format_validation_error(err: ValidationError, prefix: str = "") -> str:
    """Turn a pydantic error into one line per problem: `field = value: rule`."""
    lines = []
    for e in err.errors():
        field = _format_loc(tuple(e.get("loc", ())), prefix)
        value = e.get("input")
        if e.get("type") == "extra_forbidden":
            lines.append(
                f"{field}: unknown field (check the spelling; "
                "`latentim config show thesis` lists every field)"
            )
        elif e.get("type") == "missing":
            lines.append(f"{field}: required field is missing")
        else:
            lines.append(f"{field} = {value!r}: {e.get('msg', 'invalid value')}")
    return "; ".join(lines)
