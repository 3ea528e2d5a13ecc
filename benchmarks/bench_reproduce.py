"""The whole thesis, stage after stage, timed beside its floors and extrapolated to paper scale.

Issue 18: "the whole thesis in 30 minutes on 2 cores": ``latentim reproduce`` at paper
scale, all four grids plus Chapter 5, from nothing. This benchmark runs a shortened form
and extrapolates each stage to paper scale:

    python -m benchmarks reproduce                       # --scale=quarter --jobs=2
    python -m benchmarks reproduce --scale=demo          # the demo config: a check that it runs
    python -m benchmarks reproduce --stages=iac,collect --out=runs/bench --markdown

Options: ``--scale=quarter|demo|paper`` (default quarter; ``paper``: the thesis config
itself, every factor 1: the measured paper-scale reproduction), ``--jobs=J`` (default 2: the
pipeline's ``n_jobs``, and the cores the floors are given), ``--out=DIR`` (default a
temporary folder, removed afterwards; a given one is kept, and the pipeline resumes in
it: a stage already complete there is skipped and its time is not the stage's),
``--stages=a,b`` (a subset of iac, collect, fit, explore, report, run in the pipeline's
order), ``--floor-seconds=S`` (about how long each GEMM floor is measured, default 1),
``--markdown`` (the table as Markdown, for docs/results.md).

**Scales.** ``quarter`` is the thesis config (every default, ``configs/thesis.yaml``)
with ``tabletop.collection.n_per_combination``, ``iac.n_seeds`` and every thesis grid's
``runs`` at a quarter (rounded half up), set through the project's own config loading
(``resolve_config("thesis", ["key=value", ...])``, as ``--set`` does); steps, epochs,
iterations and every other per-run value stay the thesis's, so that a run costs what a
paper-scale run costs. ``demo`` is the bundled demo config as is: it also shrinks the
per-run values (steps, epochs, iterations), so its extrapolation is not a paper-scale
estimate, only a check of the arithmetic and the plumbing.

**Extrapolation.** Each stage's wall time is multiplied by the ratio of its paper size to
the size run, the exact ratio of the sizes (a quarter that does not divide is rounded, and
the factor is the true ratio): collect by interactions; fit by interactions too (an
*assumption*: fit time linear in the data; the autoencoder, whose epochs pass over every
training image, dominates it: its share is printed); each exploration grid by its number
of runs; iac by seeds; report by 1.

**CPU time** of a stage is this process's (``RUSAGE_SELF``), plus children reaped during
the stage (``RUSAGE_CHILDREN``), plus the CPU of the live descendants (loky's workers stay
alive between stages, so they are never "children reaped" while they run): psutil's
user + system time of every descendant alive at the stage's end (its reaped children's
included) less the same of those alive at its start, keyed by (pid, start time). A worker
alive at the start and reaped during the stage is counted by ``RUSAGE_CHILDREN`` (its
whole life) less its start reading, so nothing is counted twice. Without psutil the live
workers' CPU is missing, and the output says so.

**Floors**, measured in the same run on this machine, after the stages (never while one
is timed): collect: the replayed physics (``floors.record_interactions`` / ``replay``,
``mujoco.rollout`` with no Python per step) of 18 interactions of the config's own world
(its carrier), CPU ms each x interactions / J cores; fit: the autoencoder's FLOPs (its
training, epochs x training images x ``conv_cost``, plus one forward pass of every valid
image to encode it) at the conv layers' rate measured now (``floors.conv_rate``) on
``representation.fit_threads`` threads (the threads the fit trains on); the fit's other
parts (VAE, GMMs, elbow, routing, figures) have no floor; explore: the FLOPs of the runs
as their records give them (experiments/<grid>/steps.parquet: epochs x the training set
at every training step; probes.parquet and probe_decomposition.parquet: every probed
and routed point through 13 -> h -> 5) at the engine-shape GEMM rate of J processes
of 1 thread measured without the numeric pins (``unpinned_rate("engine_processes", J)``):
the machine's own rate for those shapes; iac and report: no floor (-).
"""

from __future__ import annotations

import functools
import math
import os
import resource
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

