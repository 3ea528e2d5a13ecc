"""The edge of the IAC stage: run methods over seeds in parallel, store runs, write figures.

Each finished run is written at once to ``out_dir/runs/<method>-seed<k>.json`` (atomic
rename); a rerun with the same config loads it instead of recomputing, so an
interrupted comparison resumes where it stopped. Runs of another config in the same
folder are refused, never overwritten.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Iterable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from latentim.atomic import atomic_write
from latentim.config import ConfigError, LatentIMConfig
from latentim.errors import DataError
from latentim.iac.agent import Method
from latentim.iac.evaluation import RunResult, run_with_evaluation
from latentim.parallel import Backend, DaskPool, open_pool

RUN_FORMAT = "latentim.iac.run/1"


def config_fingerprint(config: LatentIMConfig) -> str:
    """Hash of what a run depends on: the IAC section and the root seed."""
    payload = json.dumps(
        {"seed": config.seed, "iac": config.iac.model_dump(mode="json")}, sort_keys=True
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def run_to_dict(result: RunResult) -> dict[str, Any]:
    d = asdict(result)
    for key in ("test_mse", "sm", "outcome", "error", "leaf"):
        d[key] = np.asarray(d[key]).tolist()
    return d


_REGION_KEYS = ("cut_dim", "is_leaf", "recent_error", "a3_share", "n_exemplars", "low", "high")


def _check_run_dict(d: Any) -> None:
    """Raise ValueError naming the first field of a stored run that is not as written."""
    if not isinstance(d, dict):
        raise ValueError(f"the run is a {type(d).__name__}, not a mapping")
    if d.get("method") not in ("pe", "v"):
        raise ValueError(f"method {d.get('method')!r} is not 'pe' or 'v'")
    if not isinstance(d.get("seed"), int) or isinstance(d.get("seed"), bool):
        raise ValueError("seed is not an integer")
    sizes = d.get("training_sizes")
    if not isinstance(sizes, list) or not all(isinstance(v, int) for v in sizes):
        raise ValueError("training_sizes is not a list of integers")
    mse = np.asarray(d.get("test_mse"), dtype=np.float64)
    if mse.ndim != 2 or mse.shape[0] != len(sizes):
        raise ValueError(f"test_mse has shape {mse.shape}, not [{len(sizes)}, n_test_sets]")
    areas = d.get("test_mse_by_area")
    if not isinstance(areas, dict) or not all(
        v is None or (isinstance(v, int | float) and not isinstance(v, bool))
        for v in areas.values()
    ):
        raise ValueError("test_mse_by_area is not a mapping of numbers")
    n = len(d.get("error") or [])
    for key, tail in (("sm", (5,)), ("outcome", (2,)), ("leaf", ())):
        shape = np.asarray(d.get(key), dtype=np.float64).shape
        if shape != (n, *tail):
            raise ValueError(f"{key} has shape {shape}, expected {(n, *tail)}")
    regions = d.get("regions")
    if not isinstance(regions, list) or not all(
        isinstance(r, dict) and all(k in r for k in _REGION_KEYS) for r in regions
    ):
        raise ValueError(f"regions are not a list of region records ({', '.join(_REGION_KEYS)})")


def run_from_dict(d: dict[str, Any]) -> RunResult:
    _check_run_dict(d)
    return RunResult(
        method=d["method"],
        seed=int(d["seed"]),
        training_sizes=list(d["training_sizes"]),
        test_mse=np.asarray(d["test_mse"], dtype=np.float64),
        test_mse_by_area=dict(d["test_mse_by_area"]),
        sm=np.asarray(d["sm"], dtype=np.float64),
        outcome=np.asarray(d["outcome"], dtype=np.float64),
        error=np.asarray([np.nan if e is None else e for e in d["error"]], dtype=np.float64),
        leaf=np.asarray(d["leaf"], dtype=np.intp),
        regions=list(d["regions"]),
    )


def _run_path(out_dir: Path, method: str, seed: int) -> Path:
    return out_dir / "runs" / f"{method}-seed{seed}.json"


def _write_json(path: Path, payload: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps(payload, allow_nan=False))


def _clean_nans(x: Any) -> Any:
    """NaN is not JSON: store it as null (the first live error of a run is NaN)."""
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, list):
        return [_clean_nans(v) for v in x]
    if isinstance(x, dict):
        return {k: _clean_nans(v) for k, v in x.items()}
    return x


def load_run(path: Path, fingerprint: str | None = None) -> RunResult | None:
    """A stored run, or None if it belongs to another config; DataError if unreadable."""
    try:
        payload = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(
            f"{path}: stored IAC run is unreadable ({err.__class__.__name__}); "
            "delete it to recompute that run"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != RUN_FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise DataError(f"{path}: not an IAC run file (format {found!r})")
    if fingerprint is not None and payload.get("config") != fingerprint:
        return None
    try:
        return run_from_dict(payload["run"])
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        what = f"key {err.args[0]!r} is missing" if isinstance(err, KeyError) else str(err)
        raise DataError(
            f"{path}: stored IAC run is incomplete ({' '.join(what.split())[:100]}); "
            "delete it to recompute that run"
        ) from None


def _job(args: tuple[LatentIMConfig, Method, int]) -> tuple[str, int, dict[str, Any]]:
    """One run, anywhere: a local process or a Dask worker. It returns the run file's
    payload rather than writing it, so that a cluster's workers need no shared disk and
    every run file is written by this process, the same bytes as a local run's."""
    config, method, seed = args
    result = run_with_evaluation(config.iac, method, seed, root_seed=config.seed)
    payload = {
        "format": RUN_FORMAT,
        "config": config_fingerprint(config),
        "run": _clean_nans(run_to_dict(result)),
    }
    return method, seed, payload


