"""Table-top world speed: ms per interaction (arm, floating) beside its physics floor,
physics steps/s, ms per depth image, and a 2-worker collection of 1,000 interactions.

The physics floor is measured in the same run: the same interactions are run again with
every ``mj_step`` call's controls (``ctrl``, the mocap pose) recorded, then replayed from
the same initial state by ``mujoco.rollout`` (every step in C, no Python between steps,
no compile, IK or depth image). The replay's final object pose is compared with the
interaction's (the largest difference is printed; it should be 0 to 1e-9), and the ratio
interaction / floor is printed beside its reference target. The interactions and their
replays are timed in pairs (each interaction, then its replay) over ``--rounds=R`` rounds
(default 3): the ratio printed is the median of the rounds' CPU ratios, the times the
best round's. A machine whose speed drifts (a shared or virtual one: the same replays
were measured from 22 to 31 ms within an hour here) then slows both sides of a pair
alike, instead of whichever happened to run during a slow spell.

    python -m benchmarks tabletop                       # everything
    python -m benchmarks tabletop --n=45 --collect=0    # quick: no collection
    python -m benchmarks tabletop --n=9 --collect=0     # a few seconds: a check that it runs

Options: ``--rounds=R`` (above), ``--n=N`` interactions per carrier (default 90, all
nine (object, aperture) combinations equally), ``--collect=N`` interactions of the
collection (default 1000, 0 skips it), ``--jobs=J`` its workers (default 2). Run it on
an idle machine: other processes on the same cores make every figure pessimistic.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

TARGETS = {"arm": 60.0, "floating": 35.0}  # ms per interaction on one core
TARGET_FLOOR_RATIO = 1.3  # issue 18: CPU time against the replayed physics
POSE_TOLERANCE = 1e-9  # replayed final object pose against the interaction's [m, quat]
FULL_N = 46656


def _opt(argv: list[str], name: str, default: int) -> int:
    for a in argv:
        if a.startswith(f"--{name}="):
            return int(a.split("=", 1)[1])
    return default


def per_interaction(carrier: str, n: int) -> tuple[float, float, float]:
    """(wall ms, CPU ms per interaction, IK-failure share) over n thesis-world interactions.

    The CPU time (this process's) is what one core costs; wall time adds other processes'
    share of the cores."""
    from latentim.config.tabletop import TableTopConfig
    from latentim.envs.tabletop import TableTopSimulator, sample_interaction
    from latentim.envs.tabletop.names import FLAG_IK_FAILED

    cfg = TableTopConfig(carrier=carrier)
    sim = TableTopSimulator(cfg)
    sim.run(sample_interaction(cfg, 0, 0))  # warm-up: imports, first compile
    failed = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(n):
        failed += bool(sim.run(sample_interaction(cfg, 0, i)).flags & FLAG_IK_FAILED)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return wall / n * 1000, cpu / n * 1000, failed / n


def physics_floor(carrier: str, n: int) -> tuple[float, float, float, int]:
    """(CPU ms, wall ms per interaction, largest final-pose mismatch, physics steps per
    interaction) of the same n interactions as :func:`per_interaction`, their recorded
    controls replayed by ``mujoco.rollout``."""
    from benchmarks.floors import pose_mismatch, record_interactions, replay
    from latentim.config.tabletop import TableTopConfig
    from latentim.envs.tabletop import sample_interaction

    cfg = TableTopConfig(carrier=carrier)
    recs, _ = record_interactions(cfg, [sample_interaction(cfg, 0, i) for i in range(n)])
    replay(recs[0])  # warm-up
    wall = cpu = mismatch = 0.0
    for rec in recs:
        w, c, qpos = replay(rec)
        wall, cpu = wall + w, cpu + c
        mismatch = max(mismatch, pose_mismatch(rec, qpos))
    steps = round(sum(r.n_steps for r in recs) / n)
    return cpu / n * 1000, wall / n * 1000, mismatch, steps


def interleaved(carrier: str, n: int, rounds: int) -> dict[str, float]:
    """The same n interactions, each run and then replayed, in ``rounds`` rounds: the best
    round's CPU and wall ms per interaction of each, the median of the rounds' CPU ratios
    (``ratio``), the replay's largest final-pose mismatch, physics steps per interaction
    and the IK-failure share."""
    from benchmarks.floors import pose_mismatch, record_interactions, replay
    from latentim.config.tabletop import TableTopConfig
    from latentim.envs.tabletop import TableTopSimulator, sample_interaction
    from latentim.envs.tabletop.names import FLAG_IK_FAILED

    cfg = TableTopConfig(carrier=carrier)
    specs = [sample_interaction(cfg, 0, i) for i in range(n)]
    recs, results = record_interactions(cfg, specs)
    sim = TableTopSimulator(cfg)
    sim.run(specs[0])  # warm-up: imports, first compile
    replay(recs[0])
    best = {"cpu": np.inf, "wall": np.inf, "floor_cpu": np.inf, "floor_wall": np.inf}
    mismatch = 0.0
    ratios = []
    for _ in range(max(1, rounds)):
        got = np.zeros(4)  # interaction wall, CPU; replay wall, CPU
        for spec, rec in zip(specs, recs, strict=True):
            # each interaction, then its replay: a slow spell of the machine hits both
            t0, c0 = time.perf_counter(), time.process_time()
            sim.run(spec)
            got[:2] += time.perf_counter() - t0, time.process_time() - c0
            w, c, qpos = replay(rec)
            got[2:] += w, c
            mismatch = max(mismatch, pose_mismatch(rec, qpos))
        got *= 1000 / n
        for key, value in zip(("wall", "cpu", "floor_wall", "floor_cpu"), got, strict=True):
            best[key] = min(best[key], float(value))
        ratios.append(got[1] / got[3])
    best["ratio"] = float(np.median(ratios))
    failed = sum(bool(r.flags & FLAG_IK_FAILED) for r in results) / n
    steps = sum(r.n_steps for r in recs) / n
    return {**best, "mismatch": mismatch, "steps": steps, "failed": failed}


def physics_and_depth(n_steps: int = 3000, n_images: int = 50) -> tuple[float, float]:
    """(physics steps per CPU second, the hand resting above a cylinder; CPU ms per image)."""
    from latentim.config.tabletop import TableTopConfig
    from latentim.envs.tabletop import InteractionSpec, ObjectParams, TableTopSimulator

    sim = TableTopSimulator(TableTopConfig(carrier="floating"))
    spec = InteractionSpec(0, ObjectParams("cylinder", 0.035, 0.15, 0.0), "open", 0.28, 0.0)
    model, data, _ = sim.build(spec)
    c0 = time.process_time()
    mujoco.mj_step(model, data, nstep=n_steps)
    steps_per_s = n_steps / (time.process_time() - c0)
    c0 = time.process_time()
    for _ in range(n_images):
        sim.camera.render(model, data)
    return steps_per_s, (time.process_time() - c0) / n_images * 1000


def collection(n: int, jobs: int) -> float:
    """Seconds for `collect` of n interactions (chunks of 32) with ``jobs`` workers."""
    from latentim.config import load_config_dict
    from latentim.data.collect import collect

    per = -(-n // 9)
    cfg = load_config_dict(
        {
            "tabletop": {
                "carrier": "floating",
                "collection": {"n_per_combination": per, "chunk_size": 32},
            }
        }
    )
    tmp = Path(tempfile.mkdtemp(prefix="bench_tabletop_"))
    try:
        t0 = time.perf_counter()
        collect(cfg, tmp / "bench.zarr", n_jobs=jobs, progress=False)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv: list[str]) -> None:
    n = _opt(argv, "n", 90)
    n_collect = _opt(argv, "collect", 1000)
    jobs = _opt(argv, "jobs", 2)
    rounds = _opt(argv, "rounds", 3)
    load = os.getloadavg()[0]
    print(f"cores: {os.cpu_count()}, load average before: {load:.2f} (others' load slows all)")
    print(f"{'measure':<44}{'value':>12}   target")
    print(f"{rounds} rounds of interactions each paired with its replay; times: the best round")
    for carrier in ("floating", "arm"):
        m = interleaved(carrier, n, rounds)
        cpu, f_cpu = m["cpu"], m["floor_cpu"]
        extra = f", IK failed {m['failed']:.1%}" if carrier == "arm" else ""
        label = f"ms per interaction, {carrier}, CPU (n={n}{extra})"
        print(f"{label:<44}{cpu:>12.1f}   <= {TARGETS[carrier]:.0f}")
        print(f"{f'ms per interaction, {carrier}, wall':<44}{m['wall']:>12.1f}")
        label = f"  floor: replayed physics, CPU ({m['steps']:.0f} steps)"
        print(f"{label:<44}{f_cpu:>12.1f}")
        print(f"{'  floor: replayed physics, wall':<44}{m['floor_wall']:>12.1f}")
        print(f"{'  floor: physics steps per CPU second':<44}{m['steps'] / f_cpu * 1000:>12.0f}")
        print(
            f"{'  -> interaction / floor, CPU (median)':<44}{m['ratio']:>11.2f}x"
            f"   <= {TARGET_FLOOR_RATIO}x"
        )
        ok = "ok" if m["mismatch"] <= POSE_TOLERANCE else "MISMATCH"
        label = "  replay's final object pose, max abs diff"
        print(f"{label:<44}{m['mismatch']:>12.1e}   <= {POSE_TOLERANCE:.0e} ({ok})")
    steps, depth_ms = physics_and_depth()
    label = "steps per CPU s, hand resting, no contact"
    print(f"{label:<44}{steps:>12.0f}   ~36000")
    print(f"{'CPU ms per 128x128 depth image (mj_multiRay)':<44}{depth_ms:>12.2f}   ~3")
    if n_collect > 0:
        n_real = -(-n_collect // 9) * 9
        secs = collection(n_collect, jobs)
        rate = n_real / secs
        print(f"{f'collection of {n_real}, {jobs} workers [s]':<44}{secs:>12.1f}")
        print(f"{'  -> interactions per second':<44}{rate:>12.1f}")
        label = f"  -> full data set ({FULL_N}) extrapolated [min]"
        print(f"{label:<44}{FULL_N / rate / 60:>12.1f}   < 45")