SCALES: tuple[str, ...] = ("quarter", "demo", "paper")
QUARTER = 4
TARGET_MIN = 30.0  # issue 18: the whole thesis on 2 cores
FLOOR_INTERACTIONS = 18  # two of every (object, aperture) combination
FIT_ASSUMPTION = "assumed linear in the data (the autoencoder dominates)"


# --- options --------------------------------------------------------------------------


def fail(option: str, value: object, why: str) -> NoReturn:
    raise SystemExit(f"error: --{option}={value}: {why}")


@dataclass(frozen=True)
class Options:
    scale: str = "quarter"
    jobs: int = 2
    out: Path | None = None
    stages: tuple[str, ...] = ()  # () -> every stage
    markdown: bool = False
    floor_seconds: float = 1.0


def _stages() -> tuple[str, ...]:
    from latentim.pipeline import STAGES

    return STAGES


def parse_stages(value: str) -> tuple[str, ...]:
    stages = _stages()
    given = [s.strip() for s in value.split(",") if s.strip()]
    unknown = [s for s in given if s not in stages]
    if unknown or not given:
        what = f"unknown stage {', '.join(unknown)}" if unknown else "no stage given"
        fail("stages", value, f"{what}; choose from {', '.join(stages)}")
    return tuple(s for s in stages if s in given)  # the pipeline's order


def parse_options(argv: Sequence[str]) -> Options:
    """``--name=value`` options (and ``--markdown``); SystemExit naming a bad one."""
    values: dict[str, Any] = {}
    names = "--scale, --jobs, --out, --stages, --floor-seconds, --markdown"
    for arg in argv:
        if arg == "--markdown":
            values["markdown"] = True
            continue
        if not arg.startswith("--") or "=" not in arg:
            raise SystemExit(f"error: {arg}: not an option of this benchmark ({names})")
        name, value = arg[2:].split("=", 1)
        if name == "scale":
            if value not in SCALES:
                fail("scale", value, f"choose from {', '.join(SCALES)}")
            values["scale"] = value
        elif name == "jobs":
            if not value.isdigit() or int(value) < 1:
                fail("jobs", value, "a number of processes, 1 or more")
            values["jobs"] = int(value)
        elif name == "out":
            if not value:
                fail("out", value, "a folder")
            values["out"] = Path(value)
        elif name == "stages":
            values["stages"] = parse_stages(value)
        elif name == "floor-seconds":
            try:
                seconds = float(value)
            except ValueError:
                seconds = -1.0
            if not 0 < seconds <= 60:
                fail("floor-seconds", value, "seconds in (0, 60]")
            values["floor_seconds"] = seconds
        else:
            raise SystemExit(f"error: --{name}: not an option of this benchmark ({names})")
    return Options(**values)


# --- the scaled config ----------------------------------------------------------------


def quarter(n: int) -> int:
    """A quarter of ``n``, rounded half up, at least 1."""
    return max(1, math.floor(n / QUARTER + 0.5))


@dataclass(frozen=True)
class Size:
    """What a stage's time scales with: its size run and at paper scale."""

    what: str
    run: int
    paper: int

    @property
    def factor(self) -> float:
        return self.paper / self.run


@dataclass
class Scaled:
    scale: str
    config: Any  # LatentIMConfig
    thesis: Any  # LatentIMConfig
    overrides: list[str]
    sizes: dict[str, Size]  # row key (iac, collect, fit, explore:<grid>, report) -> size

    def factor(self, key: str) -> float:
        return self.sizes[key].factor


def grid_runs(config: Any, name: str) -> int:
    from latentim.exploration.runner import named_grid

    return len(named_grid(config, name).expand(config))


def grid_shards(config: Any, name: str) -> int:
    from latentim.exploration.runner import named_grid, shards_of
    from latentim.exploration.shards import online_names

    specs = named_grid(config, name).expand(config)
    return len(shards_of(specs, config.exploration.shard_runs, online_names()))


