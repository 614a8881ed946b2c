"""`LocomotionEnv`: the locomotion task as a batched TorchRL environment, for any robot;
`HexapodEnv` and `AntEnv` fix the robot."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from hexrl._checks import check_positive_int, check_tensor
from hexrl.envs.backends import available_cores
from hexrl.envs.contract import DirectStep
from hexrl.envs.physics import PhysicsBackend, make_backend
from hexrl.envs.task import LocomotionTask, Transition, clock, observation_dim


class LocomotionEnv(EnvBase):
    """N robots walking along x, stepped together by a physics backend; the task contract's
    reference implementation (`hexrl.envs.contract`).

    Episodes end after the robot's T control steps (`truncated`; the hexapod: 333 of 15 ms),
    or early where the physics diverged (`terminated` and `diverged`); the other envs carry on.
    Partial resets go through `"_reset"`, as TorchRL's rollouts and collectors send it.

    Args:
        robot: a registered robot (`hexrl.envs.robots`): "hexapod" or "ant".
        controller: "closed_loop" (observes the J joint angles) or "open_loop" (observes the
            time modulo 1 s).
        num_envs: N, the batch size.
        backend: the physics backend's registered name; see `hexrl.envs.available_backends`.
        reset_noise_scale: U(-1, 1) times this is added to the joint angles and velocities at
            reset; default the robot's (the hexapod: 0.1 closed loop, 0 open loop, the paper's
            PPO code's default; the paper's text states no reset noise, and its MAP-Elites code
            is not public; the Ant: 0).
        num_threads: threads of the "mujoco" backend's pool; default all cores this process
            may use ("warp" takes none).
        seed: seeds the reset noise; env i's episodes depend only on the seed and on i.
        starts: None (default), or K: env i starts its episodes as env `i % K` of an env with
            K envs and the same seed does (the task contract's repeated starts: K seeded
            starts along the batch, e.g. to evaluate many policies from the same K starts).
        device: the backend's device; default the backend's own ("cpu" for "mujoco", "cuda"
            for "warp", which also runs on "cpu").
        contact: "any" (default): a leg's contact flag counts any contact of its lower leg, as
            the lab's descriptor code does; "ground": only its contacts with the floor, as the
            paper's text words it ("in contact with the ground").
        backend_options: further keyword arguments of the backend (e.g. Warp's `nconmax`).

    Keys (shapes for the batch `[N]`, J joints and L legs; all but `action` are written by
    `reset` and `step`):
        action: `[N, J]` float32 actions, clipped to [-1, 1] (the hexapod's: joint commands
            in radians).
        observation: `[N, O]` float32, O = 1 (open loop: seconds modulo 1) or J (closed loop:
            joint angles, radians, in the model's joint order; the hexapod's leg-major: leg
            k's yaw, pitch, knee at 3k, 3k+1, 3k+2).
        reward: `[N, 1]` float32 forward displacement of the torso in this step, metres.
        contact: `[N, L]` bool, per leg, whether its lower segment touched anything (the floor
            only, with `contact="ground"`) in this step.
        descriptor: `[N, L]` float32, per leg, the fraction of this episode's steps in
            contact; where `done` is set it is the episode's descriptor.
        distance: `[N, 1]` float32 metres walked along x since reset (the sum of the episode's
            rewards); where `done` is set it is the episode's fitness.
        up: `[N, 1]` float32, the vertical component of the torso's up axis: 1 upright, -1
            upside down (the task contract's optional `up_key`; the paper's "tip-over" gait
            ends below 0).
        diverged: `[N, 1]` bool, the physics went unstable in this step (the state was kept
            from before the step, the reward is 0).
        done, terminated, truncated: `[N, 1]` bool; truncated at T steps, terminated on
            divergence, done = either.

    Examples:
        >>> env = LocomotionEnv(robot="ant", controller="open_loop", num_envs=2, num_threads=1)
        >>> env.episode_steps, env.action_spec.shape, env.observation_spec["descriptor"].shape
        (250, torch.Size([2, 8]), torch.Size([2, 4]))
    """

    fitness_key = "distance"
    fitness_unit = "m"
    descriptor_key = "descriptor"
    up_key = "up"
    batch_locked = True

    def __init__(
        self,
        *,
        robot: str = "hexapod",
        controller: str = "closed_loop",
        num_envs: int = 1,
        backend: str = "mujoco",
        reset_noise_scale: float | None = None,
        num_threads: int | None = None,
        seed: int | None = None,
        device: str | torch.device | None = None,
        contact: str = "any",
        backend_options: dict | None = None,
        starts: int | None = None,
    ) -> None:
        check_positive_int("num_envs", num_envs)
        obs_dim = observation_dim(controller, robot)
        where = {} if device is None else {"device": device}
        physics = make_backend(
            backend,
            num_envs=num_envs,
            robot=robot,
            num_threads=num_threads,
            contact=contact,
            options=backend_options,
            **where,
        )
        self.robot = physics.robot
        self.backend_options = dict(backend_options or {})
        """The backend's further keyword arguments, as given."""
        self.settings = {
            "robot": robot,
            "controller": controller,
            "num_envs": num_envs,
            "backend": backend,
            "reset_noise_scale": reset_noise_scale,
            "num_threads": num_threads,
            "seed": seed,
            "device": str(physics.device),
            "contact": contact,
            "backend_options": self.backend_options,
            "starts": starts,
        }
        """The constructor's arguments: `type(env)(**env.settings)` builds a twin (in another
        process, too)."""
        self.contact_kind = contact
        """What the contact flags (and so the descriptor) count: "any" or "ground"."""
        super().__init__(device=physics.device, batch_size=torch.Size([num_envs]))
        self.controller = controller
        self.backend_name = backend
        """The backend's registered name."""
        self.task = LocomotionTask(
            physics, controller, reset_noise_scale=reset_noise_scale, seed=seed, starts=starts
        )
        self.episode_steps = self.frames_per_episode = self.robot.episode_steps
        """T: episodes end by then, and an algorithm charges T frames per episode."""
        self._make_specs(num_envs, obs_dim)

    def worker_settings(self, num_envs: int, workers: int) -> dict:
        """The settings of one of `workers` twins in other processes with `num_envs` envs each
        (the task contract's): no seed, and on MuJoCo's engine the env's physics threads (a
        study gives each run some; by default every core) shared out among them."""
        settings = {**self.settings, "num_envs": num_envs, "seed": None}
        if self.settings["backend"] == "mujoco":
            cores = self.settings["num_threads"] or available_cores()
            settings["num_threads"] = max(1, cores // workers)
        return settings

    @property
    def observation_name(self) -> str:
        """What the policy observes: "clock" (open loop) or "joint_angles" (closed loop)."""
        return "clock" if self.controller == "open_loop" else "joint_angles"

    @property
    def backend(self) -> PhysicsBackend:
        """The physics backend stepping the N envs."""
        return self.task.backend

    def _make_specs(self, n: int, obs_dim: int) -> None:
        flag = {"n": 2, "shape": (n, 1), "dtype": torch.bool, "device": self.device}
        legs, joints = self.backend.num_legs, self.backend.num_joints
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, obs_dim), device=self.device),
            contact=Categorical(2, shape=(n, legs), dtype=torch.bool, device=self.device),
            descriptor=Bounded(0.0, 1.0, shape=(n, legs), device=self.device),
            distance=Unbounded(shape=(n, 1), device=self.device),
            up=Bounded(-1.0, 1.0, shape=(n, 1), device=self.device),
            diverged=Categorical(**flag),
            shape=(n,),
            device=self.device,
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, joints), device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), device=self.device)
        self.done_spec = Composite(
            done=Categorical(**flag),
            terminated=Categorical(**flag),
            truncated=Categorical(**flag),
            shape=(n,),
            device=self.device,
        )

    def _output(self, contact, diverged, terminated, truncated, reward=None) -> TensorDict:
        out = TensorDict(
            observation=self.task.observation(),
            contact=contact,
            descriptor=self.task.descriptor(),
            distance=self.task.distance()[:, None],
            up=self.task.up()[:, None],
            diverged=diverged[:, None],
            done=(terminated | truncated)[:, None],
            terminated=terminated[:, None],
            truncated=truncated[:, None],
            batch_size=self.batch_size,
            device=self.device,
        )
        if reward is not None:
            out["reward"] = reward[:, None]
        return out

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDict:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is not None:
            mask = mask.reshape(self.batch_size)
        self.task.reset(mask)
        no = torch.zeros(self.batch_size, dtype=torch.bool, device=self.device)
        return self._output(self.task.backend.contact.clone(), no, no, no)

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        action = tensordict.get("action", None)
        if action is None:
            raise KeyError("the input tensordict has no 'action' entry")
        t = self._step_task(action)
        return self._output(t.contact, t.diverged, t.diverged, t.truncated, t.reward)

    def _step_task(self, action: torch.Tensor, task: LocomotionTask | None = None) -> Transition:
        """One control step of the task (or of one of its lanes) on `[n, J]` actions,
        checked (`step` is this and `_output`)."""
        task = self.task if task is None else task
        # On a GPU the finiteness check would wait for the device every step; a NaN action
        # there makes the physics diverge instead, which ends the episode (`terminated`).
        check_tensor(
            "action",
            action,
            (task.backend.num_envs, self.backend.num_joints),
            self.device,
            finite=self.device.type == "cpu",
        )
        return task.step(action)

    def direct_reset(self, mask: torch.Tensor | None = None) -> torch.Tensor:
        """The task contract's direct reset: starts new episodes in the envs `mask` `[N]` bool
        selects (None: all), as `reset` does, and returns every env's `[N, O]` observation."""
        return DirectLane(self, self.task).direct_reset(mask)

    def direct_step(self, action: torch.Tensor) -> DirectStep:
        """The task contract's direct step: `step` on `[N, J]` actions (checked as `step`
        checks them), returning its entries without the TensorDict around them."""
        return DirectLane(self, self.task).direct_step(action)

    def direct_lanes(self) -> list[DirectLane]:
        """The task contract's lanes: one per physics thread on the "mujoco" backend (at most
        one per env; one lane elsewhere), each with the direct step over its block of rows.
        Build them again after `set_state` or `set_seed`."""
        return [DirectLane(self, task) for task in self.task.lanes()]

    def _set_seed(self, seed: int | None) -> None:
        self.task.seed(seed)

    def run_open_loop(self, action: torch.Tensor) -> TensorDict:
        """The fast path for open-loop controllers: B whole episodes in one physics call.

        Bitwise identical to resetting an env with `reset_noise_scale=0` and stepping it
        through the same actions, and independent of the N stepped envs (which it leaves alone).

        Args:
            action: `[B, T, J]` actions for T <= `episode_steps` control steps, any B.

        Returns:
            TensorDict `[B]`: `distance` `[B]` float32 metres, `descriptor` `[B, L]` float32,
            `diverged` `[B]` bool, `up` `[B]` float32 at the end, final `qpos` `[B, Q]` and
            `qvel` `[B, V]` float64.
        """
        j, t_max = self.backend.num_joints, self.episode_steps
        is_batch = isinstance(action, torch.Tensor) and action.dim() == 3
        if not (is_batch and action.shape[0] >= 1 and 1 <= action.shape[1] <= t_max):
            got = list(action.shape) if isinstance(action, torch.Tensor) else type(action).__name__
            raise ValueError(
                f"action must have shape [B, T, {j}] with B >= 1 and 1 <= T <= {t_max}, got {got}"
            )
        check_tensor("action", action, (*action.shape[:2], j), self.device)
        return self.task.run_open_loop(action)

    def fixed_observations(self) -> torch.Tensor | None:
        """`[T, 1]` the clock every open-loop episode sees where there is no reset noise;
        None closed loop or with reset noise (the task contract's fast path)."""
        if self.controller != "open_loop" or self.task.reset_noise_scale != 0:
            return None
        return clock(torch.arange(self.episode_steps, device=self.device), self.robot.control_ms)

    def run_fixed(self, action: torch.Tensor) -> TensorDict:
        """The task contract's fast path: `run_open_loop`."""
        return self.run_open_loop(action)

    def like(
        self, num_envs: int, *, seed: int | None = None, starts: int | None = None
    ) -> LocomotionEnv:
        """A new env of this robot, controller, backend, device, contact rule, reset noise and
        threads, with `num_envs` envs (the task contract's copy, for evaluations), its starts
        repeated every `starts` envs if given (the contract's repeated starts)."""
        return type(self)(**{**self.settings, "num_envs": num_envs, "seed": seed, "starts": starts})

    def get_state(self) -> dict:
        """Everything the N envs need to continue bitwise: physics, episode counters and each
        env's reset-noise stream, as tensors, ints and dicts that
        `torch.load(weights_only=True)` accepts.

        Not `state_dict`: `nn.Module.state_dict` keeps its meaning (the module's buffers).
        """
        return self.task.state_dict()

    def set_state(self, state: dict) -> None:
        """Restores what `get_state` returned, for an env with the same N and backend."""
        self.task.load_state_dict(state)

    def close(self, *, raise_if_closed: bool = True) -> None:
        if not self.is_closed:
            self.task.backend.close()
        super().close(raise_if_closed=raise_if_closed)


