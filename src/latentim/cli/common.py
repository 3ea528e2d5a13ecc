"""What every command shares: config loading with overrides, and one-line failures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from latentim.config import (
    ConfigError,
    LatentIMConfig,
    load_config,
    load_config_dict,
    load_yaml_text,
)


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


def resolve_config(path: str | Path | None, overrides: list[str] | None = None) -> LatentIMConfig:
    """Load a config file (or a bundled name such as ``demo``) and apply ``--set`` overrides."""
    cfg = load_config(path)
    extra = parse_overrides(overrides)
    if not extra:
        return cfg
    return load_config_dict(_merge(cfg.model_dump(), extra), source=f"{path or 'thesis'} + --set")
