"""A user's own region former and strategy, in their own package, through the command line.

The package is tests/plugin_example/latentim_halves, the example of docs/plugins.md (the
first test checks they are the same text). It registers the region former "halves"
(equal-size regions along the effect's dz) and the strategy "greedy_lp" (the region of
highest LP, no random steps); ``latentim fit``, ``explore -j 2`` (loky workers), explore
on a Dask cluster and ``latentim report`` must use them. Loading: ``--plugin MODULE`` and
the ``latentim.plugins`` entry points; a bad plug-in is one line and exit 2.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import shlex
import sys
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from latentim import plugins
from latentim.cli import main
from latentim.exploration import selection
from latentim.parallel import connect, parallel_map
from latentim.regions import formers

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = Path(__file__).resolve().parent / "plugin_example"
PACKAGE = EXAMPLE / "latentim_halves" / "__init__.py"
DOCS = REPO / "docs" / "plugins.md"
PLUGIN = ["--plugin", "latentim_halves"]

# The models and the loop of a few seconds (cf. tests/robustness/conftest.py TINY).
CONFIG = {
    "representation": {
        "autoencoder": {"channels": [4, 8], "strides": [2, 2], "epochs": 1, "batch_size": 32},
        "vae": {"epochs": 2, "train_fraction": 0.5, "batch_size": 50},
        "regions": {
            "methods": ["latent", "halves"],
            "region_counts": [2],
            "n_regions": 2,
            "elbow_max": 3,
            "elbow_methods": ["latent"],
            "n_init": 1,
        },
    },
    "exploration": {
        "hidden_units": 16,
        "K": 16,
        "kappa": 4,
        "steps": 10,
        "n_regions": 2,
        "probe_every": 5,
        "shard_runs": 2,
        # a grid of the k fitted above (the thesis's table8_2 asks for 2..7, refused here)
        "grids": {"fig8_2": {"methods": ["latent", "halves"]}},
    },
}
EXPLORE = ["--methods", "halves,latent", "--strategies", "greedy_lp,ime", "--runs", "2"]


@dataclass
class Outcome:
    code: int
    out: str
    err: str

    def error_line(self) -> str:
        lines = [ln for ln in self.err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), self.err
        return lines[0]


def cli(args: list[str]) -> Outcome:
    """``latentim ARGS`` in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else int(e.code is not None)
    return Outcome(code, out.getvalue(), err.getvalue())


# The plug-in modules these tests import; forgotten again afterwards.
PLUGIN_MODULES = ("latentim_halves", "broken_plugin", "coin_parts", "probe_parts", "probe_job")


def _restore_registries() -> Iterator[None]:
    """Leave the registries, the loaded plug-ins and the imported modules as they were."""
    saved = [(d, dict(d)) for d in (formers.REGION_FORMERS, selection.STRATEGIES)]
    loaded = dict(plugins._loaded)
    try:
        yield
    finally:
        for registry, before in saved:
            registry.clear()
            registry.update(before)
        plugins._loaded.clear()
        plugins._loaded.update(loaded)
        for name in PLUGIN_MODULES:
            sys.modules.pop(name, None)


def _fresh_local_workers() -> None:
    """The next loky workers start from now on, with this sys.path (as in a new process)."""
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)


@pytest.fixture(scope="module")
def example_on_path() -> Iterator[None]:
    """The example package importable, as once installed; everything undone afterwards."""
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(EXAMPLE))
        _fresh_local_workers()
        yield from _restore_registries()
        _fresh_local_workers()


@pytest.fixture
def clean_registries() -> Iterator[None]:
    yield from _restore_registries()


def _interactions(path: Path, n: int = 120) -> Path:
    """A data set of ``n`` made-up interactions (32x32 depth): enough to fit and explore."""
    rng = np.random.default_rng(0)
    aperture = np.arange(n) // 3 % 3
    action = np.zeros((n, 5), dtype=np.float32)
    action[:, 0] = rng.uniform(0.26, 0.31, n)
    action[:, 1] = rng.uniform(0, 2 * np.pi, n)
    action[np.arange(n), 2 + aperture] = 1.0
    np.savez(
        path,
        depth=rng.uniform(0.8, 1.0, (n, 32, 32)).astype(np.float32),
        object_type=(np.arange(n) % 3).astype(np.int8),
        object_params=rng.uniform(size=(n, 2)).astype(np.float32),
        action=action,
        effect=rng.normal(0, 0.1, (n, 5)).astype(np.float32),
        flags=np.zeros(n, dtype=np.uint8),
        index=np.arange(n, dtype=np.int64),
    )
    return path


@dataclass(frozen=True)
class Folders:
    config: Path
    models: Path
    experiment: Path


@pytest.fixture(scope="module")
def fitted(example_on_path: None, tmp_path_factory: pytest.TempPathFactory) -> Folders:
    root = tmp_path_factory.mktemp("plugin")
    config = root / "config.yaml"
    config.write_text(yaml.safe_dump(CONFIG))
    data = _interactions(root / "data.npz")
    folders = Folders(config, root / "models", root / "exp")
    args = ["fit", "-c", config, "--data", data, "--out", folders.models, "--no-figures", "-q"]
    result = cli([*args, *PLUGIN])
    assert result.code == 0, result.err
    return folders


