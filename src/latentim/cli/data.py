"""``latentim collect``, ``latentim data check`` and ``latentim show`` (Chapter 7)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from latentim.cli.log import note_other_mujoco, result, start_logging
from latentim.cli.options import (
    DEFAULT_JOBS,
    BackendOpt,
    Choice,
    ConfigOpt,
    ForceOpt,
    JobsOpt,
    LogFileOpt,
    QuietOpt,
    SchedulerOpt,
    SeedOpt,
    SetOpt,
    VerboseOpt,
    out_option,
)
from latentim.config import ConfigError
from latentim.config.tabletop import APERTURES, OBJECTS
from latentim.errors import DataError
from latentim.stages import load_config, run_collect

OBJECT = Choice("--object", OBJECTS)
APERTURE = Choice("--aperture", APERTURES)


def _store_log(store: Path) -> Path:
    # Beside the store, not in it: Zarr warns about every foreign file inside a store.
    return store.with_name(store.stem + ".log")


data_app = typer.Typer(help="Inspect interaction data sets.", no_args_is_help=True)


def collect_cmd(
    out: Annotated[
        Path, out_option("Zarr store, e.g. data/tabletop.zarr (resumed; log: data/tabletop.log)")
    ],
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    allow_version_mismatch: Annotated[
        bool,
        typer.Option(
            "--allow-version-mismatch",
            help="resume a store begun under another MuJoCo version (its chunks will differ)",
        ),
    ] = False,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Collect the interaction data set (Section 7.2); rerun the same command to resume."""
    start_logging(verbose, quiet, log_file, _store_log(out), ready=lambda _: out.is_dir())
    cfg = load_config(config, set_, seed)
    note_other_mujoco()
    path = run_collect(
        cfg,
        out,
        n_jobs=n_jobs,
        backend=backend,
        scheduler=scheduler,
        progress=not quiet,
        allow_version_mismatch=allow_version_mismatch,
    )
    result(str(path))