def quarter_overrides(thesis: Any) -> list[str]:
    """``--set`` pairs that take the thesis config to a quarter of its interactions, seeds
    and runs per grid cell."""
    from latentim.contract import THESIS_GRIDS

    grids = thesis.exploration.grids
    return [
        f"tabletop.collection.n_per_combination={quarter(thesis.tabletop.collection.n_per_combination)}",
        f"iac.n_seeds={quarter(thesis.iac.n_seeds)}",
        *(f"exploration.grids.{g}.runs={quarter(grids[g].runs)}" for g in THESIS_GRIDS),
    ]


def scaled_config(scale: str) -> Scaled:
    """The config of ``scale`` and each stage's size against the thesis's."""
    from latentim.config.overrides import resolve_config
    from latentim.contract import THESIS_GRIDS

    if scale not in SCALES:
        fail("scale", scale, f"choose from {', '.join(SCALES)}")
    thesis = resolve_config("thesis")
    overrides = quarter_overrides(thesis) if scale == "quarter" else []
    config = resolve_config("demo" if scale == "demo" else "thesis", overrides)
    n_run, n_paper = config.tabletop.n_interactions, thesis.tabletop.n_interactions
    sizes = {
        "iac": Size("seeds per method", config.iac.n_seeds, thesis.iac.n_seeds),
        "collect": Size("interactions", n_run, n_paper),
        "fit": Size("interactions", n_run, n_paper),
    }
    for g in THESIS_GRIDS:
        sizes[f"explore:{g}"] = Size(
            f"runs ({config.exploration.grids[g].runs} a cell)",
            grid_runs(config, g),
            grid_runs(thesis, g),
        )
    sizes["report"] = Size("-", 1, 1)
    return Scaled(scale, config, thesis, overrides, sizes)


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: data}


def other_differences(scaled: Scaled) -> list[tuple[str, Any, Any]]:
    """(key, value run, thesis value) of every config value that differs from the thesis's
    apart from the scaled sizes: none at quarter scale, the demo's shrunk values at demo."""
    ours = _flatten(scaled.config.model_dump(mode="json"))
    theirs = _flatten(scaled.thesis.model_dump(mode="json"))
    from latentim.contract import THESIS_GRIDS

    scaled_keys = {pair.split("=", 1)[0] for pair in quarter_overrides(scaled.thesis)}
    not_run = tuple(
        f"exploration.grids.{g}." for g in scaled.thesis.exploration.grids if g not in THESIS_GRIDS
    )
    return [
        (k, ours.get(k), theirs.get(k))
        for k in sorted(set(ours) | set(theirs))
        if k not in scaled_keys and not k.startswith(not_run) and ours.get(k) != theirs.get(k)
    ]


# --- CPU time -------------------------------------------------------------------------


@dataclass(frozen=True)
class CpuReading:
    own: float  # RUSAGE_SELF user + system
    reaped: float  # RUSAGE_CHILDREN user + system
    live: dict[tuple[int, float], float]  # (pid, start time) -> CPU of a live descendant


def _rusage(who: int) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def _psutil() -> Any:
    try:
        import psutil
    except ImportError:
        return None
    return psutil


def read_cpu() -> CpuReading:
    live: dict[tuple[int, float], float] = {}
    psutil = _psutil()
    if psutil is not None:
        for proc in psutil.Process().children(recursive=True):
            try:
                with proc.oneshot():
                    t = proc.cpu_times()
                    key = (proc.pid, proc.create_time())
                live[key] = t.user + t.system + t.children_user + t.children_system
            except psutil.Error:  # gone between the listing and the reading
                continue
    return CpuReading(_rusage(resource.RUSAGE_SELF), _rusage(resource.RUSAGE_CHILDREN), live)


def cpu_between(a: CpuReading, b: CpuReading) -> float:
    """CPU seconds of this process and its descendants from reading ``a`` to ``b``."""
    return (b.own - a.own) + (b.reaped - a.reaped) + sum(b.live.values()) - sum(a.live.values())


def cpu_method() -> str:
    if _psutil() is None:
        return (
            "CPU = RUSAGE_SELF + RUSAGE_CHILDREN differences only (psutil not installed): "
            "loky workers still alive at a stage's end are NOT counted"
        )
    return (
        "CPU = RUSAGE_SELF + RUSAGE_CHILDREN differences + psutil's user+system of the live "
        "descendants (loky workers) at the stage's end less at its start"
    )


