"""The physics backend interface and its registry.

A backend simulates N hexapods from one model and knows nothing of rewards, observations or
episodes: `HexapodTask` builds those from what a backend reports. All tensors cross the
interface as torch tensors on the backend's device, so a GPU backend can hand over its arrays
without a host round trip.

Layout of a backend's generalized coordinates (fixed by `assets/hexapod.xml`):
`qpos` is `[x, y, z, qw, qx, qy, qz, 18 joint angles]` (torso position in metres, torso
orientation, joint angles in radians in leg-major order), `qvel` is `[6 torso velocities,
18 joint velocities]`.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import torch

from hexrl._checks import check_choice

HEXAPOD_XML = Path(__file__).parent / "assets" / "hexapod.xml"
"""The MJCF model every backend loads by default."""

CONTROL_DT = 0.015
"""Seconds per control step (one frame)."""
NUM_JOINTS = 18
NUM_LEGS = 6
JOINT_QPOS = slice(7, 7 + NUM_JOINTS)
"""Where the 18 joint angles sit in `qpos`."""
JOINT_QVEL = slice(6, 6 + NUM_JOINTS)
"""Where the 18 joint velocities sit in `qvel`."""


@dataclass(frozen=True)
class Trajectory:
    """Whole episodes run by `PhysicsBackend.run_episodes`, sampled once per control step.

    After a divergence the state stays at the last finite one and the contact flags are False,
    exactly as stepping the same controls one at a time leaves them.

    Attributes:
        qpos: `[B, T + 1, 25]` in the backend's `dtype`, index 0 the initial state.
        qvel: `[B, 24]` in the backend's `dtype`, at the end (of the last finite state).
        contact: `[B, T, 6]` bool, per leg, from the last physics substep of each control step.
        diverged: `[B, T]` bool, True at the control step where an episode's physics diverged
            (at most once per episode).
    """

    qpos: torch.Tensor
    qvel: torch.Tensor
    contact: torch.Tensor
    diverged: torch.Tensor


class PhysicsBackend(abc.ABC):
    """Steps N independent hexapods, one control period at a time or whole episodes at once.

    Subclasses set `num_envs`, `device`, `dtype` and `num_substeps` and implement the abstract
    methods. The state they report is in `dtype`; the task sends float64 inputs, which a
    float32 backend rounds.
    """

    num_envs: int
    device: torch.device
    dtype: torch.dtype = torch.float64
    """The state's floating-point dtype: float64 for "mujoco", float32 for "warp" (MuJoCo
    Warp's precision)."""
    num_substeps: int
    """Physics steps per 15 ms control step."""

    @abc.abstractmethod
    def reset(self, mask: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor) -> None:
        """Puts the masked envs in the initial pose, offset by the given joint state.

        The initial pose is the model's: torso at (0, 0, 0.15) m, level and at rest, time 0.

        Args:
            mask: `[N]` bool, the envs to reset; the others are left alone.
            joint_pos: `[N, 18]` float64 joint angles added to the zero pose (radians); only
                masked rows are read.
            joint_vel: `[N, 18]` float64 joint velocities (rad/s); only masked rows are read.
        """

    @abc.abstractmethod
    def step(self, target: torch.Tensor) -> torch.Tensor:
        """Advances every env by one control period, holding the joint targets.

        An env whose physics diverges (a NaN, or the engine's instability warning) keeps its
        state from before the step and reports no contact.

        Args:
            target: `[N, 18]` float64 joint targets in radians.

        Returns:
            `[N]` bool, True for the envs that diverged during this step.
        """

    @property
    @abc.abstractmethod
    def qpos(self) -> torch.Tensor:
        """`[N, 25]` `dtype` generalized positions after the last step or reset."""

    @property
    @abc.abstractmethod
    def qvel(self) -> torch.Tensor:
        """`[N, 24]` `dtype` generalized velocities after the last step or reset."""

    @property
    @abc.abstractmethod
    def contact(self) -> torch.Tensor:
        """`[N, 6]` bool, per leg, whether its lower segment touched anything in the last step.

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
            target: `[B, T, 18]` float64 joint targets, one row per control step.
            joint_pos: `[B, 18]` float64 initial joint offsets.
            joint_vel: `[B, 18]` float64 initial joint velocities.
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

    def close(self) -> None:  # noqa: B027 (optional hook: most backends have nothing to free)
        """Frees threads or device memory; the backend can't be used afterwards."""


CONTACTS = ("any", "ground")
"""What a leg's contact flag counts: "any" contact of its lower leg (tibia or foot) with
anything, as the lab's descriptor code does (hexapod-facts §6.3, the configs' choice), or
only its contacts with the "floor" geom, as the paper's text words it."""


def load_model(
    model_path: str | Path | None = None, *, contact: str = "any"
) -> tuple[mujoco.MjModel, int]:
    """The MJCF model (default: `HEXAPOD_XML`) and its physics steps per control step.

    Args:
        model_path: the MJCF file.
        contact: "any", or "ground": the model's contact sensors then count only contacts
            with the geom named "floor" (the dynamics are the same).

    Raises:
        ValueError: the model's timestep does not divide the 15 ms control period, or an
            unknown `contact`.
    """
    check_choice("contact", contact, CONTACTS)
    spec = mujoco.MjSpec.from_file(str(model_path or HEXAPOD_XML))
    if contact == "ground":
        for sensor in spec.sensors:
            if sensor.type == mujoco.mjtSensor.mjSENS_CONTACT:
                sensor.reftype, sensor.refname = mujoco.mjtObj.mjOBJ_GEOM, "floor"
    model = spec.compile()
    substeps = CONTROL_DT / model.opt.timestep
    if abs(substeps - round(substeps)) > 1e-9:
        raise ValueError(
            f"the model's timestep {model.opt.timestep} s must divide the {CONTROL_DT} s "
            "control period"
        )
    return model, round(substeps)


_BACKENDS: dict[str, Callable[..., PhysicsBackend]] = {}


def register_backend(name: str, factory: Callable[..., PhysicsBackend]) -> None:
    """Makes `factory(num_envs=..., **kwargs)` available as `make_backend(name, ...)`."""
    _BACKENDS[name] = factory


def available_backends() -> list[str]:
    """The registered backend names."""
    return sorted(_BACKENDS)


def make_backend(name: str, *, num_envs: int, **kwargs: object) -> PhysicsBackend:
    """Builds the backend registered under `name`.

    Raises:
        ValueError: no backend has that name.
    """
    check_choice("backend", name, available_backends())
    return _BACKENDS[name](num_envs=num_envs, **kwargs)
