"""Every config field and every numeric CLI option refuses a bad value with one line and exit 2.

The fields are found by walking the pydantic models, the options by walking the command
tree, so a field or option added later is covered without editing this file.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import annotated_types as at
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from latentim.cli import NUMERIC_OPTIONS, build_command, numeric_options
from latentim.config import ConfigError, LatentIMConfig, load_config_dict
from latentim.config.overrides import merge as _merge
from latentim.config.overrides import parse_overrides
from latentim.stages import load_config as resolve_config

from .conftest import LATENTIM, REPO, run_cli, yaml_value

SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


# ----------------------------------------------------------------------------- the fields


@dataclass(frozen=True)
class Leaf:
    path: str  # dotted, as --set takes it
    kind: str  # float, int, bool, str, literal, list
    item: str | None  # the kind of a list's items
    optional: bool
    low: float | None
    low_open: bool
    high: float | None
    high_open: bool
    choices: tuple[Any, ...] = ()


def _strip_optional(tp: Any) -> tuple[Any, bool]:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return (args[0] if len(args) == 1 else tp), True
    return tp, False


def _kind(tp: Any) -> tuple[str, tuple[Any, ...]]:
    if typing.get_origin(tp) is Literal:
        return "literal", typing.get_args(tp)
    return {float: "float", int: "int", bool: "bool", str: "str"}.get(tp, "other"), ()


def _bounds(info: FieldInfo) -> tuple[float | None, bool, float | None, bool]:
    low = high = None
    low_open = high_open = False
    for m in info.metadata:
        if isinstance(m, at.Ge):
            low = m.ge
        elif isinstance(m, at.Gt):
            low, low_open = m.gt, True
        elif isinstance(m, at.Le):
            high = m.le
        elif isinstance(m, at.Lt):
            high, high_open = m.lt, True
    return low, low_open, high, high_open


def _leaves(model: type[BaseModel], prefix: str = "") -> list[Leaf]:
    out: list[Leaf] = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        tp, optional = _strip_optional(info.annotation)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            out.extend(_leaves(tp, path + "."))
            continue
        origin = typing.get_origin(tp)
        if origin is dict:
            value_type = typing.get_args(tp)[1]
            out.extend(_leaves(value_type, f"{path}.fig8_2."))
            continue
        low, low_open, high, high_open = _bounds(info)
        if origin is list:
            item_kind, choices = _kind(typing.get_args(tp)[0])
            out.append(Leaf(path, "list", item_kind, optional, None, False, None, False, choices))
            continue
        kind, choices = _kind(tp)
        assert kind != "other", f"{path}: a field type this test does not know: {tp}"
        out.append(Leaf(path, kind, None, optional, low, low_open, high, high_open, choices))
    return out


LEAVES = _leaves(LatentIMConfig)


def test_the_walk_finds_every_section() -> None:
    sections = {leaf.path.split(".")[0] for leaf in LEAVES}
    assert sections == {"seed", "iac", "tabletop", "representation", "exploration", "report"}
    paths = {leaf.path for leaf in LEAVES}
    assert "tabletop.object_model.friction" in paths
    assert "exploration.grids.fig8_2.epsilons" in paths
    assert "tabletop.object_model.cylinder_radius.low" in paths
    assert len(LEAVES) > 120


def _outside(leaf: Leaf) -> list[Any]:
    """Values just outside the field's declared range."""
    values: list[Any] = []
    if leaf.low is not None:
        if leaf.kind == "int":
            values.append(int(leaf.low) if leaf.low_open else int(leaf.low) - 1)
        else:
            values.append(leaf.low if leaf.low_open else math.nextafter(leaf.low, -math.inf))
        values.append(-1e300 if leaf.kind == "float" else -(10**30))
    if leaf.high is not None:
        if leaf.kind == "int":
            values.append(int(leaf.high) if leaf.high_open else int(leaf.high) + 1)
        else:
            values.append(leaf.high if leaf.high_open else math.nextafter(leaf.high, math.inf))
        values.append(1e300 if leaf.kind == "float" else 10**30)
    return values


