"""The physics backend interface and its registry.

A backend simulates N copies of one robot (`hexrl.envs.robots`) and knows nothing of rewards,
observations or episodes: `LocomotionTask` builds those from what a backend reports. All tensors
cross the interface as torch tensors on the backend's device, so a GPU backend can hand over its
arrays without a host round trip.

Layout of a robot's generalized coordinates (its first joint is the torso's free joint):
`qpos` is `[x, y, z, qw, qx, qy, qz, J joint angles]` (torso position in metres, torso
orientation, joint angles in radians), `qvel` is `[6 torso velocities, J joint velocities]`;
shapes below write them `[N, Q]` and `[N, V]`, the controls `[N, J]` and the legs' contact
flags `[N, L]`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import mujoco
import torch

from hexrl._checks import check_choice

# The registry lives in `hexrl.envs.backends` (no torch there); its names stay importable here.
from hexrl.envs.backends import available_backends, backend_options, make_backend, register_backend
from hexrl.envs.robots import Robot, get_robot

JOINT_QPOS = slice(7, None)
"""Where the joint angles sit in `qpos`: after the free joint's position and quaternion."""
JOINT_QVEL = slice(6, None)
"""Where the joint velocities sit in `qvel`: after the free joint's 6 velocities."""

TORSO_QUAT = slice(3, 7)
"""The torso's orientation in qpos: its free joint's quaternion (w, x, y, z)."""


def torso_up(qpos: torch.Tensor) -> torch.Tensor:
    """`[..., Q]` qpos to `[...]` float32: the z component of the torso's up axis, the (2, 2)
    entry of its rotation matrix, 1 - 2 (x^2 + y^2) for its quaternion (w, x, y, z)."""
    q = qpos[..., TORSO_QUAT].to(torch.float64)
    return (1 - 2 * (q[..., 1] ** 2 + q[..., 2] ** 2)).to(torch.float32)


@dataclass(frozen=True)
class Trajectory:
    """Whole episodes run by `PhysicsBackend.run_episodes`, sampled once per control step.

    After a divergence the state stays at the last finite one and the contact flags are False,
    exactly as stepping the same controls one at a time leaves them.

    Attributes:
        qpos: `[B, T + 1, Q]` in the backend's `dtype`, index 0 the initial state.
        qvel: `[B, V]` in the backend's `dtype`, at the end (of the last finite state).
        contact: `[B, T, L]` bool, per leg, from the last physics substep of each control step.
        diverged: `[B, T]` bool, True at the control step where an episode's physics diverged
            (at most once per episode).
    """

    qpos: torch.Tensor
    qvel: torch.Tensor
    contact: torch.Tensor
    diverged: torch.Tensor


class PhysicsBackend(abc.ABC):
    """Steps N copies of a robot, one control period at a time or whole episodes at once.

    Subclasses set `robot`, `num_envs`, `num_joints`, `num_legs`, `device`, `dtype` and
    `num_substeps` and implement the abstract methods. The state they report is in `dtype`; the
    task sends float64 inputs, which a float32 backend rounds.
    """

    robot: Robot
    num_envs: int
    num_joints: int
    """J, the actuated joints (one control each)."""
    num_legs: int
    """L, the legs with a contact sensor."""
    device: torch.device
    dtype: torch.dtype = torch.float64
    """The state's floating-point dtype: float64 for "mujoco", float32 for "warp" (MuJoCo
    Warp's precision)."""
    num_substeps: int
    """Physics steps per 15 ms control step."""

    @abc.abstractmethod
    def reset(self, mask: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor) -> None:
        """Puts the masked envs in the initial pose, offset by the given joint state.

        The initial pose is the model's (`qpos0`): for the hexapod the torso at (0, 0, 0.15) m,
        level and at rest, time 0.

        Args:
            mask: `[N]` bool, the envs to reset; the others are left alone.
            joint_pos: `[N, J]` float64 joint angles added to the zero pose (radians); only
                masked rows are read.
            joint_vel: `[N, J]` float64 joint velocities (rad/s); only masked rows are read.
        """

    @abc.abstractmethod
    def step(self, target: torch.Tensor) -> torch.Tensor:
        """Advances every env by one control period, holding the controls.

        An env whose physics diverges (a NaN, or the engine's instability warning) keeps its
        state from before the step and reports no contact.

        Args:
            target: `[N, J]` float64 controls (the hexapod's joint targets in radians).

        Returns:
            `[N]` bool, True for the envs that diverged during this step.
        """

    @property
    @abc.abstractmethod
    def qpos(self) -> torch.Tensor:
        """`[N, Q]` `dtype` generalized positions after the last step or reset."""

    @property
    @abc.abstractmethod
    def qvel(self) -> torch.Tensor:
        """`[N, V]` `dtype` generalized velocities after the last step or reset."""

    @property
    @abc.abstractmethod
    def contact(self) -> torch.Tensor:
        """`[N, L]` bool, per leg, whether its lower segment touched anything in the last step.

        Read at the last physics substep: MuJoCo detects contacts before it integrates, so
        the flags describe the state at the start of that substep.
        """

    @abc.abstractmethod
    def run_episodes(
        self, target: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor
    ) -> Trajectory:
        """Runs B open-loop episodes from the initial pose; the N stepped envs are untouched.

        The result is bitwise identical to resetting B envs with the same joint offsets and
        calling `step` T times.

        Args:
            target: `[B, T, J]` float64 controls, one row per control step.
            joint_pos: `[B, J]` float64 initial joint offsets.
            joint_vel: `[B, J]` float64 initial joint velocities.
        """

    @abc.abstractmethod
    def state_dict(self) -> dict[str, torch.Tensor]:
        """The N envs' physics state as CPU tensors, enough to continue bitwise from here."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restores what `state_dict` returned, for a backend with the same N and model.

        Raises:
            ValueError: a shape differs from this backend's.
        """

    def lanes(self) -> list[PhysicsBackend]:
        """The N envs as contiguous blocks of rows, each a backend of its own that steps and
        resets only its rows, and that can step at the same time as the others from another
        thread (sharing this backend's state: what a lane does, this backend sees).

        The default is one lane, this backend: one that cannot step blocks of rows in
        parallel leaves its threads (or device) to do it within `step`.
        """
        return [self]

    def close(self) -> None:  # noqa: B027 (optional hook: most backends have nothing to free)
        """Frees threads or device memory; the backend can't be used afterwards."""


