"""Section 8.1 stated precisely: object shares and purity per region, the strict verdict."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from latentim.report import compute_report
from latentim.report.ch8_tables import region_purity
from latentim.report.claims import DIFFERS, REPRODUCED, UNTESTABLE
from latentim.report.records import load_experiment
from latentim.report.section81 import (
    KINDS_CLAIM,
    STRICT_CLAIM,
    region_uniformity,
    strict_claim,
    uniform_objects,
)
from latentim.report.sections.region_contents import render

from .conftest import LATENT_LABELS, write_experiment


def _latent(label_objects: dict[int, tuple[float, float, float]] | None = None) -> pd.DataFrame:
    """The thesis's five kinds, objects a third each unless ``label_objects`` says."""
    rows = []
    for r, label in enumerate(LATENT_LABELS):
        cup, cyl, sph = (label_objects or {}).get(r, (1 / 3, 1 / 3, 1 / 3))
        lifted = 0.9 if label.startswith("l_") else 0.1
        rows.append(dict(method="latent", n_regions=5, region=r, label=label, n_points=900,
                         share_closed=0.1, share_half_open=0.7, share_open=0.2,
                         share_cup=cup, share_cylinder=cyl, share_sphere=sph,
                         share_lifted=lifted, dphi_std_deg=10.0))  # fmt: skip
    return region_purity(pd.DataFrame(rows))


def test_uniform_objects_is_one_third_plus_or_minus_a_tenth():
    assert uniform_objects((0.30, 0.30, 0.40))
    assert uniform_objects((0.2334, 0.3333, 0.4333))
    assert not uniform_objects((0.23, 0.34, 0.43))  # cup below 1/3 - 0.1
    assert not uniform_objects((0.45, 0.30, 0.25))
    assert not uniform_objects((np.nan, 0.5, 0.5))


def test_one_region_of_80_percent_cups_fails_the_strict_verdict_only():
    balanced = region_uniformity(_latent())
    assert strict_claim(balanced).verdict == REPRODUCED
    cups = region_uniformity(_latent({2: (0.8, 0.1, 0.1)}))
    claim = strict_claim(cups)
    assert claim.verdict == DIFFERS
    assert claim.ours == (
        "kinds right; objects uneven in 1 of 5 (R3 l_pinch: cup 80%, cylinder 10%, sphere 10%)"
    )
    assert list(cups["objects_uniform"]) == [True, True, False, True, True]
    assert cups.loc[2, "max_object_deviation"] == pytest.approx(0.8 - 1 / 3)


def test_purity_from_the_marginal_shares():
    u = region_uniformity(_latent())
    lifting = u[u["label"] == "l_pinch"].iloc[0]
    pushing = u[u["label"] == "n_push"].iloc[0]
    assert lifting["purity_aperture"] == pytest.approx(0.7)
    assert lifting["purity_lift"] == pytest.approx(0.9)  # lifted, as its label says
    assert pushing["purity_lift"] == pytest.approx(0.9)  # not lifted, as its label says
    assert lifting["purity_kind_min"] == pytest.approx(0.6)  # 0.7 + 0.9 - 1


def test_wrong_kinds_fail_it_too_and_no_shares_is_untestable():
    wrong = _latent()
    wrong.loc[1, "label"] = "n_mixed"
    assert strict_claim(region_uniformity(wrong)).verdict == DIFFERS
    no_objects = _latent().drop(columns=["share_cup", "share_cylinder", "share_sphere"])
    claim = strict_claim(region_uniformity(no_objects))
    assert claim.verdict == UNTESTABLE and claim.ours == "no object shares in regions.parquet"
    assert strict_claim(region_uniformity(_latent().iloc[:0])).verdict == UNTESTABLE


def test_the_report_shows_shares_purity_and_both_verdicts(tmp_path):
    folder = write_experiment(tmp_path / "exp", "fig8_2", n_runs=3, steps=21)
    regions = pd.read_parquet(folder / "regions.parquet")
    third = (regions["method"] == "latent") & (regions["n_regions"] == 5) & (regions["region"] == 2)
    regions.loc[third, ["share_cup", "share_cylinder", "share_sphere"]] = (0.8, 0.1, 0.1)
    regions.to_parquet(folder / "regions.parquet")
    report = compute_report(load_experiment(folder))
    verdict = {c.claim: c.verdict for c in report.claims if c.where == "Sec. 8.1"}
    assert verdict == {KINDS_CLAIM: REPRODUCED, STRICT_CLAIM: DIFFERS}
    table = report.tables["region_uniformity"]
    assert len(table) == len(report.tables["region_purity"])
    part = next(p for p in report.sections if p.anchor == "regions")
    html = render(part.content, {})
    # headed for people on the page (the CSV keeps purity_kind_min, objects_uniform)
    assert "kind purity (at least)" in html and "objects uniform" in html
    assert "80%" in html and "R3 l_pinch: cup 80%" in html
