"""Bad input: one clear error each, naming the field and the value."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from latentim.cli import main
from latentim.config import ConfigError, load_config_dict
from latentim.errors import DataError
from latentim.exploration import native
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.inputs import load_inputs
from latentim.exploration.synthetic import write_synthetic_inputs


@pytest.mark.parametrize(
    ("section", "needle"),
    [
        ({"theta": 0}, "theta = 0"),
        ({"epsilon": 1.2}, "epsilon = 1.2"),
        ({"epsilon": -0.1}, "epsilon = -0.1"),
        ({"K": 100, "kappa": 16}, "K = 100 is not a multiple of kappa = 16"),
    ],
)
def test_config_refuses_bad_values(section: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config_dict({"exploration": section})
    message = str(err.value)
    assert "\n" not in message
    assert needle in message.replace("exploration.", "")


def test_run_spec_refuses_bad_values() -> None:
    with pytest.raises(ValueError, match="theta = 0"):
        RunSpec(0, "latent", "ime", 0.3, 5, seed=0, theta=0)
    with pytest.raises(ValueError, match=r"epsilon = 2.0"):
        RunSpec(0, "latent", "ime", 2.0, 5, seed=0)
    with pytest.raises(ValueError, match="K = 100 is not a multiple of kappa = 16"):
        RunSpec(0, "latent", "ime", 0.3, 5, seed=0, K=100)


def _data(labels: np.ndarray, n: int = 50) -> ExplorationData:
    rng = np.random.default_rng(0)
    return ExplorationData(
        rng.uniform(size=(n, 13)).astype(np.float32),
        rng.uniform(size=(n, 5)).astype(np.float32),
        np.zeros(5),
        np.ones(5),
        {"labels_latent_k3": labels},
    )


def test_region_without_points_is_an_error() -> None:
    data = _data(np.arange(50) % 2)  # K = 3 but nobody is in region 2
    with pytest.raises(DataError, match=r"labels_latent_k3: region\(s\) \[2\] have no points"):
        data.region_points("labels_latent_k3", 3)


def test_labels_of_wrong_length_are_an_error() -> None:
    data = _data(np.zeros(49, dtype=np.int64))
    with pytest.raises(DataError, match=r"labels_latent_k3 has shape \(49,\) but there are 50"):
        data.region_points("labels_latent_k3", 3)


def test_labels_out_of_range_and_missing_are_errors() -> None:
    with pytest.raises(DataError, match=r"labels in 0\.\.5, expected 0\.\.2"):
        _data(np.arange(50) % 6).region_points("labels_latent_k3", 3)
    with pytest.raises(DataError, match="no label array 'labels_effect_k3'"):
        _data(np.arange(50) % 3).region_points("labels_effect_k3", 3)


def test_nan_in_inputs_is_an_error() -> None:
    x = np.zeros((4, 13), np.float32)
    x[2, 3] = np.nan
    with pytest.raises(DataError, match="1 rows with NaN"):
        ExplorationData(x, np.zeros((4, 5), np.float32), np.zeros(5), np.ones(5))


def test_corrupted_or_missing_inputs_file(tmp_path: Path) -> None:
    bad = tmp_path / "exploration_inputs.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(DataError, match="cannot be read"):
        load_inputs(tmp_path)
    with pytest.raises(DataError, match="not found"):
        load_inputs(tmp_path / "nowhere")


def test_cli_reports_one_line_and_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    models = tmp_path / "models"
    write_synthetic_inputs(models / "exploration_inputs.npz", n=300, region_counts=[2])
    out = tmp_path / "exp"
    args = ["explore", "--inputs", str(models), "--out", str(out), "-q", "--runs", "1"]
    for extra, code, needle in [
        (["--set", "exploration.theta=0"], 2, "theta = 0"),
        (["--set", "exploration.epsilon=3"], 2, "epsilon = 3"),
        (["--epsilons", "0.5,1.5"], 2, "epsilon = 1.5 is outside [0, 1]"),
        (["--methods", "vae"], 2, "methods ['vae'] unknown"),
        (["--region-counts", "5"], 1, "exploration_inputs.npz: no label array 'labels_"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            main([*args, *extra])
        assert exit_info.value.code == code
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, err
    assert not (out / "runs.parquet").exists()


@pytest.fixture
def no_compiler(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    monkeypatch.setenv("LATENTIM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_compiler", lambda: None)
    native.forget_kernel()
    yield
    native.forget_kernel()  # later tests build the real kernel again


def test_cli_without_a_compiler_native_fails_and_auto_says_torch(
    tmp_path: Path, capsys: pytest.CaptureFixture, no_compiler: None
) -> None:
    models = tmp_path / "models"
    write_synthetic_inputs(models / "exploration_inputs.npz", n=300, region_counts=[5])
    args = ["explore", "--inputs", str(models), "-q", "--runs", "1", "--methods", "random"]
    args += ["--set", "exploration.steps=2", "--set", "exploration.probe_every=1"]
    native_only = ["--set", "exploration.engine_kernel=native"]
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(tmp_path / "a"), *native_only])
    assert exit_info.value.code == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no C compiler found" in err and "engine_kernel=torch" in err
    assert not (tmp_path / "a" / "runs.parquet").exists()
    with pytest.warns(RuntimeWarning, match="training with torch"), pytest.raises(SystemExit) as ok:
        main([*args, "--out", str(tmp_path / "b")])
    assert ok.value.code in (0, None)
    assert "training kernel: torch" in capsys.readouterr().err
    assert (tmp_path / "b" / "runs.parquet").exists()
