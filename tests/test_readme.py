"""The README's Python example runs as written, and its set-up commands come first."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_opens_with_the_two_setup_commands() -> None:
    first_block = re.search(r"```bash\n(.*?)```", README.read_text(), re.S)
    assert first_block is not None
    commands = [ln.split("#")[0].strip() for ln in first_block.group(1).splitlines()]
    assert [c for c in commands if c] == ["make demo", "make test"]


def test_readme_python_example_runs() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks, "README has no Python example"
    namespace: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    from latentim.exploration.selection import STRATEGIES

    strategy = STRATEGIES["softmax"](None)  # type: ignore[arg-type]
    picks = [strategy.select(0, np.array([0.0, 0.1]), np.random.default_rng(i)) for i in range(50)]
    assert sum(picks) > 40  # LP 0.1 vs 0 at T = 0.01: region 1 nearly always
    STRATEGIES.pop("softmax")
