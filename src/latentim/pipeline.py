"""The whole system, stage after stage: the edge that `latentim demo` and `reproduce` call.

    iac  -> OUT/iac/            Chapter 5: V-IAC vs PE-IAC, figures and summary
    collect -> OUT/data.zarr    Chapter 7: the table-top interaction data set
    fit  -> OUT/models/         Chapter 6: depth encoder, VAE, GMM regions and baselines
    explore -> OUT/experiments/<grid>/   Chapter 6.6/8: lockstep exploration runs
    report -> OUT/report/       Chapter 8: every figure, table and test, as HTML

Each stage is resumable: it skips work whose output is complete, so rerunning the same
command after an interruption continues where it stopped. With ``backend='dask'`` the
collection and the exploration grids run on the cluster at ``scheduler`` (docs/cluster.md);
IAC, the fit (on ``n_jobs`` local processes) and the report run here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from latentim.atomic import atomic_write
from latentim.config import LatentIMConfig
from latentim.config.base import ConfigError
from latentim.contract import EFFECT_SPACE_VARIANTS, THESIS_GRIDS
from latentim.errors import DataError
from latentim.parallel import check_backend, check_scheduler
from latentim.stages import (
    check_region_formers,
    run_collect,
    run_explore,
    run_fit,
    run_iac,
    run_report,
)

if TYPE_CHECKING:
    from latentim.outputs import OwnedFiles

STAGES: tuple[str, ...] = ("iac", "collect", "fit", "explore", "report")


@dataclass
class PipelinePlan:
    """What to run and where: stages in order, the grids to explore, an existing data set."""

    out: Path
    stages: Sequence[str] = STAGES
    grids: Sequence[str] = THESIS_GRIDS
    data: Path | None = None
    n_jobs: int = 1
    iac_seeds: int | None = None
    progress: bool = True
    log: Callable[[str], None] = field(default=print)
    backend: str = "loky"
    scheduler: str | None = None

    def __post_init__(self) -> None:
        check_backend(self.backend, self.scheduler)
        unknown = [s for s in self.stages if s not in STAGES]
        if unknown:
            raise ConfigError(
                f"--stages: unknown stage {', '.join(unknown)}; choose from {', '.join(STAGES)}"
            )
        if not self.stages:
            raise ConfigError(f"--stages: empty; choose from {', '.join(STAGES)}")


def run_pipeline(config: LatentIMConfig, plan: PipelinePlan) -> dict[str, Path]:
    """Run the planned stages in order; return the main output of each stage.

    Every name the stages will look up (grids, region formers, strategies) is checked
    first, so that a misspelt one fails in one line before hours of earlier stages.
    """
    from latentim.outputs import check_output_path, writer_lock

    if "fit" in plan.stages:
        check_region_formers(config)
    if "explore" in plan.stages or "report" in plan.stages:
        unknown = [g for g in plan.grids if g not in config.exploration.grids]
        if unknown or not plan.grids:
            raise ConfigError(
                f"--grids: unknown grid {', '.join(unknown) or '(none given)'}; the config "
                f"defines {', '.join(config.exploration.grids)}"
            )
    if "explore" in plan.stages:
        import latentim.online  # noqa: F401  (registers the online teachers: grid teachers)
        from latentim.exploration.runner import named_grid

        for name in plan.grids:
            named_grid(config, name).validate()
        if "fit" in plan.stages:
            _check_variants_fitted(config, plan.grids)
    if plan.backend == "dask":  # one line and nothing written if it cannot be reached
        assert plan.scheduler is not None
        check_scheduler(plan.scheduler)
    out = check_output_path(plan.out)
    _owned_config(out)  # before anything is written: a user's config.yaml is refused
    if "report" in plan.stages and "explore" not in plan.stages:
        present = [g for g in plan.grids if (out / "experiments" / g).exists()]
        if not present:
            raise DataError(
                f"--stages report: no experiment folder under {out / 'experiments'} "
                f"(for {', '.join(plan.grids)}); run the explore stage first"
            )
    with writer_lock(out, f"--out {out}"):  # one pipeline per folder; each stage locks its own
        return _run_stages(config, plan, out)


def _check_variants_fitted(config: LatentIMConfig, grids: Sequence[str]) -> None:
    """ConfigError (one line) for a grid that explores an effect-space variant this
    pipeline's fit would not fit: found now, not after the fit's hours."""
    fitted = config.representation.regions.fitted_methods()
    for name in grids:
        missing = [
            m
            for m in config.exploration.grids[name].methods
            if m in EFFECT_SPACE_VARIANTS and m not in fitted
        ]
        if missing:
            raise ConfigError(
                f"grid {name!r} explores {', '.join(missing)}, which the fit fits only when"
                " asked: add --set 'representation.regions.effect_space_variants="
                f"[{','.join(EFFECT_SPACE_VARIANTS)}]'"
            )


def _owned_config(out: Path) -> OwnedFiles:
    """The pipeline's record of ``OUT``; refuses an ``OUT/config.yaml`` not on it as written.

    Ownership comes from the record alone: a YAML file that merely looks like a config
    may be the user's own.
    """
    from latentim.outputs import OwnedFiles

    owned = OwnedFiles(out, "pipeline")
    if (out / "config.yaml").exists() or (out / "config.yaml").is_symlink():
        owned.refuse_foreign(["config.yaml"], "overwritten")
    return owned


def _write_config(config: LatentIMConfig, out: Path) -> None:
    """``OUT/config.yaml``: the resolved config, replaced only if the pipeline wrote it."""
    owned = _owned_config(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "config.yaml", _dump(config))
    owned.write(["config.yaml"])


def _run_stages(config: LatentIMConfig, plan: PipelinePlan, out: Path) -> dict[str, Path]:
    from latentim.exploration.runner import named_grid

    _write_config(config, out)
    products: dict[str, Path] = {}
    data_path = plan.data or out / "data.zarr"
    models = out / "models"
    experiments = [out / "experiments" / g for g in plan.grids]

    if "iac" in plan.stages:
        plan.log("[1/5] Chapter 5: V-IAC vs PE-IAC in the 2D playground")
        products["iac"] = run_iac(
            config,
            out / "iac",
            seeds=plan.iac_seeds,
            n_jobs=plan.n_jobs,
            progress=plan.progress,
            backend=plan.backend,
            scheduler=plan.scheduler,
        )
    if "collect" in plan.stages and plan.data is None:
        plan.log("[2/5] Chapter 7: collecting table-top interactions")
        products["collect"] = run_collect(
            config,
            data_path,
            n_jobs=plan.n_jobs,
            backend=plan.backend,
            scheduler=plan.scheduler,
            progress=plan.progress,
        )
    if "fit" in plan.stages:
        plan.log("[3/5] Chapter 6: depth encoder, VAE latent space, GMM regions")
        # a rerun keeps a current models folder, so the experiments' inputs stay the same file
        products["fit"] = run_fit(
            config,
            data_path,
            models,
            valid_only=True,
            progress=plan.progress,
            n_jobs=plan.n_jobs,
            log=lambda line: plan.log(f"      {line}"),
        )
    if "explore" in plan.stages:
        for grid_name, exp_dir in zip(plan.grids, experiments, strict=True):
            plan.log(f"[4/5] Chapter 8: exploration grid {grid_name}")
            products[f"explore:{grid_name}"] = run_explore(
                config,
                models,
                exp_dir,
                named_grid(config, grid_name),
                n_jobs=plan.n_jobs,
                progress=plan.progress,
                backend=plan.backend,
                scheduler=plan.scheduler,
                log=plan.log,
            )
    if "report" in plan.stages:
        plan.log("[5/5] Chapter 8: figures, tables, statistics -> HTML report")
        present = [d for d in experiments if d.exists()]
        iac_dir = out / "iac" if (out / "iac" / "summary.json").is_file() else None
        products["report"] = run_report(present, out / "report", config.report, iac_dir=iac_dir)
    return products


def _dump(config: LatentIMConfig) -> str:
    import yaml

    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
