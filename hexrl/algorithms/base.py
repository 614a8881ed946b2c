"""The interface every hexrl algorithm implements for `hexrl.Trainer`."""

from __future__ import annotations

import abc
from typing import Any

import torch
from torch import nn


class Algorithm(abc.ABC):
    """Owns its state and spends frames (simulated control steps) one `step()` at a time.

    The trainer reads `frames` after each step to charge the budget, seeds the algorithm with
    `set_seed` before the first step, and checkpoints it through `state_dict`. Subclasses set
    `env`, keep `frames` up to date and implement the abstract methods.
    """

    env: Any
    """The training environment (a `HexapodEnv`); evaluation hooks copy its settings."""
    frames: int = 0
    """Frames spent so far, the one cost unit shared by all algorithms."""

    @abc.abstractmethod
    def step(self) -> dict[str, float]:
        """Spends some frames and returns this step's metrics, tagged `group/name`."""

    @abc.abstractmethod
    def policy(self) -> nn.Module:
        """The current best policy: a module from observations `[..., O]` to actions
        `[..., 18]`, independent of the algorithm's later steps.

        Raises:
            RuntimeError: there is no policy yet (before the first step).
        """

    @abc.abstractmethod
    def set_seed(self, seed: int) -> None:
        """Seeds the algorithm's own generators and its env."""

    @abc.abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bitwise, as tensors, numbers, strings, lists and
        dicts (what `torch.load(weights_only=True)` accepts); the env's state included."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores what `state_dict` returned into an algorithm built the same way."""

    def elite_fitness(self) -> torch.Tensor | None:
        """`[E]` float32 fitnesses of the solutions the algorithm keeps, descending (MAP-Elites:
        its archive's elites); None for an algorithm that keeps one policy (the default)."""
        return None

    def images(self) -> dict[str, torch.Tensor]:
        """Pictures worth logging now, as `[3, H, W]` float tensors in [0, 1]; none by default."""
        return {}