def run_methods(
    config: LatentIMConfig,
    methods: Sequence[Method],
    n_seeds: int,
    out_dir: Path,
    n_jobs: int = 1,
    progress: bool = True,
    backend: Backend = "loky",
    scheduler: str | None = None,
) -> dict[str, list[RunResult]]:
    """Run every method for seeds 0..n_seeds-1 (stored runs of the same config are reused).

    ``backend``/``scheduler`` as in :func:`latentim.parallel.open_pool`: ``dask`` sends
    the runs to a cluster; each finished run is written here as soon as it arrives.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise DataError(f"--out {out_dir}: exists and is not a folder")
    fp = config_fingerprint(config)
    results: dict[str, dict[int, RunResult]] = {m: {} for m in methods}
    todo = []
    for method in methods:
        for seed in range(n_seeds):
            path = _run_path(out_dir, method, seed)
            if not path.is_file():
                todo.append((config, method, seed))
                continue
            stored = load_run(path, fp)
            if stored is None:
                # Never overwrite the results of another config.
                raise DataError(
                    f"{path}: holds a run of another config; use another --out folder "
                    "or delete that folder's runs/ to recompute"
                )
            results[method][seed] = stored
    if todo:
        with open_pool(backend, n_jobs, scheduler) as pool:
            if isinstance(pool, DaskPool):
                logging.getLogger("latentim").info(pool.describe())
            stream: Iterable[tuple[str, int, dict[str, Any]]] = pool.imap(_job, todo, ordered=False)
            if progress:
                from latentim.progress import track

                stream = track(stream, total=len(todo), description="IAC runs")
            for done_method, done_seed, payload in stream:
                path = _run_path(out_dir, done_method, done_seed)
                _write_json(path, payload)
                loaded = load_run(path, fp)  # read back: the stored floats are what is used
                assert loaded is not None
                results[done_method][done_seed] = loaded
    return {m: [results[m][s] for s in range(n_seeds)] for m in methods}


def write_outputs(config: LatentIMConfig, runs: dict[str, list[RunResult]], out_dir: Path) -> Path:
    """Figures 5.2-5.5, the tables and the Markdown summary; returns the summary's path."""
    from latentim.iac.figures import write_figures
    from latentim.iac.summary import write_report

    out_dir = Path(out_dir)
    figures = write_figures(config.iac, runs, out_dir / "figures")
    return write_report(config.iac, runs, figures, out_dir)


def compare_methods(
    config: LatentIMConfig,
    n_seeds: int,
    out_dir: Path,
    n_jobs: int = 1,
    progress: bool = True,
    backend: Backend = "loky",
    scheduler: str | None = None,
) -> Path:
    """PE-IAC and V-IAC over ``n_seeds`` seeds; writes every figure and the summary.

    Returns the path of ``out_dir/summary.md``.
    """
    methods: list[Method] = ["pe", "v"]
    runs = run_methods(
        config, methods, n_seeds, out_dir, n_jobs, progress, backend=backend, scheduler=scheduler
    )
    return write_outputs(config, runs, out_dir)


READINGS_FORMAT = "latentim.iac.readings/1"


def compare_readings(
    config: LatentIMConfig,
    n_seeds: int,
    out_dir: Path,
    readings: Sequence[str] | None = None,
    n_jobs: int = 1,
    progress: bool = True,
    command: str = "latentim iac-readings",
    backend: Backend = "loky",
    scheduler: str | None = None,
) -> Path:
    """The comparison once per reading of PE-IAC's pe_{j,i} (docs/iac.md), side by side.

    Each reading's runs, figures and summary go to ``out_dir/<reading>/`` (resumable,
    like :func:`compare_methods`); ``out_dir/readings.json`` and ``readings.md`` hold
    the side-by-side table. Returns the path of ``readings.md``.
    """
    from latentim.iac.splitting import PE_AGGREGATES
    from latentim.iac.summary import readings_table, render_readings_markdown

    chosen = list(PE_AGGREGATES if readings is None else readings)
    unknown = [r for r in chosen if r not in PE_AGGREGATES]
    if unknown or not chosen:
        raise ConfigError(
            f"--readings = {','.join(chosen)!r}: expected some of {', '.join(PE_AGGREGATES)}"
        )
    out_dir = Path(out_dir)
    summaries = {}
    for reading in chosen:
        cfg = config.model_copy(
            update={"iac": config.iac.model_copy(update={"pe_aggregate": reading})}
        )
        compare_methods(
            cfg, n_seeds, out_dir / reading, n_jobs, progress, backend=backend, scheduler=scheduler
        )
        summaries[reading] = json.loads((out_dir / reading / "summary.json").read_text())
    table = readings_table(summaries)
    payload = {
        "format": READINGS_FORMAT,
        "default": type(config.iac)().pe_aggregate,
        "configured": config.iac.pe_aggregate,
        "command": command,
        **table,
    }
    _write_json(out_dir / "readings.json", _clean_nans(payload))
    path = out_dir / "readings.md"
    path.write_text(render_readings_markdown(table, command))
    return path
