"""The section "How robust is each claim?": variants file, per-variant results, verdicts, CLI.

Three tiny variants built from the synthetic Fig. 8.2 records of conftest.py:
* ``base``: as planted (LatentIM lowest, RandomIM highest, the thesis's five region kinds);
* ``swapped``: the LatentIM and EffectIM runs exchange names, so EffectIM is the best;
* ``kinds``: as planted, but its latent regions are characterised as other kinds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from latentim.cli import main
from latentim.config.base import ConfigError
from latentim.config.report import ReportConfig
from latentim.errors import DataError
from latentim.report import compute_report
from latentim.report.claims import DIFFERS, REPRODUCED, UNTESTABLE
from latentim.report.records import load_experiment
from latentim.report.sections.probes import WHERE_BOUND, WHERE_ROUTED, WHERE_UNSEEN
from latentim.report.sections.sensitivity import (
    DEPENDS,
    FAILS,
    HOLDS,
    NOT_EVERYWHERE,
    measurements,
    section_html,
    sensitivity_markdown,
)
from latentim.report.sensitivity import (
    across_variants,
    build_sensitivity,
    compute_sensitivity,
    load_variants,
)

from .conftest import write_experiment

N_RUNS = 6
BEST = "Fig. 8.2(a): LatentIM gives the lowest weighted MSE of all methods"
WORST = "Fig. 8.2(a): RandomIM performs the worst"
KINDS = "Sec. 8.1: The latent regions are the thesis's five kinds, one each"
STAYS = "Fig. 8.2(b): LatentIM beats EffectIM with p < 0.001 from a step on"


def _variant(root: Path, name: str, seed: int) -> Path:
    exp = write_experiment(root / name / "experiments", "fig8_2", n_runs=N_RUNS, seed=seed)
    runs = pd.read_parquet(exp / "runs.parquet")
    regions = pd.read_parquet(exp / "regions.parquet")
    if name == "swapped":
        swap = {"latent": "effect", "effect": "latent"}
        runs["method"] = runs["method"].map(lambda m: swap.get(m, m))
        runs.to_parquet(exp / "runs.parquet")
    if name == "kinds":  # two regions lose their kind: the set of kinds is not the thesis's
        latent = (regions["method"] == "latent") & (regions["n_regions"] == 5)
        relabel = {"n_power": "n_mixed", "l_power": "l_mixed"}
        regions.loc[latent, "label"] = regions.loc[latent, "label"].map(lambda v: relabel.get(v, v))
        regions.to_parquet(exp / "regions.parquet")  # explore copies the models' table
    (root / name / "models").mkdir(parents=True)
    regions.to_parquet(root / name / "models" / "regions.parquet")
    return exp


@pytest.fixture(scope="module")
def variants_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("variants")
    entries = []
    for seed, name in enumerate(("base", "swapped", "kinds")):
        _variant(root, name, seed)
        entries.append(
            dict(name=name, description=f"the {name} records", models=f"{name}/models",
                 experiments=f"{name}/experiments")
        )  # fmt: skip
    path = root / "variants.yaml"
    path.write_text(yaml.safe_dump(entries, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def result(variants_file: Path):
    return compute_sensitivity(load_variants(variants_file), ReportConfig(dpi=50))


def _claim_row(result, text: str) -> dict:
    rows = result.claims.to_dict("records")
    return next(r for r in rows if f"{r['where']}: {r['claim']}" == text)


def test_each_variant_shows_the_order_and_verdicts_that_follow(result):
    base, swapped, kinds = result.variants
    assert base.order == ("latent", "effect", "state", "action", "random")
    assert swapped.order[:2] == ("effect", "latent") and swapped.order[-1] == "random"
    assert base.diff_latent_effect < 0 < swapped.diff_latent_effect
    assert base.p_latent_effect < 0.001 and swapped.p_latent_effect < 0.001
    assert base.kinds == ("n_pinch", "n_power", "l_pinch", "l_power", "n_push")
    assert kinds.kinds == ("n_pinch", "n_mixed", "l_pinch", "l_mixed", "n_push")

    best = _claim_row(result, BEST)
    assert (best["base"], best["swapped"], best["kinds"]) == (REPRODUCED, DIFFERS, REPRODUCED)
    assert best["across"] == DEPENDS
    stays = _claim_row(result, STAYS)
    assert (stays["base"], stays["swapped"]) == (REPRODUCED, DIFFERS)
    assert _claim_row(result, WORST)["across"] == HOLDS
    k = _claim_row(result, KINDS)
    assert (k["base"], k["swapped"], k["kinds"]) == (REPRODUCED, REPRODUCED, DIFFERS)
    assert WORST in result.claims_with(HOLDS)
    assert {BEST, STAYS, KINDS} <= set(result.claims_with(DEPENDS))


def test_numbers_are_those_of_the_variants_own_report(result, variants_file):
    """Same functions as the report: its claims, its Kruskal-Wallis, its last-step means."""
    for r in result.variants:
        exp = load_experiment(variants_file.parent / r.name / "experiments" / "fig8_2")
        rep = compute_report(exp, ReportConfig(dpi=50))
        theirs = {(c.where, c.claim): c.verdict for c in rep.claims}
        for c in r.claims:
            # Sec. 8.1 comes from the models folder; the probe rows are tested in
            # test_sensitivity_probes.py (these folders record no decomposition)
            if c.where not in ("Sec. 8.1", WHERE_ROUTED, WHERE_UNSEEN, WHERE_BOUND):
                assert theirs[(c.where, c.claim)] == c.verdict
        kw = rep.tables["fig8_4_kruskal"]
        assert r.kruskal_h == pytest.approx(float(kw["H"].iloc[0]))
        assert r.kruskal_p == pytest.approx(float(kw["p"].iloc[0]))
        sig = rep.tables["fig8_2b_significance"].iloc[-1]
        assert r.p_latent_effect == pytest.approx(float(sig["p_L_E"]))


def test_last_step_means_and_their_95_percent_intervals(result, variants_file):
    r = result.variants[0]
    root = variants_file.parent / "base" / "experiments" / "fig8_2"
    probes = pd.read_parquet(root / "probes.parquet")
    runs = pd.read_parquet(root / "runs.parquet")
    last = probes[probes["step"] == probes["step"].max()]
    per_run = last.groupby("run_id").apply(
        lambda g: (g["n_points"] * g["mse"]).sum() / g["n_points"].sum(), include_groups=False
    )
    latent = per_run[runs.set_index("run_id").loc[per_run.index, "method"] == "latent"]
    row = r.final.set_index("method").loc["latent"]
    assert row["n"] == N_RUNS
    assert row["mean"] == pytest.approx(latent.mean())
    half = stats.t.ppf(0.975, N_RUNS - 1) * latent.std(ddof=1) / np.sqrt(N_RUNS)
    assert row["ci_high"] - row["mean"] == pytest.approx(half)
    assert row["mean"] - row["ci_low"] == pytest.approx(half)


def test_across_variants_is_plain():
    assert across_variants([REPRODUCED, REPRODUCED]) == HOLDS
    assert across_variants([DIFFERS, DIFFERS]) == FAILS
    assert across_variants([REPRODUCED, UNTESTABLE, DIFFERS]) == DEPENDS
    assert across_variants([REPRODUCED, UNTESTABLE]) == NOT_EVERYWHERE


def test_table_markdown_and_summary_line(result):
    html = section_html(result, b"png")
    for name in ("base", "swapped", "kinds"):
        assert f'<th class="l">{name}</th>' in html
    assert "EffectIM &lt; LatentIM" in html  # the swapped variant's order
    assert "depends on the variant" in html and 'class="badge differs"' in html
    md = sensitivity_markdown(result)
    assert f"| {BEST} (thesis: lowest of the 5) | reproduced | differs | reproduced | " \
           "**depends on the variant** |" in md  # fmt: skip
    assert "| runs per method | 6 | 6 | 6 | |" in md
    assert f"{BEST} (reproduced in base, kinds; differs in swapped)" in md
    assert md.count("\n|") == 2 + len(measurements(result)) + len(result.claims)  # header, rule


def test_build_writes_the_section_alone(result, tmp_path):
    path = build_sensitivity(result, tmp_path / "sens")
    out = tmp_path / "sens"
    assert path == out / "index.html" and "id='sensitivity'" in path.read_text()
    assert (out / "figures" / "sensitivity.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "sensitivity.md").read_text() == sensitivity_markdown(result)
    claims = pd.read_csv(out / "tables" / "sensitivity_claims.csv")
    assert list(claims.columns) == ["where", "claim", "thesis", "base", "swapped", "kinds",
                                    "across"]  # fmt: skip
    final = pd.read_csv(out / "tables" / "sensitivity_final_mse.csv")
    assert len(final) == 3 * 5 and set(final["variant"]) == {"base", "swapped", "kinds"}


def test_cli_sensitivity_and_report_section(variants_file, tmp_path, capsys):
    with pytest.raises(SystemExit) as ok:
        main(["sensitivity", "--variants", str(variants_file), "--out", str(tmp_path / "s"),
              "--dpi", "50"])  # fmt: skip
    assert ok.value.code in (0, None)
    assert "| Sec. 8.1:" in (tmp_path / "s" / "sensitivity.md").read_text()
    exp = variants_file.parent / "base" / "experiments" / "fig8_2"
    with pytest.raises(SystemExit) as rep:
        main(["report", str(exp), "--out", str(tmp_path / "r"), "--dpi", "50",
              "--variants", str(variants_file)])  # fmt: skip
    assert rep.value.code in (0, None)
    text = (tmp_path / "r" / "index.html").read_text()
    assert 'id="sensitivity"' in text and ">How robust is each claim?</a>" in text
    assert (tmp_path / "r" / "figures" / "sensitivity.png").is_file()
    assert (tmp_path / "r" / "tables" / "sensitivity_claims.csv").is_file()


def _write(tmp_path: Path, entries: object) -> Path:
    path = tmp_path / "v.yaml"
    path.write_text(yaml.safe_dump(entries))
    return path


def test_variants_file_errors_name_the_field(variants_file, tmp_path):
    root = variants_file.parent
    with pytest.raises(ConfigError, match=r"variants\.0\.models: required field is missing"):
        load_variants(_write(tmp_path, [{"name": "a", "experiments": "x"}]))
    with pytest.raises(ConfigError, match="'a' appears more than once"):
        entry = {"name": "a", "models": str(root / "base/models"), "experiments": "x"}
        load_variants(_write(tmp_path, [entry, entry]))
    with pytest.raises(ConfigError, match="non-empty list"):
        load_variants(_write(tmp_path, {"name": "a"}))
    with pytest.raises(ConfigError, match="'across' is reserved"):
        load_variants(_write(tmp_path, [{"name": "across", "models": "m", "experiments": "x"}]))
    with pytest.raises(DataError, match=r"variant 'a': experiments folder .*nope.* does not"):
        load_variants(_write(tmp_path, [
            {"name": "a", "models": str(root / "base/models"), "experiments": str(root / "nope")}
        ]))  # fmt: skip
    # a list of folders is accepted and resolved against the file's folder
    [v] = load_variants(_write(tmp_path, [
        {"name": "a", "models": str(root / "base/models"),
         "experiments": [str(root / "base/experiments"), str(root / "kinds/experiments")]}
    ]))  # fmt: skip
    assert v.experiments == (root / "base/experiments", root / "kinds/experiments")


def test_variant_without_fig8_2_or_with_foreign_inputs_is_refused(variants_file, tmp_path):
    other = write_experiment(tmp_path / "exp", "strategies", n_runs=2, steps=31)
    models = tmp_path / "models"
    models.mkdir()
    path = _write(tmp_path, [{"name": "s", "models": str(models), "experiments": str(other)}])
    with pytest.raises(DataError, match=r"variant 's': .* hold no fig8_2 runs"):
        compute_sensitivity(load_variants(path))
    # experiments explored on other inputs than the models folder holds
    exp = variants_file.parent / "base" / "experiments" / "fig8_2"
    (models / "exploration_inputs.npz").write_bytes(b"not the inputs the runs used")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    for f in exp.iterdir():
        (foreign / f.name).write_bytes(f.read_bytes())
    (foreign / "experiment.yaml").write_text(yaml.safe_dump({"inputs": {"sha256": "0" * 64}}))
    path = _write(tmp_path, [{"name": "f", "models": str(models), "experiments": str(foreign)}])
    with pytest.raises(DataError, match=r"variant 'f': .* other inputs"):
        compute_sensitivity(load_variants(path))
    # the same method's runs from two folders would mix two sets of regions (here the two
    # folders even hold the same runs, which loading refuses first)
    root = variants_file.parent
    both = [str(root / "base/experiments"), str(root / "kinds/experiments")]
    path = _write(tmp_path, [{"name": "b", "models": str(models), "experiments": both}])
    with pytest.raises(ConfigError, match="hold the same run"):
        compute_sensitivity(load_variants(path))
    (models / "exploration_inputs.npz").unlink()
    (models / "regions.parquet").write_bytes(b"PAR1 truncated")
    path = _write(tmp_path, [{"name": "c", "models": str(models), "experiments": str(exp)}])
    with pytest.raises(DataError, match=r"variant 'c': .*regions.parquet cannot be read"):
        compute_sensitivity(load_variants(path))


def test_cli_bad_variants_exit_codes_and_nothing_written(variants_file, tmp_path, capsys):
    bad = _write(tmp_path, [{"name": "a", "experiments": "x"}])
    exp = variants_file.parent / "base" / "experiments" / "fig8_2"
    with pytest.raises(SystemExit) as usage:
        main(["report", str(exp), "--out", str(tmp_path / "r"), "--variants", str(bad)])
    assert usage.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "variants.0.models" in err
    assert not (tmp_path / "r").exists()
    missing = _write(tmp_path, [{"name": "a", "models": "m", "experiments": "x"}])
    with pytest.raises(SystemExit) as data:
        main(["sensitivity", "--variants", str(missing), "--out", str(tmp_path / "s")])
    assert data.value.code == 1
    assert "variant 'a': models folder" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
