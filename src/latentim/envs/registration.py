"""The Gymnasium ids of latentim's worlds, registered by name only (nothing heavy loads).

``import latentim.envs`` registers both; ``gymnasium.make`` imports a world's module
(MuJoCo for the table-top) only when that world is made.
"""

from __future__ import annotations

from typing import Any

PLAYGROUND_ID = "latentim/Playground2D-v0"
TABLETOP_ID = "latentim/TableTop-v0"

ENVS: dict[str, tuple[str, dict[str, Any]]] = {
    PLAYGROUND_ID: (
        "latentim.envs.playground_gym:Playground2DEnv",
        {"max_episode_steps": 1000},
    ),
    TABLETOP_ID: ("latentim.envs.tabletop.gym_env:TableTopEnv", {}),
}


def register_envs() -> None:
    """Register every latentim id with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, (entry_point, kwargs) in ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, **kwargs)
