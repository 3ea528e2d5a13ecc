"""What every command shares: config loading with overrides, the options of where the
heavy stages run, and one-line failures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
import yaml

from latentim.config import ConfigError, LatentIMConfig, load_config, load_config_dict
from latentim.parallel import check_backend

BackendOpt = Annotated[
    str, typer.Option("--backend", help="loky (local cores), dask (a cluster) or sequential")
]
SchedulerOpt = Annotated[
    str | None, typer.Option("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
]


def check_backend_options(backend: str, scheduler: str | None) -> None:
    """``--backend`` / ``--scheduler``: ConfigError (one line, exit 2) unless usable."""
    check_backend(backend, scheduler)


def parse_overrides(pairs: list[str] | None) -> dict[str, Any]:
    """Turn ``["exploration.epsilon=0.5", ...]`` into a nested dict (values parsed as YAML)."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise ConfigError(f"--set {pair!r}: expected KEY=VALUE, e.g. exploration.epsilon=0.5")
        key, raw = pair.split("=", 1)
        node = out
        parts = key.strip().split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = yaml.safe_load(raw)
    return out


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(merged.get(k), dict):
            merged[k] = _merge(merged[k], v)
        else:
            merged[k] = v
    return merged


def resolve_config(path: str | Path | None, overrides: list[str] | None = None) -> LatentIMConfig:
    """Load a config file (or a bundled name such as ``demo``) and apply ``--set`` overrides."""
    cfg = load_config(path)
    extra = parse_overrides(overrides)
    if not extra:
        return cfg
    return load_config_dict(_merge(cfg.model_dump(), extra), source=f"{path or 'thesis'} + --set")