# --- running the stages ---------------------------------------------------------------


@dataclass
class StageTime:
    key: str  # iac, collect, fit, explore:<grid>, report
    wall: float
    cpu: float
    factor: float
    floor: float | None = None

    @property
    def ratio(self) -> float | None:
        return None if not self.floor else self.wall / self.floor

    @property
    def paper_wall(self) -> float:
        return self.wall * self.factor

    @property
    def paper_floor(self) -> float | None:
        return None if self.floor is None else self.floor * self.factor


@dataclass(frozen=True)
class Totals:
    wall: float
    cpu: float
    floor: float  # of the stages with a floor
    paper_wall: float
    paper_floor: float


def totals(rows: Iterable[StageTime]) -> Totals:
    rows = list(rows)
    return Totals(
        wall=sum(r.wall for r in rows),
        cpu=sum(r.cpu for r in rows),
        floor=sum(r.floor for r in rows if r.floor is not None),
        paper_wall=sum(r.paper_wall for r in rows),
        paper_floor=sum(r.paper_floor for r in rows if r.paper_floor is not None),
    )


def stage_plans(stages: Sequence[str]) -> list[tuple[str, str, list[str]]]:
    """(row key, pipeline stage, grids) in order; explore is one row per thesis grid."""
    from latentim.contract import THESIS_GRIDS

    plans = []
    for stage in stages:
        if stage == "explore":
            plans += [(f"explore:{g}", stage, [g]) for g in THESIS_GRIDS]
        else:
            plans.append((stage, stage, list(THESIS_GRIDS)))
    return plans


def run_stages(
    scaled: Scaled, stages: Sequence[str], out: Path, jobs: int, log: Callable[[str], None]
) -> list[StageTime]:
    """Each stage (each grid) by its own ``run_pipeline`` call, timed: wall and CPU."""
    from latentim.pipeline import PipelinePlan, run_pipeline

    rows = []
    for key, stage, grids in stage_plans(stages):
        plan = PipelinePlan(
            out=out,
            stages=[stage],
            grids=grids,
            n_jobs=jobs,
            progress=False,
            log=lambda line: None,
        )
        log(f"  {key} ...")
        cpu0, wall0 = read_cpu(), time.perf_counter()
        run_pipeline(scaled.config, plan)
        wall, cpu1 = time.perf_counter() - wall0, read_cpu()
        rows.append(StageTime(key, wall, cpu_between(cpu0, cpu1), scaled.factor(key)))
        log(f"  {key}: {wall:.1f} s wall, {rows[-1].cpu:.1f} s CPU")
    return rows


# --- floors ---------------------------------------------------------------------------


def probe_flops_per_point(hidden: int) -> int:
    """One forward pass of a point, 13 -> hidden -> 5 (bench_engine's PROBE_FLOPS_PER_POINT)."""
    from benchmarks.floors import ENGINE_N_IN, ENGINE_N_OUT

    return 2 * (ENGINE_N_IN * hidden + hidden * ENGINE_N_OUT)


def collect_floor(config: Any, jobs: int) -> tuple[float, str]:
    from benchmarks.floors import record_interactions, replay
    from latentim.envs.tabletop import sample_interaction

    world = config.tabletop
    specs = [sample_interaction(world, config.seed, i) for i in range(FLOOR_INTERACTIONS)]
    recs, _ = record_interactions(world, specs)
    replay(recs[0])  # warm-up
    per = sum(replay(rec)[1] for rec in recs) / len(recs)
    n = world.n_interactions
    return per * n / jobs, (
        f"collect floor: replayed physics (mujoco.rollout) of {len(recs)} {world.carrier} "
        f"interactions, {per * 1000:.1f} CPU ms each x {n} interactions / {jobs} cores "
        "(no IK, depth image, Python or writing)"
    )


