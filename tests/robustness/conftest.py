"""Helpers of the robustness tests: run the CLI in this process and read what it printed."""

from __future__ import annotations

import contextlib
import io
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[2]
LATENTIM = [sys.executable, "-c", "from latentim.cli import main; main()"]
# stderr lines that inform (explore's notes, its kernel, one-line warnings), not errors
STATUS_PREFIXES = ("note:", "warning:", "training kernel:")


@dataclass
class Outcome:
    code: int
    out: str
    err: str
    exception: BaseException | None = None  # anything but SystemExit escaping main()

    @property
    def err_lines(self) -> list[str]:
        return [line for line in self.err.splitlines() if line.strip()]

    def one_error_line(self) -> str:
        """The single ``error:`` line; fails the test if there is not exactly one."""
        assert self.exception is None, f"escaped main(): {self.exception!r}"
        errors = [ln for ln in self.err_lines if not ln.startswith(STATUS_PREFIXES)]
        assert len(errors) == 1, f"expected one line, got {len(errors)}:\n{self.err}"
        assert errors[0].startswith("error:") or errors[0].startswith("problem:"), errors[0]
        assert "Traceback" not in self.err and "internal error" not in self.err, self.err
        return errors[0]


def run_cli(args: list[str]) -> Outcome:
    """``latentim ARGS`` in this process: exit code, stdout, stderr."""
    from latentim.cli import main

    out, err = io.StringIO(), io.StringIO()
    code, exc = 0, None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in args])
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except BaseException as e:  # a traceback in the real CLI
            code, exc = -1, e
    return Outcome(code, out.getvalue(), err.getvalue(), exc)


def yaml_value(value: Any) -> str:
    """``value`` as the VALUE of ``--set KEY=VALUE`` (one line of flow-style YAML)."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
    return text.removesuffix("...").strip()


# ----------------------------------------------------------------------------- artefacts

import pytest  # noqa: E402

# A store of 36 interactions, models fitted in seconds, a 4-run experiment, 2 IAC runs.
TINY = [
    "--set", "tabletop.collection.n_per_combination=4",
    "--set", "tabletop.collection.chunk_size=12",
    "--set", "representation.autoencoder.epochs=1",
    "--set", "representation.autoencoder.batch_size=16",
    "--set", "representation.vae.epochs=2",
    "--set", "representation.regions.elbow_max=3",
    "--set", "representation.regions.region_counts=[2]",
    "--set", "representation.regions.n_regions=2",
    "--set", "exploration.steps=10",
    "--set", "exploration.K=16",
    "--set", "exploration.kappa=4",
    "--set", "exploration.hidden_units=16",
    "--set", "exploration.shard_runs=2",
    "--set", "exploration.n_regions=2",
    "--set", "exploration.grids.table8_2.region_counts=[2]",
    "--set", "exploration.probe_every=5",
    "--set", "iac.n_iterations=200",
    "--set", "iac.training_sizes=[100,200]",
    "--set", "iac.split_threshold=50",
    "--set", "iac.test_set_size=50",
    "--set", "iac.n_test_sets=2",
]  # fmt: skip
EXPLORE_ARGS = ["--methods", "latent,random", "--runs", "2", "-q"]


@dataclass(frozen=True)
class Artefacts:
    root: Path
    store: Path
    models: Path
    experiment: Path
    iac: Path

    def collect_args(self, out: Path) -> list[str]:
        return ["collect", "-c", "demo", *TINY, "--out", str(out), "-q", "-j", "1"]

    def fit_args(self, data: Path, out: Path) -> list[str]:
        return ["fit", "--config", "demo", *TINY, "--data", str(data), "--out", str(out),
                "-q", "--no-figures"]  # fmt: skip

    def explore_args(self, models: Path, out: Path) -> list[str]:
        return ["explore", "--config", "demo", *TINY, "--inputs", str(models), "--out",
                str(out), *EXPLORE_ARGS]  # fmt: skip

    def iac_args(self, out: Path) -> list[str]:
        return ["iac", "--method", "pe", "--seeds", "2", "-c", "demo", *TINY, "--out",
                str(out), "-q"]  # fmt: skip


def _ok(args: list[str]) -> None:
    result = run_cli(args)
    assert result.code == 0 and result.exception is None, (args[0], result.err[-2000:])


@pytest.fixture(scope="session")
def artefacts(tmp_path_factory: pytest.TempPathFactory) -> Artefacts:
    root = tmp_path_factory.mktemp("artefacts")
    a = Artefacts(root, root / "data.zarr", root / "models", root / "exp", root / "iac")
    _ok(a.collect_args(a.store))
    _ok(a.fit_args(a.store, a.models))
    _ok(a.explore_args(a.models, a.experiment))
    _ok(a.iac_args(a.iac))
    return a
