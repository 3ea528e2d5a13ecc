"""Bad IAC config values are refused: one line naming field, value and range; exit code 2."""

from __future__ import annotations

import pytest

from latentim.cli import main
from latentim.config import ConfigError, LatentIMConfig, load_config, load_config_dict


def test_defaults_are_the_thesis_values() -> None:
    c = LatentIMConfig().iac
    assert (c.n_iterations, c.split_threshold, c.epsilon, c.theta, c.tau) == (
        5000,
        1000,
        0.3,
        30,
        5,
    )
    assert (c.n_candidates, c.n_cut_values, c.n_test_sets, c.test_set_size) == (100, 10, 10, 2000)
    assert c.training_sizes == [1000, 2000, 3000, 4000, 5000]
    p = c.playground
    assert (p.size, p.reverse_below, p.keep_from, p.slippery_factor, p.sticky_divisor) == (
        8.0,
        0.33,
        0.66,
        3.0,
        2.0,
    )


def test_bundled_configs_load() -> None:
    for name in ("thesis", "demo"):
        cfg = load_config(name)
        assert cfg.iac.training_sizes[-1] <= cfg.iac.n_iterations


@pytest.mark.parametrize(
    ("section", "needle"),
    [
        ({"epsilon": 1.5}, "iac.epsilon = 1.5: Input should be less than or equal to 1"),
        ({"theta": 0}, "iac.theta = 0: Input should be greater than or equal to 1"),
        ({"training_sizes": [1000, 9000]}, "iac.training_sizes = [1000, 9000]"),
        ({"playground": {"keep_from": 0.1}}, "iac.playground.keep_from = 0.1"),
        ({"pe_aggregate": "mean"}, "iac.pe_aggregate = 'mean'"),
    ],
)
def test_bad_values_give_one_line(section: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config_dict({"iac": section})
    msg = str(err.value)
    assert needle in msg and "\n" not in msg


def test_cli_refuses_bad_value_with_exit_2(tmp_path, capsys) -> None:
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as ex:
        main(["iac-compare", "--out", str(out), "--seeds", "1", "--set", "iac.epsilon=2"])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "iac.epsilon = 2" in err and "less than or equal to 1" in err
    assert not out.exists()


def test_cli_refuses_unknown_method(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as ex:
        main(["iac", "--method", "x", "--out", str(tmp_path / "o")])
    assert ex.value.code == 2
    assert "--method = 'x'" in capsys.readouterr().err
