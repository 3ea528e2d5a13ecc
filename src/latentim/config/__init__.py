"""Validated configuration: one pydantic model per section, loaded from YAML.

Defaults are the thesis's values, so ``LatentIMConfig()`` *is* the paper-scale
config; ``configs/demo.yaml`` overrides a few sizes to run in minutes.

>>> cfg = load_config_dict({"seed": 3})
>>> cfg.seed
3
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, ValidationError

from latentim.config.base import ConfigError, StrictModel, format_validation_error
from latentim.config.exploration import ExplorationConfig
from latentim.config.iac import IACConfig
from latentim.config.representation import RepresentationConfig
from latentim.config.tabletop import TableTopConfig

__all__ = [
    "ConfigError",
    "LatentIMConfig",
    "StrictModel",
    "bundled_config_path",
    "load_config",
    "load_config_dict",
]

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


class LatentIMConfig(StrictModel):
    """Every parameter of the system; each section is owned by one stage of the pipeline."""

    seed: int = Field(0, ge=0, description="root seed; every random stream derives from it")
    iac: IACConfig = Field(default_factory=IACConfig)
    tabletop: TableTopConfig = Field(default_factory=TableTopConfig)
    representation: RepresentationConfig = Field(default_factory=RepresentationConfig)
    exploration: ExplorationConfig = Field(default_factory=ExplorationConfig)


def bundled_config_path(name: str) -> Path:
    """Path of a config shipped with the package (``demo``, ``thesis``)."""
    path = CONFIG_DIR / f"{name}.yaml"
    if not path.is_file():
        available = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
        raise ConfigError(f"config {name!r} not found; bundled configs: {', '.join(available)}")
    return path


def load_config_dict(data: dict[str, Any], source: str = "config") -> LatentIMConfig:
    """Validate a plain dict; raise ConfigError with one line per bad field."""
    try:
        return LatentIMConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(f"{source}: {format_validation_error(err)}") from None


def load_config(path: str | Path | None) -> LatentIMConfig:
    """Load a YAML config file; ``None`` gives the thesis defaults.

    A bare name such as ``demo`` or ``thesis`` picks a bundled config.
    """
    if path is None:
        return LatentIMConfig()
    p = Path(path)
    if not p.exists() and p.suffix == "" and "/" not in str(path):
        p = bundled_config_path(str(path))
    if not p.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as err:
        raise ConfigError(f"{p}: not valid YAML ({err.__class__.__name__})") from None
    if not isinstance(data, dict):
        raise ConfigError(
            f"{p}: top level must be a mapping of sections, got {type(data).__name__}"
        )
    return load_config_dict(data, source=str(p))