def fit_floor(config: Any, models: Path, seconds: float) -> tuple[float, str]:
    from benchmarks.floors import conv_rate
    from latentim.fit import read_manifest
    from latentim.representation.autoencoder import DepthAutoencoder

    manifest = read_manifest(models)
    acfg, threads = config.representation.autoencoder, config.representation.fit_threads
    size = config.tabletop.camera.image_size
    net = DepthAutoencoder.create(
        size, acfg.latent_dim, acfg.channels, 0, acfg.strides, acfg.batch_norm
    ).net
    cost, rate = conv_rate(net, size, acfg.batch_size, threads, seconds=seconds)
    ae = manifest["autoencoder"]
    flops = ae["epochs"] * ae["train_images"] * cost.train + manifest["n_valid"] * cost.forward
    timings = manifest.get("timings_s", {})
    share = ""
    if timings.get("autoencoder") and sum(timings.values()) > 0:
        share = f"; the autoencoder took {timings['autoencoder'] / sum(timings.values()):.0%}"
        share += " of the fit's own timings"
    return flops / (rate * 1e9), (
        f"fit floor: the autoencoder only, {ae['epochs']} epochs x {ae['train_images']} images"
        f" x {cost.train / 1e6:.1f} MFLOP + encoding {manifest['n_valid']} images = "
        f"{flops:.3g} FLOPs at its conv shapes' rate {rate:.1f} GFLOP/s ({threads} thread(s),"
        f" fit_threads); VAE, GMMs, elbow, routing and figures have no floor{share}"
    )


def _tables(exp: Path, name: str) -> list[Path]:
    whole = exp / name
    return [whole] if whole.is_file() else sorted(exp.glob(f"shards/**/{name}"))


def explore_flops(config: Any, exp: Path) -> tuple[float, str] | None:
    """(FLOPs, how) of a grid's runs from its records; None where they cannot be read."""
    import pandas as pd

    from benchmarks.floors import engine_flops_per_sample
    from latentim.contract import PROBE_DECOMPOSITION_FILE, PROBES_FILE, STEPS_FILE

    ex = config.exploration
    steps_files, probe_files = _tables(exp, STEPS_FILE), _tables(exp, PROBES_FILE)
    if not steps_files or not probe_files:
        return None
    try:
        samples = 0
        for path in steps_files:
            steps = pd.read_parquet(path, columns=["chosen", "n_train"])
            samples += int(steps.loc[steps["chosen"].astype(bool), "n_train"].sum())
        probed = sum(
            int(pd.read_parquet(p, columns=["n_points"])["n_points"].sum()) for p in probe_files
        )
        routed = 0
        for path in _tables(exp, PROBE_DECOMPOSITION_FILE):
            routed += int(pd.read_parquet(path, columns=["routed_n_points"]).sum().iloc[0])
    except (KeyError, ValueError, OSError):
        return None
    samples *= ex.epochs
    flops = samples * engine_flops_per_sample(ex.hidden_units) + (
        probed + routed
    ) * probe_flops_per_point(ex.hidden_units)
    return float(flops), f"{samples:.3g} training samples, {probed + routed:.3g} probed points"


def estimated_explore_flops(config: Any, grid: str) -> float:
    """FLOPs of a grid estimated from its runs x steps (records unread): bootstrapping,
    then the chosen model's training set at every step, the chosen region taken in turn
    (SGS: always the same); region exhaustion and probes are not counted."""
    from benchmarks.floors import engine_flops_per_sample
    from latentim.exploration.runner import named_grid

    ex = config.exploration
    total = 0
    for spec in named_grid(config, grid).expand(config):
        k, n_boot = spec.n_regions, spec.n_boot
        boot = sum(k * spec.kappa * (b + 1) for b in range(n_boot))
        per = 1.0 if spec.strategy == "sgs" else 1.0 / k
        steps = sum(spec.K + spec.kappa * (1 + s * per) for s in range(ex.steps))
        total += ex.epochs * (boot + steps)
    return float(total * engine_flops_per_sample(ex.hidden_units))


def explore_rate(config: Any, jobs: int, seconds: float) -> tuple[float, str]:
    from benchmarks.floors import unpinned_rate

    ex = config.exploration
    kw = {"units": 64, "batch": ex.batch_size, "hidden": ex.hidden_units, "seconds": seconds}
    if jobs > 1:
        rate = unpinned_rate("engine_processes", jobs, **kw)
        return rate, f"{jobs} processes x 1 thread, no numeric pins"
    return unpinned_rate("engine", 1, **kw), "1 thread, no numeric pins"