def _bad_values(leaf: Leaf) -> list[tuple[str, Any]]:
    """(why, value) pairs that every field of this kind must refuse."""
    nonfinite = [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf)]
    mapping = ("a mapping", {"a": 1})
    if leaf.kind == "float":
        return [*nonfinite, ("a bool", True), ("a string", "abc"), ("a list", [1.0]), mapping] + [
            ("out of range", v) for v in _outside(leaf)
        ]
    if leaf.kind == "int":
        bad = [("a bool", True), ("a fraction", 1.5), ("a string", "7"), ("a list", [1])]
        return [*bad, *nonfinite[:2], mapping] + [("out of range", v) for v in _outside(leaf)]
    if leaf.kind == "bool":
        return [("an int", 3), ("a string", "abc"), ("a float", 0.5), ("a list", [True]), mapping]
    if leaf.kind in ("str", "literal"):
        bad = [("an int", 3), ("a bool", True), ("a list", ["x"]), mapping]
        return bad + ([("not a choice", "bogus-choice")] if leaf.kind == "literal" else [])
    # lists
    bad = [("a scalar", 3), ("a string", "abc"), mapping]
    if leaf.item == "float":
        bad += [("a NaN item", [math.nan]), ("an inf item", [math.inf]), ("a bool item", [True])]
    elif leaf.item == "int":
        bad += [("a bool item", [True]), ("a fraction item", [1.5]), ("a string item", ["2"])]
    elif leaf.item == "literal":
        bad += [("an unknown item", ["bogus-choice"]), ("an int item", [3])]
    elif leaf.item == "str":
        bad += [("an int item", [3])]
    return bad


def _names_field(line: str, path: str) -> bool:
    """The error names the field: its dotted path (list items add `.0`), or its section
    and its own name (a rule between fields, e.g. K and kappa)."""
    parent, _, name = path.rpartition(".")
    return path in line or (name in line and (not parent or parent in line))


DEMO = resolve_config("demo").model_dump()


@pytest.mark.parametrize("leaf", LEAVES, ids=[leaf.path for leaf in LEAVES])
def test_every_field_refuses_a_bad_value(leaf: Leaf) -> None:
    accepted = []
    for why, value in _bad_values(leaf):
        pair = f"{leaf.path}={yaml_value(value)}"
        try:  # what resolve_config does after reading the file
            load_config_dict(_merge(DEMO, parse_overrides([pair])), source="demo + --set")
        except ConfigError as err:
            message = str(err)
            assert "\n" not in message
            assert _names_field(message, leaf.path), message
        else:
            accepted.append(f"{why}: {value!r}")
    assert not accepted, f"{leaf.path} accepted {accepted}"


def _leaf_value(leaf: Leaf) -> st.SearchStrategy[Any]:
    floats = st.floats(allow_nan=True, allow_infinity=True)
    ints = st.integers(min_value=-(10**25), max_value=10**25)
    scalar = st.one_of(floats, ints, st.booleans(), st.text(max_size=8), st.none())
    return st.one_of(scalar, st.lists(scalar, max_size=3))


def _declared_ok(leaf: Leaf, value: Any) -> bool | None:
    """False when the value breaks the field's declared type or range; None: unknown."""
    if value is None:
        return None if leaf.optional else False
    if leaf.kind == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if not math.isfinite(value):
            return False
    elif leaf.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            return False
    elif leaf.kind == "bool":
        return isinstance(value, bool) or None
    else:
        return None
    for bound, is_open, below in (
        (leaf.low, leaf.low_open, True),
        (leaf.high, leaf.high_open, False),
    ):
        if bound is None:
            continue
        outside = (
            (value <= bound if is_open else value < bound)
            if below
            else (value >= bound if is_open else value > bound)
        )
        if outside:
            return False
    return None


@SETTINGS
@given(leaf=st.sampled_from(LEAVES), data=st.data())
def test_any_value_through_the_cli_is_taken_or_refused_in_one_line(
    leaf: Leaf, data: st.DataObject
) -> None:
    value = data.draw(_leaf_value(leaf))
    result = run_cli(["config", "show", "demo", "--set", f"{leaf.path}={yaml_value(value)}"])
    assert result.exception is None, repr(result.exception)
    assert result.code in (0, 2), result.err
    if result.code == 2:
        line = result.one_error_line()
        assert _names_field(line, leaf.path) or "--set" in line, line
    elif _declared_ok(leaf, value) is False:
        pytest.fail(f"{leaf.path} = {value!r} was accepted:\n{result.out[:300]}")
    else:  # accepted: the printed config holds it
        node: Any = yaml.safe_load(result.out)
        for part in leaf.path.split("."):
            node = node[part]
        assert node == value or (isinstance(value, int | float) and float(node) == value)


