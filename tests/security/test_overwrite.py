"""No command overwrites a file it did not write (issue 17, class 5): ``show -o``,
``show --gif`` and the pipeline's ``config.yaml`` are replaced only when latentim's
record says it wrote them (or with ``show --force``); a refusal writes nothing."""

from __future__ import annotations

import pytest
import yaml
from tests.robustness.conftest import run_cli

from latentim.config import LatentIMConfig

SHOW = ["show", "-c", "demo", "-q"]


@pytest.mark.parametrize("flag, name", [("--out", "mine.png"), ("--gif", "mine.gif")])
def test_show_refuses_a_file_it_did_not_write(tmp_path, flag, name):
    mine = tmp_path / name
    mine.write_bytes(b"the user's picture")
    args = [*SHOW, "--out", tmp_path / "new.png"] if flag == "--gif" else [*SHOW]
    result = run_cli([*args, flag, mine])
    assert result.code == 2 and flag in result.one_error_line() and "--force" in result.err
    assert mine.read_bytes() == b"the user's picture"
    assert not (tmp_path / "new.png").exists()  # refused before any work


def test_show_replaces_its_own_file_and_a_forced_one(tmp_path):
    out = tmp_path / "pic.png"
    assert run_cli([*SHOW, "--out", out]).code == 0
    assert run_cli([*SHOW, "--out", out, "--index", "1"]).code == 0  # its own: replaced
    out.write_bytes(b"edited by the user")  # changed since: no longer its own
    assert run_cli([*SHOW, "--out", out]).code == 2
    assert run_cli([*SHOW, "--out", out, "--force"]).code == 0
    assert out.read_bytes() != b"edited by the user"


@pytest.mark.parametrize("stages", ["report", "explore,report"])
def test_reproduce_keeps_a_users_config_yaml(tmp_path, stages):
    out = tmp_path / "X"
    out.mkdir()
    # a YAML with exactly the config's keys: it looks like the pipeline's, but is the user's
    text = yaml.safe_dump({k: {} for k in LatentIMConfig.model_fields}) + "# my notes\n"
    (out / "config.yaml").write_text(text)
    result = run_cli(["reproduce", "-c", "demo", "--out", out, "--stages", stages])
    assert result.code != 0 and "config.yaml" in result.one_error_line()
    assert (out / "config.yaml").read_text() == text


def test_reproduce_report_alone_writes_nothing_when_it_cannot_run(tmp_path):
    out = tmp_path / "X"
    result = run_cli(["reproduce", "-c", "demo", "--out", out, "--stages", "report"])
    assert result.code == 1 and "explore" in result.one_error_line()
    assert not (out / "config.yaml").exists()
