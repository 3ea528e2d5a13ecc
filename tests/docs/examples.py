"""The code blocks of README.md and docs/*.md, and how each is run (tests/docs).

A block is a fenced code block with a language:

* ``python``: executed; the blocks of one page share a namespace, in the page's order.
* ``bash``: one bash script (``set -e``), line by line.
* ``console``: each ``$ command`` is run; the lines below it, if any, are its whole
  output (stdout and stderr together). An ``error:`` line means the command must fail.
* anything else (``text``, ``yaml``, ``toml``, a block with no language): not run.

Every block runs in one shared workspace folder, laid out from a ``latentim demo`` folder
(``data/demo.zarr``, ``models/demo``, ``runs/demo``, ``MODELS``, ``EXP/<grid>``, ...), with
``latentim`` and ``python`` being this interpreter.

An HTML comment on the line right above the fence (Markdown renders none) says otherwise:

* ``<!-- doctest: skip (why) -->``: not run; ``why`` is required (a cluster, a download, a
  command that changes the machine).
* ``<!-- doctest: slow (why) -->``: run only with ``pytest -m slow`` (paper scale, a fit).
* ``<!-- doctest: file PATH -->``: the block is a file: written to ``PATH`` in the
  workspace for the blocks after it (``python toy_world.py``, ``--plugin MODULE``), and
  checked to compile.

Whatever a block's marker, every ``latentim ...`` command line in it, and in every inline
code span, is checked against the real command tree: the command exists and takes each
flag named (tests/docs/test_doc_examples.py).
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
RUN_LANGUAGES = {"python", "bash", "console"}

# The markers of the pages another part of the project edits (docs/report.md,
# docs/plugins.md, docs/cluster.md): kept here, not in the page. (page, the block's first
# line begins so) -> what the comment above it would say. An entry that matches no block fails
# test_every_runner_marker_matches_a_block, so a changed block is noticed.
RUNNER_MARKERS: dict[tuple[str, str], str] = {
    (
        "docs/report.md",
        "latentim report EXP/fig8_2 EXP/table8_1",
    ): "slow (builds the report of the demo's four grids: about 20 s)",
    (
        "docs/report.md",
        "from pathlib import Path",
    ): "slow (builds a report of the demo's Fig. 8.2 grid: about 10 s)",
    (
        "docs/report.md",
        "latentim sensitivity --variants variants.yaml",
    ): "skip (needs the variants' folders of the section below: paper scale)",
    (
        "docs/report.md",
        "V=runs/variants/arm;",
    ): "skip (paper scale: a collection and a fit per variant, hours on 2 cores)",
    (
        "docs/report.md",
        "latentim fit --config thesis --set seed=1",
    ): "skip (paper scale: a fit and 100 exploration runs, hours on 2 cores)",
    (
        "docs/plugins.md",
        '"""latentim_halves: a latentim plug-in',
    ): "file path/to/latentim-halves/latentim_halves.py",
    (
        "docs/plugins.md",
        "$ export PYTHONPATH=path/to/latentim-halves",
    ): "skip (its Dask line needs a scheduler at tcp://head-node:8786)",
    (
        "docs/plugins.md",
        '"""latentim_run_counts: a latentim plug-in',
    ): "file path/to/folder/latentim_run_counts.py",
    (
        "docs/plugins.md",
        "$ PYTHONPATH=path/to/folder latentim report",
    ): "slow (builds a report of the demo's Fig. 8.2 grid with the section: about 10 s)",
    (
        "docs/cluster.md",
        "# on one machine (the head node)",
    ): "skip (needs a Dask cluster: a scheduler and workers on other machines)",
    (
        "docs/cluster.md",
        "from pathlib import Path",
    ): "skip (needs a SLURM cluster and dask_jobqueue)",
}