@pytest.fixture(scope="module")
def explored(fitted: Folders) -> Folders:
    args = ["explore", "-c", fitted.config, "--inputs", fitted.models, "--out", fitted.experiment]
    result = cli([*args, *EXPLORE, "-j", "2", "-q", *PLUGIN])
    assert result.code == 0, result.err
    return fitted


def _code_blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", DOCS.read_text(), re.S)


# ----------------------------------------------------------------------------- the docs


def test_the_docs_example_is_the_package_these_tests_run() -> None:
    assert PACKAGE.read_text() in _code_blocks("python")


def test_the_docs_entry_point_names_the_example_module() -> None:
    (block,) = [b for b in _code_blocks("toml") if plugins.ENTRY_POINT_GROUP in b]
    points = tomllib.loads(block)["project"]["entry-points"][plugins.ENTRY_POINT_GROUP]
    assert list(points.values()) == ["latentim_halves"]


def test_the_docs_errors_are_what_latentim_says(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(formers.REGION_FORMERS, "halves", raising=False)  # not loaded
    pairs = re.findall(r"^\$ latentim (.*)\n(error: .*)$", DOCS.read_text(), re.M)
    assert len(pairs) == 2
    for command, error in pairs:
        result = cli(shlex.split(command))
        assert result.code == 2 and result.error_line() == error
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- the stages


def test_fit_forms_the_plugin_regions(fitted: Folders) -> None:
    with np.load(fitted.models / "exploration_inputs.npz") as inputs:
        labels, dz = inputs["labels_halves_k2"], inputs["effect"][:, 2]
    # Two halves of the scaled dz, cut at its median: what EffectHalves does.
    np.testing.assert_array_equal(labels, (dz > np.median(dz)).astype(np.int64))
    regions = pd.read_parquet(fitted.models / "regions.parquet")
    assert regions.loc[regions["method"] == "halves", "n_points"].tolist() == [60, 60]
    manifest = json.loads((fitted.models / "manifest.json").read_text())
    assert "halves" in manifest["methods"]


def test_a_models_folder_with_plugin_regions_loads_back(fitted: Folders) -> None:
    from latentim.fit import load_fitted

    models = load_fitted(fitted.models)
    with np.load(fitted.models / "exploration_inputs.npz") as inputs:
        stored = inputs["labels_halves_k2"]
    again = models.formers[("halves", 2)].predict(models.stored_spaces())
    np.testing.assert_array_equal(again, stored)


def test_explore_on_two_processes_runs_the_plugin_strategy(explored: Folders) -> None:
    exp = explored.experiment
    runs = pd.read_parquet(exp / "runs.parquet")
    cells = set(zip(runs["method"], runs["strategy"], strict=True))
    assert cells == {(m, s) for m in ("halves", "latent") for s in ("greedy_lp", "ime")}
    steps = pd.read_parquet(exp / "steps.parquet")
    steps = steps[(steps["phase"] == "explore") & steps["run_id"].isin(runs["run_id"])]
    greedy_ids = runs.loc[runs["strategy"] == "greedy_lp", "run_id"]
    for _, step in steps[steps["run_id"].isin(greedy_ids)].groupby(["run_id", "step"]):
        lp = step["lp"].fillna(np.inf).to_numpy()  # an undefined LP is tried first
        assert lp[step["chosen"].to_numpy()][0] == lp.max()
    assert yaml.safe_load((exp / "experiment.yaml").read_text())["plugins"] == ["latentim_halves"]
    regions = pd.read_parquet(exp / "regions.parquet")
    assert set(regions["method"]) == {"halves", "latent"}


def test_report_shows_the_plugin_regions_and_strategy(explored: Folders, tmp_path: Path) -> None:
    result = cli(["report", explored.experiment, "--out", tmp_path / "report", "-q", *PLUGIN])
    assert result.code == 0, result.err
    table = pd.read_csv(tmp_path / "report" / "tables" / "custom_last_step.csv")
    assert {"halves", "latent"} == set(table["method"])
    assert {"greedy_lp", "ime"} == set(table["strategy"])
    purity = pd.read_csv(tmp_path / "report" / "tables" / "region_purity.csv")
    assert "halves" in set(purity["method"])
    html = (tmp_path / "report" / "index.html").read_text()
    assert "halves" in html and "greedy_lp" in html


def test_explore_on_a_dask_cluster_gives_the_local_records(
    explored: Folders, tmp_path: Path
) -> None:
    distributed = pytest.importorskip("distributed")
    # Worker processes of their own: they import the plug-in by its module name.
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=":0",
    ) as cluster:
        args = ["explore", "-c", explored.config, "--inputs", explored.models]
        args += ["--out", tmp_path / "exp", *EXPLORE, "-q", *PLUGIN]
        result = cli([*args, "--backend", "dask", "--scheduler", cluster.scheduler_address])
        assert result.code == 0, result.err
        with distributed.Client(cluster.scheduler_address) as client:
            imported = client.run(lambda: "latentim_halves" in sys.modules)
    assert list(imported.values()) == [True]
    for table in ("runs", "steps", "probes"):
        local = pd.read_parquet(explored.experiment / f"{table}.parquet")
        remote = pd.read_parquet(tmp_path / "exp" / f"{table}.parquet")
        pd.testing.assert_frame_equal(local.drop(columns="kernel", errors="ignore"),
                                      remote.drop(columns="kernel", errors="ignore"))  # fmt: skip


