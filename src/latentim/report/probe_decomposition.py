"""Each method's error under probes that do not read the answer: loading and weighting.

The thesis's probe (Section 8.2) sends every point to the forward model (FM) of its own
region; a region label cut on the effect (EffectIM's GMM on E, LatentIM's on the VAE of
(S, A, E)) thus tells the probe part of what it predicts (issue 22). ``latentim explore``
records, beside it, per run, probe step and region (``probe_decomposition.parquet``):

* **thesis**: the thesis's probe, per channel (``mse_dx`` .. ``mse_cos``);
* **unseen**: the thesis's probe on the points the region's FM never trained on;
* **routed**: each point sent to the FM of the region an out-of-fold k-NN classifier
  predicts from (S, A) alone; no point's own effect picks its model;
* **floor**: each region predicting its points' mean effect (a constant predictor).

The models folder holds the data set's **bound** (``predictability.csv``: the best
out-of-fold error any (S, A)-only model tried reaches, :mod:`latentim.data.predictability`)
and the classifier's accuracy (``routing.csv``). Each probe is weighted over regions as
Section 8.2 weights the thesis's one ("weighting the MSE of a region by its number of
samples"), each by its own count:

    thesis_ch = Σ n_points · mse_ch / Σ n_points
    unseen    = Σ n_unseen · unseen_mse / Σ n_unseen
    routed    = Σ routed_n_points · routed_mse / Σ routed_n_points  (and per channel)
    floor     = Σ n_points · floor_mse / Σ n_points                  (and per channel)

A region with no point under a probe (its count 0) adds nothing. Pure functions on
DataFrames, apart from the three readers that name the file they cannot read.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from latentim.contract import (
    PREDICTABILITY_FILE,
    PROBE_DECOMPOSITION_COLUMNS,
    PROBE_DECOMPOSITION_FILE,
    ROUTING_TABLE,
)
from latentim.data.predictability import ALL_GROUP, CHANNELS, MEAN_ROW
from latentim.errors import DataError
from latentim.exploration.decomposition import weighted_decomposition as engine_weighting
from latentim.report.records import Experiment

DECOMPOSITION_FILE = PROBE_DECOMPOSITION_FILE
ROUTING_FILE = ROUTING_TABLE
DECOMPOSITION_COLUMNS = PROBE_DECOMPOSITION_COLUMNS
PREDICTABILITY_COLUMNS: tuple[str, ...] = ("group", "channel", "bound")
ROUTING_COLUMNS: tuple[str, ...] = ("key", "folds", "classifier", "accuracy")

# The probes, in the order the report shows them; "thesis" is Section 8.2's.
PROBES: tuple[str, ...] = ("thesis", "routed", "unseen", "floor")
PROBE_NAMES: dict[str, str] = {
    "thesis": "thesis probe",
    "routed": "routed by (S, A)",
    "unseen": "unseen points",
    "floor": "region-mean floor",
}
# The report's name of each weighted column of the decomposition (the engine's name).
_RENAMED: dict[str, str] = {
    **{f"mse_{c}": f"thesis_{c}" for c in CHANNELS},
    "unseen_mse": "unseen",
    "routed_mse": "routed",
    **{f"routed_mse_{c}": f"routed_{c}" for c in CHANNELS},
    "floor_mse": "floor",
    **{f"floor_mse_{c}": f"floor_{c}" for c in CHANNELS},
}
_WEIGHTED: tuple[str, ...] = tuple(_RENAMED.values())
CI_LEVEL = 0.95


def t_halfwidth(std: np.ndarray, n: np.ndarray, level: float = CI_LEVEL) -> np.ndarray:
    """Half the width of the t-interval of a mean: t_{(1+level)/2, n-1} · std / √n.

    NaN for a single run (std undefined).

    >>> float(np.round(t_halfwidth(np.array([1.0]), np.array([4]))[0], 4))
    1.5912
    """
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return stats.t.ppf(0.5 + level / 2, n - 1) * np.asarray(std, dtype=float) / np.sqrt(n)


# ------------------------------------------------------------------ reading (the edges)


def _read_table(path: Path, required: tuple[str, ...]) -> pd.DataFrame:
    try:
        df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as err:  # pyarrow / the csv parser raise several types
        raise DataError(f"{path}: not readable ({err.__class__.__name__}); rewrite it") from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise DataError(
            f"{path}: missing column(s) {', '.join(missing)}; found {', '.join(map(str, df))}"
        )
    return df


def load_decomposition(exp: Experiment) -> pd.DataFrame | None:
    """Every folder's ``probe_decomposition.parquet``, run ids as in ``exp.runs``.

    None when no folder holds one; the runs of a folder without it have no rows. A
    folder's run ids are renumbered as :func:`~latentim.report.records.load_experiments`
    renumbered its runs (``source_run_id``).
    """
    parts = []
    for source, runs in exp.runs.groupby("source", sort=True):
        path = Path(str(source)) / DECOMPOSITION_FILE
        if not path.is_file():
            continue
        df = _read_table(path, DECOMPOSITION_COLUMNS)
        original = runs["source_run_id"] if "source_run_id" in runs else runs["run_id"]
        to_run = dict(zip(original.astype(int), runs["run_id"].astype(int), strict=True))
        unknown = sorted(set(df["run_id"].astype(int)) - set(to_run))
        if unknown:
            raise DataError(f"{path}: run_id(s) {unknown[:5]} not in runs.parquet")
        parts.append(df.assign(run_id=df["run_id"].astype(int).map(to_run)))
    return pd.concat(parts, ignore_index=True) if parts else None


def models_folder(exp: Experiment, sources: set[str]) -> Path | None:
    """The models folder the runs of ``sources`` explored (their ``experiment.yaml``'s
    ``inputs.path``'s folder); None when not recorded or when they name several."""
    folders = set()
    for source in sources:
        inputs = exp.configs.get(source, {}).get("inputs")
        path = inputs.get("path") if isinstance(inputs, dict) else None
        if not isinstance(path, str):
            return None
        folders.add(Path(path).parent)
    return folders.pop() if len(folders) == 1 else None


def load_predictability(folder: Path | None) -> pd.DataFrame | None:
    """The models folder's ``predictability.csv``; None when there is none."""
    if folder is None or not (folder / PREDICTABILITY_FILE).is_file():
        return None
    return _read_table(folder / PREDICTABILITY_FILE, PREDICTABILITY_COLUMNS)


def load_routing(folder: Path | None) -> pd.DataFrame | None:
    """The models folder's ``routing.csv`` (key, folds, classifier, accuracy); None if absent."""
    if folder is None or not (folder / ROUTING_FILE).is_file():
        return None
    return _read_table(folder / ROUTING_FILE, ROUTING_COLUMNS)


# ------------------------------------------------------------------ computing (pure)


def bounds(predictability: pd.DataFrame | None) -> dict[str, float]:
    """The data set's (S, A) bound per channel and ``mean`` (group ``all``); {} if none.

    >>> table = pd.DataFrame({"group": ["all", "all", "cup open"], "channel": ["mean", "sin",
    ...                       "mean"], "bound": [0.02, 0.06, 0.01]})
    >>> bounds(table)
    {'mean': 0.02, 'sin': 0.06}
    """
    if predictability is None:
        return {}
    rows = predictability[predictability["group"].astype(str) == ALL_GROUP]
    wanted = (*CHANNELS, MEAN_ROW)
    return {
        str(ch): float(b)
        for ch, b in zip(rows["channel"], rows["bound"], strict=True)
        if str(ch) in wanted
    }


def weighted_decomposition(decomp: pd.DataFrame, wmse: pd.DataFrame) -> pd.DataFrame:
    """Per (run_id, step): every probe's region-weighted MSE (the module's equations).

    ``thesis`` is the recorded thesis probe (``wmse``, Fig. 8.2's number), joined on
    (run_id, step); ``thesis_<ch>``, ``routed``, ``routed_<ch>``, ``unseen``, ``floor``
    and ``floor_<ch>`` are weighted from ``decomp`` by
    :func:`latentim.exploration.decomposition.weighted_decomposition` (the one
    implementation), renamed here. NaN where a probe has no point.
    """
    weighted = engine_weighting(decomp).rename(columns=_RENAMED)
    out_df = weighted[["run_id", "step", *_WEIGHTED]]
    thesis = wmse[["run_id", "step", "wmse"]].rename(columns={"wmse": "thesis"})
    return out_df.merge(thesis, on=["run_id", "step"], how="left")


def with_methods(per_run: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Attach each run's method and region count (``runs.parquet``)."""
    return per_run.merge(runs[["run_id", "method", "n_regions"]], on="run_id", how="inner")


def last_steps(per_run: pd.DataFrame) -> pd.DataFrame:
    """The rows of each run's last probe step."""
    return per_run.loc[per_run.groupby("run_id")["step"].idxmax()].reset_index(drop=True)


def summarise(
    per_run: pd.DataFrame, columns: list[str], by: tuple[str, ...] = ("method",)
) -> pd.DataFrame:
    """Long table: per ``by`` group and column, n, mean, std and the 95 % t-interval
    over runs (no interval where every run has the same value, e.g. a fixed label array's
    floor)."""
    rows = []
    for key, group in per_run.groupby(list(by), sort=True):
        keys = key if isinstance(key, tuple) else (key,)
        for col in columns:
            values = group[col].dropna().to_numpy(dtype=float)
            n = int(values.size)
            mean = float(values.mean()) if n else float("nan")
            std = float(values.std(ddof=1)) if n > 1 else float("nan")
            half = float(t_halfwidth(np.array([std]), np.array([n]))[0]) if n > 1 else np.nan
            varies = n > 1 and float(np.ptp(values)) > 0
            rows.append(
                {**dict(zip(by, keys, strict=True)), "probe": col, "n": n, "mean": mean,
                 "std": std, "ci_low": mean - half if varies else float("nan"),
                 "ci_high": mean + half if varies else float("nan")}
            )  # fmt: skip
    return pd.DataFrame(rows)


def method_order_by(summary: pd.DataFrame, probe: str) -> tuple[str, ...]:
    """The methods by their mean under ``probe``, lowest first (methods without a value
    left out)."""
    rows = summary[(summary["probe"] == probe) & summary["mean"].notna()]
    return tuple(rows.sort_values(["mean", "method"])["method"])


def means(summary: pd.DataFrame, probe: str) -> dict[str, float]:
    """{method: mean under ``probe``}."""
    rows = summary[summary["probe"] == probe]
    return {str(m): float(v) for m, v in zip(rows["method"], rows["mean"], strict=True)}


def config_value(config: Mapping[str, Any] | None, dotted: str) -> object:
    """A nested config value by its dotted name (``tabletop.path.settle_after``); None when
    absent.

    >>> config_value({"tabletop": {"path": {"settle_after": 0.5}}}, "tabletop.path.settle_after")
    0.5
    """
    node: object = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node
