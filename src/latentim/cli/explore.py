"""``latentim explore``: run an exploration grid in lockstep into an experiment folder."""

from __future__ import annotations

from pathlib import Path

import typer

from latentim.cli.common import resolve_config
from latentim.config import ConfigError

ALL_METHODS = "latent,effect,state,action,random"


def _split(value: str | None, kind: type, flag: str) -> tuple | None:
    if value is None:
        return None
    try:
        items = tuple(kind(v.strip()) for v in value.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"{flag} {value!r}: expected a comma-separated list") from None
    if not items:
        raise ConfigError(f"{flag} {value!r}: empty list")
    return items


def explore(
    inputs: Path = typer.Option(..., "--inputs", help="MODELS folder of `latentim fit`"),
    out: Path = typer.Option(..., "--out", help="experiment folder to write (resumable)"),
    config: str = typer.Option(None, "--config", help="config file or bundled name (demo)"),
    overrides: list[str] = typer.Option(None, "--set", help="KEY=VALUE config override"),
    grid_name: str = typer.Option(
        None, "--grid", help="named grid of the config: fig8_2, table8_1, table8_2, strategies"
    ),
    methods: str = typer.Option(None, "--methods", help=f"comma list of {ALL_METHODS}"),
    runs: int = typer.Option(None, "--runs", help="runs per grid cell"),
    epsilons: str = typer.Option(None, "--epsilons", help="comma list, e.g. 0,0.5,1"),
    strategies: str = typer.Option(None, "--strategies", help="comma list of ime,fc,sgs,random"),
    region_counts: str = typer.Option(None, "--region-counts", help="comma list, e.g. 2,3,5"),
    n_jobs: int = typer.Option(1, "--n-jobs", "-j", help="processes over shards (0: all cores)"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
) -> None:
    """Explore: bootstrapping, LP-driven steps and probes for every run of a grid."""
    import time

    import pandas as pd

    from latentim.exploration.grid import Grid, run_grid, small_regions

    cfg = resolve_config(config, overrides)
    base = Grid.named(cfg, grid_name or "fig8_2", runs=runs)
    custom = {
        "methods": _split(methods, str, "--methods"),
        "strategies": _split(strategies, str, "--strategies"),
        "epsilons": _split(epsilons, float, "--epsilons"),
        "region_counts": _split(region_counts, int, "--region-counts"),
    }
    given = {k: v for k, v in custom.items() if v is not None}
    if runs is not None and runs < 1:
        raise ConfigError(f"--runs {runs}: must be >= 1")
    name = base.name if (grid_name or not given) else "custom"
    grid = Grid(
        name=name,
        methods=given.get("methods", base.methods),
        strategies=given.get("strategies", base.strategies),
        epsilons=given.get("epsilons", base.epsilons),
        region_counts=given.get("region_counts", base.region_counts),
        runs=base.runs,
    )
    specs = grid.expand(cfg)
    # Built here, once, before the workers start: they find it in the cache, and
    # engine_kernel=native fails before any run does.
    from latentim.exploration.engine import kernel_label, select_kernel

    kernel = select_kernel(cfg.exploration.engine_kernel, cfg.exploration.hidden_units)
    from latentim.exploration.inputs import inputs_file

    for note in small_regions(cfg, inputs_file(inputs), specs):
        typer.echo(f"note: {note}; its FM takes every point, then starts a new pass", err=True)
    typer.echo(f"training kernel: {kernel_label(kernel)}", err=True)
    start = time.perf_counter()
    from latentim.outputs import EXPLORE, writing_folder

    with writing_folder(out, EXPLORE):  # lock, never overwrite a file explore did not write
        exp = run_grid(cfg, inputs, out, grid, n_jobs=n_jobs, progress=not quiet)
    seconds = time.perf_counter() - start
    probes = pd.read_parquet(exp / "probes.parquet")
    runs_df = pd.read_parquet(exp / "runs.parquet")
    last = probes[probes["step"] == probes["step"].max()]
    weighted = (
        last.assign(w=last["n_points"] * last["mse"]).groupby("run_id")[["w", "n_points"]].sum()
    )
    per_run = (weighted["w"] / weighted["n_points"]).rename("weighted_mse")
    table = runs_df.set_index("run_id").join(per_run)
    summary = table.groupby(["method", "strategy", "epsilon", "n_regions"])["weighted_mse"]
    exhausted = int(runs_df["n_exhausted_regions"].sum())
    typer.echo(f"{len(runs_df)} runs in {seconds:.1f} s -> {exp}")
    for key, values in summary:
        typer.echo(
            f"  {'/'.join(str(k) for k in key)}: final weighted MSE "
            f"{values.mean():.6f} ± {values.std(ddof=1) if len(values) > 1 else 0:.6f} "
            f"(n={len(values)})"
        )
    if exhausted:
        typer.echo(f"note: {exhausted} region(s) ran out of new points during runs", err=True)


def register(app: typer.Typer) -> None:
    app.command("explore")(explore)