_FENCE = re.compile(r"^```([\w-]*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
_MARKER = re.compile(r"<!--\s*doctest:\s*(skip|slow|file)\b\s*(.*?)\s*-->\s*$")


@dataclass(frozen=True)
class Block:
    page: Path
    line: int  # of the opening fence, 1-based
    language: str
    code: str
    marker: str = ""  # "", "skip", "slow" or "file"
    argument: str = ""  # skip/slow: the reason; file: the path

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"

    @property
    def kind(self) -> str:
        """How the run counts it: run, skip, slow, file or text (never run)."""
        if self.marker in ("skip", "slow", "file"):
            return self.marker
        return "run" if self.language in RUN_LANGUAGES else "text"


def blocks(page: Path) -> list[Block]:
    """Every fenced block of ``page`` with the marker above it; a bad marker is an error."""
    text = page.read_text()
    found = []
    for match in _FENCE.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        above = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        kept = _runner_marker(page, match.group(2))
        if kept is not None and "doctest" not in above:
            above = f"<!-- doctest: {kept} -->"
        marker = argument = ""
        if "doctest" in above:
            m = _MARKER.search(above)
            if m is None:
                raise ValueError(f"{page.name}:{line - 1}: not a doctest marker: {above!r}")
            marker, argument = m.group(1), m.group(2).strip()
            if marker in ("skip", "slow") and not re.fullmatch(r"\(.+\)", argument):
                raise ValueError(f"{page.name}:{line - 1}: `doctest: {marker}` needs (a reason)")
            if marker == "file" and not argument:
                raise ValueError(f"{page.name}:{line - 1}: `doctest: file` needs a PATH")
            argument = argument.strip("()")
        found.append(Block(page, line, match.group(1), match.group(2), marker, argument))
    return found


def _runner_marker(page: Path, code: str) -> str | None:
    name = page.relative_to(REPO).as_posix()
    said = [m for (p, start), m in RUNNER_MARKERS.items() if p == name and code.startswith(start)]
    return said[0] if said else None


def all_blocks() -> list[Block]:
    return [b for page in PAGES for b in blocks(page)]


# ------------------------------------------------------------------ console blocks
@dataclass(frozen=True)
class ConsoleStep:
    command: str
    output: tuple[str, ...]  # the lines shown below it; () = not compared


def console_steps(code: str) -> list[ConsoleStep]:
    """``$ command`` lines (with ``\\`` continuations) and the output lines below each."""
    steps: list[ConsoleStep] = []
    lines = code.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.startswith("$ "):
            raise ValueError(f"console block: output {line!r} before any `$ command`")
        command = line[2:]
        while command.endswith("\\") and i + 1 < len(lines):
            i += 1
            command = command[:-1] + " " + lines[i].strip()
        i += 1
        output = []
        while i < len(lines) and not lines[i].startswith("$ "):
            output.append(lines[i].rstrip())
            i += 1
        steps.append(ConsoleStep(command, tuple(output)))
    return steps


# ------------------------------------------------------------------ command lines
def command_lines(block: Block) -> list[str]:
    """The ``latentim ...`` commands a block shows, continuations joined, comments cut."""
    if block.language == "python" or block.marker == "file":
        return []
    if block.language == "console":
        raw = [s.command for s in console_steps(block.code)]
    else:
        raw, current = [], ""
        for line in block.code.splitlines():
            current += line.rstrip()
            if current.endswith("\\"):
                current = current[:-1] + " "
                continue
            raw.append(current)
            current = ""
    out = []
    for line in raw:
        line = _without_comment(line).strip()
        # `VAR=... latentim ...`, `for ...; do latentim ...`: the part from `latentim`
        m = re.search(r"(?:^|[;&|]\s*|^\S+=\S+\s+|\bdo\s+)(latentim\s.*|latentim$)", line)
        if m:
            out.append(m.group(1).split(";")[0].strip())
    return out


def inline_commands(page: Path) -> list[tuple[int, str]]:
    """``latentim ...`` in the page's inline code spans, outside the fenced blocks."""
    text = _FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), page.read_text())
    found = []
    for n, line in enumerate(text.splitlines(), 1):
        for span in re.findall(r"`(latentim [^`]+)`", line):
            found.append((n, span.replace("\\|", "|")))
    return found


def _without_comment(line: str) -> str:
    try:
        lexer = shlex.shlex(line, posix=True, punctuation_chars=False)
        lexer.whitespace_split = True
        lexer.commenters = "#"
        return " ".join(shlex.quote(t) if " " in t else t for t in lexer)
    except ValueError:
        return line.split(" #", 1)[0]
