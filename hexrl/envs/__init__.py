"""Environments: the batched MuJoCo hexapod for TorchRL and Gymnasium, and its physics backends.

- `HexapodEnv`: a TorchRL `EnvBase` with batch `[N]`.
- `make_env(name, **kwargs)`: `"hexapod"` or `"gym:<id>"` for any Gymnasium env via TorchRL.
- `HexapodGymEnv`: a single Gymnasium env, registered as `"hexrl/Hexapod-v0"`.
- `PhysicsBackend`, `make_backend`, `register_backend`, `available_backends`: the backend
  interface; `"mujoco"` (`MujocoBackend`, MuJoCo's C engine) and `"warp"` (`WarpBackend`,
  MuJoCo Warp on a GPU, or the CPU for tests; needs the `warp` extra) are built in.
"""

from hexrl.envs.gymnasium_env import HexapodGymEnv
from hexrl.envs.hexapod import HexapodEnv
from hexrl.envs.make import make_env
from hexrl.envs.mujoco_backend import MujocoBackend
from hexrl.envs.physics import (
    HEXAPOD_XML,
    PhysicsBackend,
    Trajectory,
    available_backends,
    make_backend,
    register_backend,
)
from hexrl.envs.task import (
    CONTROLLERS,
    EPISODE_STEPS,
    HexapodTask,
    action_to_target,
    clock,
    random_gaits,
)
from hexrl.envs.warp_backend import WarpBackend

__all__ = [
    "CONTROLLERS",
    "EPISODE_STEPS",
    "HEXAPOD_XML",
    "HexapodEnv",
    "HexapodGymEnv",
    "HexapodTask",
    "MujocoBackend",
    "PhysicsBackend",
    "Trajectory",
    "WarpBackend",
    "action_to_target",
    "available_backends",
    "clock",
    "make_backend",
    "make_env",
    "random_gaits",
    "register_backend",
]
