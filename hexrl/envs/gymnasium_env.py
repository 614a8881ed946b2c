"""`LocomotionGymEnv`: one robot as a plain `gymnasium.Env`, registered as "hexrl/Hexapod-v0"
and "hexrl/Ant-v0"."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium
import numpy as np
import torch

from hexrl.envs.physics import make_backend
from hexrl.envs.task import LocomotionTask, observation_dim

GYM_ID = "hexrl/Hexapod-v0"


class LocomotionGymEnv(gymnasium.Env):
    """The locomotion task for one robot, with Gymnasium's API and numpy arrays.

    The same task as `LocomotionEnv` with N = 1: the same physics, reward, observations and
    episode end (`truncated` after the robot's T steps, `terminated` on a physics divergence).
    `info` carries `contact` `[L]` bool, `descriptor` `[L]` and `distance` (metres since
    reset), and `diverged`.

    Args:
        robot: "hexapod" or "ant" (`hexrl.envs.robots`).
        controller: "closed_loop" or "open_loop".
        reset_noise_scale: as in `LocomotionEnv`.
        backend: a registered physics backend name.
        render_mode: None, "rgb_array" (`render()` returns the robot from a camera that
            follows it, `[height, width, 3]` uint8, as Gymnasium's `RecordVideo` and TorchRL's
            `GymEnv(..., from_pixels=True)` take it) or "human" (MuJoCo's viewer window; needs
            a display).
        width, height: the rendered image's size in pixels.
        renderer: what `render()` draws with, called once on the first render as
            `renderer(robot, width=width, height=height)`; it returns an object with
            `frame(qpos) -> [height, width, 3] uint8`, `model`, `data` and `close()`.
            `gymnasium.make` of a registered id passes `hexrl.render.Scene`; a render mode
            needs one. The env imports no rendering itself: rendering sits above the envs.

    Examples:
        >>> env = gymnasium.make("hexrl/Ant-v0", controller="open_loop")
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, env.action_space.shape, info["descriptor"].shape
        ((1,), (8,), (4,))
    """

    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array"]}

    def __init__(
        self,
        controller: str = "closed_loop",
        reset_noise_scale: float | None = None,
        backend: str = "mujoco",
        robot: str = "hexapod",
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        renderer: Callable[..., Any] | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if render_mode is not None and renderer is None:
            raise ValueError(
                f"render_mode={render_mode!r} needs a renderer, got renderer=None: pass "
                "renderer=hexrl.render.Scene, or build the env with gymnasium.make(id, "
                "render_mode=...), which passes it"
            )
        if render_mode == "human" and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.name == "nt"
        ):
            raise ValueError(
                "render_mode='human' opens MuJoCo's viewer and needs a display (DISPLAY is "
                "unset); use render_mode='rgb_array' for images"
            )
        obs_dim = observation_dim(controller, robot)
        # One env: one thread where the backend has a pool, and numpy's device.
        threads = {"num_threads": 1} if backend == "mujoco" else {}
        physics = make_backend(backend, num_envs=1, robot=robot, device="cpu", **threads)
        self.task = LocomotionTask(physics, controller, reset_noise_scale=reset_noise_scale)
        self.num_joints = physics.num_joints
        # Joint angles stay within their limits (the hexapod's soft ±pi/2, the Ant's ±70°),
        # well inside ±pi.
        low, high = (0.0, 1.0) if controller == "open_loop" else (-np.pi, np.pi)
        self.observation_space = gymnasium.spaces.Box(low, high, (obs_dim,), np.float32)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (self.num_joints,), np.float32)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1 / physics.robot.control_dt}
        self._size = (width, height)
        self._renderer = renderer
        self._scene = None  # built on the first render: OpenGL only where it is used
        self._viewer = None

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
        if action.shape != (self.num_joints,):
            raise ValueError(
                f"action must have shape [{self.num_joints}], got {list(action.shape)}"
            )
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

    def render(self) -> np.ndarray | None:
        """The robot now: `[height, width, 3]` uint8 in "rgb_array" mode; in "human" mode the
        viewer window shows it (and None is returned); None without a render mode."""
        if self.render_mode is None:
            return None
        if self._scene is None:
            width, height = self._size
            self._scene = self._renderer(self.task.backend.robot, width=width, height=height)
        qpos = self.task.backend.qpos[0].numpy()
        if self.render_mode == "rgb_array":
            return self._scene.frame(qpos)
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self._scene.model, self._scene.data)
        self._scene.data.qpos[:] = qpos
        mujoco.mj_forward(self._scene.model, self._scene.data)
        self._viewer.sync()
        return None

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
        if self._scene is not None:
            self._scene.close()
        self.task.backend.close()


class HexapodGymEnv(LocomotionGymEnv):
    """The hexapod as a Gymnasium env ("hexrl/Hexapod-v0").

    Examples:
        >>> env = gymnasium.make("hexrl/Hexapod-v0", controller="open_loop")
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, env.action_space.shape
        ((1,), (18,))
    """

    def __init__(self, controller: str = "closed_loop", **kwargs: Any) -> None:
        super().__init__(controller, robot="hexapod", **kwargs)


class AntGymEnv(LocomotionGymEnv):
    """Gymnasium's Ant on hexrl's task ("hexrl/Ant-v0"; see `hexrl.envs.AntEnv`)."""

    def __init__(self, controller: str = "closed_loop", **kwargs: Any) -> None:
        super().__init__(controller, robot="ant", **kwargs)
