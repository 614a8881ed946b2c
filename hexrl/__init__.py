"""hexrl: PPO against MAP-Elites on simulated legged robots (the paper's 18-joint hexapod, and
Gymnasium's Ant), on TorchRL and MuJoCo.

- `hexrl.make_env` builds environments; `hexrl.envs` holds the robots' envs (`HexapodEnv`,
  `AntEnv`), the task contract the algorithms read them through, their Gymnasium registrations
  ("hexrl/Hexapod-v0", "hexrl/Ant-v0") and the physics backends.
- `hexrl.algorithms` holds the algorithms (`RandomSearch`, `MAPElites`, `PPO`) and their
  registry, `hexrl.policies` the MLP policies over flat parameters and their export.
- `hexrl.Trainer` runs an algorithm with `hexrl.hooks` (TensorBoard, metrics file, progress
  bar, checkpoints, evaluation, early stopping) and resumes it exactly.
- `hexrl.config` reads YAML run configs; `hexrl.builders` turns them into trainers.
- `hexrl.render` draws episodes headless as videos (`hexrl render`) and galleries of elites.
- `hexrl.study` runs the paper's study (search, replications, statistics, figures, report)
  on Ray.

Submodules and names load on first use: `import hexrl` itself imports no torch.
"""

from hexrl._gl import default_gl as _default_gl
from hexrl._gym import register as _register_gym
from hexrl._lazy import lazy_attributes

__version__ = "0.1.0"

_WHERE = {
    **{name: f"hexrl.{name}" for name in ("algorithms", "builders", "config", "envs", "hooks")},
    **{name: f"hexrl.{name}" for name in ("policies", "render", "study", "trainer")},
    "AntEnv": "hexrl.envs",
    "HexapodEnv": "hexrl.envs",
    "LocomotionEnv": "hexrl.envs",
    "make_env": "hexrl.envs",
    "Trainer": "hexrl.trainer",
}
__getattr__, __dir__ = lazy_attributes(__name__, _WHERE)
__all__ = ["AntEnv", "HexapodEnv", "LocomotionEnv", "Trainer", "algorithms", "envs", "hooks"]
__all__ += ["make_env", "policies", "render"]

_default_gl()  # before anything imports MuJoCo: its renderer reads MUJOCO_GL once
_register_gym()