CONTACTS = ("any", "ground")
"""What a leg's contact flag counts: "any" contact of its lower leg with anything, as the lab's
descriptor code does for the hexapod (hexapod-facts §6.3, the configs' choice), or only its
contacts with the "floor" geom, as the paper's text words it."""


def load_model(
    robot: str | Robot = "hexapod", *, contact: str = "any"
) -> tuple[mujoco.MjModel, int]:
    """A robot's compiled model and its physics steps per control step.

    Args:
        robot: a registered robot name or a `Robot`.
        contact: "any", or "ground": the model's contact sensors then count only contacts
            with the geom named "floor" (the dynamics are the same).

    Raises:
        ValueError: an unknown robot or `contact`, a model whose timestep does not divide the
            control period, or whose first joint is not free or whose first sensors are not
            its contact sensors.
    """
    robot = get_robot(robot)
    check_choice("contact", contact, CONTACTS)
    spec = robot.spec()
    if contact == "ground":
        for sensor in spec.sensors:
            if sensor.type == mujoco.mjtSensor.mjSENS_CONTACT:
                sensor.reftype, sensor.refname = mujoco.mjtObj.mjOBJ_GEOM, "floor"
    model = spec.compile()
    substeps = robot.control_dt / model.opt.timestep
    if abs(substeps - round(substeps)) > 1e-9:
        raise ValueError(
            f"robot {robot.name!r}: the model's timestep {model.opt.timestep} s must divide "
            f"the {robot.control_dt} s control period"
        )
    if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(
            f"robot {robot.name!r}: the model's first joint must be the torso's free joint"
        )
    if model.nu != model.nq - 7 or len(robot.action_sign) != model.nu:
        raise ValueError(
            f"robot {robot.name!r}: needs one actuator per hinge joint and one action sign per "
            f"actuator, got {model.nq - 7} joints, {model.nu} actuators, "
            f"{len(robot.action_sign)} signs"
        )
    legs = num_legs(model)
    if legs == 0 or any(model.sensor_adr[k] != k for k in range(legs)):
        raise ValueError(
            f"robot {robot.name!r}: the model's first sensors must be one contact sensor per leg"
        )
    return model, round(substeps)


def num_legs(model: mujoco.MjModel) -> int:
    """L, the contact sensors a model's sensors start with (one per leg)."""
    legs = 0
    while legs < model.nsensor and model.sensor_type[legs] == mujoco.mjtSensor.mjSENS_CONTACT:
        legs += 1
    return legs


__all__ = [
    "CONTACTS",
    "JOINT_QPOS",
    "JOINT_QVEL",
    "PhysicsBackend",
    "Trajectory",
    "available_backends",
    "backend_options",
    "load_model",
    "make_backend",
    "num_legs",
    "register_backend",
]