def measure_floors(
    scaled: Scaled, rows: list[StageTime], out: Path, jobs: int, seconds: float
) -> list[str]:
    """Set each row's floor (None: none); return one line per floor saying what it counts."""
    config = scaled.config
    notes: list[str] = []
    keys = {r.key for r in rows}
    if "collect" in keys:
        floor, note = collect_floor(config, jobs)
        _set(rows, "collect", floor)
        notes.append(note)
    if "fit" in keys:
        floor, note = fit_floor(config, out / "models", seconds)
        _set(rows, "fit", floor)
        notes.append(note)
    grids = [r.key.split(":", 1)[1] for r in rows if r.key.startswith("explore:")]
    if grids:
        rate, how = explore_rate(config, jobs, seconds)
        notes.append(
            f"explore floor: the runs' training + probe FLOPs at the engine-shape GEMM rate "
            f"{rate:.1f} GFLOP/s ({how}; 64 models x {config.exploration.batch_size} rows x "
            f"13 -> {config.exploration.hidden_units} -> 5, torch.bmm)"
        )
        for g in grids:
            got = explore_flops(config, out / "experiments" / g)
            if got is None:
                flops, how = estimated_explore_flops(config, g), "ESTIMATED from runs x steps"
                how += " (records unread; probes not counted)"
            else:
                flops, how = got[0], f"from the records: {got[1]}"
            _set(rows, f"explore:{g}", flops / (rate * 1e9))
            notes.append(f"  {g}: {flops:.3g} FLOPs, {how}")
    return notes


def _set(rows: list[StageTime], key: str, floor: float) -> None:
    for row in rows:
        if row.key == key:
            row.floor = floor


def shard_notes(scaled: Scaled, rows: Sequence[StageTime], jobs: int) -> list[str]:
    """Where a grid at this scale keeps fewer of the J processes busy than at paper scale
    (shards of exploration.shard_runs runs): its runs-ratio extrapolation is pessimistic."""
    notes = []
    for row in rows:
        if not row.key.startswith("explore:"):
            continue
        g = row.key.split(":", 1)[1]
        here, paper = grid_shards(scaled.config, g), grid_shards(scaled.thesis, g)
        if min(here, jobs) < min(paper, jobs):
            notes.append(
                f"{g}: {here} shard(s) here, {paper} at paper scale: {min(here, jobs)} of "
                f"{jobs} processes busy here; with CPU x factor / {jobs} instead: "
                f"{row.cpu * row.factor / jobs / 60:.1f} min"
            )
    return notes


# --- the table ------------------------------------------------------------------------

HEADERS = (
    "stage",
    "wall s",
    "CPU s",
    "floor s",
    "wall/floor",
    "factor",
    "paper wall min",
    "paper floor min",
)


def _cells(row: StageTime) -> list[str]:
    dash = "-"
    return [
        row.key,
        f"{row.wall:.1f}",
        f"{row.cpu:.1f}",
        dash if row.floor is None else f"{row.floor:.1f}",
        dash if row.ratio is None else f"{row.ratio:.2f}x",
        f"{row.factor:.3g}",
        f"{row.paper_wall / 60:.1f}",
        dash if row.paper_floor is None else f"{row.paper_floor / 60:.1f}",
    ]


def table_lines(rows: Sequence[StageTime], markdown: bool = False) -> list[str]:
    tot = totals(rows)
    total = [
        "total",
        f"{tot.wall:.1f}",
        f"{tot.cpu:.1f}",
        f"{tot.floor:.1f}",
        "",
        "",
        f"{tot.paper_wall / 60:.1f}",
        f"{tot.paper_floor / 60:.1f}",
    ]
    body = [_cells(r) for r in rows] + [total]
    if markdown:
        lines = ["| " + " | ".join(HEADERS) + " |", "|" + "|".join(["---", *["---:"] * 7]) + "|"]
        return lines + ["| " + " | ".join(cells) + " |" for cells in body]
    widths = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(HEADERS)]

    def fmt(cells: Sequence[str]) -> str:
        return "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    return [fmt(HEADERS), *(fmt(c) for c in body)]


