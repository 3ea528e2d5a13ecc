from __future__ import annotations

import pytest

from latentim.cli import main
from latentim.config import ConfigError, LatentIMConfig, load_config, load_config_dict
from latentim.config.overrides import parse_overrides
from latentim.contract import BUILTIN_METHODS
from latentim.regions.formers import REGION_FORMERS, RandomFormer
from latentim.stages import load_config as resolve_config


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


# ------------------------------------------------------------- names of registered parts
def test_region_formers_and_grids_default_to_the_builtin_names() -> None:
    cfg = LatentIMConfig()
    assert cfg.representation.regions.methods == list(BUILTIN_METHODS)
    assert cfg.exploration.grids["fig8_2"].methods == list(BUILTIN_METHODS)
    assert "random" not in cfg.representation.regions.elbow_methods


def test_a_plugin_name_is_a_valid_config_value() -> None:
    # Whether it is registered is checked when the config is used, not when it is read.
    cfg = load_config_dict(
        {
            "representation": {"regions": {"methods": ["latent", "halves"]}},
            "exploration": {"grids": {"mine": {"methods": ["halves"], "strategies": ["ucb"]}}},
        }
    )
    assert cfg.representation.regions.methods == ["latent", "halves"]
    assert cfg.exploration.grids["mine"].strategies == ["ucb"]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"representation": {"regions": {"methods": []}}}, "representation.regions.methods = []"),
        (
            {"representation": {"regions": {"methods": ["latent", "latent"]}}},
            "representation.regions.methods = ['latent', 'latent']: Value error, 'latent' listed"
            " twice",
        ),
        (
            {"representation": {"regions": {"methods": ["latent", "my former"]}}},
            "'my former' is not a name (letters, digits and '_', from a letter)",
        ),
        (
            {"exploration": {"grids": {"g": {"strategies": ["ime", "9lives"]}}}},
            "exploration.grids.g.strategies = ['ime', '9lives']: Value error, '9lives' is not",
        ),
        (
            {"exploration": {"grids": {"g": {"methods": ["effect", "effect"]}}}},
            "exploration.grids.g.methods = ['effect', 'effect']: Value error, 'effect' listed",
        ),
        (
            {"representation": {"regions": {"elbow_methods": ["halves"]}}},
            "'halves': the elbow scans the spaces of the built-in formers only",
        ),
        (
            {"exploration": {"grids": {"g": {"epsilons": [0.5, 1.5]}}}},
            "exploration.grids.g.epsilons = [0.5, 1.5]: Value error, epsilon = 1.5 is outside",
        ),
    ],
)
def test_names_and_epsilons_are_still_checked(data: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config_dict(data)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_former_the_registry_lacks_is_refused_when_the_config_is_resolved(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    overrides = ["representation.regions.methods=[latent,halves]"]
    with pytest.raises(ConfigError) as err:
        resolve_config("demo", overrides)
    assert str(err.value) == (
        "demo + --set: representation.regions.methods ['halves'] unknown; choose from latent,"
        " effect, state, action, random, effect_position, effect_rotation (or load the plug-in"
        " that registers yours: --plugin MODULE, docs/plugins.md)"
    )
    monkeypatch.setitem(REGION_FORMERS, "halves", lambda n, ctx: RandomFormer(n, ctx.seed))
    assert resolve_config("demo", overrides).representation.regions.methods == ["latent", "halves"]


def test_fit_with_an_unknown_former_exits_2_before_reading_the_data(
    capsys, tmp_path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--data", "none.npz", "--out", "unused", "--set",
              "representation.regions.methods=[latent,halves]"])  # fmt: skip
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: thesis + --set: representation.regions.methods ['halves']")
    assert len(err.splitlines()) == 1 and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["exploration.grids.table8_2.region_counts=[2,9]"],
            "exploration.grids.table8_2.region_counts = [2, 9]: k = 9 is not fitted"
            " (representation.regions.region_counts + n_regions = [2, 3, 4, 5, 6, 7])",
        ),
        (
            ["representation.regions.region_counts=[2,3]", "representation.regions.n_regions=3"],
            "exploration.n_regions = 5: k = 5 is not fitted"
            " (representation.regions.region_counts + n_regions = [2, 3])",
        ),
    ],
)
def test_a_region_count_exploration_asks_for_must_be_fitted(
    overrides: list[str], message: str, capsys, tmp_path, monkeypatch
) -> None:
    with pytest.raises(ConfigError) as err:
        resolve_config("thesis", overrides)
    assert str(err.value) == f"thesis + --set: {message}"
    # at the command line: exit 2 before any stage starts, the one line on stderr
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--data", "none.npz", "--out", "unused", *(f"--set={o}" for o in overrides)])
    assert exc.value.code == 2
    assert capsys.readouterr().err.strip() == f"error: thesis + --set: {message}"
    assert list(tmp_path.iterdir()) == []
