"""The report at the thesis's scale (40 runs x 5 methods x 400 steps, 30-run tables)."""

from __future__ import annotations

import time

import pandas as pd
import pytest

from latentim.report import build_report

from .conftest import write_experiment


@pytest.mark.slow
def test_report_at_thesis_scale(tmp_path):
    start = time.perf_counter()
    folders = [
        write_experiment(tmp_path / "exp", "fig8_2", n_runs=40, steps=400, seed=0),
        write_experiment(tmp_path / "exp", "table8_1", n_runs=30, steps=400, seed=1),
        write_experiment(
            tmp_path / "exp", "table8_2", n_runs=30, steps=400, seed=2,
            region_counts=(2, 3, 4, 5, 6, 7),
        ),
        write_experiment(tmp_path / "exp", "strategies", n_runs=30, steps=400, seed=3),
    ]  # fmt: skip
    written = time.perf_counter()
    html = build_report(folders, tmp_path / "report")
    done = time.perf_counter()
    print(f"\nrecords written in {written - start:.1f} s, report built in {done - written:.1f} s")
    claims = pd.read_csv(tmp_path / "report" / "tables" / "claims.csv")
    verdict = dict(zip(claims["where"] + " | " + claims["claim"], claims["verdict"], strict=True))
    assert verdict["Fig. 8.2(a) | LatentIM gives the lowest weighted MSE of all methods"] == (
        "reproduced"
    )
    assert verdict["Table 8.2, 5 clusters | lowest mean that is significantly lowest"] == (
        "reproduced"
    )
    order = claims[claims["claim"].str.startswith("Developmental order")].iloc[0]
    assert order["verdict"] == "reproduced"
    t82 = pd.read_csv(tmp_path / "report" / "tables" / "table8_2.csv")
    assert t82["n_regions"].tolist() == [2, 3, 4, 5, 6, 7]
    assert (t82["df_within"] == 87).all()  # F(2, 87) with 30 runs per method, as the thesis
    assert html.stat().st_size > 100_000
