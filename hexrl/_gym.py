"""Gymnasium ids of hexrl's robots, registered with an entry-point string: registering imports
gymnasium only, and `make` imports the env and the renderer when `gymnasium.make` builds one."""

from __future__ import annotations

from typing import Any

GYM_IDS = {
    "hexrl/Hexapod-v0": ("hexapod", 333),
    "hexrl/Ant-v0": ("ant", 250),
}
"""Each id's robot and episode length (the env truncates there itself; Gymnasium's
`max_episode_steps` tells the tools that read the spec, such as `hexrl.builders.episode_steps`)."""


def make(**kwargs: Any) -> Any:
    """A registered id's env: `LocomotionGymEnv(**kwargs)`, its renderer `hexrl.render.Scene`
    unless `kwargs` name another. Here, above both, because the env imports no rendering."""
    from hexrl.envs.gymnasium_env import LocomotionGymEnv
    from hexrl.render.scene import Scene

    return LocomotionGymEnv(**{"renderer": Scene, **kwargs})


def register() -> None:
    """Registers "hexrl/Hexapod-v0" and "hexrl/Ant-v0" with Gymnasium (done on `import hexrl`)."""
    import gymnasium

    for gym_id, (robot, steps) in GYM_IDS.items():
        if gym_id not in gymnasium.registry:
            gymnasium.register(
                gym_id,
                entry_point="hexrl._gym:make",
                kwargs={"robot": robot},
                max_episode_steps=steps,
            )
