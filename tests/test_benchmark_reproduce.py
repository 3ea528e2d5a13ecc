"""``python -m benchmarks reproduce`` (benchmarks/bench_reproduce.py): the scaled configs,
the extrapolation arithmetic, the CPU accounting, the FLOPs read from run records, the
one-line errors of bad options, and a real run of the demo's collection."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # the benchmarks live in the clone, not in the package
    sys.path.insert(0, str(ROOT))

from benchmarks import bench_reproduce as br  # noqa: E402


@pytest.fixture(scope="module")
def quarter() -> br.Scaled:
    return br.scaled_config("quarter")


def test_quarter_is_the_thesis_at_a_quarter_of_its_sizes(quarter: br.Scaled) -> None:
    cfg, thesis = quarter.config, quarter.thesis
    assert thesis.tabletop.collection.n_per_combination == 5184
    assert cfg.tabletop.collection.n_per_combination == 5184 // 4
    assert cfg.iac.n_seeds == thesis.iac.n_seeds // 4 == 5
    for grid in ("fig8_2", "table8_1", "table8_2", "strategies"):
        assert cfg.exploration.grids[grid].runs == br.quarter(thesis.exploration.grids[grid].runs)
    assert cfg.exploration.grids["fig8_2"].runs == 10
    assert cfg.exploration.grids["table8_1"].runs == 8  # 30 / 4 = 7.5, rounded half up
    # what a run costs stays the thesis's
    assert cfg.exploration.steps == thesis.exploration.steps == 400
    assert cfg.iac.n_iterations == thesis.iac.n_iterations
    assert cfg.representation == thesis.representation
    assert cfg.tabletop.carrier == thesis.tabletop.carrier
    assert br.other_differences(quarter) == []


def test_factors_are_the_exact_ratios_of_the_sizes_run(quarter: br.Scaled) -> None:
    f = {k: s.factor for k, s in quarter.sizes.items()}
    assert f["collect"] == f["fit"] == 46656 / 11664 == 4.0
    assert f["iac"] == 4.0
    assert f["explore:fig8_2"] == 200 / 50
    assert f["explore:table8_1"] == pytest.approx(360 / 96)  # 3 methods x 4 epsilons x 8
    assert f["explore:table8_2"] == pytest.approx(540 / 144)
    assert f["explore:strategies"] == pytest.approx(90 / 24)
    assert f["report"] == 1.0


def test_demo_is_the_bundled_demo_config_and_says_it_shrinks_runs() -> None:
    from latentim.config import load_config

    demo = br.scaled_config("demo")
    assert demo.config == load_config("demo")
    assert demo.overrides == []
    assert demo.sizes["collect"].run == 288
    keys = [k for k, _, _ in br.other_differences(demo)]
    assert "exploration.steps" in keys  # per-run values differ: not a paper-scale estimate
    assert "iac.n_seeds" not in keys and "exploration.grids.fig8_2.runs" not in keys


def test_quarter_rounds_half_up_and_never_to_zero() -> None:
    assert [br.quarter(n) for n in (1, 2, 3, 6, 30, 40, 5184)] == [1, 1, 1, 2, 8, 10, 1296]


def _rows() -> list[br.StageTime]:
    return [
        br.StageTime("iac", wall=60.0, cpu=110.0, factor=4.0),
        br.StageTime("collect", wall=120.0, cpu=230.0, factor=4.0, floor=40.0),
        br.StageTime("explore:table8_1", wall=30.0, cpu=55.0, factor=3.75, floor=20.0),
        br.StageTime("report", wall=10.0, cpu=10.0, factor=1.0),
    ]


def test_extrapolation_of_hand_made_timings() -> None:
    rows = _rows()
    assert rows[1].ratio == 3.0 and rows[0].ratio is None
    assert rows[1].paper_wall == 480.0 and rows[1].paper_floor == 160.0
    assert rows[2].paper_wall == 112.5 and rows[2].paper_floor == 75.0
    tot = br.totals(rows)
    assert tot.wall == 220.0 and tot.cpu == 405.0
    assert tot.floor == 60.0  # the stages with a floor only
    assert tot.paper_wall == 240.0 + 480.0 + 112.5 + 10.0
    assert tot.paper_floor == 235.0
    summary = br.summary_lines(rows, ["iac", "collect", "explore", "report"])
    assert "14.0 min against the target 30 min (within)" in summary[0]
    assert "the stages run" in summary[0]
    assert "3.9 min" in summary[1]


def test_table_plain_and_markdown() -> None:
    plain = br.table_lines(_rows())
    assert plain[0].split()[:2] == ["stage", "wall"]
    iac = plain[1].split()
    assert iac[0] == "iac" and iac[3] == "-" and iac[4] == "-" and iac[6] == "4.0"
    assert plain[-1].split()[0] == "total"
    md = br.table_lines(_rows(), markdown=True)
    assert md[0].startswith("| stage | wall s |") and md[1].startswith("|---|---:|")
    assert all(line.count("|") == len(br.HEADERS) + 1 for line in md)
    assert md[-1].startswith("| total | 220.0 | 405.0 | 60.0 |")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scale=half"], "error: --scale=half: choose from quarter, demo, paper"),
        (["--stages=collect,fitt"], "error: --stages=collect,fitt: unknown stage fitt;"),
        (["--stages="], "error: --stages=: no stage given;"),
        (["--jobs=0"], "error: --jobs=0:"),
        (["--jobs=two"], "error: --jobs=two:"),
        (["--floor-seconds=x"], "error: --floor-seconds=x:"),
        (["--sclae=demo"], "error: --sclae: not an option"),
        (["demo"], "error: demo: not an option"),
    ],
)
def test_bad_options_fail_in_one_line(argv: list[str], message: str) -> None:
    with pytest.raises(SystemExit) as err:
        br.main(argv)
    text = str(err.value)
    assert text.startswith(message) and "\n" not in text


def test_options_and_stage_order() -> None:
    opts = br.parse_options(["--stages=report,collect", "--jobs=3", "--markdown", "--out=x"])
    assert opts.stages == ("collect", "report")  # the pipeline's order
    assert opts.jobs == 3 and opts.markdown and opts.out == Path("x")
    assert br.parse_options([]) == br.Options()
    keys = [k for k, _, _ in br.stage_plans(["fit", "explore"])]
    assert keys == [
        "fit",
        *(f"explore:{g}" for g in ("fig8_2", "table8_1", "table8_2", "strategies")),
    ]


def test_cpu_between_counts_live_and_reaped_workers_once() -> None:
    a = br.CpuReading(own=1.0, reaped=2.0, live={(10, 0.0): 5.0, (11, 0.0): 3.0})
    # pid 10 still alive (+4), pid 11 reaped during the stage (its 7 s in all are now in
    # RUSAGE_CHILDREN), pid 12 born and alive (+2)
    b = br.CpuReading(own=1.5, reaped=9.0, live={(10, 0.0): 9.0, (12, 1.0): 2.0})
    assert br.cpu_between(a, b) == pytest.approx(0.5 + 4.0 + 4.0 + 2.0)


def test_read_cpu_sees_a_live_worker() -> None:
    pytest.importorskip("psutil")
    code = (
        "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass\n"
        "print(1, flush=True)\ntime.sleep(30)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "1"
        reading = br.read_cpu()
        assert reading.live.get(next(k for k in reading.live if k[0] == proc.pid), 0) >= 0.25
    finally:
        proc.kill()
        proc.wait()


def test_explore_flops_from_records(tmp_path: Path) -> None:
    from benchmarks.bench_engine import FLOPS_PER_SAMPLE, PROBE_FLOPS_PER_POINT
    from benchmarks.floors import engine_flops_per_sample

    assert engine_flops_per_sample(512) == FLOPS_PER_SAMPLE
    assert br.probe_flops_per_point(512) == PROBE_FLOPS_PER_POINT
    cfg = br.scaled_config("demo").config
    pd.DataFrame({"chosen": [True, False, True], "n_train": [16, 99, 32]}).to_parquet(
        tmp_path / "steps.parquet"
    )
    pd.DataFrame({"n_points": [100, 50]}).to_parquet(tmp_path / "probes.parquet")
    pd.DataFrame({"routed_n_points": [10, 0]}).to_parquet(tmp_path / "probe_decomposition.parquet")
    got = br.explore_flops(cfg, tmp_path)
    assert got is not None
    flops = got[0]
    epochs = cfg.exploration.epochs
    assert flops == epochs * 48 * FLOPS_PER_SAMPLE + 160 * PROBE_FLOPS_PER_POINT
    assert br.explore_flops(cfg, tmp_path / "missing") is None
    assert br.estimated_explore_flops(cfg, "strategies") > 0


def test_demo_collection_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The demo's collection (288 floating-hand interactions) timed, floored and tabled."""
    t0 = time.perf_counter()
    br.main(["--scale=demo", "--stages=collect", "--jobs=2", f"--out={tmp_path / 'out'}"])
    text = capsys.readouterr().out
    lines = text.splitlines()
    table = lines[next(i for i, line in enumerate(lines) if "wall/floor" in line) :]
    row = next(line.split() for line in table if line.startswith("collect "))
    wall, cpu, floor, ratio, factor = row[1:6]
    assert float(wall) > 0 and float(cpu) > 0 and float(floor) > 0
    assert ratio.endswith("x") and factor == "162"
    assert "collect floor: replayed physics" in text and "load average" in text
    assert (tmp_path / "out" / "data.zarr").exists()
    assert time.perf_counter() - t0 < 120


def test_paper_scale_is_the_thesis_config_with_every_factor_one() -> None:
    paper = br.scaled_config("paper")
    assert paper.config == paper.thesis
    assert paper.overrides == []
    assert br.other_differences(paper) == []
    assert all(size.run == size.paper for size in paper.sizes.values())
