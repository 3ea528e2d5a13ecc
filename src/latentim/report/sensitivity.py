"""How robust is each claim? Chapter 8's Fig. 8.2 / Section 8.1 / 8.3 claims across variants.

A *variant* is one choice the thesis leaves open (the carrier, the object set, the VAE's
seed, ...) run end to end: its models folder (``latentim fit``) and its experiment folder
with at least the Fig. 8.2 grid (``latentim explore --grid fig8_2``). For each variant,
:func:`compute_sensitivity` runs the report's own analysis (:func:`compute_report` on the
variant's Fig. 8.2 runs, so every number and verdict is the one its report would show) and
keeps, per variant: Fig. 8.2's last-step order with 95 % intervals, the LatentIM - EffectIM
difference at the last probe with its post-hoc p, the kinds of the latent regions
(Section 8.1, and the strict verdict of :mod:`latentim.report.section81`), the
Kruskal-Wallis H and p of Section 8.3, the order under the probes that do not read the
effect and the data set's (S, A) bound (:mod:`latentim.report.sections.probes`; untestable
for a variant whose folders do not record them), the world's rotation reading and physics
(from the models folder's ``config.yaml``), and each claim's verdict. Each claim then holds
in every variant, fails in every variant, or depends on the variant.

Rendering (one table, one figure, one summary line; HTML and markdown) is kept apart from
the computation. Usage::

    result = compute_sensitivity(load_variants(Path("variants.yaml")))
    build_sensitivity(result, Path("sens"))  # sens/index.html, sens/sensitivity.md, ...

The variants file is a YAML list; paths are relative to the file::

    - name: floating
      description: floating hand, the thesis's objects
      models: floating/models
      experiments: floating/experiments      # a folder, or a list of folders
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from pydantic import ConfigDict, Field, TypeAdapter, ValidationError, field_validator

from latentim.config.base import ConfigError, StrictModel, format_validation_error
from latentim.config.report import ReportConfig
from latentim.config.yaml_io import safe_load, yaml_problem
from latentim.contract import FIG8_2, INPUTS_FILE, RUNS_FILE
from latentim.errors import DataError
from latentim.names import check_name
from latentim.report import section81
from latentim.report.build import install_files
from latentim.report.ch8_tables import region_purity
from latentim.report.claims import DIFFERS, MISSING, REPRODUCED, Claim
from latentim.report.compute import Chapter8Report, compute_report
from latentim.report.html import esc, figure_png, page
from latentim.report.probe_decomposition import config_value, t_halfwidth
from latentim.report.records import (
    Experiment,
    load_experiments,
    region_count,
    weighted_probe_errors,
    with_run_info,
)
from latentim.report.sections import SECTIONS
from latentim.report.sections import probes as probe_section
from latentim.report.sections.sensitivity import (
    ANCHOR,
    CI_LEVEL,
    DEPENDS,
    FAILS,
    HOLDS,
    NOT_EVERYWHERE,
    NOWHERE,
    TITLE,
    section_html,
    sensitivity_figure,
    sensitivity_markdown,
    tables,
)

GRID = FIG8_2
THESIS_KINDS = section81.THESIS_KINDS  # Section 8.1's five kinds, which Section 8.3 orders
# The world a variant's data set was collected in, from its models folder's config.yaml:
# (dotted config name, what the panel's header row calls it).
WORLD_SETTINGS: tuple[tuple[str, str], ...] = (
    ("tabletop.rotation_reading", "rotation reading (Δφz)"),
    ("tabletop.object_model.torsional_friction", "torsional friction on cup and cylinder"),
    ("tabletop.path.settle_after", "settle after the path [s]"),
)
# The report's claims that this section follows (their `where`), after Section 8.1's own.
FOLLOWED = ("Fig. 8.2(a)", "Fig. 8.2(b)", "Sec. 8.3")
RESERVED_NAMES = frozenset({"where", "claim", "thesis", "across"})  # columns of the claims table


# ------------------------------------------------------------------ the variants file


class VariantSpec(StrictModel):
    """One variant: a models folder and its experiment folder(s), paths as given."""

    model_config = ConfigDict(**{**StrictModel.model_config, "strict": False})  # str -> Path

    name: str = Field(min_length=1)
    description: str = ""
    models: Path
    experiments: list[Path] = Field(min_length=1)

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        # a variant's name heads a column, names a CSV value and a markdown cell: one rule
        return check_name(v)

    @field_validator("experiments", mode="before")
    @classmethod
    def _one_or_many(cls, v: object) -> object:
        return [v] if isinstance(v, str | Path) else v


@dataclass(frozen=True)
class Variant:
    """A variant with its paths resolved against the variants file's folder."""

    name: str
    description: str
    models: Path
    experiments: tuple[Path, ...]


