"""Gymnasium registration of the navdata environments (runs on `import navdata`).

    navdata/Corridor-v0, navdata/House-v0, navdata/Office-v0, navdata/Maze-v0

Each is registered with an ``entry_point`` (single env, the N = 1 case of the
batched core) and a ``vector_entry_point`` (the batched core itself, native
autoreset), so ``gymnasium.make`` and ``gymnasium.make_vec`` both work.
"""

from __future__ import annotations

import gymnasium

ENV_IDS = {
    "corridor": "navdata/Corridor-v0",
    "house": "navdata/House-v0",
    "office": "navdata/Office-v0",
    "maze": "navdata/Maze-v0",
}


def _register() -> None:
    for family, env_id in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="navdata.sim.env:NavEnv",
            vector_entry_point="navdata.sim.env:NavVectorEnv",
            kwargs={"family": family},
        )


_register()