class HexapodEnv(LocomotionEnv):
    """The paper's 18-joint hexapod: `LocomotionEnv(robot="hexapod", ...)`; 333 control steps
    of 15 ms, 6 legs, observations 1 (open loop) or 18 (closed loop).

    Examples:
        >>> env = HexapodEnv(controller="open_loop", num_envs=4, num_threads=1)
        >>> td = env.rollout(333, break_when_any_done=False)
        >>> td["next", "distance"].shape, td["next", "done"][:, -1].all().item()
        (torch.Size([4, 333, 1]), True)
        >>> result = env.run_open_loop(torch.zeros(2, 333, 18))
        >>> result["descriptor"].shape
        torch.Size([2, 6])
    """

    def __init__(self, *, robot: str = "hexapod", **kwargs) -> None:
        _check_robot(robot, "hexapod", "HexapodEnv")
        super().__init__(robot="hexapod", **kwargs)


class AntEnv(LocomotionEnv):
    """Gymnasium's Ant (model read from the gymnasium package) on hexrl's task, the one QD
    papers call ant-uni: `LocomotionEnv(robot="ant", ...)`.

    8 joints driven by torque motors (an action is a motor's control in [-1, 1], 150 N m at
    1), 4 legs; 250 control steps of 50 ms (12.5 s; Gymnasium's Ant-v5 control period, hexrl's
    episode length); reward the torso's forward x displacement; descriptor the fraction of
    steps each foot (lower leg) touches the ground. No healthy-state termination (Gymnasium's
    Ant ends an episode when the torso leaves z in [0.2, 1]; here only a divergence ends one
    early), and no reset noise by default (Gymnasium's adds 0.1).

    Examples:
        >>> env = AntEnv(controller="closed_loop", num_envs=2, num_threads=1)
        >>> env.observation_spec["observation"].shape, env.action_spec.shape
        (torch.Size([2, 8]), torch.Size([2, 8]))
    """

    def __init__(self, *, robot: str = "ant", **kwargs) -> None:
        _check_robot(robot, "ant", "AntEnv")
        super().__init__(robot="ant", **kwargs)


def _check_robot(robot: object, name: str, cls: str) -> None:
    robot_name = getattr(robot, "name", robot)
    if robot_name != name:
        raise ValueError(f"{cls} is the {name}'s env, got robot={robot_name!r}")


class DirectLane:
    """A block of a `LocomotionEnv`'s envs, rows `rows` of its N, with the task contract's
    direct step over them (`LocomotionEnv.direct_lanes`): `direct_reset(mask)` and
    `direct_step(action)` as the env's, on `[n]` masks and `[n, J]` actions of its n envs.
    Lanes share the env's state, and may step at the same time from different threads."""

    def __init__(self, env: LocomotionEnv, task: LocomotionTask) -> None:
        self.env, self.task, self.rows = env, task, task.rows

    def direct_reset(self, mask: torch.Tensor | None = None) -> torch.Tensor:
        self.task.reset(mask)
        return self.task.observation()

    def direct_step(self, action: torch.Tensor) -> DirectStep:
        t = self.env._step_task(action, self.task)
        task = self.task
        return DirectStep(
            task.observation(), t.reward, t.diverged, t.truncated, task.distance(),
            task.descriptor(),
        )  # fmt: skip