def load_variants(path: Path) -> list[Variant]:
    """Read a variants file (YAML list of name / description / models / experiments).

    A malformed file or field is a :class:`ConfigError` naming the entry and the field;
    a folder that does not exist is a :class:`DataError` naming the variant.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"--variants {str(path)!r}: no such file")
    try:
        raw = safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML {yaml_problem(err)}") from None
    if not isinstance(raw, list) or not raw:
        raise ConfigError(
            f"{path}: expected a non-empty list of variants "
            "(- name: ..., models: DIR, experiments: DIR)"
        )
    try:
        specs = TypeAdapter(list[VariantSpec]).validate_python(raw)
    except ValidationError as err:
        raise ConfigError(f"{path}: {format_validation_error(err, 'variants')}") from None
    names = [spec.name for spec in specs]
    reserved = next((n for n in names if n in RESERVED_NAMES), None)
    if reserved is not None:
        raise ConfigError(f"{path}: variant name {reserved!r} is reserved; choose another")
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError(f"{path}: variant name {dup!r} appears more than once")
    base = path.parent
    variants = []
    for spec in specs:
        models = base / spec.models
        experiments = tuple(base / e for e in spec.experiments)
        for what, folder in (("models", models), *(("experiments", e) for e in experiments)):
            if not folder.is_dir():
                raise DataError(f"{path}: variant {spec.name!r}: {what} folder {str(folder)!r} "
                                "does not exist")  # fmt: skip
        variants.append(Variant(spec.name, spec.description, models, experiments))
    return variants


# ------------------------------------------------------------------ computing (pure data)


@dataclass
class VariantResult:
    """What the section shows of one variant."""

    name: str
    description: str
    final: pd.DataFrame  # method, mean, std, n, ci_low, ci_high; lowest mean first
    diff_latent_effect: float  # mean LatentIM - mean EffectIM at the last probe
    p_latent_effect: float
    posthoc: str  # tukey / games-howell, by Section 8.2's Levene rule
    kinds: tuple[str, ...]  # labels of the latent regions R1..Rk (Section 8.1)
    kruskal_h: float
    kruskal_df: int
    kruskal_p: float
    kruskal_steps: str  # the interval actually tested, e.g. "[0, 139]"
    claims: list[Claim]
    world: dict[str, str] = field(default_factory=dict)  # WORLD_SETTINGS name -> value
    probe_orders: dict[str, tuple[str, ...]] = field(default_factory=dict)  # probe -> methods
    bound: float = float("nan")  # the data set's (S, A) bound (channel mean)
    probes_recorded: bool = False  # the folders hold probe_decomposition.parquet

    @property
    def order(self) -> tuple[str, ...]:
        """Fig. 8.2's last-step order, lowest mean weighted MSE first."""
        return tuple(self.final["method"])


@dataclass
class SensitivityResult:
    """Every variant's result and, per claim, its verdict in each variant."""

    variants: list[VariantResult]
    settings: ReportConfig
    # where, claim, thesis, one verdict column per variant (by name), across
    claims: pd.DataFrame = field(default_factory=pd.DataFrame)

    def claims_with(self, across: str) -> list[str]:
        """The claims ("where: claim") whose verdict across variants is ``across``."""
        rows = self.claims[self.claims["across"] == across]
        return [f"{w}: {c}" for w, c in zip(rows["where"], rows["claim"], strict=True)]


def experiment_folders(folder: Path) -> list[Path]:
    """An experiment folder itself, else the experiment folders directly inside it."""
    if (folder / RUNS_FILE).is_file():
        return [folder]
    inside = sorted(p for p in folder.iterdir() if (p / RUNS_FILE).is_file())
    if not inside:
        raise DataError(
            f"{folder}: no runs.parquet in it or in its subfolders; give the folder that "
            "`latentim explore --grid fig8_2 --out EXP/fig8_2` wrote (or EXP)"
        )
    return inside


def _grid_only(exp: Experiment, grid: str) -> Experiment:
    runs = exp.grid_runs(grid)
    ids = set(runs["run_id"])
    return Experiment(
        runs,
        exp.steps[exp.steps["run_id"].isin(ids)],
        exp.probes[exp.probes["run_id"].isin(ids)],
        exp.regions,
        exp.configs,
    )