def test_a_config_file_with_a_bad_value_is_refused_naming_file_and_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("tabletop:\n  object_model:\n    friction: .inf\n")
    result = run_cli(["config", "show", str(bad)])
    assert result.code == 2
    line = result.one_error_line()
    assert str(bad) in line and "tabletop.object_model.friction" in line


def test_seed_true_is_refused_not_coerced_to_one() -> None:
    result = run_cli(["config", "show", "demo", "--set", "seed=true"])
    assert result.code == 2 and "seed = True" in result.one_error_line()


@pytest.mark.parametrize(
    "pair", ["seed=[unclosed", "seed={a: ", "seed=: :", "=3", "seed", "a..b=1", "x=\t@"]
)
def test_set_values_that_do_not_parse_are_one_line(pair: str) -> None:
    result = run_cli(["config", "show", "demo", "--set", pair])
    assert result.code == 2
    assert "--set" in result.one_error_line()


# ----------------------------------------------------------------------------- CLI options

OPTIONS = numeric_options(build_command())


def test_every_numeric_option_has_a_rule() -> None:
    flags = {o.flag for o in OPTIONS}
    assert {"--yaw", "--lift-threshold", "--kruskal-from", "--index", "--n-jobs"} <= flags
    unknown = sorted(f for f in flags if f not in NUMERIC_OPTIONS)
    assert not unknown, f"add a range for {unknown} to latentim.cli.NUMERIC_OPTIONS"


def _command_args(option: Any, value: str, tmp: Path) -> list[str]:
    """The command, dummies for its required parameters, and the option under test."""
    words = option.command.split()[1:]
    command = build_command()
    for w in words:
        command = command.commands[w]
    args = list(words)
    for param in command.params:
        if param.required and param.name != option.param:
            # a flag of listed choices (metavar "[pe|v]") takes its first choice
            metavar = str(getattr(param, "metavar", None) or "")
            listed = metavar.startswith("[") and "|" in metavar
            first = metavar.strip("[]").split("|")[0]
            dummy = first if listed else str(tmp / f"dummy-{param.name}.png")
            args += [dummy] if not param.opts[0].startswith("-") else [param.opts[0], dummy]
    return [*args, option.flag, value]


def _bad_option_values(opt: Any) -> list[str]:
    bad = ["abc", "", "1e400" if opt.kind is float else "1.5", "nan", "inf", "-inf"]
    if opt.low is not None:
        bad.append(str(opt.low if opt.low_open else (opt.low - (1 if opt.kind is int else 1e-6))))
        bad.append("-" + "9" * 25)
    if opt.high is not None:
        bad.append(str(opt.high + 1 if opt.kind is int else opt.high * 1.000001 + 1e-9))
        bad.append("9" * 25)
    return bad


OPTION_CASES = [(o, v) for o in OPTIONS for v in _bad_option_values(o)]


@pytest.mark.parametrize(
    ("option", "value"), OPTION_CASES, ids=[f"{o.command[9:]}{o.flag}={v}" for o, v in OPTION_CASES]
)
def test_every_numeric_option_refuses_a_bad_value(option: Any, value: str, tmp_path: Path) -> None:
    result = run_cli(_command_args(option, value, tmp_path))
    assert result.code == 2, result.err
    line = result.one_error_line()
    assert option.flag in line or f"'{option.param}'" in line, line
    assert not any(tmp_path.iterdir()), "a refused command wrote a file"


