"""What made a report: package version, git commit, config, seed, runs per cell, libraries.

The report's header shows this, and warns when the runs are smaller than the thesis's
(for example "N = 3 per method: not thesis scale"), so that a page of demo-sized results
cannot be mistaken for the thesis-scale rerun.

>>> GridScale("fig8_2", 3, 3, 40, "thesis text", 100, 400).warning
'Fig. 8.2: N = 3 per method: not thesis scale (thesis: 40); 100 exploration steps (thesis: 400)'
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from latentim.contract import FIG8_2, STRATEGIES, TABLE8_1, TABLE8_2, THESIS_RUNS
from latentim.report.html import esc
from latentim.report.records import Experiment

GRID_NAMES = {
    FIG8_2: "Fig. 8.2",
    TABLE8_1: "Table 8.1",
    TABLE8_2: "Table 8.2",
    STRATEGIES: "Sec. 8.4.3",
}
CELL_WORD = {STRATEGIES: "per strategy"}  # every other Chapter 8 grid: runs per method


@dataclass(frozen=True)
class GridScale:
    """How large one grid's runs are, beside the thesis's size."""

    grid: str
    runs_min: int  # the fewest runs of any cell (method x epsilon x region count x strategy)
    runs_max: int
    thesis_runs: int | None
    thesis_runs_source: str  # "thesis text", "thesis config" or "" when unknown
    steps: int
    thesis_steps: int

    @property
    def demo_sized(self) -> bool:
        too_few = self.thesis_runs is not None and self.runs_min < self.thesis_runs
        return too_few or self.steps < self.thesis_steps

    @property
    def runs_text(self) -> str:
        lo, hi = self.runs_min, self.runs_max
        n = str(lo) if lo == hi else f"{lo}-{hi}"
        return f"N = {n} {CELL_WORD.get(self.grid, 'per method')}"

    @property
    def warning(self) -> str:
        """One line for the header's warning ("" at thesis scale)."""
        if not self.demo_sized:
            return ""
        parts = []
        if self.thesis_runs is not None and self.runs_min < self.thesis_runs:
            where = "thesis" if self.thesis_runs_source == "thesis text" else "thesis config"
            parts.append(f"{self.runs_text}: not thesis scale ({where}: {self.thesis_runs})")
        if self.steps < self.thesis_steps:
            parts.append(f"{self.steps} exploration steps (thesis: {self.thesis_steps})")
        return f"{GRID_NAMES.get(self.grid, self.grid)}: " + "; ".join(parts)


@dataclass(frozen=True)
class ReportProvenance:
    """Everything the header stamps; :meth:`to_dict` is written to ``provenance.json``."""

    package_version: str
    git_commit: str  # "" outside a git checkout
    configs: dict[str, str]  # experiment folder -> bundled config name / "custom" / ...
    seeds: dict[str, int | None]  # experiment folder -> root seed (None: not recorded)
    scales: list[GridScale]
    libraries: dict[str, str]  # this install (the one that computed the statistics)
    run_libraries: dict[str, dict[str, str]] = field(default_factory=dict)  # as recorded

    @property
    def warnings(self) -> list[str]:
        return [scale.warning for scale in self.scales if scale.demo_sized]

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["warnings"] = self.warnings
        return out


@cache
def _bundled_configs() -> dict[str, str]:
    """``{json of the validated config: name}`` of every config shipped with the package."""
    import json

    from latentim.config import CONFIG_DIR, load_config

    return {
        json.dumps(load_config(p).model_dump(mode="json"), sort_keys=True): p.stem
        for p in sorted(CONFIG_DIR.glob("*.yaml"))
    }


def config_name(header: dict[str, Any]) -> str:
    """The bundled config (``demo``, ``thesis``) an experiment folder's header was run with.

    ``custom`` when the recorded config is valid but none of the bundled ones, ``not
    recorded`` without one (folders written before headers held the config).
    """
    import json

    from latentim.config import ConfigError, load_config_dict

    recorded = header.get("config")
    if not isinstance(recorded, dict):
        return "not recorded"
    try:
        dump = load_config_dict(recorded).model_dump(mode="json")
    except ConfigError:
        return "custom (not valid for this version)"
    return _bundled_configs().get(json.dumps(dump, sort_keys=True), "custom")


def _seed(header: dict[str, Any]) -> int | None:
    config = header.get("config")
    seed = config.get("seed") if isinstance(config, dict) else header.get("seed")
    return int(seed) if isinstance(seed, int) else None


