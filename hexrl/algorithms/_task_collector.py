"""`TaskCollector`: PPO's batches from a task env's direct step, in one loop.

Written by hand for the same reason as `GymCollector`: on the paper's closed-loop settings
(512 envs x 64 steps a batch) TorchRL's `Collector`, `TransformedEnv` and the env's
TensorDicts cost about 4 ms a step around about 12 ms of physics, most of it per-call work
that does not grow with the envs; a partial reset, which staggered starts bring at almost
every step, goes through the same stack again. The loop here calls the env's direct step
(the task contract's `direct_step` and `direct_reset`, which do what `step` and `reset` do
without the TensorDicts), the actor's sampler and
the transforms' tensor functions (`StaggeredStarts.advance`, `NormalizeObservation.observe`,
`ScaleReward.scale`) in the order the `TransformedEnv` applies them, and hands back the
TensorDict the `Collector` would have: every key PPO reads, bitwise
(tests/algorithms/test_task_collector.py).

It takes the pipeline `PPO` builds on a task env with a direct step (`LocomotionEnv`, any
robot) on the CPU and nothing else; `task_pipeline` says why any other env is not one (PPO
then uses TorchRL's `Collector`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs import EnvBase, RewardSum, TransformedEnv

from hexrl.algorithms._collector_state import is_torchrl_state
from hexrl.algorithms._loop_collector import NEXT_KEYS, LoopCollector, flat_transforms
from hexrl.envs.contract import TaskEnv, has_direct_step
from hexrl.envs.normalization import NormalizeObservation, ScaleReward
from hexrl.envs.stagger import StaggeredStarts

_ORDER = (StaggeredStarts, RewardSum, NormalizeObservation, ScaleReward)
"""The transforms the loop applies, in the only order it applies them (`PPO`'s)."""


@dataclass
class _Pipeline:
    """A `TransformedEnv` over a task env with a direct step, taken apart."""

    base: TaskEnv
    transforms: list[Any]
    """In `_ORDER`."""


def task_pipeline(env: EnvBase) -> _Pipeline | str:
    """`env` taken apart for `TaskCollector`, or why it can't be: a task env with the
    contract's direct step, on the CPU, inside `TransformedEnv`s of the transforms in
    `_ORDER`, each at most once."""
    transforms: list[Any] = []
    while isinstance(env, TransformedEnv):
        transforms = flat_transforms(env.transform) + transforms
        env = env.base_env
    if not has_direct_step(env):
        return (
            f"the env is a {type(env).__name__}, which does not offer the task contract's "
            "direct step (hexrl.envs.contract)"
        )
    if env.device != torch.device("cpu"):
        return f"the env is on {env.device}, not the CPU"
    for t in transforms:
        if isinstance(t, RewardSum) and (t.in_keys, t.out_keys) != (["reward"], ["episode_reward"]):
            return "its RewardSum sums other keys than reward into episode_reward"
        if not isinstance(t, _ORDER):
            return f"it has a {type(t).__name__} transform, which TaskCollector does not apply"
    ranks = [next(i for i, kind in enumerate(_ORDER) if isinstance(t, kind)) for t in transforms]
    if ranks != sorted(set(ranks)):
        return "its transforms are not in the order " + ", ".join(k.__name__ for k in _ORDER)
    return _Pipeline(env, transforms)


class TaskCollector(LoopCollector):
    """Yields `[N, T]` TensorDicts of `frames_per_batch` frames, as TorchRL's `Collector` on
    the same env and policy would: `observation`, `action`, `action_log_prob`, and under
    `"next"` the `observation`, `reward`, `done`, `terminated`, `truncated`, `distance` (the
    env's fitness), and `episode_reward` and `shortened` where `RewardSum` and
    `StaggeredStarts` are there, after the env's transforms. Envs whose episode ended are
    reset before the next step, as `Collector` does.

    Args:
        env: the `TransformedEnv` PPO collects from (`task_pipeline` must accept it).
        policy: `[N, O]` observations to `[N, A]` actions and `[N]` log-probabilities (PPO's
            `GaussianSampler`), called under `no_grad`.
        frames_per_batch: a multiple of N.

    Raises:
        ValueError: an env `task_pipeline` does not accept, naming why.
    """

    def __init__(self, env: EnvBase, policy: nn.Module, frames_per_batch: int) -> None:
        super().__init__(env, policy, task_pipeline)
        pipeline = self.pipeline
        self._base, self.transforms = pipeline.base, pipeline.transforms
        self._done_shape = tuple(self._base.full_done_spec["done"].shape)  # [N, 1]
        self.steps = frames_per_batch // self._base.batch_size.numel()
        self.reset()

    def reset(self) -> None:
        """Resets every env and the transforms' per-episode state, as `env.reset()` does."""
        self._observation = self._reset_observation(None)
        self._episode_reward = torch.zeros(self._done_shape)

    def state_dict(self) -> dict[str, Any]:
        """The counters and the current step's observations and episode returns (the env's
        own state is the env's `get_state`)."""
        return {
            "by": "TaskCollector",
            "frames": self.frames,
            "iter": self.iterations,
            "carrier": {
                "observation": self._observation.clone(),
                "episode_reward": self._episode_reward.clone(),
            },
        }

    def load_state_dict(self, state: dict[str, Any], *, carrier: bool = True) -> None:
        """Restores what `state_dict` returned, or a TorchRL `Collector`'s state from
        `hexrl.algorithms._collector_state` (whose carrier holds the same two entries, and
        whose `iter` is the last batch's index, from 0: one less than the batches counted);
        the counters alone if not `carrier`."""
        self.frames, self.iterations = state["frames"], state["iter"] + is_torchrl_state(state)
        if not carrier:
            return
        self._observation = state["carrier"]["observation"].clone()
        self._episode_reward = state["carrier"]["episode_reward"].clone()

    def _reset_observation(self, mask: torch.Tensor | None) -> torch.Tensor:
        """Resets the envs `mask` `[N, 1]` selects (None: all) and returns `[N, O]` their
        observations as the transforms' `_reset` give them: normalised, not counted in the
        statistics; the ended envs' discounted returns restart."""
        observation = self._base.direct_reset(None if mask is None else mask.reshape(-1))
        return self.at_reset(observation, mask)

    def _collect(self) -> TensorDict:
        fitness = self._base.fitness_key
        keys = ("observation", "action", "action_log_prob", "next_observation", *NEXT_KEYS)
        keys += (fitness, "shortened", "episode_reward")
        out: dict[str, list[torch.Tensor | None]] = {key: [] for key in keys}
        shape = self._done_shape
        obs, episode_reward = self._observation, self._episode_reward
        for _ in range(self.steps):
            action, log_prob = self.policy(obs)
            t = self._base.direct_step(action)
            terminated = t.terminated.reshape(shape)
            next_obs, score = t.observation, t.fitness.reshape(shape)
            next_obs, reward, truncated, done, episode_reward, shortened = self.after_step(
                next_obs, t.reward.reshape(shape), terminated, t.truncated.reshape(shape),
                episode_reward,
            )  # fmt: skip
            values = (obs, action, log_prob, next_obs, reward, terminated, truncated, done)
            values += (score, shortened, episode_reward)
            for key, value in zip(keys, values, strict=True):
                out[key].append(value)
            obs = next_obs
            if done.any():
                obs = torch.where(done, self._reset_observation(done), obs)
                episode_reward = torch.where(done, 0.0, episode_reward)
        self._observation, self._episode_reward = obs, episode_reward
        return self.stack(out, (shape[0],), more_next=(fitness,))
