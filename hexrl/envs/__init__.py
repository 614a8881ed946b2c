"""Environments: batched MuJoCo robots for TorchRL and Gymnasium, their physics backends, and
the task contract the algorithms read them through.

- `hexrl.envs.contract`: the task contract (`TaskEnv`, `is_task_env`): fitness and descriptor
  keys, episode length and frames, specs, and an optional whole-episode fast path.
- `LocomotionEnv`: a TorchRL `EnvBase` with batch `[N]` over a robot; `HexapodEnv` (the paper's
  18-joint hexapod) and `AntEnv` (Gymnasium's Ant) fix the robot. `hexrl.envs.robots` holds
  the robots (`Robot`, `register_robot`).
- `make_env(name, **kwargs)`: a robot's name, or `"gym:<id>"` for any Gymnasium env via TorchRL.
- `StaggeredStarts`: a transform that cuts each env's first episode short, so that N envs run
  out of phase (PPO's `staggered_starts`).
- `LocomotionGymEnv`: a single Gymnasium env, registered as `"hexrl/Hexapod-v0"` and
  `"hexrl/Ant-v0"`.
- `PhysicsBackend`, `make_backend`, `register_backend`, `available_backends`,
  `backend_options`: the backend interface and registry; `"mujoco"` (`MujocoBackend`, MuJoCo's
  C engine) and `"warp"` (`WarpBackend`, MuJoCo Warp on a GPU, or the CPU for tests; needs the
  `warp` extra) are built in.

Names load on first use, from the modules below.
"""

from hexrl._lazy import lazy_attributes

DEFAULT_ROBOT = "hexapod"
"""The robot a run config, the command line and the renderer take where none is named: the
one place above the robots' own modules that names one."""

_WHERE = {
    **dict.fromkeys(["TaskEnv", "is_task_env"], "hexrl.envs.contract"),
    **dict.fromkeys(["AntGymEnv", "HexapodGymEnv", "LocomotionGymEnv"], "hexrl.envs.gymnasium_env"),
    **dict.fromkeys(["AntEnv", "HexapodEnv", "LocomotionEnv"], "hexrl.envs.locomotion"),
    **dict.fromkeys(["env_names", "make_env"], "hexrl.envs.make"),
    "MujocoBackend": "hexrl.envs.mujoco_backend",
    "WarpBackend": "hexrl.envs.warp_backend",
    **dict.fromkeys(["PhysicsBackend", "Trajectory"], "hexrl.envs.physics"),
    **dict.fromkeys(
        ["available_backends", "backend_options", "make_backend", "register_backend"],
        "hexrl.envs.backends",
    ),
    **dict.fromkeys(
        ["ANT", "HEXAPOD", "HEXAPOD_XML", "Robot", "ant_xml_path", "available_robots"],
        "hexrl.envs.robots",
    ),
    **dict.fromkeys(["get_robot", "register_robot"], "hexrl.envs.robots"),
    **dict.fromkeys(
        ["CONTROLLERS", "EPISODE_STEPS", "LocomotionTask", "action_to_control", "clock"],
        "hexrl.envs.task",
    ),
    "random_gaits": "hexrl.envs.task",
    "StaggeredStarts": "hexrl.envs.stagger",
}
for _name in ("backends", "contract", "gymnasium_env", "locomotion", "make", "mujoco_backend"):
    _WHERE[_name] = f"hexrl.envs.{_name}"
for _name in ("normalization", "physics", "robots", "stagger", "task", "warp_backend"):
    _WHERE[_name] = f"hexrl.envs.{_name}"
__getattr__, __dir__ = lazy_attributes(__name__, _WHERE)
__all__ = sorted(name for name, where in _WHERE.items() if where != f"hexrl.envs.{name}")
