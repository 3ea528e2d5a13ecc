"""The predictability bound on synthetic data whose answer is known, and its command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from threadpoolctl import threadpool_limits

from latentim.cli import main
from latentim.data.predictability import CHANNELS, predictability_bound

N = 2000


def _world(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(S, A) [N, 13]; effect whose dx, dy, dz, cos are smooth in (S, A) and whose sin is
    noise independent of it; groups of two kinds."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(N, 13))
    effect = np.column_stack(
        [
            0.5 + 0.4 * np.sin(3 * x[:, 0]) * x[:, 8],
            x[:, 1] ** 2,
            0.5 * (x[:, 2] + x[:, 9]),
            rng.uniform(size=N),  # sin: pure noise
            0.5 + 0.5 * np.cos(2 * x[:, 3]),
        ]
    )
    groups = np.where(x[:, 12] > 0.5, "cup open", "sphere closed")
    return x, effect, groups


def _row(table: pd.DataFrame, channel: str, group: str = "all") -> pd.Series:
    rows = table[(table["group"] == group) & (table["channel"] == channel)]
    assert len(rows) == 1
    return rows.iloc[0]


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    x, effect, groups = _world()
    return predictability_bound(x, effect, groups, folds=5, seed=0)


def test_smooth_channels_are_predictable(table: pd.DataFrame) -> None:
    for channel in ("dx", "dy", "dz", "cos"):
        for group in ("all", "cup open", "sphere closed"):
            row = _row(table, channel, group)
            assert row["ratio"] < 0.1, (channel, group, row["ratio"])
            assert row["best"] == "model"


def test_noise_channel_is_at_its_variance(table: pd.DataFrame) -> None:
    row = _row(table, "sin")
    assert 0.9 < row["ratio"] < 1.1
    assert row["bound"] == pytest.approx(row["variance"], rel=0.1)


def test_table_shape_and_mean_row(table: pd.DataFrame) -> None:
    assert set(table["group"]) == {"all", "cup open", "sphere closed"}
    assert len(table) == 3 * (len(CHANNELS) + 1)
    assert _row(table, "dx")["n"] == N
    per_channel = table[(table["group"] == "all") & (table["channel"] != "mean")]
    assert _row(table, "mean")["bound"] == pytest.approx(per_channel["bound"].mean())
    assert (table["bound"] <= table["constant_mse"]).all()


def test_same_seed_same_bytes_under_any_thread_count() -> None:
    x, effect, groups = _world()
    x, effect, groups = x[:600], effect[:600], groups[:600]
    with threadpool_limits(limits=1):
        one = predictability_bound(x, effect, groups, folds=3, seed=4).to_csv(index=False)
    with threadpool_limits(limits=2):
        two = predictability_bound(x, effect, groups, folds=3, seed=4).to_csv(index=False)
    assert one == two
    other = predictability_bound(x, effect, groups, folds=3, seed=5).to_csv(index=False)
    assert other != one


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"folds": 1}, "folds = 1: must be in 2..50"),
        ({"effect": np.zeros((50, 4))}, r"effect: shape \(50, 4\), expected \[50, 5\]"),
        ({"groups": np.zeros(3)}, r"groups: shape \(3,\), expected \[50\]"),
    ],
)
def test_bad_input_is_one_line(kwargs: dict, needle: str) -> None:
    args = {"features": np.zeros((50, 13)), "effect": np.zeros((50, 5)), **kwargs}
    with pytest.raises(ValueError, match=needle):
        predictability_bound(**args)


def _exit_code(args: list[str]) -> int | str | None:
    """``latentim ARGS``'s exit code (main always exits, 0 included)."""
    with pytest.raises(SystemExit) as exit_:
        main(args)
    return exit_.value.code


def _models(folder: Path, n: int = 300) -> Path:
    """A models folder with the npz arrays `latentim fit` writes (those this command reads)."""
    x, effect, _ = _world()
    folder.mkdir()
    np.savez(
        folder / "exploration_inputs.npz",
        state=x[:n, :8].astype(np.float32),
        action=x[:n, 8:].astype(np.float32),
        effect=effect[:n].astype(np.float32),
        effect_min=np.zeros(5),
        effect_max=np.ones(5),
        object_type=(np.arange(n) % 3).astype(np.int8),
        aperture=(np.arange(n) // 3 % 3).astype(np.int8),
    )
    return folder


def test_command_writes_the_csv_and_keeps_a_foreign_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    models = _models(tmp_path / "models")
    out = tmp_path / "bound.csv"
    args = ["data", "predictability", str(models), "--folds", "3", "-o", str(out)]
    assert _exit_code(args) == 0
    table = pd.read_csv(out)
    assert len(table) == (1 + 9) * (len(CHANNELS) + 1)  # all + 3 objects x 3 apertures
    assert "cup closed" in set(table["group"])
    first = out.read_bytes()
    assert _exit_code(args) == 0  # its own file: replaced, by the same bytes
    assert out.read_bytes() == first

    foreign = tmp_path / "mine.csv"
    foreign.write_text("keep me\n")
    capsys.readouterr()
    assert _exit_code([*args[:-1], str(foreign)]) == 2
    assert foreign.read_text() == "keep me\n"
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "mine.csv" in err and "was not written by" in err


def test_command_names_a_folder_without_inputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _exit_code(["data", "predictability", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "exploration_inputs.npz" in err and "not found" in err


def test_command_seeds_from_the_models_config(tmp_path: Path) -> None:
    models = _models(tmp_path / "models", n=150)
    (models / "config.yaml").write_text("seed: 7\n")
    base = ["data", "predictability", str(models), "--folds", "2", "-q"]
    assert _exit_code([*base, "-o", str(tmp_path / "a.csv")]) == 0
    assert _exit_code([*base, "--seed", "7", "-o", str(tmp_path / "b.csv")]) == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
