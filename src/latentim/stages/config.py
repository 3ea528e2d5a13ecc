"""The config a stage runs with: resolved (file, ``--set``, ``--seed``), its names checked."""

from __future__ import annotations

from pathlib import Path

from latentim.config import LatentIMConfig
from latentim.config.overrides import config_source, resolve_config
from latentim.contract import BUILTIN_METHODS
from latentim.plugins import check_registered


def check_region_formers(config: LatentIMConfig, source: str = "config") -> None:
    """ConfigError (one line) unless every former of ``representation.regions.methods`` is
    registered: built in, or by a plug-in loaded by now (latentim.plugins)."""
    methods = config.representation.regions.methods
    if all(m in BUILTIN_METHODS for m in methods):
        return  # always registered: no need to import the registry (torch, scikit-learn)
    from latentim.regions.formers import former_names

    check_registered(f"{source}: representation.regions.methods", methods, former_names())


def load_config(
    path: str | Path | None, overrides: list[str] | None = None, seed: int | None = None
) -> LatentIMConfig:
    """:func:`latentim.config.overrides.resolve_config`, then its region formers must be
    registered (built in or a plug-in's)."""
    cfg = resolve_config(path, overrides, seed)
    check_region_formers(cfg, config_source(path, overrides, seed))
    return cfg
