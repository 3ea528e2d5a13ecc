"""A config as the user gives it: a file (or a bundled name), ``--set`` overrides, ``--seed``,
and a command's own flags over one section. Every merge of values into a config is here.

>>> parse_overrides(["exploration.epsilon=0.5", "seed=3"])
{'exploration': {'epsilon': 0.5}, 'seed': 3}
>>> resolve_config("demo", ["seed=7"]).seed
7
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from latentim.config import (
    ConfigError,
    LatentIMConfig,
    load_config,
    load_config_dict,
    load_yaml_text,
)
from latentim.config.base import format_validation_error

LOG = logging.getLogger("latentim")
Section = TypeVar("Section", bound=BaseModel)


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


def merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` over it, nested dicts merged key by key."""
    merged = dict(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(merged.get(k), dict):
            merged[k] = merge(merged[k], v)
        else:
            merged[k] = v
    return merged


def config_source(
    path: str | Path | None, overrides: list[str] | None = None, seed: int | None = None
) -> str:
    """How error messages name the config: ``demo``, ``demo + --set``, ``demo + --seed``."""
    if not overrides and seed is None:
        return str(path or "thesis")
    return f"{path or 'thesis'} + {'--set' if overrides else '--seed'}"


def resolve_config(
    path: str | Path | None, overrides: list[str] | None = None, seed: int | None = None
) -> LatentIMConfig:
    """Load a config file (or a bundled name such as ``demo``), apply ``--set`` overrides,
    then ``--seed``."""
    cfg = load_config(path)
    extra = parse_overrides([*(overrides or []), *([] if seed is None else [f"seed={seed}"])])
    if extra:
        source = config_source(path, overrides, seed)
        cfg = load_config_dict(merge(cfg.model_dump(), extra), source=source)
    LOG.debug(f"config {path or 'thesis'}, overrides {extra or 'none'}: seed {cfg.seed}")
    return cfg


def with_values(section: Section, values: dict[str, Any], what: str) -> Section:
    """``section`` with the given ``values`` (None: not given) over it; ConfigError (one line,
    ``what`` naming where they came from) if a value is refused."""
    given = {k: v for k, v in values.items() if v is not None}
    try:
        return type(section).model_validate({**section.model_dump(), **given})
    except ValidationError as err:
        raise ConfigError(f"{what}: {format_validation_error(err)}") from None
