"""Errors a user can act on. The CLI prints them as one line and exits non-zero."""

from __future__ import annotations


class LatentIMError(Exception):
    """Base of every error whose message tells the user what to fix (exit code 1)."""


class DataError(LatentIMError):
    """A data set or model folder is missing, corrupted, foreign or inconsistent."""


class SimulationError(LatentIMError):
    """The simulator produced NaN/inf or otherwise unusable results."""


class NotFittedError(LatentIMError):
    """A region former was asked for labels (or its state) before it was fitted."""