def summary_lines(rows: Sequence[StageTime], stages: Sequence[str]) -> list[str]:
    tot = totals(rows)
    every = set(stages) == set(_stages())
    scope = "the whole thesis" if every else f"the stages run ({', '.join(stages)})"
    verdict = "within" if tot.paper_wall <= TARGET_MIN * 60 else "over"
    lines = [
        f"paper scale extrapolated, {scope}: {tot.paper_wall / 60:.1f} min against the target"
        f" {TARGET_MIN:.0f} min ({verdict})",
        f"sum of the extrapolated floors (stages with one): {tot.paper_floor / 60:.1f} min"
        + (
            "; the target is below the floors on this machine"
            if tot.paper_floor > TARGET_MIN * 60
            else "; the target is above the floors"
        ),
    ]
    return lines


def _bullets(lines: Sequence[str], markdown: bool) -> list[str]:
    return [f"- {line.strip()}" if markdown else line for line in lines]


# --- main -----------------------------------------------------------------------------


def main(argv: list[str]) -> None:
    opts = parse_options(argv)
    stages = opts.stages or _stages()
    from latentim.errors import LatentIMError

    scaled = scaled_config(opts.scale)
    say = functools.partial(print, flush=True)  # progress lines as they happen
    start = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    load_before = os.getloadavg()
    say(f"scale {opts.scale}, {opts.jobs} jobs, stages {', '.join(stages)}")
    if scaled.overrides:
        say("config: thesis with --set " + " ".join(scaled.overrides))
    else:
        say(f"config: the bundled {'demo' if opts.scale == 'demo' else 'thesis'} config as is")
    diffs = other_differences(scaled)
    if not diffs:
        say("every other config value is the thesis's (a run costs what a paper-scale run costs)")
    else:
        say(
            f"{len(diffs)} other values differ from the thesis's (so the extrapolation is NOT "
            "a paper-scale estimate), e.g. "
            + ", ".join(f"{k} {a} (thesis {b})" for k, a, b in diffs[:6])
        )
    say(f"{'stage':<22}{'what':<26}{'run':>8}{'paper':>8}{'factor':>9}")
    for key, size in scaled.sizes.items():
        note = f"   {FIT_ASSUMPTION}" if key == "fit" else ""
        say(f"{key:<22}{size.what:<26}{size.run:>8}{size.paper:>8}{size.factor:>9.4g}{note}")

    tmp = None
    out = opts.out
    if out is None:
        tmp = Path(tempfile.mkdtemp(prefix="bench_reproduce_"))
        out = tmp / "out"
    elif out.exists() and any(out.iterdir()):
        say(f"note: {out} is not empty: a stage already complete there is skipped (resumed)")
    try:
        say(f"running into {out}")
        try:
            rows = run_stages(scaled, stages, out, opts.jobs, say)
            say("measuring the floors ...")
            notes = measure_floors(scaled, rows, out, opts.jobs, opts.floor_seconds)
        except LatentIMError as err:
            raise SystemExit(f"error: {err}") from None
        load_after = os.getloadavg()
        end = time.strftime("%Y-%m-%d %H:%M:%S %Z")
        say("")
        for line in table_lines(rows, opts.markdown):
            say(line)
        say("")
        info = [
            *summary_lines(rows, stages),
            f"machine: {os.cpu_count()} cores; load average (1, 5, 15 min) before "
            f"{', '.join(f'{x:.2f}' for x in load_before)}, after "
            f"{', '.join(f'{x:.2f}' for x in load_after)}",
            f"started {start}, ended {end}",
            "factor: paper size / size run (collect, fit: interactions; explore: runs per "
            "grid; iac: seeds; report: 1); paper wall = wall x factor",
            f"fit: {FIT_ASSUMPTION}",
            cpu_method(),
            *notes,
            *shard_notes(scaled, rows, opts.jobs),
            "iac and report: no floor",
        ]
        for line in _bullets(info, opts.markdown):
            say(line)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1:])
