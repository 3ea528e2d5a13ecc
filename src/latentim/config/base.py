"""Shared pieces of every config model: strictness and one-line error messages."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from latentim.errors import LatentIMError

# Every value a config holds is finite unless its field says otherwise: NaN or inf in a
# physical parameter reaches MuJoCo or torch as garbage (a segfault, a flagged data set).
# Strict types: YAML already types its scalars, so ``seed: true`` or ``epochs: "5"`` is a
# mistake to report, not a value to coerce (an int is still accepted for a float).


class StrictModel(BaseModel):
    """A config section: unknown keys are errors, values are validated on assignment,
    types are strict (no bool -> int, no str -> number) and floats are finite."""

    model_config = ConfigDict(
        extra="forbid",
        validate_assignment=True,
        frozen=False,
        strict=True,
        allow_inf_nan=False,
    )


class ConfigError(LatentIMError, ValueError):
    """A config value was refused; the message is one line naming field, value and rule.

    The CLI exits with code 2 on it (a usage error), like a bad command-line flag.
    """


_MAX_VALUE_CHARS = 60


def _format_loc(loc: tuple[Any, ...], prefix: str) -> str:
    parts = [str(p) for p in loc]
    dotted = ".".join(parts)
    return f"{prefix}.{dotted}" if prefix and dotted else (dotted or prefix or "<root>")


def _short_repr(value: Any) -> str:
    text = repr(value)
    text = " ".join(text.split())  # a multi-line value stays on the one line
    if len(text) > _MAX_VALUE_CHARS:
        text = text[: _MAX_VALUE_CHARS - 3] + "..."
    return text


def format_validation_error(err: ValidationError, prefix: str = "") -> str:
    """Turn a pydantic error into one line per problem: `field = value: rule`."""
    lines = []
    for e in err.errors():
        field = _format_loc(tuple(e.get("loc", ())), prefix)
        value = e.get("input")
        kind = e.get("type")
        msg = " ".join(str(e.get("msg", "invalid value")).split())
        if kind == "extra_forbidden":
            lines.append(
                f"{field}: unknown field (check the spelling; "
                "`latentim config show thesis` lists every field)"
            )
        elif not e.get("loc") and kind == "value_error":
            # a check across sections names its own fields; the whole config is no value
            lines.append(msg.removeprefix("Value error, "))
        elif kind == "missing":
            lines.append(f"{field}: required field is missing")
        elif kind in ("model_type", "model_attributes_type", "dict_type") and isinstance(
            value, str | int | float | bool | list | type(None)
        ):
            lines.append(f"{field} = {_short_repr(value)}: a section, expected a mapping of keys")
        else:
            lines.append(f"{field} = {_short_repr(value)}: {msg}")
    return "; ".join(lines)
