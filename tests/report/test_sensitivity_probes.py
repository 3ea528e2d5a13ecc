"""The panel's new rows: the claims under each probe, the bound check, Section 8.1's strict
verdict, and the world each variant was collected in.

Two variants of the synthetic Fig. 8.2 records:
* ``probed``: with a probe decomposition (probe_fixtures.py: EffectIM best under the thesis
  probe and below the bound, worst routed by (S, A)); its models folder records the world;
* ``plain``: without one, and its third latent region is 80 % cups.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import yaml

from latentim.config.report import ReportConfig
from latentim.report import compute_report
from latentim.report.claims import DIFFERS, REPRODUCED, UNTESTABLE
from latentim.report.records import load_experiment
from latentim.report.section81 import KINDS_CLAIM, STRICT_CLAIM
from latentim.report.sections import probes as probe_section
from latentim.report.sections.sensitivity import DEPENDS, NOT_EVERYWHERE, measurements
from latentim.report.sensitivity import compute_sensitivity, load_variants

from .conftest import write_experiment
from .probe_fixtures import add_decomposition, point_at_models, write_models

WORLD = {
    "tabletop": {
        "rotation_reading": "twist_z",
        "object_model": {"torsional_friction": True},
        "path": {"settle_after": 0.5},
    }
}
ROUTED_BEST = f"{probe_section.WHERE_ROUTED}: LatentIM gives the lowest weighted MSE of all methods"
ROUTED_WORST = f"{probe_section.WHERE_ROUTED}: RandomIM performs the worst"
UNSEEN_WORST = f"{probe_section.WHERE_UNSEEN}: RandomIM performs the worst"
BOUND = f"{probe_section.WHERE_BOUND}: {probe_section.BOUND_CLAIM}"
STRICT = f"Sec. 8.1: {STRICT_CLAIM}"
KINDS = f"Sec. 8.1: {KINDS_CLAIM}"


@pytest.fixture(scope="module")
def variants_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("probe_variants")
    entries = []
    for seed, name in enumerate(("probed", "plain")):
        exp = write_experiment(root / name / "experiments", "fig8_2", n_runs=4, steps=31,
                               seed=seed)  # fmt: skip
        regions = pd.read_parquet(exp / "regions.parquet")
        if name == "probed":
            add_decomposition(exp)
            models = write_models(root / name / "models", world=WORLD)
            point_at_models(exp, models)
        else:
            third = (regions["method"] == "latent") & (regions["region"] == 2)
            regions.loc[third, ["share_cup", "share_cylinder", "share_sphere"]] = (0.8, 0.1, 0.1)
            (root / name / "models").mkdir(parents=True)
        regions.to_parquet(root / name / "models" / "regions.parquet")
        entries.append(dict(name=name, models=f"{name}/models", experiments=f"{name}/experiments"))
    path = root / "variants.yaml"
    path.write_text(yaml.safe_dump(entries, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def result(variants_file: Path):
    return compute_sensitivity(load_variants(variants_file), ReportConfig(dpi=50))


def _row(result, text: str) -> dict:
    return next(
        r for r in result.claims.to_dict("records") if f"{r['where']}: {r['claim']}" == text
    )


def test_claims_under_each_probe_and_untestable_without_the_table(result):
    best = _row(result, ROUTED_BEST)
    assert (best["probed"], best["plain"], best["across"]) == (DIFFERS, UNTESTABLE,
                                                               NOT_EVERYWHERE)  # fmt: skip
    assert _row(result, ROUTED_WORST)["probed"] == DIFFERS  # EffectIM is worst routed
    assert _row(result, UNSEEN_WORST)["probed"] == REPRODUCED
    bound = _row(result, BOUND)
    assert (bound["probed"], bound["plain"]) == (REPRODUCED, UNTESTABLE)
    probed, plain = result.variants
    assert probed.probe_orders["routed"] == ("state", "action", "latent", "random", "effect")
    assert plain.probe_orders["routed"] == () and not plain.probes_recorded
    assert probed.bound == pytest.approx(0.02)


def test_the_panel_agrees_with_the_variants_own_report(result, variants_file):
    exp = load_experiment(variants_file.parent / "probed" / "experiments" / "fig8_2")
    theirs = {(c.where, c.claim): c.verdict for c in compute_report(exp).claims}
    mine = [c for c in result.variants[0].claims
            if c.where in (probe_section.WHERE_ROUTED, probe_section.WHERE_UNSEEN)]  # fmt: skip
    assert len(mine) == 4
    for c in mine:
        assert theirs[(c.where, c.claim)] == c.verdict


def test_strict_section_8_1_row_beside_todays(result):
    kinds, strict = _row(result, KINDS), _row(result, STRICT)
    assert (kinds["probed"], kinds["plain"]) == (REPRODUCED, REPRODUCED)  # today's: unchanged
    assert (strict["probed"], strict["plain"], strict["across"]) == (REPRODUCED, DIFFERS, DEPENDS)
    claims = list(result.claims["claim"])
    assert claims.index(STRICT_CLAIM) == claims.index(KINDS_CLAIM) + 1


def test_world_rows_head_the_panel(result):
    table = measurements(result)
    assert list(table[""])[:3] == [
        "rotation reading (Δφz)",
        "torsional friction on cup and cylinder",
        "settle after the path [s]",
    ]
    assert list(table["probed"])[:3] == ["twist_z", "true", "0.5"]
    assert list(table["plain"])[:3] == ["not recorded"] * 3
    rows = table.set_index("")
    assert rows.loc["last-step order, routed by (S, A)", "probed"].startswith("StateIM < ")
    assert rows.loc["last-step order, routed by (S, A)", "plain"] == "not recorded"
    assert rows.loc["(S, A) bound (weighted MSE)", "probed"].startswith("0.0200; lowest thesis")
