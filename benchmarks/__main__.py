"""Run benchmarks: ``python -m benchmarks`` (all) or ``python -m benchmarks iac tabletop``.

Each module ``benchmarks/bench_<name>.py`` defines ``main(argv: list[str]) -> None`` that
prints its own table. Timings are never asserted in tests; targets are printed beside them.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path


def available() -> list[str]:
    here = Path(__file__).parent
    return sorted(
        m.name[len("bench_") :]
        for m in pkgutil.iter_modules([str(here)])
        if m.name.startswith("bench_")
    )


def main(argv: list[str]) -> None:
    names = [a for a in argv if not a.startswith("-")] or available()
    extra = [a for a in argv if a.startswith("-")]
    unknown = sorted(set(names) - set(available()))
    if unknown:
        sys.exit(
            f"error: unknown benchmark {', '.join(unknown)}; available: {', '.join(available())}"
        )
    for name in names:
        print(f"\n== benchmark: {name} ==", flush=True)
        importlib.import_module(f"benchmarks.bench_{name}").main(extra)


if __name__ == "__main__":
    main(sys.argv[1:])
