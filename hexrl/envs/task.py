"""The locomotion task of Brych & Cully, for any robot (`hexrl.envs.robots`) on any backend.

An episode is T control steps (the hexapod: 333 of 15 ms, 5 s). The reward of a step is the
torso's forward (x) displacement, so the return is the distance walked. Open-loop controllers
observe the time modulo a 1 s period, closed-loop ones the robot's J joint angles. Actions are J
values, clipped to [-1, 1] and multiplied by the robot's per-actuator sign to give the controls:
for the hexapod, joint targets in radians with the lab's code's sign rule (ppo_cpp and
robot_dart, hexapod-facts §2.1):
target_i = +a_i for the hip pitch joints (i mod 3 == 1) and -a_i for the others.

`LocomotionTask` keeps the per-env episode bookkeeping (steps, start position, contact counts)
so that the TorchRL env and the Gymnasium env share one definition of the task.
"""

from __future__ import annotations

import copy
import functools
from typing import NamedTuple

import numpy as np
import torch
from tensordict import TensorDict

from hexrl._checks import check_choice, check_positive_int
from hexrl.envs.physics import JOINT_QPOS, PhysicsBackend, torso_up
from hexrl.envs.robots import HEXAPOD, Robot, get_robot

CONTROLLERS = ("open_loop", "closed_loop")
EPISODE_STEPS = HEXAPOD.episode_steps
"""The hexapod's control steps per episode: 5 s at 15 ms, the paper's "5 seconds
(corresponding to 333 time steps)"."""
_PERIOD_MS = 1000


@functools.cache
def _sign(robot: Robot, device: torch.device) -> torch.Tensor:
    # One copy per device: copying it to a GPU every step would wait on the host each time.
    return torch.tensor(robot.action_sign, dtype=torch.float64, device=device)


@functools.cache
def _sign_numpy(robot: Robot) -> np.ndarray:
    return np.array(robot.action_sign, dtype=np.float64)


def action_to_control(action: torch.Tensor, robot: str | Robot = "hexapod") -> torch.Tensor:
    """Maps actions to controls: clipped to [-1, 1], then the robot's per-actuator sign (the
    hexapod's: joint targets in radians with the lab's code's sign rule).

    Args:
        action: `[..., J]` floating-point actions.
        robot: the robot's name or `Robot`.

    Returns:
        `[..., J]` float64 controls.
    """
    control = action.to(torch.float64, copy=True)  # in place from here: one pass fewer each
    return control.clamp_(-1.0, 1.0).mul_(_sign(get_robot(robot), action.device))


def clock(steps: torch.Tensor, control_ms: int = HEXAPOD.control_ms) -> torch.Tensor:
    """The open-loop observation: time since reset modulo the 1 s period.

    Computed from integer milliseconds, so it is exact and the same on every backend.

    Args:
        steps: `[...]` int64 control steps since reset.
        control_ms: the control period in milliseconds (the hexapod's 15 by default).

    Returns:
        `[..., 1]` float32 seconds in [0, 1).
    """
    return ((steps * control_ms) % _PERIOD_MS).to(torch.float32).div(_PERIOD_MS).unsqueeze(-1)


def random_gaits(num: int, seed: int, robot: str | Robot = "hexapod") -> torch.Tensor:
    """Random periodic open-loop actions: per joint, an offset plus a 1 s sine.

    For demos, tests and benchmarks that need varied walking without a trained policy.

    Returns:
        `[num, T, J]` float32 actions (the env clips them to [-1, 1]).
    """
    robot = get_robot(robot)
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(robot.episode_steps) * (robot.control_ms / _PERIOD_MS)
    shape = (num, 1, len(robot.action_sign))
    amplitude, phase = torch.rand(shape, generator=g), torch.rand(shape, generator=g)
    offset = torch.rand(shape, generator=g) * 0.6 - 0.3
    return offset + amplitude * torch.sin(2 * torch.pi * (t[None, :, None] + phase))


def observation_dim(controller: str, robot: str | Robot = "hexapod") -> int:
    """O, the observation size: 1 for open loop, J (the hexapod's 18) for closed loop."""
    check_choice("controller", controller, CONTROLLERS)
    return 1 if controller == "open_loop" else len(get_robot(robot).action_sign)


class Transition(NamedTuple):
    """What one control step of N envs produced.

    Attributes:
        reward: `[N]` float32 forward displacement of the torso in metres.
        contact: `[N, L]` bool per-leg contact flags.
        diverged: `[N]` bool, the physics diverged (the env's state was kept from before).
        truncated: `[N]` bool, the episode reached its T steps.
    """

    reward: torch.Tensor
    contact: torch.Tensor
    diverged: torch.Tensor
    truncated: torch.Tensor


