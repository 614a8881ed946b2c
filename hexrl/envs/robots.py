"""Robots: a MuJoCo model with one contact sensor per leg, and the task's timing around it.

A `Robot` is what the physics backends and `LocomotionTask` need to know of a legged robot: its
model (a free-floating torso, then hinge joints, one actuator per joint; its first sensors one
contact sensor per leg), its control period, its episode length, how actions map to controls and
its default reset noise. Two are registered: the hexapod (the lab's robot model) and
Gymnasium's Ant.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import mujoco

from hexrl._checks import check_choice
from hexrl._gym import register_id

HEXAPOD_XML = Path(__file__).parent / "assets" / "hexapod.xml"
"""The hexapod's MJCF model."""


@dataclass(frozen=True, eq=False)  # compared and hashed by identity
class Robot:
    """A legged robot and its locomotion task's timing.

    Attributes:
        name: the registered name (`make_env(name)`).
        spec: builds the model's `MjSpec`: the first joint is the torso's free joint, every
            other joint a hinge with one actuator, and the first sensors are one contact
            sensor per leg (`data="found"`), counting contacts of the leg's lower segment.
        control_dt: seconds per control step (one frame); the model's timestep divides it.
        episode_steps: T, control steps per episode.
        action_sign: per actuator, the sign that maps a clipped action in [-1, 1] to its
            control (a joint target or a torque, as the model's actuators take it).
        reset_noise: the default reset noise scale per controller.
        about: where the model and its task come from, for docs and errors.
    """

    name: str
    spec: Callable[[], mujoco.MjSpec]
    control_dt: float
    episode_steps: int
    action_sign: tuple[float, ...]
    reset_noise: dict[str, float] = field(
        default_factory=lambda: {"open_loop": 0.0, "closed_loop": 0.0}
    )
    about: str = ""

    @property
    def control_ms(self) -> int:
        """The control period in whole milliseconds (the open-loop clock counts in them)."""
        return round(self.control_dt * 1000)


def _hexapod_spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(HEXAPOD_XML))


ANT_FEET = ("left_ankle_geom", "right_ankle_geom", "third_ankle_geom", "fourth_ankle_geom")
"""The geoms of the Ant's four lower legs, in ant.xml's order (its bodies `front_left_leg`,
`front_right_leg`, `back_leg`, `right_back_leg`, at +x+y, -x+y, -x-y and +x-y of the torso):
the legs whose ground contact the descriptor counts."""


def ant_xml_path() -> Path:
    """Gymnasium's `ant.xml`, read from the installed gymnasium package (not copied)."""
    return Path(str(resources.files("gymnasium.envs.mujoco") / "assets" / "ant.xml"))


def _ant_spec() -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(ant_xml_path()))
    # Warmstart off, as in hexapod.xml: mujoco.rollout zeroes it at each call, so with it on a
    # step-by-step episode and a whole-episode call would differ in the last bits.
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_WARMSTART
    for k, geom in enumerate(ANT_FEET):
        sensor = spec.add_sensor(name=f"contact_leg_{k}", type=mujoco.mjtSensor.mjSENS_CONTACT)
        sensor.objtype, sensor.objname = mujoco.mjtObj.mjOBJ_GEOM, geom
        # As the hexapod's `data="found"` parses: the number of contacts found, one value.
        sensor.intprm[0], sensor.intprm[1], sensor.intprm[2] = 1, 0, 1
    return spec


HEXAPOD = Robot(
    name="hexapod",
    spec=_hexapod_spec,
    control_dt=0.015,
    episode_steps=333,
    # The lab's code's sign rule (hexapod-facts §2.1): +a for the hip pitch joints, -a otherwise.
    action_sign=(-1.0, 1.0, -1.0) * 6,
    # The lab's PPO code's default (ppo_cpp `--rn`, hexapod-facts §3); the paper's text
    # states none, and its MAP-Elites code is not public.
    reset_noise={"open_loop": 0.0, "closed_loop": 0.1},
    about="the lab's 18-joint hexapod model (assets/hexapod.xml): 5 s episodes of 15 ms steps",
)

ANT = Robot(
    name="ant",
    spec=_ant_spec,
    # Gymnasium's Ant-v5: timestep 10 ms, frame_skip 5.
    control_dt=0.05,
    # hexrl's choice, 12.5 s: Gymnasium's Ant-v5 runs 1,000 steps, QD papers' ant-uni 100 to
    # 1,000; at 250, a 3 M-frame MAP-Elites run is 58 generations of 200.
    episode_steps=250,
    action_sign=(1.0,) * 8,  # the actions are the motors' controls (torque / 150 N m)
    # hexrl's choice: deterministic episodes, as the paper's task ("the
    # environment is deterministic").
    reset_noise={"open_loop": 0.0, "closed_loop": 0.0},
    about="Gymnasium's Ant (8 joints, 4 legs, ant.xml from the gymnasium package): 12.5 s "
    "episodes of 50 ms steps",
)

_ROBOTS: dict[str, Robot] = {}


def register_robot(robot: Robot, *, gym_id: str | None = None) -> None:
    """Makes `robot` available by its name to the backends, `make_env` and run configs
    (`env.name`), and, with `gym_id` (e.g. "myrobots/Walker-v0"), to `gymnasium.make` as a
    single Gymnasium env."""
    _ROBOTS[robot.name] = robot
    if gym_id is not None:
        register_id(gym_id, robot.name, robot.episode_steps)


def available_robots() -> list[str]:
    """The registered robot names."""
    return sorted(_ROBOTS)


def get_robot(robot: str | Robot) -> Robot:
    """The robot registered under a name (a `Robot` is returned as is).

    Raises:
        ValueError: no robot has that name.
    """
    if isinstance(robot, Robot):
        return robot
    check_choice("robot", robot, available_robots())
    return _ROBOTS[robot]


register_robot(HEXAPOD)
register_robot(ANT)
