"""Gymnasium ids of hexrl's robots, registered with entry-point strings: registering imports
gymnasium only, and the env's module is imported when `gymnasium.make` builds one."""

from __future__ import annotations

GYM_IDS = {
    "hexrl/Hexapod-v0": ("hexrl.envs.gymnasium_env:HexapodGymEnv", 333),
    "hexrl/Ant-v0": ("hexrl.envs.gymnasium_env:AntGymEnv", 250),
}
"""Each id's entry point and episode length (the env truncates there itself; Gymnasium's
`max_episode_steps` tells the tools that read the spec, such as `hexrl.builders.episode_steps`)."""


def register() -> None:
    """Registers "hexrl/Hexapod-v0" and "hexrl/Ant-v0" with Gymnasium (done on `import hexrl`)."""
    import gymnasium

    for gym_id, (entry_point, steps) in GYM_IDS.items():
        if gym_id not in gymnasium.registry:
            gymnasium.register(gym_id, entry_point=entry_point, max_episode_steps=steps)