def test_names_the_registries_lack_are_one_line_naming_the_field(fitted: Folders) -> None:
    args = ["fit", "-c", fitted.config, "--data", "unused.npz", "--out", "unused", *PLUGIN]
    result = cli([*args, "--set", "representation.regions.methods=[latent,halfs]"])
    assert result.code == 2
    line = result.error_line()
    assert "representation.regions.methods ['halfs'] unknown; choose from latent," in line
    assert "halves" in line and "--plugin MODULE" in line  # the plug-in's are available
    args = ["explore", "-c", fitted.config, "--inputs", fitted.models, "--out", "unused"]
    result = cli([*args, "--methods", "halves", "--strategies", "greedy", *PLUGIN])
    assert result.code == 2
    assert (
        "strategies ['greedy'] unknown; choose from ime, fc, sgs, random, exp3, exp3s, "
        "alp_greedy, alp_prop, greedy_lp" in result.error_line()
    )
    assert not Path("unused").exists()


# ----------------------------------------------------------------------------- loading


@pytest.mark.parametrize(
    ("module", "why"),
    [
        ("no_such_plugin", "no module of that name on the Python path"),
        ("bad name", "not a module name"),
        ("broken_plugin", "importing it failed: ZeroDivisionError: division by zero"),
    ],
)
def test_a_bad_plugin_is_one_line_and_exit_2(
    module: str, why: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, clean_registries: None
) -> None:
    (tmp_path / "broken_plugin.py").write_text("1 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "out"
    for args in (
        ["fit", "--data", tmp_path / "none.npz", "--out", out],
        ["explore", "--inputs", tmp_path, "--out", out],
        ["report", tmp_path, "--out", out],
        ["demo", "--out", out],
        ["config", "show", "demo"],
    ):
        result = cli([*args, "--plugin", module])
        assert result.code == 2, (args, result.err)
        assert result.error_line().startswith(f"error: --plugin {module!r}: {why}")
    assert not out.exists()


def test_an_installed_entry_point_is_loaded_without_a_flag(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, clean_registries: None
) -> None:
    # A distribution installed into tmp_path: its module and its .dist-info.
    (tmp_path / "coin_parts.py").write_text(
        "from latentim.regions import RandomFormer, register_former\n"
        "register_former('coin', lambda n_regions, ctx: RandomFormer(n_regions, ctx.seed))\n"
    )
    dist = tmp_path / "coin_parts-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: coin-parts\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{plugins.ENTRY_POINT_GROUP}]\ncoin = coin_parts\n")
    args = ["config", "show", "demo", "--set", "representation.regions.methods=[latent,coin]"]
    assert "['coin'] unknown" in cli(args).error_line()  # no plug-in registers it
    monkeypatch.syspath_prepend(str(tmp_path))
    result = cli(args)
    assert result.code == 0, result.err
    assert yaml.safe_load(result.out)["representation"]["regions"]["methods"] == ["latent", "coin"]
    assert "coin_parts" in plugins.loaded_plugins()
    (dist / "entry_points.txt").write_text(
        f"[{plugins.ENTRY_POINT_GROUP}]\ncoin = coin_parts:register\n"
    )
    line = cli(args).error_line()
    assert "entry point coin = 'coin_parts:register' of coin-parts: names an object" in line


def test_worker_processes_import_the_loaded_plugins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, clean_registries: None
) -> None:
    # The job does not refer to the plug-in: only the worker's own import of it can load it.
    (tmp_path / "probe_parts.py").write_text("")
    (tmp_path / "probe_job.py").write_text(
        "import sys\n\ndef imported(name):\n    return name in sys.modules\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import probe_job  # type: ignore[import-not-found]

    plugins._loaded.clear()  # none but the probe's (clean_registries puts them back)
    _fresh_local_workers()
    try:
        assert parallel_map(probe_job.imported, ["probe_parts"] * 4, n_jobs=2) == [False] * 4
        plugins.load_plugins(["probe_parts"])
        assert parallel_map(probe_job.imported, ["probe_parts"] * 4, n_jobs=2) == [True] * 4
    finally:
        _fresh_local_workers()
        sys.modules.pop("probe_job", None)


def test_a_dask_worker_that_cannot_import_a_plugin_is_refused_on_connect(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    distributed = pytest.importorskip("distributed")
    from latentim.config import ConfigError

    # In this process the module was loaded; on the worker it is not there.
    monkeypatch.setitem(plugins._loaded, "only_on_the_client", None)
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    with cluster, pytest.raises(ConfigError) as err:
        connect(cluster.scheduler_address)
    message = str(err.value)
    assert "plug-in 'only_on_the_client': no module of that name" in message
    assert "\n" not in message