def thesis_runs(grid: str) -> tuple[int | None, str]:
    """Runs per condition in the thesis: its text (Sections 8.2, Tables 8.1, 8.2), else the
    thesis config (Section 8.4.3 does not say); with where the number comes from."""
    if grid in THESIS_RUNS:
        return THESIS_RUNS[grid], "thesis text"
    from latentim.config import LatentIMConfig

    spec = LatentIMConfig().exploration.grids.get(grid)
    return (spec.runs, "thesis config") if spec is not None else (None, "")


def grid_scales(exp: Experiment) -> list[GridScale]:
    """Runs per cell and steps of every grid present, beside the thesis's."""
    from latentim.config import LatentIMConfig

    thesis_steps = LatentIMConfig().exploration.steps
    out = []
    for grid in exp.grids:
        runs = exp.grid_runs(grid)
        per_cell = runs.groupby(["method", "strategy", "epsilon", "n_regions"]).size()
        n, source = thesis_runs(grid)
        out.append(
            GridScale(
                grid,
                int(per_cell.min()),
                int(per_cell.max()),
                n,
                source,
                int(runs["steps"].max()),
                thesis_steps,
            )
        )
    return out


def report_provenance(exp: Experiment) -> ReportProvenance:
    """The provenance of a report on ``exp``, made by this install."""
    from latentim.versions import PROVENANCE_KEY, code_version, library_versions

    version, _, commit = code_version().partition("+")
    configs = {folder: config_name(h) for folder, h in exp.configs.items()}
    seeds = {folder: _seed(h) for folder, h in exp.configs.items()}
    recorded = {
        folder: {str(k): str(v) for k, v in h[PROVENANCE_KEY].items()}
        for folder, h in exp.configs.items()
        if isinstance(h.get(PROVENANCE_KEY), dict)
    }
    return ReportProvenance(
        version, commit, configs, seeds, grid_scales(exp), library_versions(), recorded
    )


def _grouped(by_folder: dict[str, Any]) -> str:
    """``demo`` when every folder agrees, else ``demo (fig8_2), custom (strategies)``."""
    values: dict[str, list[str]] = {}
    for folder, value in by_folder.items():
        values.setdefault("not recorded" if value is None else str(value), []).append(
            Path(folder).name
        )
    if len(values) <= 1:
        return esc(next(iter(values), "not recorded"))
    return ", ".join(f"{esc(v)} ({esc(', '.join(f))})" for v, f in values.items())


def provenance_html(prov: ReportProvenance) -> str:
    """The header's provenance block and, for demo-sized runs, its warning."""
    commit = f"<code>{esc(prov.git_commit)}</code>" if prov.git_commit else "not a git checkout"
    scales = " · ".join(
        f"{esc(GRID_NAMES.get(scale.grid, scale.grid))} {esc(scale.runs_text)}, {scale.steps} steps"
        for scale in prov.scales
    )
    libs = ", ".join(f"{esc(k)} {esc(v)}" for k, v in prov.libraries.items())
    differing = {
        folder: {k: v for k, v in libs_run.items() if prov.libraries.get(k) != v}
        for folder, libs_run in prov.run_libraries.items()
    }
    run_libs = ""
    if not prov.run_libraries:
        run_libs = " (the experiment folders record none; these computed the statistics)"
    elif any(differing.values()):
        run_libs = "; <b>the runs were made with</b> " + "; ".join(
            f"{esc(Path(f).name)}: " + ", ".join(f"{esc(k)} {esc(v)}" for k, v in d.items())
            for f, d in differing.items()
            if d
        )
    items = [
        ("package", f"latentim {esc(prov.package_version)}, commit {commit}"),
        ("config", _grouped(prov.configs)),
        ("seed", _grouped(prov.seeds)),
        ("runs", scales or "—"),
        ("libraries", libs + run_libs),
    ]
    rows = "".join(f"<div><dt>{k}</dt><dd>{v}</dd></div>" for k, v in items)
    block = f"<dl class='prov'>{rows}</dl>"
    if prov.warnings:
        lines = "".join(f"<li>{esc(warning)}</li>" for warning in prov.warnings)
        block += (
            "<div class='warn' role='alert'><b>Demo-sized runs: not thesis scale.</b> "
            "p-values are larger than with the thesis's runs, and some tests are undefined "
            f"(see the tables).<ul>{lines}</ul></div>"
        )
    return block
