"""Every command's --help: the shared flags exist where docs/cli.md says, and mean the same."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import latentim
from latentim.cli import build_command, main
from latentim.cli import options as c

REPO = Path(__file__).resolve().parents[2]

# flag -> (short, help, default); the one definition is common.py, this is the contract.
SHARED = {
    "--out": ("-o", None, None),  # help names what is written: differs by command
    "--config": ("-c", c.CONFIG_HELP, None),
    "--set": (None, c.SET_HELP, None),
    "--seed": (None, c.SEED_HELP, None),
    "--n-jobs": ("-j", c.JOBS_HELP, 1),
    "--quiet": ("-q", c.QUIET_HELP, False),
    "--verbose": ("-v", c.VERBOSE_HELP, 0),
    "--log-file": (None, c.LOG_FILE_HELP, None),
    "--plugin": (None, c.PLUGIN_HELP, None),
}
LOGGING = {"--quiet", "--verbose", "--log-file"}
CONFIG = {"--config", "--set", "--seed"}
STAGE = {"--out", "--plugin", *LOGGING}  # a command that reads a config or runs a stage
# docs/cli.md, "Which command takes which"
EXPECTED = {
    ("iac",): {"--n-jobs", *CONFIG, *STAGE},
    ("iac-compare",): {"--n-jobs", *CONFIG, *STAGE},
    ("iac-readings",): {"--n-jobs", *CONFIG, *STAGE},
    ("collect",): {"--n-jobs", *CONFIG, *STAGE},
    ("show",): {*CONFIG, *STAGE},
    ("fit",): {"--n-jobs", *CONFIG, *STAGE},
    ("explore",): {"--n-jobs", *CONFIG, *STAGE},
    ("report",): {"--config", "--set", *STAGE},
    ("sensitivity",): {"--config", "--set", *STAGE},
    ("demo",): {"--n-jobs", *CONFIG, *STAGE},
    ("reproduce",): {"--n-jobs", *CONFIG, *STAGE},
    ("config", "show"): {*CONFIG, "--plugin", *LOGGING},
    ("data", "check"): LOGGING,
    ("data", "predictability"): {"--seed", *STAGE},
    ("data", "poses"): {*CONFIG, *STAGE},
}


def _commands() -> dict[tuple[str, ...], object]:
    found: dict[tuple[str, ...], object] = {}

    def walk(group: object, path: tuple[str, ...]) -> None:
        for name, cmd in group.commands.items():  # type: ignore[attr-defined]
            if hasattr(cmd, "commands"):
                walk(cmd, (*path, name))
            else:
                found[(*path, name)] = cmd

    walk(build_command(), ())  # the tree main() runs: --plugin is added to it there
    return found


def _help(argv: list[str], capsys: pytest.CaptureFixture) -> str:
    with pytest.raises(SystemExit) as done:
        main(argv)
    assert done.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def test_every_command_is_in_the_contract() -> None:
    assert set(_commands()) == set(EXPECTED)


@pytest.mark.parametrize("path", sorted(EXPECTED), ids=" ".join)
def test_shared_flags_have_one_meaning(path: tuple[str, ...], capsys) -> None:
    cmd = _commands()[path]
    options = {p.opts[0]: p for p in cmd.params if p.opts and p.opts[0].startswith("--")}  # type: ignore[attr-defined]
    assert {f for f in SHARED if f in options} == EXPECTED[path]
    text = _help([*path, "-h"], capsys)
    assert text == _help([*path, "--help"], capsys)
    for flag in EXPECTED[path]:
        short, help_text, default = SHARED[flag]
        param = options[flag]
        assert sorted(param.opts) == sorted(filter(None, [flag, short])), (path, flag)
        if help_text is not None:
            assert param.help == help_text, (path, flag)
        if default is not None:
            assert param.default == default, (path, flag)
        shown = f"{short}, {flag}" if short else flag
        assert shown in text, (path, flag)
        if help_text is not None:
            assert " ".join(help_text.split()) in text, (path, flag)
    if "--n-jobs" in EXPECTED[path]:
        assert "-j, --n-jobs N worker processes; 0 = one per CPU core [default: 1]" in text
    if "--out" in EXPECTED[path]:
        assert options["--out"].help.startswith("where to write: ")


def test_choices_are_listed(capsys) -> None:
    assert "--method [pe|v]" in _help(["iac", "-h"], capsys)
    assert "--backend [loky|dask|sequential]" in _help(["collect", "-h"], capsys)
    assert "--grid [fig8_2|table8_1|table8_2|strategies|effect_spaces|teachers|NAME]" in _help(
        ["explore", "-h"], capsys
    )
    for command in ("demo", "reproduce"):
        text = _help([command, "-h"], capsys)
        assert "--stages [iac|collect|fit|explore|report],..." in text


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["iac", "-m", "x", "-o", "unused"], "error: --method = 'x': choose pe or v"),
        (
            ["collect", "-o", "unused.zarr", "--backend", "mpi"],
            "error: --backend = 'mpi': choose loky, dask or sequential",
        ),
        (
            ["demo", "-o", "unused", "--stages", "fit,plot"],
            "error: --stages = 'fit,plot': unknown plot; "
            "choose from iac, collect, fit, explore or report",
        ),
        (
            ["iac", "-o", "unused"],
            "error: Missing option '--method' / '-m'. (`latentim iac -h` lists the options)",
        ),
        (
            ["config", "show", "--nope"],
            "error: No such option: --nope (`latentim config show -h` lists the options)",
        ),
        (
            ["fit", "--data", "d.npz", "-o", "unused", "--plugin", "no_such_plugin"],
            "error: --plugin 'no_such_plugin': no module of that name on the Python path;"
            " install its package or add its folder to PYTHONPATH",
        ),
    ],
)
def test_a_bad_flag_is_one_line_and_exit_2(argv, line, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as done:
        main(argv)
    assert done.value.code == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == line and captured.out == ""
    assert list(tmp_path.iterdir()) == []  # nothing written, no log


def test_seed_is_set_seed(capsys) -> None:
    main_out = []
    for argv in (["config", "show", "--seed", "7"], ["config", "show", "--set", "seed=7"]):
        with pytest.raises(SystemExit):
            main(argv)
        main_out.append(capsys.readouterr().out)
    assert main_out[0] == main_out[1] and main_out[0].startswith("seed: 7\n")
    with pytest.raises(SystemExit) as done:
        main(["config", "show", "demo", "--seed", "-1"])
    assert done.value.code == 2
    assert "seed = -1" in capsys.readouterr().err


def test_version_short_help_and_module(capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == f"latentim {latentim.__version__}\n"
    text = _help(["-h"], capsys)
    assert "--install-completion" in text and "iac-compare" in text
    r = subprocess.run(
        [sys.executable, "-m", "latentim", "--version"], capture_output=True, text=True, cwd=REPO
    )
    assert r.returncode == 0 and r.stdout == f"latentim {latentim.__version__}\n"


def test_version_is_the_package_metadata() -> None:
    import tomllib

    meta = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert meta["project"]["dynamic"] == ["version"]
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "latentim.__version__"}


@pytest.mark.parametrize(
    ("words", "expected"),
    [
        ("latentim iac --method ", ["pe", "v"]),
        ("latentim demo --stages fit,e", ["fit,explore"]),
        ("latentim collect --backend ", ["loky", "dask", "sequential"]),
        ("latentim iac-c", ["iac-compare"]),
    ],
)
def test_shell_completion_completes_commands_and_choices(words: str, expected) -> None:
    env = {
        **os.environ,
        "PYTHONPATH": str(REPO / "src"),
        "_LATENTIM_COMPLETE": "complete_bash",
        "COMP_WORDS": words,
        "COMP_CWORD": str(len(words.split(" ")) - 1),
    }
    code = "import sys; sys.argv[0] = 'latentim'; from latentim.cli import main; main()"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and r.stdout.split() == expected, r.stderr
