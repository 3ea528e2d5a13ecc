"""``latentim iac`` and ``latentim iac-compare`` (Chapter 5). Owned by the IAC stage."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the Chapter 5 commands to the app (filled in by the IAC stage)."""
