"""The probes section: each method under probes that do not read the answer.

Planted (probe_fixtures.py): EffectIM is best under the thesis probe and below the (S, A)
bound, but worst routed by (S, A), where StateIM is best; sin and cos carry 90 % of every
error; the routing accuracies are 41 % and 62 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from latentim.errors import DataError
from latentim.report import build_report, compute_report
from latentim.report.claims import DIFFERS, REPRODUCED, UNTESTABLE
from latentim.report.probe_decomposition import (
    DECOMPOSITION_FILE,
    load_decomposition,
    weighted_decomposition,
)
from latentim.report.records import load_experiment, load_experiments
from latentim.report.sections import SECTIONS
from latentim.report.sections import probes as section

from .conftest import write_experiment
from .probe_fixtures import BOUND, add_decomposition, point_at_models, probed_fig8_2, write_models

THESIS_ORDER = ("effect", "latent", "state", "action", "random")
ROUTED_ORDER = ("state", "action", "latent", "random", "effect")


def _content(report) -> section.ProbeDecomposition:
    return next(p.content for p in report.sections if p.anchor == section.ANCHOR)


@pytest.fixture(scope="module")
def probed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return probed_fig8_2(tmp_path_factory.mktemp("probed"))


@pytest.fixture(scope="module")
def content(probed) -> section.ProbeDecomposition:
    return _content(compute_report(load_experiment(probed[0])))


def test_weighted_forms_by_hand():
    """Two regions: each probe weighted by its own count; a region with none adds nothing."""
    decomp = pd.DataFrame(
        dict(run_id=0, step=0, region=[0, 1], n_points=[1, 3],
             **{f"mse_{c}": [0.1, 0.2] for c in ("dx", "dy", "dz", "sin", "cos")},
             n_unseen=[0, 2], unseen_mse=[np.nan, 0.3],
             routed_n_points=[4, 0], routed_mse=[0.5, np.nan],
             **{f"routed_mse_{c}": [0.5, np.nan] for c in ("dx", "dy", "dz", "sin", "cos")},
             floor_mse=[0.4, 0.8],
             **{f"floor_mse_{c}": [0.4, 0.8] for c in ("dx", "dy", "dz", "sin", "cos")})
    )  # fmt: skip
    wmse = pd.DataFrame(dict(run_id=[0], step=[0], wmse=[0.175]))
    row = weighted_decomposition(decomp, wmse).iloc[0]
    assert row["thesis_sin"] == pytest.approx((1 * 0.1 + 3 * 0.2) / 4)
    assert row["unseen"] == pytest.approx(0.3)
    assert row["routed"] == pytest.approx(0.5) and row["routed_cos"] == pytest.approx(0.5)
    assert row["floor"] == pytest.approx((0.4 + 3 * 0.8) / 4)
    assert row["thesis"] == pytest.approx(0.175)
    none_unseen = decomp.assign(n_unseen=0, unseen_mse=np.nan)
    assert np.isnan(weighted_decomposition(none_unseen, wmse).iloc[0]["unseen"])


def test_last_step_numbers_and_intervals_are_the_weighted_forms(probed, content):
    """Recomputed here by loops from the files: Σ n·mse / Σ n per run, then mean and t-CI."""
    folder = probed[0]
    decomp = pd.read_parquet(folder / DECOMPOSITION_FILE)
    runs = pd.read_parquet(folder / "runs.parquet").set_index("run_id")
    last = decomp[decomp["step"] == decomp["step"].max()]
    per_run: dict[str, list[float]] = {}
    for run_id, g in last.groupby("run_id"):
        routed = (g["routed_n_points"] * g["routed_mse"]).sum() / g["routed_n_points"].sum()
        per_run.setdefault(runs.loc[run_id, "method"], []).append(routed)
    summary = content.last_step.set_index(["method", "probe"])
    for method, values in per_run.items():
        row = summary.loc[(method, "routed")]
        assert row["mean"] == pytest.approx(np.mean(values))
        half = stats.t.ppf(0.975, len(values) - 1) * np.std(values, ddof=1) / np.sqrt(len(values))
        assert row["ci_high"] - row["mean"] == pytest.approx(half)
        assert row["bound"] == pytest.approx(BOUND)
    # the floor is one number per label array: no interval
    assert summary.loc[("effect", "floor"), "ci_low"] != summary.loc[("effect", "floor"), "ci_low"]
    assert summary.loc[("effect", "floor"), "mean"] == pytest.approx(0.03)
    # the thesis probe is Fig. 8.2's number (probes.parquet), at the same step
    fig = compute_report(load_experiment(folder)).tables["fig8_2a_last_step"].set_index("method")
    assert summary.loc[("latent", "thesis"), "mean"] == pytest.approx(fig.loc["latent", "mean"])


def test_orders_title_and_claims_say_what_was_planted(content):
    assert content.orders["thesis"] == THESIS_ORDER
    assert content.orders["routed"] == ROUTED_ORDER
    assert content.orders["unseen"] == THESIS_ORDER
    assert content.title == (
        "Probes — EffectIM's lead comes from routing by the effect: routed by (S, A), "
        "StateIM predicts best"
    )
    verdict = {(c.where, c.claim): c.verdict for c in content.claims}
    assert verdict[(section.WHERE_ROUTED, "LatentIM gives the lowest weighted MSE of all "
                    "methods")] == DIFFERS  # fmt: skip
    assert verdict[(section.WHERE_ROUTED, "RandomIM performs the worst")] == DIFFERS
    assert verdict[(section.WHERE_UNSEEN, "RandomIM performs the worst")] == REPRODUCED
    assert verdict[(section.WHERE_BOUND, section.BOUND_CLAIM)] == REPRODUCED
    # the summary takes the thesis's claims under the probes, not the bound check
    assert {c.where for c in content.summary_claims()} == {
        section.WHERE_ROUTED,
        section.WHERE_UNSEEN,
    }


def test_sentences_are_computed_from_the_numbers(content):
    text = " ".join(content.sentences)
    thesis_effect = content.last_step.set_index(["method", "probe"]).loc[("effect", "thesis")]
    assert f"EffectIM {thesis_effect['mean']:.4f} is below the data set's (S, A) bound of " \
           f"{BOUND:.4f}" in text  # fmt: skip
    assert "EffectIM's region labels are computed from each point's effect" in text
    assert "still below the bound: memorising its training points does not explain why" in text
    assert "Routed by (S, A) the order changes: StateIM" in text
    assert "EffectIM 1 → 5" in text
    assert "Routed by (S, A), no method is below the bound" in text
    assert "sin and cos carry 90 % of the thesis-probe error" in text
    assert "Every method's FMs beat their regions' mean effect" in text
    assert "sends 41-62 % of the points to their own region" in text


def test_channels_stand_beside_the_bound_per_channel(content):
    ch = content.channels.set_index(["method", "channel"])
    assert ch.loc[("effect", "sin"), "bound"] == pytest.approx(5 * BOUND * 0.45)
    total = ch.loc["effect", "thesis"].sum()
    assert ch.loc[("effect", "sin"), "thesis"] / total == pytest.approx(0.45)
    assert ch.loc[("state", "cos"), "routed"] < ch.loc[("effect", "cos"), "routed"]


def test_a_method_reading_only_s_a_below_the_bound_is_not_said_to_be_told(tmp_path):
    """StateIM best and below the bound under both probes: a neutral title, and the bound
    is called loose rather than the probe told."""
    planted = {
        "latent": (0.0210, 0.0260, 0.0230, 0.04),
        "effect": (0.0250, 0.0300, 0.0260, 0.04),
        "state": (0.0100, 0.0120, 0.0110, 0.04),
        "action": (0.0260, 0.0270, 0.0270, 0.04),
        "random": (0.0280, 0.0310, 0.0290, 0.04),
    }
    folder = write_experiment(tmp_path / "exp", "fig8_2", n_runs=3, steps=21)
    add_decomposition(folder, planted)
    point_at_models(folder, write_models(tmp_path / "models"))
    c = _content(compute_report(load_experiment(folder)))
    assert c.title == "Probes — StateIM predicts best under the thesis probe and routed by (S, A)"
    text = " ".join(c.sentences)
    assert "StateIM's labels come from (S, A) alone" in text and "not a floor" in text
    assert "Routed by (S, A), StateIM is below the bound too" in text
    assert "Routed by (S, A) the order changes" not in text or "StateIM 1 →" not in text


def test_without_the_bound_the_section_says_so(tmp_path):
    folder = write_experiment(tmp_path / "exp", "fig8_2", n_runs=3, steps=21)
    add_decomposition(folder)
    c = _content(compute_report(load_experiment(folder)))  # experiment.yaml names no models
    assert "holds no predictability.csv" in " ".join(c.sentences)
    assert "holds no routing.csv" in " ".join(c.sentences)
    bound = next(x for x in c.claims if x.where == section.WHERE_BOUND)
    assert bound.verdict == UNTESTABLE and bound.ours == "no (S, A) bound"


def test_absent_table_is_one_line_and_the_rest_unchanged(tmp_path):
    folder = write_experiment(tmp_path / "exp", "fig8_2", n_runs=3, steps=21)
    plain = compute_report(load_experiment(folder))
    c = _content(plain)
    assert c.absent == section.NO_TABLE and c.title == ""
    assert section.render(c, {}) == f"<p>{section.NO_TABLE}</p>"
    assert not [t for t in plain.tables if t.startswith("probes_")]
    assert "probes_over_steps" not in plain.figures
    assert not [x for x in plain.claims if x.where.startswith("Fig. 8.2(a), ")]
    others = [s for s in SECTIONS if s.anchor != section.ANCHOR]
    without = compute_report(load_experiment(folder), sections=others)
    assert plain.claims == without.claims and set(plain.tables) == set(without.tables)
    html = build_report([folder], tmp_path / "r")
    page = html.read_text()
    assert page.count(section.NO_TABLE) == 1
    assert 'id="probes"' in page and f">{section.TITLE.split(' — ')[0]}</a>" in page


def test_report_with_the_table_has_its_figure_tables_and_title(probed, tmp_path):
    html = build_report([probed[0]], tmp_path / "r")
    page = html.read_text()
    assert "EffectIM&#x27;s lead comes from routing by the effect" in page
    out = tmp_path / "r"
    assert (out / "figures" / "probes_over_steps.png").read_bytes()[:4] == b"\x89PNG"
    for name in ("probes_last_step", "probes_channels", "probes_over_steps"):
        assert (out / "tables" / f"{name}.csv").is_file()
    claims = pd.read_csv(out / "tables" / "claims.csv")
    assert section.WHERE_ROUTED in set(claims["where"])


def test_table8_2_under_the_routed_probe(tmp_path):
    fig = write_experiment(tmp_path / "exp", "fig8_2", n_runs=3, steps=21)
    t82 = write_experiment(tmp_path / "exp", "table8_2", n_runs=3, steps=21, seed=2,
                           region_counts=(2, 3))  # fmt: skip
    add_decomposition(fig)
    add_decomposition(t82)
    c = _content(compute_report(load_experiments([fig, t82])))
    assert c.table8_2 is not None
    table = c.table8_2.set_index(["n_regions", "method", "probe"])
    assert set(table.index.get_level_values("n_regions")) == {2, 3}
    # the planted routed order is L < R < E at every k
    for k in (2, 3):
        routed = table.xs((k, "routed"), level=("n_regions", "probe"))["mean"]
        assert routed["latent"] < routed["random"] < routed["effect"]
    view = section._table8_2_view(c.table8_2)
    assert list(view["routed order"]) == ["Latent < Random < Effect"] * 2


def test_a_broken_table_is_one_line_naming_it(tmp_path):
    folder = write_experiment(tmp_path / "exp", "fig8_2", n_runs=2, steps=11)
    add_decomposition(folder)
    df = pd.read_parquet(folder / DECOMPOSITION_FILE).drop(columns="routed_mse")
    df.to_parquet(folder / DECOMPOSITION_FILE)
    with pytest.raises(DataError, match=r"probe_decomposition.parquet: missing column\(s\) "
                       "routed_mse"):  # fmt: skip
        load_decomposition(load_experiment(folder))
