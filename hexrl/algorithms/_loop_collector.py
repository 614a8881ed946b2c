"""`LoopCollector`: what hexrl's hand-written collectors (`TaskCollector`, `GymCollector`)
share, the part of TorchRL's collector interface PPO uses: iteration, frame and iteration
counters, `reset`, `update_policy_weights_` and `shutdown`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs import EnvBase
from torchrl.envs.transforms import Compose


def flat_transforms(transform: Any) -> list[Any]:
    """A transform's leaves, `Compose`s taken apart, in the order they apply."""
    if isinstance(transform, Compose):
        return [leaf for child in transform for leaf in flat_transforms(child)]
    return [transform]


class LoopCollector(ABC):
    """Yields `_collect()`'s batches under `no_grad`, counting their frames.

    Subclasses set `steps` (per env and batch), implement `_collect` and `reset`, and call
    `reset()` at the end of their `__init__`.
    """

    steps: int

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

    def update_policy_weights_(self) -> None:
        """Nothing to do: the loop calls the policy module itself, not a copy."""
        return None

    def shutdown(self, close_env: bool = False) -> None:
        if close_env:
            self.env.close()
