"""The fit's figures and purity tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from latentim.fit.figures import (
    plot_elbow,
    plot_latent_scatter,
    plot_reconstructions,
    purity_table_markdown,
)


def test_purity_table_rows_and_percentages() -> None:
    regions = pd.DataFrame(
        [
            dict(
                method="latent",
                n_regions=2,
                region=1,
                n_points=10,
                label="n_push",
                share_closed=1.0,
                share_half_open=0.0,
                share_open=0.0,
                share_cup=0.5,
                share_cylinder=0.25,
                share_sphere=0.25,
                share_lifted=0.0,
                dphi_std_deg=3.21,
            ),
            dict(
                method="latent",
                n_regions=2,
                region=0,
                n_points=30,
                label="l_power",
                share_closed=0.0,
                share_half_open=0.1,
                share_open=0.9,
                share_cup=1 / 3,
                share_cylinder=1 / 3,
                share_sphere=1 / 3,
                share_lifted=0.8,
                dphi_std_deg=10.0,
            ),
            dict(
                method="effect",
                n_regions=2,
                region=0,
                n_points=40,
                label="x",
                share_closed=0.0,
                share_half_open=0.0,
                share_open=1.0,
                share_cup=1.0,
                share_cylinder=0.0,
                share_sphere=0.0,
                share_lifted=1.0,
                dphi_std_deg=1.0,
            ),
        ]
    )
    lines = purity_table_markdown(regions, "latent", 2).splitlines()
    rows = [ln for ln in lines if ln.startswith("| R")]
    assert rows == [
        "| R1 | 30 | 0% | 10% | 90% | 33% | 33% | 33% | 80% | 10.0 | l_power |",
        "| R2 | 10 | 100% | 0% | 0% | 50% | 25% | 25% | 0% | 3.2 | n_push |",
    ]


def test_figures_are_written(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    elbow = pd.DataFrame(
        {"method": ["latent"] * 4, "n_components": [2, 3, 4, 5], "score": [0.0, 2.0, 2.5, 2.7]}
    )
    paths = [
        plot_elbow(elbow, {"latent": 3}, tmp_path / "e.png"),
        plot_latent_scatter(
            rng.normal(size=(50, 3)),
            rng.integers(0, 3, 50),
            tmp_path / "s.png",
            "t",
            ["a", "b", "c"],
        ),
        plot_reconstructions(
            rng.uniform(size=(3, 128, 128)), rng.uniform(size=(3, 128, 128)), tmp_path / "r.png"
        ),
    ]
    for p in paths:
        assert p.stat().st_size > 1000


def test_state_decodability_sees_what_the_state_encodes() -> None:
    from latentim.representation.decodability import state_decodability

    rng = np.random.default_rng(0)
    n = 600
    object_type = np.repeat([0, 1, 2], n // 3)
    params = np.stack(
        [rng.uniform(0.03, 0.05, n), np.full(n, 0.1), rng.uniform(-np.pi, np.pi, n)], axis=1
    )
    # the state holds the radius and the yaw, nothing about the height
    state = np.stack([params[:, 0] * 100, np.sin(params[:, 2]), np.cos(params[:, 2])], axis=1)
    df = state_decodability(state, object_type, params).set_index(["object", "target"])
    assert df.loc[("cup", "radius"), "knn_r2"] > 0.9
    assert df.loc[("cup", "sin yaw"), "knn_r2"] > 0.9
    assert np.isnan(df.loc[("cup", "height"), "knn_r2"])  # constant: nothing to predict
    noise = state_decodability(rng.normal(size=(n, 3)), object_type, params)
    assert noise["knn_r2"].max() < 0.1