def _check_inputs(variant: Variant, exp: Experiment) -> None:
    """The latent runs must have explored the models folder's inputs (by their sha256)."""
    from latentim.outputs import file_sha256

    npz = variant.models / INPUTS_FILE
    if not npz.is_file():
        return
    sha = file_sha256(npz)
    for source in sorted(set(exp.runs.loc[exp.runs["method"] == "latent", "source"])):
        recorded = (exp.configs.get(source, {}).get("inputs") or {}).get("sha256")
        if recorded is not None and recorded != sha:
            raise DataError(
                f"variant {variant.name!r}: {source} was explored on other inputs than "
                f"{npz} (sha256 differs); pair each experiment folder with its models folder"
            )


def latent_kinds(regions: pd.DataFrame, n_regions: int) -> tuple[str, ...]:
    """The labels of the latent regions R1..Rk (``regions.parquet``); empty if absent."""
    rows = regions[(regions["method"] == "latent") & (regions["n_regions"] == n_regions)]
    return tuple(str(v) for v in rows.sort_values("region")["label"])


def latent_rows(regions: pd.DataFrame, n_regions: int) -> pd.DataFrame:
    """The latent regions R1..Rk of ``regions.parquet`` (empty if absent)."""
    rows = regions[(regions["method"] == "latent") & (regions["n_regions"] == n_regions)]
    return rows.sort_values("region").reset_index(drop=True)


def world_settings(models: Path) -> dict[str, str]:
    """The variant's rotation reading and physics, read from ``models/config.yaml``
    ("not recorded" where the file or the setting is absent: an older models folder)."""
    from latentim.contract import CONFIG_FILE

    path = models / CONFIG_FILE
    config = None
    if path.is_file():
        try:
            config = safe_load(path.read_text())
        except (yaml.YAMLError, OSError, UnicodeDecodeError):
            raise DataError(f"{path}: not valid YAML; refit the models") from None
    out = {}
    for name, _ in WORLD_SETTINGS:
        value = config_value(config if isinstance(config, dict) else None, name)
        out[name] = "not recorded" if value is None else str(value).lower()
    return out


def _final_with_ci(last: pd.DataFrame, level: float = CI_LEVEL) -> pd.DataFrame:
    """Add the t-interval of each mean (NaN for a single run)."""
    half = t_halfwidth(last["std"].to_numpy(dtype=float), last["n"].to_numpy(dtype=float), level)
    return last.assign(ci_low=last["mean"] - half, ci_high=last["mean"] + half).reset_index(
        drop=True
    )


def variant_result(variant: Variant, settings: ReportConfig | None = None) -> VariantResult:
    """Load one variant and compute what the section shows (through :func:`compute_report`)."""
    folders = [f for e in variant.experiments for f in experiment_folders(e)]
    exp = _grid_only(load_experiments(folders), GRID)
    if exp.runs.empty:
        raise DataError(
            f"variant {variant.name!r}: {', '.join(map(str, variant.experiments))} hold no "
            f"{GRID} runs; run `latentim explore --grid {GRID}` for it"
        )
    sources = exp.runs.groupby("method")["source"].nunique()
    if (sources > 1).any():
        method = str(sources[sources > 1].index[0])
        raise DataError(
            f"variant {variant.name!r}: {method} runs come from several experiment folders; "
            "give each method's runs once (e.g. `explore --methods latent` for a seed variant)"
        )
    _check_inputs(variant, exp)
    # the probes section reads its bound from the variant's own models folder, below
    others = [section for section in SECTIONS if section.anchor != probe_section.ANCHOR]
    rep: Chapter8Report = compute_report(exp, settings, sections=others)
    probes = probe_section.compute(
        exp, with_run_info(weighted_probe_errors(exp.probes), exp.runs), models=variant.models
    )
    final = _final_with_ci(rep.tables["fig8_2a_last_step"])
    sig = rep.tables.get("fig8_2b_significance", pd.DataFrame())
    last_sig = sig.sort_values("step").iloc[-1] if len(sig) else pd.Series(dtype=object)
    kw = rep.tables.get("fig8_4_kruskal")
    kinds: tuple[str, ...] = ()
    latent = pd.DataFrame()
    k = region_count(exp.runs, "latent")
    if k is not None:
        models_regions = variant.models / "regions.parquet"
        if models_regions.is_file():
            try:
                latent = latent_rows(pd.read_parquet(models_regions), k)
                kinds = tuple(str(v) for v in latent["label"])
            except Exception as err:  # pyarrow raises several types; a bad column: KeyError
                raise DataError(
                    f"variant {variant.name!r}: {models_regions} cannot be read "
                    f"({err.__class__.__name__}); refit the models"
                ) from None
        if not kinds:
            latent = latent_rows(exp.regions, k)
            kinds = tuple(str(v) for v in latent["label"])
    strict = section81.strict_claim(section81.region_uniformity(region_purity(latent))
                                    if not latent.empty else latent)  # fmt: skip
    followed = [c for c in rep.claims if c.where in FOLLOWED and c.verdict != MISSING]
    return VariantResult(
        name=variant.name,
        description=variant.description,
        final=final,
        diff_latent_effect=float(last_sig.get("diff_L_E", np.nan)),
        p_latent_effect=float(last_sig.get("p_L_E", np.nan)),
        posthoc=str(last_sig.get("test", "")),
        kinds=kinds,
        kruskal_h=float(kw["H"].iloc[0]) if kw is not None else float("nan"),
        kruskal_df=int(kw["df"].iloc[0]) if kw is not None else 0,
        kruskal_p=float(kw["p"].iloc[0]) if kw is not None else float("nan"),
        kruskal_steps=str(kw["interval"].iloc[0]) if kw is not None else "",
        claims=[section81.kinds_claim(kinds), strict, *followed, *probes.claims],
        world=world_settings(variant.models),
        probe_orders={p: probes.orders.get(p, ()) for p in ("thesis", "routed", "unseen")},
        bound=probes.bound.get("mean", float("nan")),
        probes_recorded=not probes.absent,
    )


