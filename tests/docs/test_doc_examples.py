"""Every shell and Python block of README.md and docs/*.md runs as written (issue 19).

How a block runs, and the markers that skip it or mark it slow: tests/docs/examples.py.
The summary at the end of the run counts the blocks run, skipped and slow.
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
from pathlib import Path
from typing import Any

import pytest
from tests.docs.examples import (
    PAGES,
    REPO,
    RUNNER_MARKERS,
    Block,
    all_blocks,
    command_lines,
    console_steps,
    inline_commands,
)

from latentim.cli import build_command

BLOCKS = all_blocks()
NAMESPACES: dict[Path, dict[str, Any]] = {}
MARK = "@@doc-example-exit@@"


def _params() -> list[Any]:
    out = []
    for b in BLOCKS:
        if b.kind in ("text", "skip"):
            continue
        marks = [pytest.mark.slow] if b.kind == "slow" else []
        out.append(pytest.param(b, id=b.id, marks=marks))
    return out


def _env(workspace: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}
    env["PATH"] = f"{workspace / '.bin'}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO / "src"), str(REPO)]))
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", COLUMNS="80")
    return env


def _bash(script: str, workspace: Path, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    """Run ``script``; past ``timeout`` its whole process group is killed (a block's
    commands start worker processes of their own)."""
    proc = subprocess.Popen(
        ["bash", "-c", script],
        cwd=workspace,
        env=_env(workspace),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"the block ran past {timeout:.0f} s:\n{out[-2000:]}\n{err[-2000:]}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _run_console(block: Block, workspace: Path) -> None:
    steps = console_steps(block.code)
    # `{ cmd\n}`: a comment at the end of cmd ends at the newline; export X=... persists
    script = "".join(f"{{ {s.command}\n}} 2>&1; echo '{MARK}' $?\n" for s in steps)
    run = _bash(script, workspace)
    chunks = run.stdout.split(MARK)
    assert len(chunks) == len(steps) + 1, f"{block.id}: the block stopped early\n{run.stderr}"
    for i, step in enumerate(steps):
        printed = chunks[i] if i == 0 else chunks[i].partition("\n")[2]
        output = [line.rstrip() for line in printed.splitlines()]
        code = int(chunks[i + 1].partition("\n")[0])
        expect_error = any(line.startswith("error:") for line in step.output)
        assert (code != 0) == expect_error, (
            f"{block.id}: `{step.command}` exited {code}:\n" + "\n".join(output[-20:])
        )
        if step.output:
            assert output == list(step.output), f"{block.id}: `{step.command}` printed other lines"


def _restore_registries() -> Any:
    from latentim.exploration.selection import STRATEGIES
    from latentim.regions.formers import REGION_FORMERS
    from latentim.report.sections import SECTIONS

    saved = (dict(STRATEGIES), dict(REGION_FORMERS), list(SECTIONS))

    def restore() -> None:
        for registry, copy in zip((STRATEGIES, REGION_FORMERS), saved[:2], strict=True):
            registry.clear()
            registry.update(copy)
        SECTIONS[:] = saved[2]

    return restore


@pytest.mark.parametrize("block", _params())
def test_doc_block_runs(
    block: Block, docs_workspace: Path, monkeypatch: pytest.MonkeyPatch, doc_counts: Any
) -> None:
    doc_counts.ran(block)
    if block.kind == "file":  # written by docs_workspace, for every block after it
        target = docs_workspace / block.argument
        assert target.read_text() == block.code
        if target.suffix == ".py":
            compile(block.code, str(target), "exec")  # a SyntaxError fails here
        return
    if block.language == "python":
        monkeypatch.chdir(docs_workspace)
        restore = _restore_registries()
        namespace = NAMESPACES.setdefault(block.page, {"__name__": "__doc_example__"})
        try:
            exec(compile(block.code, block.id, "exec"), namespace)
        finally:
            restore()
    elif block.language == "bash":
        # a slow block may be paper scale: hours on 2 cores
        timeout = 6 * 3600 if block.kind == "slow" else 900
        run = _bash("set -euo pipefail\n" + block.code, docs_workspace, timeout)
        assert run.returncode == 0, f"{block.id}:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    else:
        _run_console(block, docs_workspace)


# ------------------------------------------------------------- the commands they name
def _tree() -> Any:
    return build_command()


def _flags(command: Any) -> set[str]:
    names = {"-h", "--help"}
    for param in command.params:
        names.update(getattr(param, "opts", ()))
        names.update(getattr(param, "secondary_opts", ()))
    return names


def check_command_line(line: str) -> list[str]:
    """What is wrong with the ``latentim ...`` command ``line``: an unknown command or
    flag. Placeholders (``COMMAND``, ``[--flag X]``, ``...``) are read as such."""
    try:
        tokens = shlex.split(line)
    except ValueError:
        tokens = line.split()
    command, path = _tree(), "latentim"
    rest = tokens[1:]
    while rest and getattr(command, "commands", None) and not rest[0].startswith("-"):
        name = rest[0]
        if name.isupper() or name == "...":  # `latentim COMMAND -h`
            return []
        if name not in command.commands:
            return [f"`{path} {name}`: no such command"]
        command, path, rest = command.commands[name], f"{path} {name}", rest[1:]
    if getattr(command, "commands", None) and rest and not rest[0].startswith("-"):
        return [f"`{path}`: needs a command"]
    known = _flags(command)
    problems = []
    for token in rest:
        flag = token.strip("[]()").split("=")[0]
        if flag.startswith("--") and len(flag) > 2:
            flag = flag.rstrip(",.")
        elif not (len(flag) == 2 and flag[0] == "-" and flag[1].isalpha()):
            continue
        if flag not in known:
            problems.append(f"`{path}` has no flag {flag}")
    return problems


def test_every_documented_command_and_flag_exists() -> None:
    """Skipped and slow blocks too, and inline code: a renamed flag shows up here."""
    problems = []
    for block in BLOCKS:
        for line in command_lines(block):
            problems += [f"{block.id}: {p}" for p in check_command_line(line)]
    for page in PAGES:
        for n, line in inline_commands(page):
            problems += [f"{page.relative_to(REPO)}:{n}: {p}" for p in check_command_line(line)]
    assert problems == []


def test_the_checker_finds_a_wrong_flag_and_command() -> None:
    assert check_command_line("latentim explore --inputs M --out E --grdi x") == [
        "`latentim explore` has no flag --grdi"
    ]
    assert check_command_line("latentim pipeline --out x") == [
        "`latentim pipeline`: no such command"
    ]
    assert check_command_line("latentim data check STORE [--against OTHER] -j 2") == [
        "`latentim data check` has no flag -j"
    ]
    assert check_command_line("latentim COMMAND -h") == []


def test_every_marker_is_well_formed_and_every_page_has_run_blocks() -> None:
    kinds = {b.kind for b in BLOCKS}
    assert {"run", "skip", "slow", "file"} <= kinds
    for block in BLOCKS:
        if block.kind == "skip" or block.kind == "slow":
            assert len(block.argument) > 10, f"{block.id}: say why it is {block.kind}"


def test_readme_show_example_draws_what_its_file_is_named() -> None:
    """`show --out cup.png --index N`: interaction N of the thesis config is a cup."""
    from latentim.config import load_config
    from latentim.envs.tabletop import sample_interaction

    readme = inline_commands(REPO / "README.md")
    (line,) = [c for _, c in readme if c.startswith("latentim show") and "--index" in c]
    tokens = line.split()
    index = int(tokens[tokens.index("--index") + 1])
    config = load_config("thesis")
    assert "cup.png" in tokens
    assert sample_interaction(config.tabletop, config.seed, index).object.name == "cup"


def test_every_runner_marker_matches_a_block() -> None:
    """A marker kept in tests/docs/examples.py names a block that exists, once."""
    for (page, first), said in RUNNER_MARKERS.items():
        found = [b for b in BLOCKS if b.id.startswith(f"{page}:") and b.code.startswith(first)]
        assert len(found) == 1, f"{page}: no one block starts with {first!r} ({said})"
        assert found[0].marker == said.split()[0]
