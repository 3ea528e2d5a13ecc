"""Shared pieces of the security tests: crafted folders, built cheaply (no demo run)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from tests.report.conftest import write_experiment

# Every HTML-significant character, and a payload that runs when a page is opened raw.
PAYLOAD = "<img src=x onerror=alert(1)>\"'&"


def set_runs_column(folder: Path, column: str, value: str) -> None:
    """Rewrite one column of ``runs.parquet`` (what a crafted, shared folder can hold)."""
    runs = pd.read_parquet(folder / "runs.parquet")
    runs[column] = value
    runs.to_parquet(folder / "runs.parquet")


def readings_payload(names: list[str]) -> dict:
    """A well-formed ``readings.json`` of ``latentim iac-readings`` naming ``names``."""
    row = {
        "n_seeds": 2,
        "splits_per_tree": {"pe": {"mean": 1.0, "sd": 0.0}, "v": {"mean": 1.0, "sd": 0.0}},
        "share_of_trees_cutting_on_f": 0.5,
        "f_cuts": 1,
        "f_cut_places": {},
        "f_cut_values": [0.5],
        "first_cut": {},
        "test_error": [],
    }
    return {
        "format": "latentim.iac.readings/1",
        "configured": names[0],
        "readings": [{"reading": n, **row} for n in names],
    }


def write_readings(folder: Path, payload: object) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "readings.json").write_text(json.dumps(payload))
    return folder


__all__ = ["PAYLOAD", "readings_payload", "set_runs_column", "write_experiment", "write_readings"]