@SETTINGS
@given(
    option=st.sampled_from(OPTIONS),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not math.isfinite(v)),
        st.integers(min_value=10**7, max_value=10**30),
        st.integers(min_value=-(10**30), max_value=-1025),
        st.text(alphabet="abcxyz,;:[]{}", min_size=1, max_size=6),
    ),
)
def test_a_numeric_option_outside_its_rule_is_one_line(option: Any, value: Any) -> None:
    from latentim.cli import _check_number

    text = repr(value) if isinstance(value, float) else str(value)
    try:
        number = option.kind(float(text)) if option.kind is float else int(text)
        _check_number(option, number)
        in_rule = True
    except (ValueError, OverflowError, ConfigError):
        in_rule = False
    if in_rule:  # e.g. a huge --yaw: the option's rule is only "finite"
        return
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / "latentim-no-such-dir"
    result = run_cli(_command_args(option, text, tmp))
    assert result.code == 2
    result.one_error_line()


@SETTINGS
@given(option=st.sampled_from(OPTIONS), fraction=st.floats(0, 1))
def test_a_value_inside_the_rule_passes_the_check(option: Any, fraction: float) -> None:
    from latentim.cli import _check_number

    low = -1e6 if option.low is None else option.low
    high = 1e6 if option.high is None else min(option.high, low + 1e6)
    value = low + fraction * (high - low)
    if option.kind is int:
        value = min(max(round(value), math.ceil(low)), math.floor(high))
    if option.low_open and value <= option.low:
        return
    _check_number(option, value)


def test_kruskal_from_after_kruskal_to_is_refused(tmp_path: Path) -> None:
    result = run_cli(
        ["report", str(tmp_path), "--out", str(tmp_path / "r"), "--kruskal-from", "50",
         "--kruskal-to", "10"]
    )  # fmt: skip
    assert result.code == 2
    assert "kruskal" in result.one_error_line()


# ----------------------------------------------------------------------------- MuJoCo


def test_show_with_a_nan_yaw_is_refused_not_a_segfault(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    for value in ("nan", "inf", "-inf"):
        r = subprocess.run(
            [*LATENTIM, "show", "-c", "demo", "--out", str(tmp_path / "x.png"), "--yaw", value],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            env=env,
            timeout=120,
        )
        assert r.returncode == 2, (r.returncode, r.stderr)
        assert r.stderr.strip().splitlines() == [f"error: --yaw = {value}: must be a finite number"]
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_mujoco_warnings_are_one_line_and_no_log_file(tmp_path: Path) -> None:
    """A world that goes unstable: one warning line, no MUJOCO_LOG.TXT, no raw prints."""
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    unstable = [
        "--set", "tabletop.timestep=0.01",
        "--set", "tabletop.object_model.density=1",
        "--set", "tabletop.object_model.friction=10",
        "--set", "tabletop.object_model.cylinder_radius={low: 0.001, high: 0.002}",
        "--set", "tabletop.object_model.cylinder_height={low: 0.08, high: 0.24}",
        "--set", "tabletop.object_model.sphere_radius={low: 0.001, high: 0.002}",
        "--set", "tabletop.collection.n_per_combination=1",
        "--set", "tabletop.collection.chunk_size=9",
    ]  # fmt: skip
    r = subprocess.run(
        [*LATENTIM, "collect", "-c", "demo", "--out", "s.zarr", "-q", "-j", "1", *unstable],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "WARNING" not in r.stdout and "WARNING" not in r.stderr
    warning_lines = [ln for ln in r.stderr.splitlines() if ln.startswith("warning: MuJoCo")]
    assert len(warning_lines) == 1, r.stderr
    # the store, its lock and its log (beside it: Zarr warns of foreign files inside)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".latentim-locks", "s.log", "s.zarr"]


def test_a_store_whose_every_interaction_is_flagged_is_not_ok(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import numpy as np

    from latentim.config import load_config_dict
    from latentim.data import collect as collect_mod
    from latentim.data.check import check_store

    original = collect_mod.run_chunk

    def all_unstable(job: Any) -> Any:
        import dataclasses

        chunk = original(job)
        rows = dataclasses.replace(chunk.rows, flags=np.full_like(chunk.rows.flags, 4))
        return dataclasses.replace(chunk, rows=rows)

    monkeypatch.setattr(collect_mod, "run_chunk", all_unstable)
    cfg = load_config_dict({"tabletop": {"collection": {"n_per_combination": 1, "chunk_size": 9}}})
    collect_mod.collect(cfg, tmp_path / "s.zarr", n_jobs=1, progress=False)
    report = check_store(tmp_path / "s.zarr")
    assert any("all 9 interactions are flagged" in p for p in report.problems)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