def check_cmd(
    data: Annotated[Path, typer.Argument(help="Zarr store made by `latentim collect`")],
    lift_threshold: Annotated[
        float | None,
        typer.Option(
            "--lift-threshold", help="dz counted as a lift [m] (default: the store's config)"
        ),
    ] = None,
    against: Annotated[
        Path | None,
        typer.Option(
            "--against",
            help="compare with another data set, field by field (exit 1 if any differs)",
        ),
    ] = None,
    rotation: Annotated[
        bool,
        typer.Option(
            "--rotation",
            help="also print |dphi_z| per object x aperture x outcome (lifted, pushed, still)",
        ),
    ] = False,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Verify schema, counts, value ranges, no NaN; print lifted / moved / flagged shares."""
    from rich.console import Console
    from rich.table import Table

    start_logging(verbose, quiet, log_file)
    from latentim.data.check import check_store

    if against is not None:
        from latentim.data.check import print_comparison

        raise typer.Exit(print_comparison(data, against, lift_threshold))
    report = check_store(data, lift_threshold=lift_threshold)
    if not report.verified:  # damaged files: name them, nothing to summarise
        for p in report.problems:
            typer.echo(f"problem: {p}", err=True)
        raise typer.Exit(1)
    console = Console()
    table = Table(
        title=f"{data}: {report.n} interactions, {report.n_valid} valid (carrier {report.carrier})"
    )
    for col in ("object", "aperture", "n", "lifted", "moved", "flagged", "mean dz [m]"):
        table.add_column(col, justify="left" if col in ("object", "aperture") else "right")
    for g in report.groups:
        table.add_row(
            g.object,
            g.aperture,
            str(g.n),
            f"{g.lifted:.1%}",
            f"{g.moved:.1%}",
            f"{g.flagged:.1%}",
            f"{g.mean_dz:+.3f}",
        )
    console.print(table)
    console.print("lifted and moved are shares of the valid interactions; flagged of all")
    if rotation:
        _print_rotation(console, data, report.lift_threshold)
    if report.problems:
        for p in report.problems:
            typer.echo(f"problem: {p}", err=True)
        raise typer.Exit(1)
    console.print(f"ok: schema, counts, value ranges, no NaN (code {report.code_version})")


def show_cmd(
    out: Annotated[Path, out_option("PNG file (before | after)")],
    index: Annotated[
        int,
        typer.Option(
            "--index", "-i", help="interaction index (its parameters follow from seed, index)"
        ),
    ] = 0,
    data: Annotated[
        Path | None, typer.Option("--data", help="take the world config from this data set")
    ] = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    gif: Annotated[
        Path | None, typer.Option("--gif", help="also write the whole motion as an animated GIF")
    ] = None,
    object_: Annotated[
        str | None, OBJECT.option("--object", help="override: cup, cylinder or sphere")
    ] = None,
    aperture: Annotated[
        str | None, APERTURE.option("--aperture", help="override: closed, half_open or open")
    ] = None,
    r_path: Annotated[
        float | None, typer.Option("--r-path", help="override the path radius [m]")
    ] = None,
    phi_path: Annotated[
        float | None, typer.Option("--phi-path", help="override the approach direction [rad]")
    ] = None,
    yaw: Annotated[
        float | None, typer.Option("--yaw", help="override the object's z-orientation [rad]")
    ] = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Render one interaction to PNG (RGB if GL works, depth otherwise), optionally a GIF."""
    from latentim.outputs import check_new_file, record_new_files

    # before any work: a file there that latentim did not write is the user's
    check_new_file(out, "show", "--out", force)
    if gif is not None:
        check_new_file(gif, "show", "--gif", force)
    start_logging(verbose, quiet, log_file)
    from latentim.data.render import render_interaction
    from latentim.envs.tabletop import override_spec, sample_interaction

    if data is not None:
        from latentim.data.store import world_config

        cfg = world_config(data)
    else:
        cfg = load_config(config, set_, seed)
    if index < 0:
        raise ConfigError(f"--index = {index}: must be >= 0")
    tt = cfg.tabletop
    try:
        spec = override_spec(
            tt,
            sample_interaction(tt, cfg.seed, index),
            object_name=object_,
            yaw=yaw,
            aperture=aperture,
            r_path=r_path,
            phi_path=phi_path,
        )
    except ValueError as err:
        raise ConfigError(str(err)) from None
    outcome, mode = render_interaction(tt, spec, out, gif)
    record_new_files([out] if gif is None else [out, gif], "show")
    e = outcome.effect
    result(
        f"{out} ({mode}): {spec.object.name} {spec.aperture} "
        f"r_path={spec.r_path:.3f} phi={spec.phi_path:.2f} "
        f"effect dx={e[0]:+.3f} dy={e[1]:+.3f} dz={e[2]:+.3f} flags={outcome.flags}"
    )


def _models_seed(folder: Path) -> int:
    """The root seed in the models folder's config.yaml; 0 where there is none."""
    import yaml

    from latentim.contract import CONFIG_FILE

    try:
        seed = yaml.safe_load((folder / CONFIG_FILE).read_text()).get("seed", 0)
    except (OSError, yaml.YAMLError, AttributeError):
        return 0
    return seed if isinstance(seed, int) and 0 <= seed < 2**32 else 0


def _print_rotation(console: Any, data: Path, lift_threshold: float) -> None:
    import numpy as np
    from rich.table import Table

    from latentim.data.rotation_summary import rotation_table
    from latentim.data.store import InteractionStore

    valid = InteractionStore.open(data).interactions(only_valid=True)
    rows = rotation_table(
        valid.effect, np.asarray(valid.object_type), np.asarray(valid.aperture), lift_threshold
    )
    table = Table(title="|dphi_z| of the valid interactions (tabletop.rotation_reading)")
    for col in ("object", "aperture", "outcome", "n", "share", "median", "q75", "> 45°"):
        left = col in ("object", "aperture", "outcome")
        table.add_column(col, justify="left" if left else "right")
    for r in rows.itertuples():
        table.add_row(
            r.object,
            r.aperture,
            r.outcome,
            str(r.n),
            f"{r.share:.0%}",
            f"{r.median_deg:.1f}°",
            f"{r.q75_deg:.1f}°",
            f"{r.over_45deg:.0%}",
        )
    console.print(table)


def predictability_cmd(
    models: Annotated[
        Path, typer.Argument(help="models folder made by `latentim fit` (or its npz)")
    ],
    folds: Annotated[
        int, typer.Option("--folds", help="cross-validation folds (out-of-fold errors)")
    ] = 5,
    seed: SeedOpt = None,
    out: Annotated[Path | None, out_option("CSV file of the table (default: print only)")] = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """The best out-of-fold error from (S, A) alone, per effect channel and object x aperture.

    Folds and boosting are seeded by --seed, by default the models' own root seed."""
    from latentim.outputs import check_new_file, record_new_files

    if out is not None:  # before any work: a file there that latentim did not write is the user's
        check_new_file(out, "data predictability", "--out", force)
    start_logging(verbose, quiet, log_file)
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from latentim.data.predictability import (
        ALL_GROUP,
        object_aperture_groups,
        predictability_bound,
    )
    from latentim.envs.tabletop.names import APERTURE_NAMES, OBJECT_NAMES
    from latentim.exploration.inputs import inputs_file, load_inputs

    data = load_inputs(models)  # validated; its effect is the probes' scaled one
    if seed is None:  # the models' own root seed: the bound of a data set is reproducible
        seed = _models_seed(inputs_file(models).parent)
    with np.load(inputs_file(models), allow_pickle=False) as npz:
        names = set(npz.files)
        obj = npz["object_type"] if "object_type" in names else None
        ape = npz["aperture"] if "aperture" in names else None
    parts = []  # object x aperture, or as much of it as the npz holds
    for field, values, names_of in (
        ("object_type", obj, OBJECT_NAMES),
        ("aperture", ape, APERTURE_NAMES),
    ):
        if values is None:
            continue
        if values.shape != (len(data.x),) or not np.isin(values, range(len(names_of))).all():
            raise DataError(
                f"{inputs_file(models)}: field {field!r} has values outside 0..{len(names_of) - 1}"
                f" or shape {values.shape} (expected [{len(data.x)}])"
            )
        parts.append((values, names_of))
    groups = object_aperture_groups(parts)
    if folds > len(data.x):
        raise ConfigError(f"--folds = {folds}: more than the {len(data.x)} interactions")
    table = predictability_bound(data.x, data.y, groups, folds=folds, seed=seed)
    if out is not None:
        table.to_csv(out, index=False)
        record_new_files([out], "data predictability")
    if not quiet:
        shown = Table(title=f"{models}: (S, A) bound, {folds}-fold, seed {seed} (all groups)")
        for col in ("channel", "variance", "constant", "boosting", "bound", "bound / var"):
            shown.add_column(col, justify="left" if col == "channel" else "right")
        for r in table[table["group"] == ALL_GROUP].itertuples():
            shown.add_row(
                str(r.channel),
                f"{r.variance:.4f}",
                f"{r.constant_mse:.4f}",
                f"{r.model_mse:.4f}",
                f"{r.bound:.4f}",
                f"{r.ratio:.2f}",
            )
        Console().print(shown)
        Console().print("errors in the probes' scaled effect; per object x aperture: the CSV")
    if out is not None:
        result(str(out))


def poses_cmd(
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    per_cell: Annotated[
        int, typer.Option("--per-cell", help="interactions per object x aperture")
    ] = 20,
    out: Annotated[Path | None, out_option("CSV file of every interaction's row")] = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Re-simulate the first interactions of each object x aperture and read their two poses:
    how far each object tipped, and dphi_z under every rotation reading (issue 22)."""
    from latentim.outputs import check_new_file, record_new_files

    if out is not None:
        check_new_file(out, "data poses", "--out", force)
    start_logging(verbose, quiet, log_file)
    from rich.console import Console
    from rich.table import Table

    from latentim.data.pose_study import pose_study, summarise

    cfg = load_config(config, set_, seed)
    tt = cfg.tabletop
    cells = [(o, a) for o in tt.objects for a in tt.apertures]
    study = pose_study(tt, cfg.seed, cells, per_cell)
    if out is not None:
        study.to_csv(out, index=False)
        record_new_files([out], "data poses")
    summary = summarise(study)
    readings = [c for c in summary.columns if c.startswith("median_abs_")]
    table = Table(title=f"poses of {len(study)} valid interactions ({config}, seed {cfg.seed})")
    for col in ("object", "aperture", "tipped", "n", "tilt", "dxy [cm]"):
        left = col in ("object", "aperture")
        table.add_column(col, justify="left" if left else "right", no_wrap=True)
    short = {"euler_zyx_yaw": "zyx", "twist_z": "twist", "euler_xyz_gamma": "xyz-γ"}
    for col in readings:
        name = col.removeprefix("median_abs_").removesuffix("_deg")
        table.add_column(f"|{short.get(name, name)}|", justify="right", no_wrap=True)
    for r in summary.itertuples(index=False):
        d = r._asdict()
        table.add_row(
            d["object"],
            d["aperture"],
            "yes" if d["tipped"] else "no",
            str(d["n"]),
            f"{d['median_tilt_deg']:.0f}°",
            f"{d['median_dxy_cm']:.1f}",
            *(f"{d[c]:.1f}°" for c in readings),
        )
    Console().print(table)
    Console().print("medians; tipped: the body's z axis turned more than 45°")
    if out is not None:
        result(str(out))


def register(app: typer.Typer) -> None:
    """Add collect, data check, data predictability and show."""
    app.command("collect")(collect_cmd)
    data_app.command("check")(check_cmd)
    data_app.command("predictability")(predictability_cmd)
    data_app.command("poses")(poses_cmd)
    app.add_typer(data_app, name="data")
    app.command("show")(show_cmd)
