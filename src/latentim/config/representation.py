"""Sections 6.1, 6.3, 6.4: depth autoencoder, scaling, VAE and region formers.

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
"""

from __future__ import annotations

from latentim.config.base import StrictModel


class RepresentationConfig(StrictModel):
    """Sections 6.1, 6.3, 6.4: depth autoencoder, scaling, VAE and region formers."""
