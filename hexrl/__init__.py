"""hexrl: PPO against MAP-Elites on a simulated 18-joint hexapod, on TorchRL and MuJoCo.

`hexrl.make_env` builds environments; `hexrl.envs` holds the hexapod, its Gymnasium
registration ("hexrl/Hexapod-v0") and the physics backends.
"""

from hexrl import envs
from hexrl.envs import HexapodEnv, make_env
from hexrl.envs.gymnasium_env import register as _register_gym

_register_gym()

__version__ = "0.1.0"
__all__ = ["HexapodEnv", "envs", "make_env"]
