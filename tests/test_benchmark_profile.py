"""The engine profile (benchmarks/bench_profile.py) on a tiny case: the rows add up to the
total, count what the run did, leave its numbers unchanged, and the methods come back."""

from __future__ import annotations

import copy
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # the benchmarks live in the clone, not in the package
    sys.path.insert(0, str(ROOT))

from benchmarks import bench_profile as bp  # noqa: E402
from benchmarks.bench_engine import FLOPS_PER_SAMPLE, _specs, synthetic_inputs  # noqa: E402

STEPS = 4


def _nodes(n: bp.Node) -> list[bp.Node]:
    out = []
    for c in n.children.values():
        out += [c, *_nodes(c)]
    return out


def _only(p: bp.Profile, label: str) -> bp.Node:
    (node,) = p.root.find(label)
    return node


@pytest.fixture(scope="module")
def case() -> tuple[Any, list[Any], Any]:
    from latentim.config import LatentIMConfig

    config = LatentIMConfig()
    data = synthetic_inputs(2000)
    specs = _specs(1, STEPS, config)
    ex = config.exploration.model_copy(update={"steps": STEPS, "hidden_units": 32})
    return data, specs, ex


@pytest.mark.parametrize("kernel", ["auto", "torch"])
def test_profile_adds_up_and_counts_the_run(case: tuple[Any, list[Any], Any], kernel: str) -> None:
    from latentim.exploration.data_model import probe_schedule

    data, specs, base = case
    ex = base.model_copy(update={"engine_kernel": kernel})
    before = bp.originals()
    p = bp.profile(data, specs, ex, check=True)
    after = bp.originals()
    assert all(after[k] is before[k] for k in before)  # the methods are the originals again

    assert p.identical is True
    nodes = _nodes(p.root)
    for n in [p.root, *nodes]:
        assert n.wall >= 0 and n.cpu >= 0
        assert n.self_wall >= -1e-9 and n.self_cpu >= -1e-9
    listed = sum(n.self_wall for n in nodes)
    assert listed + p.root.self_wall == pytest.approx(p.root.wall, abs=1e-9)  # with "other"
    assert 0 <= p.root.self_wall <= p.root.wall

    n_steps = specs[0].n_boot + STEPS
    assert p.lockstep_steps == n_steps
    train = _only(p, "training (_train)")
    assert train.calls == n_steps  # every bootstrap round and step trains
    kernel_row = (
        "torch kernel (_train_torch)" if "torch" in p.kernel else "C kernel (FusedKernel.train)"
    )
    assert _only(p, kernel_row).calls == n_steps
    assert _only(p, kernel_row).flops == FLOPS_PER_SAMPLE * p.training_samples
    assert train.work()[0] == FLOPS_PER_SAMPLE * p.training_samples
    n_probes = len(probe_schedule(STEPS, ex.probe_every))
    assert _only(p, "thesis probe (_probe)").calls == n_probes
    assert _only(p, "decomposition (_decomposition_now)").calls == n_probes
    assert _only(p, bp.WRITE_LABEL).calls == 1
    assert _only(p, "region selection (select_region)").calls == STEPS * len(specs)
    # every model's points predicted once per probe at most (cached when untrained)
    points = sum(int(r.n_points.sum()) for r in p.results)
    predicted = _only(p, "thesis probe (_probe)").work()[0]
    assert 0 < predicted <= 2 * n_probes * points * bp.PROBE_FLOPS_PER_POINT  # with the routed

    training, probes = bp.summary(p)
    assert training.startswith("training: ") and probes.startswith("probes: ")
    plain = bp.table(p)
    md = bp.table(p, markdown=True)
    for text in (plain, md):
        assert "training (_train)" in text and "other (rest of _run" in text and "total" in text
    assert all(line.startswith("|") for line in md.splitlines())
    shares = [float(c[2].rstrip("%")) for _, c in bp.rows(p)[:-1]]
    assert sum(shares) == pytest.approx(100.0, abs=0.1 * len(shares))


def test_wrappers_are_restored_after_an_error() -> None:
    before = bp.originals()
    with pytest.raises(RuntimeError), bp.profiled(bp.Profiler()):
        assert bp.originals() != before
        raise RuntimeError("boom")
    after = bp.originals()
    assert all(after[k] is before[k] for k in before)


def test_a_changed_result_is_seen(case: tuple[Any, list[Any], Any]) -> None:
    data, specs, ex = case
    results = bp.run_shard(data, specs[:1], ex)
    assert bp.same_results(results, results)
    other = copy.deepcopy(results)
    other[0].errors[0, 0] = np.nextafter(other[0].errors[0, 0], 1.0)  # a bootstrap error
    assert not bp.same_results(results, other)


def test_main_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    bp.main(["--runs=1", "--steps=2", "--n=2000", "--decomposed=off", "--markdown"])
    out = capsys.readouterr().out
    assert "identical to an unprofiled run: yes" in out
    assert "| phase |" in out and "routed probe" not in out
