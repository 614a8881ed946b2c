"""`HexapodGymEnv`: one hexapod as a plain `gymnasium.Env`, registered as "hexrl/Hexapod-v0"."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
import torch

from hexrl.envs.physics import NUM_JOINTS, make_backend
from hexrl.envs.task import HexapodTask, observation_dim

GYM_ID = "hexrl/Hexapod-v0"


class HexapodGymEnv(gymnasium.Env):
    """The hexapod task for one robot, with Gymnasium's API and numpy arrays.

    The same task as `HexapodEnv` with N = 1: the same physics, reward, observations and
    episode end (`truncated` after 333 steps, `terminated` on a physics divergence). `info`
    carries `contact` `[6]` bool, `descriptor` `[6]` and `distance` (metres since reset),
    and `diverged`.

    Args:
        controller: "closed_loop" or "open_loop".
        reset_noise_scale: as in `HexapodEnv`.
        backend: a registered physics backend name.

    Examples:
        >>> env = gymnasium.make("hexrl/Hexapod-v0", controller="open_loop")
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, env.action_space.shape
        ((1,), (18,))
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(
        self,
        controller: str = "closed_loop",
        reset_noise_scale: float | None = None,
        backend: str = "mujoco",
    ) -> None:
        obs_dim = observation_dim(controller)
        # One env: one thread where the backend has a pool, and numpy's device.
        threads = {"num_threads": 1} if backend == "mujoco" else {}
        physics = make_backend(backend, num_envs=1, device="cpu", **threads)
        self.task = HexapodTask(physics, controller, reset_noise_scale=reset_noise_scale)
        # Joint angles stay within their soft ±pi/2 limits, well inside ±pi.
        low, high = (0.0, 1.0) if controller == "open_loop" else (-np.pi, np.pi)
        self.observation_space = gymnasium.spaces.Box(low, high, (obs_dim,), np.float32)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (NUM_JOINTS,), np.float32)

    def _observation(self) -> np.ndarray:
        return self.task.observation()[0].numpy()

    def _info(self, diverged: bool = False) -> dict[str, Any]:
        return {
            "contact": self.task.backend.contact[0].numpy().copy(),
            "descriptor": self.task.descriptor()[0].numpy(),
            "distance": float(self.task.distance()[0]),
            "diverged": diverged,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.task.seed(seed)
        self.task.reset()
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.asarray(action)
        if action.shape != (NUM_JOINTS,):
            raise ValueError(f"action must have shape [{NUM_JOINTS}], got {list(action.shape)}")
        if not np.issubdtype(action.dtype, np.floating) or not np.isfinite(action).all():
            raise ValueError(f"action must be finite floats, got {action!r}")
        t = self.task.step(torch.from_numpy(action)[None])
        diverged = bool(t.diverged[0])
        return (
            self._observation(),
            float(t.reward[0]),
            diverged,
            bool(t.truncated[0]),
            self._info(diverged),
        )

    def close(self) -> None:
        self.task.backend.close()


def register() -> None:
    """Registers "hexrl/Hexapod-v0" with Gymnasium (done on `import hexrl`)."""
    if GYM_ID not in gymnasium.registry:
        gymnasium.register(GYM_ID, entry_point=HexapodGymEnv)
