"""`record_episodes`: a policy's episodes on a task env, with the robot's pose at every step."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torchrl.envs.utils import step_mdp

from hexrl.envs.locomotion import LocomotionEnv


@dataclass(frozen=True)
class Recording:
    """N episodes, step by step.

    Attributes:
        qpos: `[N, T + 1, Q]` float64 poses (index 0 the initial one), in the physics
            backends' layout; after an episode's end (a divergence) its last pose repeats.
        distance: `[N, T + 1]` the fitness so far (metres along x for the robots).
        descriptor: `[N, D]` the episodes' descriptors at their end.
        length: `[N]` int64 steps each episode ran (T unless it diverged).
        control_dt: seconds per step.
        robot: the robot's name.
    """

    qpos: torch.Tensor
    distance: torch.Tensor
    descriptor: torch.Tensor
    length: torch.Tensor
    control_dt: float
    robot: str

    @property
    def num_episodes(self) -> int:
        return self.qpos.shape[0]


def record_episodes(
    env: LocomotionEnv, policy: Callable[[torch.Tensor], torch.Tensor]
) -> Recording:
    """Runs one episode in each of a robot env's N envs with `policy` and records the poses.

    Steps the env with TorchRL's `step` and `step_mdp` rather than `env.rollout`, whose
    callback runs after the automatic reset and not after the last step, so it sees neither
    the final pose nor a diverged episode's last one.

    Args:
        env: a robot's env (`hexrl.make_env`, any backend and device); its seed and reset
            noise decide the starting states.
        policy: maps observations `[N, O]` to actions `[N, A]`, e.g. `Algorithm.policy()`.

    Raises:
        ValueError: an env that is not a `LocomotionEnv` (it has no robot poses to record).
    """
    if not isinstance(env, LocomotionEnv):
        raise ValueError(
            f"env must be a robot's LocomotionEnv (hexrl.make_env), got {type(env).__name__}: "
            "only a robot env has poses to draw"
        )
    if isinstance(policy, torch.nn.Module) and env.device != torch.device("cpu"):
        policy = copy.deepcopy(policy).to(env.device)
    n, steps = env.batch_size[0], env.episode_steps
    qpos = torch.empty(n, steps + 1, env.backend.qpos.shape[-1], dtype=torch.float64)
    distance = torch.zeros(n, steps + 1)
    length = torch.full((n,), steps, dtype=torch.int64)
    running = torch.ones(n, dtype=torch.bool)
    td = env.reset()
    qpos[:, 0] = env.backend.qpos.cpu()
    descriptor = td[env.descriptor_key].cpu().clone()
    with torch.no_grad():
        for t in range(steps):
            td = env.step(td.set("action", policy(td["observation"])))
            nxt = td["next"]
            qpos[:, t + 1] = torch.where(running[:, None], env.backend.qpos.cpu(), qpos[:, t])
            score = nxt[env.fitness_key].reshape(n).cpu()
            distance[:, t + 1] = torch.where(running, score, distance[:, t])
            descriptor[running] = nxt[env.descriptor_key].cpu()[running]
            done = nxt["done"].reshape(n).cpu()
            length[running & done] = t + 1
            running &= ~done
            td = step_mdp(td)
    return Recording(qpos, distance, descriptor, length, env.robot.control_dt, env.robot.name)
