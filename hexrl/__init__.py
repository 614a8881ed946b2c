"""hexrl: PPO against MAP-Elites on a simulated 18-joint hexapod, on TorchRL and MuJoCo.

- `hexrl.make_env` builds environments; `hexrl.envs` holds the hexapod, its Gymnasium
  registration ("hexrl/Hexapod-v0") and the physics backends.
- `hexrl.algorithms` holds the algorithms (`RandomSearch`, `MAPElites`, `PPO`),
  `hexrl.policies` the MLP policies over flat parameters.
- `hexrl.Trainer` runs an algorithm with `hexrl.hooks` (TensorBoard, metrics file, progress
  bar, checkpoints, evaluation, early stopping) and resumes it exactly.
- `hexrl.config` reads YAML run configs; `hexrl.builders` turns them into trainers.
- `hexrl.study` runs the paper's study (search, replications, statistics, figures, report)
  on Ray.
"""

from hexrl import algorithms, envs, hooks, policies
from hexrl.envs import HexapodEnv, make_env
from hexrl.envs.gymnasium_env import register as _register_gym
from hexrl.trainer import Trainer

_register_gym()

__version__ = "0.1.0"
__all__ = ["HexapodEnv", "Trainer", "algorithms", "envs", "hooks", "make_env", "policies"]
