"""``latentim demo``: the main job on the small embedded config, end to end."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the demo command (wired once the stages land)."""
