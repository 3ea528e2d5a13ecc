"""Validated configuration: one pydantic model per section, loaded from YAML.

Defaults are the thesis's values, so ``LatentIMConfig()`` *is* the paper-scale
config; ``configs/demo.yaml`` overrides a few sizes to run in minutes.

>>> cfg = load_config_dict({"seed": 3})
>>> cfg.seed
3
"""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, ValidationError, model_validator

from latentim.config.base import ConfigError, StrictModel, format_validation_error
from latentim.config.exploration import ExplorationConfig
from latentim.config.iac import IACConfig
from latentim.config.report import ReportConfig
from latentim.config.representation import RepresentationConfig
from latentim.config.tabletop import TableTopConfig
from latentim.config.yaml_io import safe_load, yaml_problem

__all__ = [
    "PARALLELISM_FIELDS",
    "ConfigError",
    "LatentIMConfig",
    "StrictModel",
    "bundled_config_path",
    "bundled_names",
    "comparable_config",
    "is_bundled_name",
    "load_config",
    "load_config_dict",
    "load_yaml_text",
    "resolve_config_path",
]

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


class LatentIMConfig(StrictModel):
    """Every parameter of the system, one section per stage of the pipeline."""

    seed: int = Field(
        0, ge=0, le=2**63 - 1, description="root seed; every random stream derives from it"
    )
    iac: IACConfig = Field(default_factory=IACConfig)
    tabletop: TableTopConfig = Field(default_factory=TableTopConfig)
    representation: RepresentationConfig = Field(default_factory=RepresentationConfig)
    exploration: ExplorationConfig = Field(default_factory=ExplorationConfig)
    report: ReportConfig = Field(default_factory=ReportConfig)

    @model_validator(mode="after")
    def _explored_counts_are_fitted(self) -> LatentIMConfig:
        # exploration reads the labels the fit wrote: a k it asks for that the fit never
        # produces would surface only when the grid runs, after the fit's hours
        fitted = self.representation.regions.all_counts()
        asked: list[tuple[str, int | list[int]]] = [
            ("exploration.n_regions", self.exploration.n_regions)
        ]
        for name, spec in self.exploration.grids.items():
            if spec.region_counts is not None:
                asked.append((f"exploration.grids.{name}.region_counts", spec.region_counts))
        for field, value in asked:
            missing = [
                k for k in (value if isinstance(value, list) else [value]) if k not in fitted
            ]
            if missing:
                raise ValueError(
                    f"{field} = {value}: k = {', '.join(map(str, missing))} is not fitted "
                    f"(representation.regions.region_counts + n_regions = {fitted})"
                )
        return self


# A bare name (letters, digits, '_', '-') always means a bundled config, whatever the
# working directory holds; anything else (``./demo``, ``demo.yaml``, ``runs/x``) is a path.
_BUNDLED_NAME = re.compile(r"[A-Za-z0-9_-]+")
MAX_YAML_BYTES = 1 << 20  # a config is a few kB; more is a mistake (or an attack)
MAX_YAML_VALUES = 100_000  # after aliases are expanded: "billion laughs" is refused


# Settings that decide how fast, not what: a resume that changes only these gives the same
# bytes (every chunk and run derives from its seed), so it is accepted.
PARALLELISM_FIELDS: tuple[str, ...] = ("tabletop.collection.n_jobs", "exploration.shard_runs")
# Sections that decide how results are shown, not what they are: a data set, models or an
# experiment made under other report settings is the same.
PRESENTATION_SECTIONS: tuple[str, ...] = ("report",)


def comparable_config(data: Any) -> Any:
    """A config dict (``model_dump(mode="json")``) without :data:`PARALLELISM_FIELDS` and
    :data:`PRESENTATION_SECTIONS`: what two runs must share to give the same bytes."""
    if not isinstance(data, dict):
        return data
    out = {k: copy.deepcopy(v) for k, v in data.items() if k not in PRESENTATION_SECTIONS}
    for dotted in PARALLELISM_FIELDS:
        *parents, leaf = dotted.split(".")
        node: Any = out
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(leaf, None)
    return out


def bundled_names() -> list[str]:
    """The configs shipped with the package (``demo``, ``thesis``)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))


def is_bundled_name(text: str) -> bool:
    """True for a bare name such as ``demo``: the rule between bundled names and paths."""
    return bool(_BUNDLED_NAME.fullmatch(text))


def bundled_config_path(name: str) -> Path:
    """Path of a config shipped with the package (``demo``, ``thesis``)."""
    path = CONFIG_DIR / f"{name}.yaml"
    if not is_bundled_name(name) or not path.is_file():
        raise ConfigError(
            f"config {name!r} is not a bundled config (bundled: {', '.join(bundled_names())}); "
            f"a file is named by a path with a '/' or a .yaml suffix, e.g. ./{name}"
        )
    return path


def _count_values(data: Any, source: str) -> None:
    """Refuse a structure that expands to more than MAX_YAML_VALUES values (or is cyclic)."""
    stack, seen = [data], 0
    while stack:
        node = stack.pop()
        seen += 1
        if seen > MAX_YAML_VALUES:
            raise ConfigError(
                f"{source}: more than {MAX_YAML_VALUES} values once its YAML aliases are "
                "expanded (nested or recursive aliases?); refused"
            )
        if isinstance(node, dict):
            stack.extend(node.keys())
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)


def load_yaml_text(text: str, source: str) -> Any:
    """``yaml.safe_load`` with limits: one-line ConfigError naming ``source`` on bad YAML."""
    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(f"{source}: {len(text)} characters, more than a config can hold")
    try:
        data = safe_load(text)  # duplicate keys refused
    except yaml.YAMLError as err:
        raise ConfigError(f"{source}: not valid YAML {yaml_problem(err)}") from None
    except RecursionError:
        raise ConfigError(f"{source}: YAML nested too deeply; refused") from None
    _count_values(data, source)
    return data


def load_config_dict(data: dict[str, Any], source: str = "config") -> LatentIMConfig:
    """Validate a plain dict; raise ConfigError with one line per bad field."""
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: top level must be a mapping of sections, got {type(data).__name__}"
        )
    try:
        return LatentIMConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(f"{source}: {format_validation_error(err)}") from None
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply; refused") from None


def resolve_config_path(path: str | Path) -> Path:
    """The file a ``--config`` value names: a bundled name, or a path (see is_bundled_name)."""
    text = str(path)
    if isinstance(path, str) and is_bundled_name(text):
        return bundled_config_path(text)
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"config file {text!r} is a folder, not a YAML file")
    if not p.is_file():
        hint = ""
        if (
            is_bundled_name(p.name.removesuffix(".yaml"))
            and (CONFIG_DIR / f"{p.name.removesuffix('.yaml')}.yaml").is_file()
        ):
            hint = f"; for the bundled config write {p.name.removesuffix('.yaml')!r}"
        raise ConfigError(f"config file {text!r} does not exist{hint}")
    return p


def load_config(path: str | Path | None) -> LatentIMConfig:
    """Load a YAML config file; ``None`` gives the thesis defaults.

    A bare name such as ``demo`` or ``thesis`` always picks a bundled config, even when a
    file or folder of that name is in the working directory; a file is named by a path
    with a ``/`` or a suffix (``./demo``, ``my.yaml``).
    """
    if path is None:
        return LatentIMConfig()
    p = resolve_config_path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"config file {str(p)!r}: cannot be read ({err.strerror})") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(f"{p}: {len(raw)} bytes, more than a config can hold; refused")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not a text file (not UTF-8)") from None
    data = load_yaml_text(text, str(p))
    return load_config_dict(data or {}, source=str(p))
