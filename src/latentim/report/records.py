"""Load experiment folders (written by ``latentim explore``) into validated DataFrames.

The reading side of the experiment folder described in :mod:`latentim.contract`;
:mod:`latentim.exploration.record_writer` is the writing side. A folder holds
``experiment.yaml``, ``runs.parquet``, ``steps.parquet``, ``probes.parquet`` and
``regions.parquet``; each table must have the columns a reader needs (the contract's
``*_REQUIRED`` lists, all of ``PROBE_COLUMNS``) and keeps any other. Everything else in
``latentim.report`` works on the :class:`Experiment` this returns.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from latentim.config.base import ConfigError
from latentim.config.yaml_io import safe_load, yaml_problem
from latentim.contract import (
    ANALYSIS_GRIDS,
    CUSTOM_GRID,
    EXPERIMENT_FILE,
    FIG8_2,
    PROBE_COLUMNS,
    PROBE_METRICS,
    PROBES_FILE,
    REGION_COLUMNS,
    REGION_COLUMNS_REQUIRED,
    REGIONS_FILE,
    RUN_COLUMNS_REQUIRED,
    RUNS_FILE,
    SHIPPED_METHODS,
    STEP_COLUMNS_REQUIRED,
    STEPS_FILE,
    STRATEGIES,
    TABLE8_1,
    TABLE8_2,
    THESIS_GRIDS,
)
from latentim.errors import DataError
from latentim.names import check_stored_name

GRIDS: tuple[str, ...] = (*THESIS_GRIDS, *ANALYSIS_GRIDS, CUSTOM_GRID)

# Probe columns that must be finite: a NaN there means a broken probe, not "not recorded".
_FINITE_PROBE_COLUMNS: tuple[str, ...] = ("n_points", "mse")


@dataclass
class Experiment:
    """The records of one or more experiment folders, run_ids unique across them.

    runs:    one row per run (``grid`` always present, ``source`` = folder it came from)
    steps:   one row per (run_id, step, region)
    probes:  one row per (run_id, probe step, region)
    regions: one row per (method, n_regions, region); may be empty
    configs: the parsed ``experiment.yaml`` of each folder, by folder path
    """

    runs: pd.DataFrame
    steps: pd.DataFrame
    probes: pd.DataFrame
    regions: pd.DataFrame
    configs: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def grids(self) -> list[str]:
        """The grids present, in the order of :data:`GRIDS` (unknown names last)."""
        present = set(self.runs["grid"].unique())
        return [g for g in GRIDS if g in present] + sorted(present - set(GRIDS))

    def grid_runs(self, grid: str) -> pd.DataFrame:
        """The runs of one grid (empty if absent)."""
        return self.runs[self.runs["grid"] == grid]


def _read_parquet(path: Path, required: tuple[str, ...]) -> pd.DataFrame:
    if not path.is_file():
        raise DataError(
            f"{path}: missing; an experiment folder needs runs/steps/probes.parquet "
            "(write one with `latentim explore --out EXP`)"
        )
    try:
        df = pd.read_parquet(path)
    except Exception as err:  # pyarrow raises several types for a truncated/foreign file
        raise DataError(
            f"{path}: not a readable Parquet file ({err.__class__.__name__}); "
            "rerun `latentim explore` for this folder"
        ) from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise DataError(
            f"{path}: missing column(s) {', '.join(missing)}; "
            f"found {', '.join(map(str, df.columns))}"
        )
    return df


def infer_grid(runs: pd.DataFrame) -> pd.Series:
    """Name the grid of each run from the parameters that vary, when ``grid`` is absent.

    strategies vary -> ``strategies``; epsilon varies -> ``table8_1``; region count
    varies -> ``table8_2``; otherwise ``fig8_2``.
    """
    if runs["strategy"].nunique() > 1:
        name = STRATEGIES
    elif runs["epsilon"].nunique() > 1:
        name = TABLE8_1
    elif runs["n_regions"].nunique() > 1:
        name = TABLE8_2
    else:
        name = FIG8_2
    return pd.Series(name, index=runs.index, dtype=object)


def _check_finite(df: pd.DataFrame, columns: tuple[str, ...], path: Path) -> None:
    for col in columns:
        values = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            row = df.loc[bad].iloc[0]
            raise DataError(
                f"{path}: column {col} has {int(bad.sum())} non-finite value(s), first at "
                f"run_id={row['run_id']} step={row['step']} ({row[col]}); "
                "the probe is broken: rerun that experiment"
            )


def load_experiment(path: str | Path) -> Experiment:
    """Load and validate one experiment folder.

    Raises :class:`DataError` naming the file and the column when something is missing
    or corrupted; run_ids referenced by steps/probes must exist in runs.
    """
    root = Path(path)
    if not root.is_dir():
        raise DataError(f"experiment folder {str(root)!r} does not exist")
    config: dict[str, Any] = {}
    cfg_path = root / EXPERIMENT_FILE
    if cfg_path.is_file():
        try:
            config = safe_load(cfg_path.read_text()) or {}
        except yaml.YAMLError as err:
            raise DataError(f"{cfg_path}: not valid YAML {yaml_problem(err)}") from None
        except (OSError, UnicodeDecodeError) as err:
            raise DataError(f"{cfg_path}: not valid YAML ({err.__class__.__name__})") from None
        if not isinstance(config, dict):
            raise DataError(f"{cfg_path}: not a mapping ({type(config).__name__}); damaged")
        kinds: tuple[tuple[str, type | tuple[type, ...]], ...] = (
            ("grid", (dict, str)),  # explore writes the grid's spec; other tools its name
            ("config", dict),
            ("n_runs", int),
        )
        for key, kind in kinds:
            if key in config and not isinstance(config[key], kind):
                raise DataError(f"{cfg_path}: {key} is a {type(config[key]).__name__}; damaged")
    _refuse_lost_files(root)
    runs = _read_parquet(root / RUNS_FILE, RUN_COLUMNS_REQUIRED)
    steps = _read_parquet(root / STEPS_FILE, STEP_COLUMNS_REQUIRED)
    probes = _read_parquet(root / PROBES_FILE, PROBE_COLUMNS)
    regions_path = root / REGIONS_FILE
    regions = (
        _read_parquet(regions_path, REGION_COLUMNS_REQUIRED)
        if regions_path.is_file()
        else pd.DataFrame(columns=REGION_COLUMNS)
    )
    if runs.empty:
        raise DataError(f"{root / RUNS_FILE}: no runs recorded")
    if runs["run_id"].duplicated().any():
        dup = runs.loc[runs["run_id"].duplicated(), "run_id"].iloc[0]
        raise DataError(f"{root / RUNS_FILE}: run_id {dup} appears more than once")
    methods = _known_methods(config)
    bad_methods = sorted(set(runs["method"]) - set(methods))
    if bad_methods:
        raise DataError(
            f"{root / RUNS_FILE}: unknown method(s) {bad_methods}; expected one of {methods}"
        )
    known = set(runs["run_id"])
    for table, df in ((STEPS_FILE, steps), (PROBES_FILE, probes)):
        orphans = set(df["run_id"].unique()) - known
        if orphans:
            raise DataError(
                f"{root / table}: run_id(s) {[int(i) for i in sorted(orphans)[:5]]} "
                f"not in {RUNS_FILE}"
            )
    _check_finite(probes, _FINITE_PROBE_COLUMNS, root / PROBES_FILE)
    if "grid" not in runs.columns:
        runs = runs.assign(grid=infer_grid(runs))
    # grid and method names become report file names (figures/{grid}.png): a crafted
    # folder must not name a path outside the report
    for column in ("grid", "method", "strategy"):
        for value in runs[column].unique():
            check_stored_name(value, root / RUNS_FILE, column)
    runs = runs.assign(source=str(root))
    return Experiment(runs, steps, probes, regions, {str(root): config})


def _known_methods(config: dict[str, Any]) -> tuple[str, ...]:
    """The region formers a folder's runs may name: those that come with latentim and
    those its ``experiment.yaml`` grid lists (a user's registered former, which a reader
    without the plugin does not know).

    >>> _known_methods({"grid": {"methods": ["latent", "mine"]}})[-3:]
    ('effect_position', 'effect_rotation', 'mine')
    """
    grid = config.get("grid")
    listed = grid.get("methods") if isinstance(grid, dict) else None
    extra = [m for m in listed if isinstance(m, str)] if isinstance(listed, list) else []
    return (*SHIPPED_METHODS, *(m for m in extra if m not in SHIPPED_METHODS))


def _refuse_lost_files(root: Path) -> None:
    """A folder ``latentim explore`` recorded: its tables must all still be there (a lost
    regions.parquet would silently drop every region label from the report)."""
    from latentim.outputs import RECORD_NAME, OwnedFiles

    if not (root / RECORD_NAME).is_file():
        return
    owned = OwnedFiles(root, "explore")
    names = [EXPERIMENT_FILE, RUNS_FILE, STEPS_FILE, PROBES_FILE, REGIONS_FILE]
    lost = owned.missing_or_changed(names)
    if lost:
        gone = [n for n in lost if not (root / n).exists()]
        what = "missing" if gone else "changed since `latentim explore` wrote it"
        raise DataError(f"{root / lost[0]}: {what}; rerun `latentim explore` for this folder")


RUN_IDENTITY: tuple[str, ...] = ("grid", "method", "strategy", "epsilon", "n_regions", "seed")


def _refuse_shared_runs(parts: list[Experiment]) -> None:
    """Two folders holding the same runs (a copy, or one grid explored twice) would count
    every run twice, doubling n and shrinking every p-value."""
    owner: dict[tuple[Any, ...], str] = {}
    for exp in parts:
        source = str(exp.runs["source"].iloc[0])
        cols = [c for c in RUN_IDENTITY if c in exp.runs.columns]
        for key in exp.runs[cols].itertuples(index=False, name=None):
            other = owner.setdefault(key, source)
            if other != source:
                run = ", ".join(f"{c}={v}" for c, v in zip(cols, key, strict=True))
                raise ConfigError(
                    f"{other!r} and {source!r} hold the same run ({run}); a copy of one "
                    "folder? give each experiment once"
                )


def load_experiments(paths: list[str | Path] | list[Path]) -> Experiment:
    """Load several folders (e.g. one per grid) into one :class:`Experiment`.

    run_ids are renumbered per folder (offset by the previous folders' maximum + 1) so that
    they stay unique; the original id is kept in ``source_run_id``. Region tables are
    merged, the first folder winning for a (method, n_regions, region) seen twice.
    """
    if not paths:
        raise DataError("no experiment folder given")
    seen: dict[Path, str] = {}
    for p in paths:
        key = Path(p).resolve()
        if key in seen:
            raise ConfigError(
                f"experiment folder {str(p)!r} is given twice (also as {seen[key]!r}); "
                "each folder counts once"
            )
        seen[key] = str(p)
    parts = [load_experiment(p) for p in paths]
    _refuse_shared_runs(parts)
    offset = 0
    runs, steps, probes, regions = [], [], [], []
    configs: dict[str, dict[str, Any]] = {}
    for exp in parts:
        shift = offset - int(exp.runs["run_id"].min())
        runs.append(
            exp.runs.assign(source_run_id=exp.runs["run_id"], run_id=exp.runs["run_id"] + shift)
        )
        steps.append(exp.steps.assign(run_id=exp.steps["run_id"] + shift))
        probes.append(exp.probes.assign(run_id=exp.probes["run_id"] + shift))
        regions.append(exp.regions)
        configs.update(exp.configs)
        offset = int(exp.runs["run_id"].max()) + shift + 1
    nonempty_regions = [r for r in regions if not r.empty]
    merged_regions = (
        pd.concat(nonempty_regions, ignore_index=True).drop_duplicates(
            ["method", "n_regions", "region"], keep="first"
        )
        if nonempty_regions
        else pd.DataFrame(columns=REGION_COLUMNS)
    )
    return Experiment(
        pd.concat(runs, ignore_index=True),
        pd.concat(steps, ignore_index=True),
        pd.concat(probes, ignore_index=True),
        merged_regions.reset_index(drop=True),
        configs,
    )


def weighted_probe_errors(probes: pd.DataFrame) -> pd.DataFrame:
    """Per (run_id, step): the region-size-weighted mean of each probe error (Section 8.2).

    ``wmse`` = sum(n_points * mse) / sum(n_points), the thesis's "weighted average MSE";
    the MAE channels (cm / degrees) are weighted the same way, giving the error over all data.
    """
    cols = list(PROBE_METRICS)
    weights = probes["n_points"].to_numpy(dtype=float)
    weighted = (
        probes[cols]
        .mul(weights, axis=0)
        .assign(
            run_id=probes["run_id"].to_numpy(), step=probes["step"].to_numpy(), n_points=weights
        )
    )
    sums = weighted.groupby(["run_id", "step"], sort=True).sum()
    out = sums[cols].div(sums["n_points"], axis=0).rename(columns={"mse": "wmse"})
    return out.reset_index()


def with_run_info(df: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Attach the run's grid and parameters to per-run rows."""
    keep = ["run_id", "grid", "method", "strategy", "epsilon", "n_regions", "seed", "sgs_region"]
    return df.merge(runs[keep], on="run_id", how="inner")


def region_labels(regions: pd.DataFrame, method: str, n_regions: int) -> dict[int, str]:
    """``{region: "R<k+1> <label>"}`` for one region former; plain ``R<k+1>`` when unknown."""
    rows = regions[(regions["method"] == method) & (regions["n_regions"] == n_regions)]
    labels = {int(r): str(lbl) for r, lbl in zip(rows["region"], rows["label"], strict=True)}
    return {k: f"R{k + 1} {labels[k]}" if k in labels else f"R{k + 1}" for k in range(n_regions)}


def region_count(runs: pd.DataFrame, method: str) -> int | None:
    """The number of regions the runs of ``method`` explored, read from their ``n_regions``.

    A grid that varies k (Table 8.2's) does not say which one its regions are shown at, so
    only the grids whose runs of ``method`` share one k are read; None when there are none,
    or when they disagree (the records then hold no one k).

    >>> runs = pd.DataFrame({"grid": ["fig8_2", "table8_2", "table8_2"],
    ...                      "method": "latent", "n_regions": [5, 2, 3]})
    >>> region_count(runs, "latent"), region_count(runs, "effect")
    (5, None)
    """
    mine = runs[runs["method"] == method]
    per_grid = mine.groupby("grid", sort=False)["n_regions"].unique()
    counts = {int(ks[0]) for ks in per_grid if len(ks) == 1}
    return counts.pop() if len(counts) == 1 else None
