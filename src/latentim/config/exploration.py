"""Sections 6.5, 6.6, 8.4.3: forward models, bootstrapping, learning progress, strategies, probes.

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
"""

from __future__ import annotations

from latentim.config.base import StrictModel


class ExplorationConfig(StrictModel):
    """Forward models, bootstrapping, learning progress, strategies and probes."""