def across_variants(verdicts: Sequence[str]) -> str:
    """One claim's verdicts in every variant -> holds / fails / depends / partly / nowhere."""
    seen = set(verdicts)
    if seen == {REPRODUCED}:
        return HOLDS
    if seen == {DIFFERS}:
        return FAILS
    if {REPRODUCED, DIFFERS} <= seen:
        return DEPENDS
    return NOWHERE if not seen & {REPRODUCED, DIFFERS} else NOT_EVERYWHERE


def claims_table(results: Sequence[VariantResult]) -> pd.DataFrame:
    """One row per claim (in first-seen order), a verdict column per variant, ``across``."""
    keys: list[tuple[str, str]] = []
    thesis: dict[tuple[str, str], str] = {}
    verdict: dict[tuple[str, str, str], str] = {}
    for r in results:
        for c in r.claims:
            key = (c.where, c.claim)
            if key not in thesis:
                keys.append(key)
                thesis[key] = c.thesis
            verdict[(*key, r.name)] = c.verdict
    rows = []
    for where, claim in keys:
        per = {r.name: verdict.get((where, claim, r.name), MISSING) for r in results}
        rows.append(
            dict(where=where, claim=claim, thesis=thesis[(where, claim)], **per,
                 across=across_variants(list(per.values())))
        )  # fmt: skip
    return pd.DataFrame(rows)


def compute_sensitivity(
    variants: Sequence[Variant], settings: ReportConfig | None = None
) -> SensitivityResult:
    """Every variant's Fig. 8.2 / Section 8.1 / 8.3 results and each claim across them."""
    if not variants:
        raise ConfigError("variants: the list is empty; give at least one variant")
    settings = settings or ReportConfig()
    results = [variant_result(v, settings) for v in variants]
    return SensitivityResult(results, settings, claims_table(results))


# ------------------------------------------------------------------ rendering


def build_sensitivity(result: SensitivityResult, out_dir: Path) -> Path:
    """Write the section alone: ``index.html``, ``sensitivity.md``, ``figures/sensitivity.png``
    and ``tables/sensitivity*.csv`` under ``out_dir``; return the HTML path.

    Everything is rendered before the first file is written, and installed as the report's
    files are (:func:`latentim.report.build.install_files`): a failure leaves earlier files
    as they were, and a file that ``sensitivity`` did not write is never replaced.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise DataError(f"--out {str(out_dir)!r} is a file; give a folder")
    png = figure_png(sensitivity_figure(result), result.settings.dpi)
    html_text = page(
        "LatentIM — " + TITLE,
        "Chapter 8's claims across variants of the choices the thesis leaves open",
        [(ANCHOR, TITLE)],
        f"<section id='{ANCHOR}'><h2>{esc(TITLE)}</h2>{section_html(result, png)}</section>",
        "Generated by <code>latentim sensitivity</code>. The table as markdown in "
        "<code>sensitivity.md</code>, as CSV in <code>tables/</code>.",
    )
    files = {
        "index.html": html_text.encode("utf-8"),
        "sensitivity.md": sensitivity_markdown(result).encode("utf-8"),
        "figures/sensitivity.png": png,
        **{f"tables/{n}.csv": df.to_csv(index=False).encode() for n, df in tables(result).items()},
    }
    install_files(out_dir, "sensitivity", files)
    return out_dir / "index.html"
