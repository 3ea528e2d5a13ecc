"""The benchmarks' floors (benchmarks/floors.py) at tiny sizes: finite positive rates, the
FLOP counts they divide by, and a physics replay that reproduces the interaction."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # the benchmarks live in the clone, not in the package
    sys.path.insert(0, str(ROOT))

from benchmarks import floors  # noqa: E402


def _positive(x: float) -> bool:
    return math.isfinite(x) and x > 0


def test_gemm_floors_are_positive_rates() -> None:
    assert _positive(floors.sgemm_peak(1, n=128, seconds=0.05))
    assert _positive(floors.sgemm_peak(2, n=128, seconds=0.05))
    kw: dict[str, Any] = {"units": 4, "batch": 8, "hidden": 32, "steps": 2, "seconds": 0.05}
    assert _positive(floors.engine_gemm_rate(1, **kw))
    assert _positive(floors.in_processes("engine", 2, **kw))
    assert _positive(floors.in_processes("sgemm", 2, n=128, seconds=0.05))


def test_the_machines_own_peak_is_measured_without_the_pins() -> None:
    """The unpinned peak runs in a fresh process with LATENTIM_NUMERICS=native; where
    latentim's pins hold torch's sgemm to a slower path it is the higher of the two."""
    import latentim  # noqa: F401  (this process: under the pins)

    unpinned = floors.unpinned_sgemm_peak(1, seconds=0.3)
    assert _positive(unpinned)
    assert unpinned >= 0.8 * floors.sgemm_peak(1, seconds=0.3)  # never the slower path


def test_engine_flops_match_the_benchmarks_constant() -> None:
    from benchmarks.bench_engine import FLOPS_PER_SAMPLE

    assert floors.engine_flops_per_sample(512) == FLOPS_PER_SAMPLE


def _small_net(batch_norm: bool = False) -> Any:
    from latentim.representation.autoencoder import DepthAutoencoder

    return DepthAutoencoder.create(32, 4, [4, 8], 0, [2, 2], batch_norm).net


def test_conv_cost_counts_each_layer() -> None:
    cost = floors.conv_cost(_small_net(), 32)
    # encoder: conv 1->4 k4 s2 (32->16), conv 4->8 k4 s2 (16->8); linear 512->4, 4->512;
    # decoder: tconv 8->4 k4 s2 (8->16), tconv 4->1 k4 s2 (16->32)
    fwd = [
        2 * 16 * 16 * 4 * (1 * 4 * 4),
        2 * 8 * 8 * 8 * (4 * 4 * 4),
        2 * 512 * 4,
        2 * 4 * 512,
        2 * (8 * 8 * 8) * 4 * 4 * 4,
        2 * (4 * 16 * 16) * 1 * 4 * 4,
    ]
    assert cost.forward == pytest.approx(sum(fwd))
    assert cost.train == pytest.approx(2 * fwd[0] + 3 * sum(fwd[1:]))


def test_conv_rate_is_a_positive_rate() -> None:
    cost, rate = floors.conv_rate(_small_net(batch_norm=True), 32, 8, 1, seconds=0.05)
    assert _positive(rate) and _positive(cost.train)


def test_autoencoder_floor_of_a_fit_manifest() -> None:
    from benchmarks.bench_fit import autoencoder_floor

    from latentim.config import load_config_dict

    cfg = load_config_dict(
        {"representation": {"autoencoder": {"channels": [4, 8], "strides": [2, 2]}}}
    )
    manifest = {
        "autoencoder": {"train_images": 64, "epochs": 2},
        "n_valid": 80,
        "timings_s": {"autoencoder": 1.0},
    }
    floor, ratio = autoencoder_floor(cfg, manifest, 32, 1, 0.05)
    assert _positive(floor) and _positive(ratio)


@pytest.mark.parametrize("carrier", ["floating", "arm"])
def test_replay_reproduces_the_final_pose(carrier: Literal["floating", "arm"]) -> None:
    from latentim.config.tabletop import TableTopConfig
    from latentim.envs.tabletop import TableTopSimulator, sample_interaction

    cfg = TableTopConfig(carrier=carrier)
    specs = [sample_interaction(cfg, 0, i) for i in range(2)]
    real_step = mujoco.mj_step
    recs, recorded = floors.record_interactions(cfg, specs)
    assert mujoco.mj_step is real_step  # the recorder is gone after the block
    plain = [TableTopSimulator(cfg).run(s) for s in specs]
    for rec, a, b in zip(recs, recorded, plain, strict=True):
        # recording reads the data only: the interaction is the same to the bit
        assert np.array_equal(a.effect, b.effect) and np.array_equal(a.depth, b.depth)
        assert a.flags == b.flags
        assert rec.n_steps > 100 and len(rec.controls) > 1
        wall, cpu, qpos = floors.replay(rec)
        assert _positive(wall) and cpu >= 0
        assert floors.pose_mismatch(rec, qpos) <= 1e-9
        # the object's final position is the interaction's last pose (read from xpos,
        # which mj_step computes before its last integration: one step older)
        assert np.allclose(qpos[rec.object_qpos][:3], a.last_pose[:3], atol=1e-3)


def test_tabletop_physics_floor() -> None:
    from benchmarks.bench_tabletop import physics_floor

    cpu, wall, mismatch, steps = physics_floor("floating", 2)
    assert _positive(wall) and cpu >= 0 and steps > 100
    assert mismatch <= 1e-9


def test_engine_floor_helpers() -> None:
    from benchmarks.bench_engine import _at, _floor_line

    assert _at({1: 10.0, 2: 18.0}, 2) == (18.0, "2 thread(s), measured")
    assert _at({1: 10.0, 2: 18.0}, 4)[0] == 36.0
    assert "wall / floor   2.00x" in _floor_line("x", 1e9, 1.0, "1 thread", 2.0, "")


def test_cluster_calibration_sizes_shards(tmp_path: Path) -> None:
    from benchmarks.bench_cluster import calibrate

    from latentim.exploration.synthetic import write_synthetic_inputs

    models = tmp_path / "models"
    write_synthetic_inputs(models / "exploration_inputs.npz", n=2000, region_counts=[5], seed=0)
    per_method, took = calibrate(models, tmp_path / "cal", 16, 2, 5, seconds=0.0)
    assert per_method == 1 and _positive(took)
    per_method, took = calibrate(models, tmp_path / "cal2", 16, 2, 5, seconds=100 * took)
    assert per_method > 1
