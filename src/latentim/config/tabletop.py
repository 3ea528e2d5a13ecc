"""Chapter 7: the MuJoCo table-top scene and the data-set collection (7.1, 7.2).

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
"""

from __future__ import annotations

from latentim.config.base import StrictModel


class TableTopConfig(StrictModel):
    """Chapter 7: the MuJoCo table-top scene and the data-set collection (7.1, 7.2)."""
