from __future__ import annotations

import pytest

from latentim.cli import main
from latentim.cli.common import parse_overrides, resolve_config
from latentim.config import ConfigError, LatentIMConfig, load_config


def test_defaults_are_the_thesis_config() -> None:
    assert load_config("thesis") == LatentIMConfig()


def test_demo_config_loads() -> None:
    assert isinstance(load_config("demo"), LatentIMConfig)


def test_unknown_field_is_named(tmp_path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("seed: 1\nexploraton: {}\n")
    with pytest.raises(ConfigError, match="exploraton: unknown field"):
        load_config(p)


def test_missing_file_is_named() -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_config("/no/such/config.yaml")


def test_overrides_nest_and_parse_yaml() -> None:
    assert parse_overrides(["a.b=0.5", "a.c=[1, 2]", "d=x"]) == {
        "a": {"b": 0.5, "c": [1, 2]},
        "d": "x",
    }
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_overrides(["nonsense"])


def test_bad_value_exits_2_with_one_line(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["config", "show", "demo", "--set", "seed=-3"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "seed = -3" in err and "greater than or equal to 0" in err


def test_resolve_config_applies_override() -> None:
    assert resolve_config("demo", ["seed=7"]).seed == 7


def test_resume_compares_what_decides_the_bytes_not_how_they_are_shown() -> None:
    from latentim.config import LatentIMConfig, comparable_config

    base = LatentIMConfig().model_dump(mode="json")
    other_report = LatentIMConfig.model_validate({"report": {"levene_alpha": 0.01}})
    other_seed = LatentIMConfig.model_validate({"seed": 1})
    assert comparable_config(other_report.model_dump(mode="json")) == comparable_config(base)
    without_report = {k: v for k, v in base.items() if k != "report"}  # a header from 0.2.0
    assert comparable_config(without_report) == comparable_config(base)
    assert comparable_config(other_seed.model_dump(mode="json")) != comparable_config(base)
