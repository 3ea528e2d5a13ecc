"""The fit's models do not depend on the machine: same bytes for any thread setting and -j.

``representation.fit_threads`` (default 1) pins torch's and BLAS's threads in every fit
process, whatever ``OMP_NUM_THREADS`` says; ``-j`` only spreads the independent fits over
processes. Before it, torch's default threads (one per core) gave other labels than
``OMP_NUM_THREADS=1`` on the demo (67 of its 145 model hashes differed with 2 threads).

The fits run as subprocesses: the thread count is read from the environment when torch
starts, and tests/conftest.py sets ``OMP_NUM_THREADS=1`` for this process.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from tests.reference.fingerprint import models_fingerprint

from latentim.config import ConfigError, load_config_dict
from latentim.contract import AUTOENCODER_FILE, MANIFEST_FILE, VAE_FILE, VAE_SEEDS_DIR
from latentim.fit import fit_all, read_interactions
from latentim.fit.artifacts import read_config
from latentim.resume import fit_inputs
from representation.synthetic import make_interactions, small_config_dict

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
# The demo's fit with 2 autoencoder epochs instead of 60 (the threads decide the numbers
# from the first batch on): about 12 s a fit on 2 idle cores.
FIT = ["-c", "demo", "--set", "representation.autoencoder.epochs=2", "-q", "--no-figures"]


def _env(threads: str | None) -> dict[str, str]:
    """This environment with the thread variables set to ``threads``, or unset (None)."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    return env if threads is None else {**env, **dict.fromkeys(THREAD_VARS, threads)}


def _latentim(args: list[str], env: dict[str, str]) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "latentim", *args], capture_output=True, text=True, env=env
    )
    assert run.returncode == 0, run.stderr[-2000:]


def _fit(store: Path, out: Path, threads: str | None, n_jobs: int) -> Path:
    args = ["fit", *FIT, "--data", str(store), "--out", str(out), "-j", str(n_jobs)]
    _latentim(args, _env(threads))
    return out


def _digests(models: Path) -> dict[str, str]:
    """Every array, table and network weight of a models folder, as bytes."""
    out = models_fingerprint(models)
    for name in (AUTOENCODER_FILE, VAE_FILE):
        state = torch.load(models / name, weights_only=True)
        for key, value in state["weights"].items():
            out[f"{name}:{key}"] = hashlib.sha256(value.numpy().tobytes()).hexdigest()
        out[f"{name}:losses"] = json.dumps(state["losses"])
    return out


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo") / "data.zarr"
    _latentim(["collect", "-c", "demo", "--out", str(out), "-q", "-j", "2"], _env("1"))
    return out


@pytest.fixture(scope="module")
def reference(store: Path) -> Path:
    """The sequential, single-threaded fit (how the demo fingerprint was made)."""
    return _fit(store, store.parent / "one_thread", "1", 1)


def test_the_manifest_records_the_thread_setting(reference: Path) -> None:
    manifest = json.loads((reference / MANIFEST_FILE).read_text())
    assert manifest["fit_threads"] == 1


@pytest.mark.parametrize(
    ("threads", "n_jobs"),
    [("2", 1), (None, 1), (None, 2)],
    ids=["OMP_NUM_THREADS=2", "torch default threads", "torch default threads, -j 2"],
)
def test_the_models_are_the_same_bytes_for_any_threads_and_jobs(
    store: Path, reference: Path, tmp_path: Path, threads: str | None, n_jobs: int
) -> None:
    expected = _digests(reference)
    got = _digests(_fit(store, tmp_path / "models", threads, n_jobs))
    assert sorted(got) == sorted(expected)
    changed = [name for name in expected if got[name] != expected[name]]
    assert not changed, f"{len(changed)} of {len(expected)} differ: {', '.join(changed[:5])}"


def test_another_thread_setting_is_another_fit(store: Path, reference: Path) -> None:
    one = read_config(reference)
    rep = one.representation.model_copy(update={"fit_threads": 2})
    two = one.model_copy(update={"representation": rep})
    assert fit_inputs(one, store) != fit_inputs(two, store)  # not "current": fitted again
    with pytest.raises(ConfigError, match=r"fit_threads 1, this config has .*fit_threads = 2;"):
        fit_all(two, read_interactions(store), store.parent / "x", reuse_encoder=reference)


@pytest.mark.parametrize("value", [0, 1025, "two"])
def test_a_bad_thread_setting_is_one_line_naming_it(value: object) -> None:
    with pytest.raises(ConfigError) as err:
        load_config_dict({"representation": {"fit_threads": value}})
    assert f"representation.fit_threads = {value!r}:" in str(err.value)
    assert "\n" not in str(err.value)


def test_the_seed_study_is_the_same_bytes_on_two_processes(tmp_path: Path) -> None:
    data = make_interactions(n=240, seed=0)
    data = replace(data, flags=data.flags.copy())
    config = load_config_dict(small_config_dict())
    folders = {}
    for n_jobs in (1, 2):
        out = tmp_path / f"j{n_jobs}"
        fit_all(config, data, out, progress=False, figures=False, vae_seeds=3, n_jobs=n_jobs)
        folders[n_jobs] = out
    one, two = folders[1], folders[2]
    assert _digests(one) == _digests(two)
    for seed in range(3):
        sub = Path(VAE_SEEDS_DIR) / f"seed_{seed}"
        assert _digests(one / sub) == _digests(two / sub)
    study = [json.loads((f / "vae_seeds.json").read_text()) for f in (one, two)]
    assert study[0] == study[1]
