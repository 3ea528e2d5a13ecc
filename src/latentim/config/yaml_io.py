"""The one YAML loader of the package: ``yaml.safe_load`` that refuses duplicate keys.

PyYAML keeps the last of two equal keys, so a section given twice silently loses the
first one's values (``exploration:`` twice dropped ``exploration.steps``). Every YAML the
package reads (configs, ``experiment.yaml``, variants files, the headers it wrote) goes
through :func:`safe_load`; a duplicate is a ``yaml.YAMLError`` naming the key and its line,
so every caller's existing handling of bad YAML applies.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import yaml

MERGE_TAG = "tag:yaml.org,2002:merge"


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping that holds one key twice."""


class _UniqueKeyLoader(yaml.SafeLoader):
    pass


def _construct_map(loader: yaml.SafeLoader, node: yaml.MappingNode) -> Iterator[dict[Any, Any]]:
    seen: dict[Any, int] = {}
    for key_node, _value in node.value:
        # `<<: *base` then an explicit key is YAML's override, not a duplicate
        if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == MERGE_TAG:
            continue
        key = loader.construct_object(key_node)
        line = key_node.start_mark.line + 1
        try:
            first = seen.get(key)
        except TypeError:  # unhashable: construct_mapping says so
            continue
        if first is not None:
            raise DuplicateKeyError(
                None, None, f"duplicate key {key!r} (first at line {first})", key_node.start_mark
            )
        seen[key] = line
    yield from yaml.SafeLoader.construct_yaml_map(loader, node)


_UniqueKeyLoader.add_constructor("tag:yaml.org,2002:map", _construct_map)


def safe_load(text: str) -> Any:
    """``yaml.safe_load(text)``, refusing a mapping with a duplicate key (DuplicateKeyError)."""
    return yaml.load(text, Loader=_UniqueKeyLoader)


def yaml_problem(err: yaml.YAMLError) -> str:
    """One line: where and what, e.g. ``at line 7, column 1 (duplicate key 'steps' ...)``."""
    mark = getattr(err, "problem_mark", None)
    where = f"at line {mark.line + 1}, column {mark.column + 1} " if mark else ""
    problem = getattr(err, "problem", None) or err.__class__.__name__
    return f"{where}({problem})"
