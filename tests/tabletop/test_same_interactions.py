"""The table-top speed work changes no byte: interactions hash as before it, and the depth
camera's culled ray casting equals casting every ray.

``INTERACTION_SHA256`` was taken with the code before the speed work (commit 6cab367):
each carrier's first 18 thesis-world interactions (every object x aperture twice), with
frames recorded on some and the depth image after on others, so the recording and the
second image are covered too. A deliberate change of the world regenerates it with
:func:`interaction_sha256` and says so in its commit.
"""

from __future__ import annotations

import hashlib

import mujoco
import numpy as np
import pytest

from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop import (
    InteractionSpec,
    ObjectParams,
    TableTopSimulator,
    sample_interaction,
)
from latentim.envs.tabletop.objects import OBJECT_BODY

INTERACTION_SHA256 = {
    "floating": "5ed06bfc52183fd08063025a632105afb958367c582f2a201ee7ae42ea86cdb4",
    "arm": "19bc626ca63f8973afbe8849a895482aa21f9bd4be3d1f3791ea75dfebd48aee",
}
N_INTERACTIONS = 18


def interaction_sha256(carrier: str, n: int = N_INTERACTIONS) -> str:
    cfg = TableTopConfig(carrier=carrier)
    sim = TableTopSimulator(cfg)
    h = hashlib.sha256()
    for i in range(n):
        res = sim.run(
            sample_interaction(cfg, 0, i),
            record_every=0.05 if i % 7 == 0 else None,
            depth_after=i % 5 == 0,
        )
        arrays = [res.depth, res.effect, res.first_pose, res.last_pose, np.int64(res.flags)]
        arrays += res.frames
        if res.depth_after is not None:
            arrays.append(res.depth_after)
        for a in arrays:
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("carrier", ["floating", "arm"])
def test_interactions_hash_as_before_the_speed_work(carrier: str) -> None:
    assert interaction_sha256(carrier) == INTERACTION_SHA256[carrier]


def _object_state(
    model: mujoco.MjModel, data: mujoco.MjData, pos: list[float], quat: list[float]
) -> None:
    body = model.body(OBJECT_BODY)
    adr = int(model.jnt_qposadr[body.jntadr[0]])
    data.qpos[adr : adr + 3] = pos
    data.qpos[adr + 3 : adr + 7] = np.asarray(quat) / np.linalg.norm(quat)
    mujoco.mj_forward(model, data)


@pytest.mark.parametrize("carrier", ["floating", "arm"])
@pytest.mark.parametrize("name", ["cup", "cylinder", "sphere"])
def test_culled_depth_equals_casting_every_ray(carrier: str, name: str) -> None:
    cfg = TableTopConfig(carrier=carrier)
    sim = TableTopSimulator(cfg)
    rng = np.random.default_rng(7)
    spec = InteractionSpec(0, ObjectParams(name, 0.04, 0.12, 0.3), "open", 0.3, 1.0)
    model, data, _ = sim.build(spec)
    poses = [
        ([0.0, 0.0, 0.06], [1, 0, 0, 0]),  # resting in the middle
        ([0.12, -0.2, 0.04], [1, 1, 0, 0]),  # tipped over, off centre
        ([0.5, 0.45, -0.7], [1, 0, 1, 0]),  # fallen to the floor past the table's corner
        ([0.0, 0.0, 0.6], [1, 0, 0, 1]),  # lifted close to the camera
        ([3.0, 0.0, 0.1], [1, 0, 0, 0]),  # out of the view
    ]
    poses += [
        (rng.uniform([-0.3, -0.3, -0.1], [0.3, 0.3, 0.4]).tolist(), rng.normal(size=4).tolist())
        for _ in range(10)
    ]
    for pos, quat in poses:
        _object_state(model, data, pos, quat)
        fast, full = sim.camera.render(model, data), sim.camera.render_all(model, data)
        assert fast.dtype == full.dtype == np.float32
        assert np.array_equal(fast, full), f"{name} at {pos}: {np.sum(fast != full)} pixels differ"


def test_a_changed_static_scene_is_cast_again() -> None:
    """The kept table hits belong to one static scene: a table of another size gets its own."""
    spec = InteractionSpec(0, ObjectParams("cylinder", 0.04, 0.12, 0.0), "open", 0.3, 0.0)
    small = TableTopSimulator(TableTopConfig(carrier="floating", table_half_size=0.3))
    model_a, data_a, _ = small.build(spec)
    big_cfg = TableTopConfig(carrier="floating", table_half_size=0.6)
    model_b, data_b, _ = TableTopSimulator(big_cfg).build(spec)
    image_a = small.camera.render(model_a, data_a)
    image_b = small.camera.render(model_b, data_b)  # the same camera, another table
    assert np.array_equal(image_b, small.camera.render_all(model_b, data_b))
    assert not np.array_equal(image_a, image_b)
