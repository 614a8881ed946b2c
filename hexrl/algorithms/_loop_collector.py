"""`LoopCollector`: what hexrl's hand-written collectors (`TaskCollector`, `GymCollector`)
share: the part of TorchRL's collector interface PPO uses (iteration, frame and iteration
counters, `reset`, `update_policy_weights_`, `shutdown`), the env's transforms applied in
their order after a step and at a reset, and the batch stacked as TorchRL's `Collector`
yields it."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs import DoubleToFloat, EnvBase, RewardSum
from torchrl.envs.transforms import Compose

from hexrl.algorithms._collector_state import private
from hexrl.envs.normalization import NormalizeObservation, ScaleReward
from hexrl.envs.stagger import StaggeredStarts

NEXT_KEYS = ("reward", "terminated", "truncated", "done")
"""What a step gives under `"next"` besides the observation, in the loops' order."""


def flat_transforms(transform: Any) -> list[Any]:
    """A transform's leaves, `Compose`s taken apart, in the order they apply."""
    if isinstance(transform, Compose):
        return [leaf for child in transform for leaf in flat_transforms(child)]
    return [transform]


class LoopCollector(ABC):
    """Yields `_collect()`'s batches under `no_grad`, counting their frames.

    Subclasses set `steps` (per env and batch) and `transforms` (the env's, in the order the
    `TransformedEnv` applies them), implement `_collect` and `reset`, and call `reset()` at
    the end of their `__init__`.
    """

    steps: int
    transforms: list[Any]

    def __init__(
        self, env: EnvBase, policy: nn.Module, take_apart: Callable[[EnvBase], Any]
    ) -> None:
        """`take_apart(env)` gives the env taken apart for the loop (kept as `pipeline`), or
        why the loop can't step it.

        Raises:
            ValueError: `take_apart` returned why the loop can't step `env`.
        """
        pipeline = take_apart(env)
        if isinstance(pipeline, str):
            raise ValueError(f"{type(self).__name__} can't step this env: {pipeline}")
        self.env, self.policy, self.pipeline = env, policy, pipeline
        self.frames = 0
        self.iterations = 0

    def __iter__(self) -> LoopCollector:
        return self

    def __next__(self) -> TensorDict:
        with torch.no_grad():
            data = self._collect()
        self.frames += data.numel()
        self.iterations += 1
        return data

    @abstractmethod
    def _collect(self) -> TensorDict:
        """One batch: `[*B, steps]` frames of the env, as TorchRL's `Collector` yields them."""

    @abstractmethod
    def reset(self) -> None:
        """Starts every env's episode afresh, as `env.reset()` does."""

    def after_step(
        self,
        observation: torch.Tensor,
        reward: torch.Tensor,
        terminated: torch.Tensor,
        truncated: torch.Tensor,
        episode_reward: torch.Tensor,
    ) -> tuple[torch.Tensor, ...]:
        """A step's raw results through the transforms, in their order, as the
        `TransformedEnv` gives them: `(observation, reward, truncated, done, episode_reward,
        shortened)` (`shortened` None without `StaggeredStarts`).

        Raises:
            TypeError: a transform the loop does not apply (the pipeline checks refuse it
                first; this names it if one got through).
        """
        done = terminated | truncated
        shortened = None
        for t in self.transforms:
            if isinstance(t, DoubleToFloat):
                if t.in_keys:
                    observation = private(t, "_apply_transform")(observation)
            elif isinstance(t, StaggeredStarts):
                cut, shortened = t.advance(done)
                truncated, done = truncated | cut, done | cut
            elif isinstance(t, RewardSum):
                episode_reward = episode_reward + reward
            elif isinstance(t, NormalizeObservation):
                observation = t.observe(observation)
            elif isinstance(t, ScaleReward):
                reward = t.scale(reward, done)
            else:
                raise TypeError(f"{type(self).__name__} does not apply {type(t).__name__}")
        return observation, reward, truncated, done, episode_reward, shortened

    def at_reset(self, observation: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        """The transformed observations of a reset of the envs `mask` selects (None: all), as
        the transforms' `_reset` give them: converted, normalised but not counted in the
        statistics; the ended envs' discounted returns restart."""
        for t in self.transforms:
            if isinstance(t, DoubleToFloat) and t.in_keys:
                observation = private(t, "_apply_transform")(observation)
            elif isinstance(t, NormalizeObservation):
                observation = t.stats.normalize(observation, t.clip)
            elif isinstance(t, ScaleReward):
                t.reset_returns(None if mask is None else mask.reshape(-1))
        return observation

    def stack(
        self,
        out: dict[str, list[torch.Tensor | None]],
        batch: tuple[int, ...],
        more_next: tuple[str, ...] = (),
    ) -> TensorDict:
        """The batch's steps `out` (per key, one tensor per step; None where a step has no
        such value) as TorchRL's `Collector` yields them: `[*batch, steps]`, the step's
        results (and the keys `more_next`) under `"next"`, `episode_reward` and `shortened`
        only where `RewardSum` and `StaggeredStarts` make them."""
        dim, shape = len(batch), [*batch, self.steps]
        stacked = {
            key: torch.stack(values, dim) for key, values in out.items() if values[0] is not None
        }
        nxt = {key: stacked.pop(key) for key in (*NEXT_KEYS, *more_next)}
        nxt["observation"] = stacked.pop("next_observation")
        kinds = tuple(type(t) for t in self.transforms)
        for key, kind in (("shortened", StaggeredStarts), ("episode_reward", RewardSum)):
            value = stacked.pop(key, None)
            if value is not None and kind in kinds:
                nxt[key] = value
        return TensorDict({**stacked, "next": TensorDict(nxt, shape)}, shape)

    def update_policy_weights_(self) -> None:
        """Nothing to do: the loop calls the policy module itself, not a copy."""
        return None

    def shutdown(self, close_env: bool = False) -> None:
        if close_env:
            self.env.close()
