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
        errors = [ln for ln in self.err_lines if not ln.startswith("warning:")]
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
