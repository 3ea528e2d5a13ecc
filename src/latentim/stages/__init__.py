"""The stages as entry points: each ``run_*`` guards its output folder, checks its inputs,
skips work that is current, runs and records what it wrote.

The CLI commands and the pipeline (``demo``, ``reproduce``) both call these, so the two
ways in do the same thing. Heavy imports are inside the functions: ``--help`` stays fast.
"""

from latentim.stages.collect import run_collect
from latentim.stages.config import check_region_formers, load_config
from latentim.stages.explore import run_explore
from latentim.stages.fit import run_fit
from latentim.stages.iac import run_iac, run_iac_readings
from latentim.stages.report import run_report

__all__ = [
    "check_region_formers",
    "load_config",
    "run_collect",
    "run_explore",
    "run_fit",
    "run_iac",
    "run_iac_readings",
    "run_report",
]