class LocomotionTask:
    """N episodes of the locomotion task over one backend, for the backend's robot.

    Args:
        backend: the physics of the N envs.
        controller: "open_loop" or "closed_loop".
        reset_noise_scale: the joint angles and velocities at reset get U(-1, 1) times this
            added; default the robot's (`Robot.reset_noise`; the hexapod's: 0.1 closed loop
            and 0 open loop, the lab's PPO code's default).
        seed: seeds the reset noise. Env i draws from its own stream, so its episodes do not
            depend on N or on the other envs.
        starts: None (default), or K: env i draws from stream `i % K` instead, so its
            episodes start as env `i % K`'s of a task with K envs and the same seed do (K
            seeded starts, repeated along the batch).
    """

    def __init__(
        self,
        backend: PhysicsBackend,
        controller: str,
        *,
        reset_noise_scale: float | None = None,
        seed: int | None = None,
        starts: int | None = None,
    ) -> None:
        check_choice("controller", controller, CONTROLLERS)
        if starts is not None:
            check_positive_int("starts", starts)
        self.starts = starts
        self.robot = backend.robot
        if reset_noise_scale is None:
            reset_noise_scale = self.robot.reset_noise[controller]
        if not (isinstance(reset_noise_scale, int | float) and reset_noise_scale >= 0):
            raise ValueError(f"reset_noise_scale must be a number >= 0, got {reset_noise_scale!r}")
        self.backend = backend
        self.controller = controller
        self.reset_noise_scale = float(reset_noise_scale)
        n, device = backend.num_envs, backend.device
        self.num_joints, self.episode_steps = backend.num_joints, self.robot.episode_steps
        self.steps = torch.zeros(n, dtype=torch.int64, device=device)
        self.contact_count = torch.zeros(n, backend.num_legs, dtype=torch.int64, device=device)
        self._x_start = torch.zeros(n, dtype=torch.float64, device=device)
        self._x = torch.zeros(n, dtype=torch.float64, device=device)
        self.rows = slice(0, n)
        """The envs this task steps, as rows of the task it is a lane of (itself: all)."""
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        """Restarts the reset-noise stream of every env from `seed`."""
        n = self.backend.num_envs
        # SeedSequence's child k depends on the seed and k alone, so env i % K's stream here is
        # env i % K's of a task with K envs.
        children = np.random.SeedSequence(seed).spawn(n if self.starts is None else self.starts)
        self._rngs = [np.random.default_rng(children[i % len(children)]) for i in range(n)]

    def state_dict(self) -> dict:
        """Episode bookkeeping, reset-noise streams and physics: resuming from it is bitwise."""
        return {
            "physics": self.backend.state_dict(),
            "steps": self.steps.cpu().clone(),
            "contact_count": self.contact_count.cpu().clone(),
            "x_start": self._x_start.cpu().clone(),
            "x": self._x.cpu().clone(),
            "rngs": [rng.bit_generator.state for rng in self._rngs],
        }

    def load_state_dict(self, state: dict) -> None:
        """Restores what `state_dict` returned, for a task with the same N.

        Raises:
            ValueError: the state is for a different number of envs.
        """
        if len(state["rngs"]) != self.backend.num_envs:
            raise ValueError(
                f"the state is for {len(state['rngs'])} envs, this task has {self.backend.num_envs}"
            )
        self.backend.load_state_dict(state["physics"])
        device = self.backend.device
        self.steps = state["steps"].to(device).clone()
        self.contact_count = state["contact_count"].to(device).clone()
        self._x_start = state["x_start"].to(device).clone()
        self._x = state["x"].to(device).clone()
        for rng, rng_state in zip(self._rngs, state["rngs"], strict=True):
            rng.bit_generator.state = rng_state

    def _reset_noise(self, rows: torch.Tensor) -> torch.Tensor:
        j = self.num_joints
        noise = torch.zeros(self.backend.num_envs, 2 * j, dtype=torch.float64)
        if self.reset_noise_scale > 0:
            # One generator per env keeps env i's noise independent of N, at the price of a
            # Python loop that runs once per episode, not per step.
            for i in rows.nonzero().flatten().tolist():
                noise[i] = torch.from_numpy(self._rngs[i].uniform(-1.0, 1.0, 2 * j))
            noise *= self.reset_noise_scale
        return noise.to(self.backend.device)

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Starts new episodes in the masked envs (`[N]` bool; default all)."""
        if mask is None:
            mask = torch.ones(self.backend.num_envs, dtype=torch.bool, device=self.backend.device)
        noise = self._reset_noise(mask.cpu())
        self.backend.reset(mask, noise[:, : self.num_joints], noise[:, self.num_joints :])
        self.steps.masked_fill_(mask, 0)
        self.contact_count.masked_fill_(mask[:, None], 0)
        x = self.backend.qpos[:, 0].to(torch.float64)
        # In place here and in `step`: a lane's tensors are views of its task's.
        self._x_start.copy_(torch.where(mask, x, self._x_start))
        self._x.copy_(torch.where(mask, x, self._x))

    def step(self, action: torch.Tensor) -> Transition:
        """Applies `[N, J]` actions (trusted: the envs check them) for one control step."""
        if self.backend.device.type == "cpu":
            return self._step_numpy(action)
        diverged = self.backend.step(action_to_control(action, self.robot))
        x = self.backend.qpos[:, 0].to(torch.float64, copy=True)
        reward = (x - self._x).to(torch.float32)
        self._x.copy_(x)
        self.steps += 1
        contact = self.backend.contact.clone()
        self.contact_count += contact
        return Transition(reward, contact, diverged.clone(), self.steps >= self.episode_steps)

    def _step_numpy(self, action: torch.Tensor) -> Transition:
        # `step` on the CPU, its operations one for one in numpy on the same buffers (the
        # tensors' `.numpy()` views): the same bits (IEEE arithmetic, casts rounded to
        # nearest), written apart because a torch call on these small tensors costs about 4
        # times numpy's, and a closed-loop evaluation steps them hundreds of times a batch.
        control = np.maximum(action.detach().numpy().astype(np.float64), -1.0)
        np.minimum(control, 1.0, out=control)
        control *= _sign_numpy(self.robot)
        diverged = self.backend.step(torch.from_numpy(control)).numpy().copy()
        x = self.backend.qpos.numpy()[:, 0].astype(np.float64)
        last = self._x.numpy()
        reward = (x - last).astype(np.float32)
        last[:] = x
        steps = self.steps.numpy()
        steps += 1
        contact = self.backend.contact.numpy().copy()
        self.contact_count.numpy()[:] += contact
        truncated = steps >= self.episode_steps
        return Transition(*map(torch.from_numpy, (reward, contact, diverged, truncated)))

    def lanes(self) -> list[LocomotionTask]:
        """The backend's lanes (`PhysicsBackend.lanes`) as tasks over their rows: each steps
        and resets only its envs, in this task's bookkeeping and reset-noise streams, and can
        step at the same time as the others from another thread. Built again after
        `load_state_dict` or `seed`, which replace what the lanes view."""
        backends = self.backend.lanes()
        if len(backends) == 1:
            return [self]
        lanes, start = [], 0
        for backend in backends:
            rows = slice(start, start + backend.num_envs)
            start = rows.stop
            lane = copy.copy(self)
            lane.backend, lane.rows, lane._rngs = backend, rows, self._rngs[rows]
            for name in ("steps", "contact_count", "_x_start", "_x"):
                setattr(lane, name, getattr(self, name)[rows])
            lanes.append(lane)
        return lanes

    def observation(self) -> torch.Tensor:
        """`[N, O]` float32: the clock (open loop) or the joint angles (closed loop)."""
        if self.controller == "open_loop":
            return clock(self.steps, self.robot.control_ms)
        if self.backend.device.type == "cpu":  # (as `_step_numpy`, for the same reason)
            return torch.from_numpy(self.backend.qpos.numpy()[:, JOINT_QPOS].astype(np.float32))
        return self.backend.qpos[:, JOINT_QPOS].to(torch.float32)

    def distance(self) -> torch.Tensor:
        """`[N]` float32 metres walked along x since the episode started."""
        if self._x.device.type == "cpu":
            return torch.from_numpy((self._x.numpy() - self._x_start.numpy()).astype(np.float32))
        return (self._x - self._x_start).to(torch.float32)

    def up(self) -> torch.Tensor:
        """`[N]` float32 vertical component of the torso's up axis (1 upright)."""
        return torso_up(self.backend.qpos)

    def descriptor(self) -> torch.Tensor:
        """`[N, L]` float32 fraction of the episode's steps each leg touched something.

        Exact fractions k / steps, not rounded to 2 decimals as the lab's DutyCycle code does:
        binning them is the archive's job.
        """
        if self.steps.device.type == "cpu":
            steps = np.maximum(self.steps.numpy(), 1).astype(np.float32)
            count = self.contact_count.numpy().astype(np.float32)
            return torch.from_numpy(count / steps[:, None])
        steps = self.steps.clamp(min=1).to(torch.float32)
        return self.contact_count.to(torch.float32) / steps[:, None]

    def run_open_loop(self, action: torch.Tensor) -> TensorDict:
        """Runs `[B, T, J]` actions as B whole episodes from the noise-free initial pose.

        See `LocomotionEnv.run_open_loop`, which checks the actions and documents the result.
        """
        batch, steps, _ = action.shape
        zeros = torch.zeros(batch, self.num_joints, dtype=torch.float64, device=action.device)
        traj = self.backend.run_episodes(action_to_control(action, self.robot), zeros, zeros)
        diverged = traj.diverged.any(1)
        num_steps = torch.where(diverged, traj.diverged.to(torch.int64).argmax(1) + 1, steps)
        descriptor = traj.contact.sum(1).to(torch.float32) / num_steps.to(torch.float32)[:, None]
        last, first = traj.qpos[:, -1].to(torch.float64), traj.qpos[:, 0].to(torch.float64)
        return TensorDict(
            distance=(last[:, 0] - first[:, 0]).to(torch.float32),
            descriptor=descriptor,
            diverged=diverged,
            up=torso_up(last),
            qpos=last,
            qvel=traj.qvel.to(torch.float64),
            batch_size=[batch],
        )
