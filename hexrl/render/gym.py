"""The entry point of every robot's Gymnasium id: the env, handed hexrl's renderer."""

from __future__ import annotations

from typing import Any

from hexrl.envs.gymnasium_env import LocomotionGymEnv
from hexrl.render.scene import Scene


def make(**kwargs: Any) -> LocomotionGymEnv:
    """`LocomotionGymEnv(**kwargs)` drawing with `Scene` unless `kwargs` name another renderer
    (`gymnasium.make` of a robot's id calls it with the robot's name, `robot=...`)."""
    return LocomotionGymEnv(**{"renderer": Scene, **kwargs})
