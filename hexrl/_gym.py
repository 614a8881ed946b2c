"""Gymnasium ids of hexrl's robots, registered with an entry-point string: registering imports
gymnasium only, and `gymnasium.make` imports the env and its renderer when it builds one
(`hexrl.render.gym.make`)."""

from __future__ import annotations

ENTRY_POINT = "hexrl.render.gym:make"
"""What `gymnasium.make` calls for every robot's id, with `robot=<name>`."""
GYM_IDS = {
    "hexrl/Hexapod-v0": ("hexapod", 333),
    "hexrl/Ant-v0": ("ant", 250),
}
"""The built-in robots' ids, robots and episode lengths (the env truncates there itself;
Gymnasium's `max_episode_steps` tells the tools that read the spec, such as
`hexrl.builders.episode_steps`)."""


def register_id(gym_id: str, robot: str, episode_steps: int) -> None:
    """Registers `gym_id` as a robot's single Gymnasium env (`register_robot(..., gym_id=)`
    does for a robot of its own); an id already registered is left as it is."""
    import gymnasium

    if gym_id not in gymnasium.registry:
        gymnasium.register(
            gym_id,
            entry_point=ENTRY_POINT,
            kwargs={"robot": robot},
            max_episode_steps=episode_steps,
        )


def register() -> None:
    """Registers "hexrl/Hexapod-v0" and "hexrl/Ant-v0" with Gymnasium (done on `import hexrl`)."""
    for gym_id, (robot, steps) in GYM_IDS.items():
        register_id(gym_id, robot, steps)
