"""Chapter 5: the 2D playground, IAC (V-IAC / PE-IAC) and its evaluation (5.3, 5.4).

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
"""

from __future__ import annotations

from latentim.config.base import StrictModel


class IACConfig(StrictModel):
    """Chapter 5: the 2D playground, IAC (V-IAC / PE-IAC) and its evaluation (5.3, 5.4)."""
