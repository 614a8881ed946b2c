"""`Scene`: a robot's model drawn headless by MuJoCo's renderer, from a camera that follows it."""

from __future__ import annotations

import os

import mujoco
import numpy as np

from hexrl._gl import GL_HELP
from hexrl.envs import DEFAULT_ROBOT
from hexrl.envs.robots import Robot, get_robot


class RenderError(RuntimeError):
    """MuJoCo's renderer could not draw: no OpenGL context on this machine."""


def _visual_spec(robot: Robot) -> mujoco.MjSpec:
    """The robot's model with a chequered floor where it has a plain one, so the ground moves
    under a camera that follows the robot. Only visual elements are added: the physics (and
    `qpos`) are the robot's own."""
    spec = robot.spec()
    floor = next((g for g in spec.geoms if g.name == "floor"), None)
    if floor is not None and not floor.material:
        spec.add_texture(
            name="hexrl_grid",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            rgb1=[0.62, 0.66, 0.70],
            rgb2=[0.82, 0.85, 0.88],
            width=256,
            height=256,
        )
        # texuniform: texrepeat counts per metre, so a checker square is 0.2 m.
        spec.add_material(name="hexrl_grid", textures=["", "hexrl_grid"], texrepeat=[2.5, 2.5],
                          texuniform=True)  # fmt: skip
        floor.material = "hexrl_grid"
    for geom in spec.geoms:  # the robot's grey geoms (MuJoCo's default colour) in orange
        if geom is not floor and not geom.material and np.allclose(geom.rgba, [0.5, 0.5, 0.5, 1]):
            geom.rgba = [0.90, 0.50, 0.15, 1.0]
    if not any(t.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX for t in spec.textures):
        spec.add_texture(
            name="hexrl_sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            rgb1=[0.75, 0.82, 0.90],
            rgb2=[0.25, 0.30, 0.38],
            width=256,
            height=256,
        )
    return spec


class Scene:
    """Draws a robot's poses: `frame(qpos)` is an `[H, W, 3]` uint8 image.

    The camera tracks the torso from behind and to the side, at a distance scaled to the
    model's size, so the robot stays in the middle of the frame and the floor's squares (0.2 m
    on the hexapod's floor) show how it moves.

    Args:
        robot: a registered robot name or a `Robot`.
        width, height: the image size in pixels.
        distance: the camera's distance from the torso in metres; default 3.5 x the robot's
            radius in its initial pose.
        azimuth, elevation: the camera's heading and pitch in degrees (MuJoCo's free camera).

    Raises:
        ValueError: a size below 16 pixels.
        RenderError: no OpenGL context (see `GL_HELP`).
    """

    def __init__(
        self,
        robot: str | Robot = DEFAULT_ROBOT,
        *,
        width: int = 480,
        height: int = 360,
        distance: float | None = None,
        azimuth: float = 135.0,
        elevation: float = -25.0,
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, int) or value < 16:
                raise ValueError(f"{name} must be an int >= 16 pixels, got {value!r}")
        self.robot = get_robot(robot)
        self.model = _visual_spec(self.robot).compile()
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        self.model.vis.headlight.ambient[:] = 0.4  # the models light from above only
        self.model.vis.headlight.diffuse[:] = 0.6
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        try:
            self._renderer = mujoco.Renderer(self.model, height, width)
        except Exception as error:  # FatalError, ImportError, PyOpenGL's errors: all the same
            gl = os.environ.get("MUJOCO_GL", "")
            raise RenderError(
                f"MuJoCo's renderer has no OpenGL context (MUJOCO_GL={gl!r}: "
                f"{type(error).__name__}: {error}); {GL_HELP}"
            ) from error
        # Shadows and reflections cost 4x the time of a frame on a software renderer (Mesa's
        # EGL here: 107 against 27 ms at 480 x 360) and show little under a light from above.
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = 1  # the torso: the body of the free joint
        self.camera.distance = 3.5 * self._radius() if distance is None else distance
        self.camera.azimuth, self.camera.elevation = azimuth, elevation

    def _radius(self) -> float:
        """How far the robot's geoms reach from its torso in the initial pose, in metres."""
        mujoco.mj_kinematics(self.model, self.data)
        robot = self.model.geom_bodyid > 0
        centre = self.data.xpos[1]
        reach = np.linalg.norm(self.data.geom_xpos[robot] - centre, axis=1)
        return float((reach + self.model.geom_rbound[robot]).max())

    def frame(self, qpos: np.ndarray) -> np.ndarray:
        """The robot in pose `qpos` `[Q]` (the physics backends' layout) as `[H, W, 3]` uint8."""
        qpos = np.asarray(qpos, dtype=np.float64)
        if qpos.shape != (self.model.nq,):
            raise ValueError(
                f"qpos must have shape [{self.model.nq}] ({self.robot.name}), "
                f"got {list(qpos.shape)}"
            )
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)  # the subtree centre the tracking camera follows
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
