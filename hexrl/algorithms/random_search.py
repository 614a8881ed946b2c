"""Random search: a control that MAP-Elites and PPO should beat (the paper runs none)."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from hexrl._checks import check_positive_int, check_positive_number
from hexrl.algorithms.base import Algorithm
from hexrl.algorithms.evaluation import evaluate
from hexrl.envs import EPISODE_STEPS, HexapodEnv
from hexrl.envs.physics import NUM_JOINTS
from hexrl.envs.task import observation_dim
from hexrl.policies import MLP


class RandomSearch(Algorithm):
    """Samples a population of random policies per step and keeps the fittest seen so far.

    Each parameter is drawn from U(-param_range, param_range), the weight range MAP-Elites'
    genes map to (hexapod-facts §8.3), so the two explore the same space. A step evaluates one
    generation of `population_size` policies for one episode each: 333 frames per policy.

    Args:
        env: the training env; its controller fixes the policy's input.
        hidden: the MLP's hidden widths; default `[4, 5]`, the paper's closed-loop net.
        population_size: P, policies per step (the paper's MAP-Elites batch is 200).
        param_range: parameters are drawn from U(-param_range, param_range).
        seed: seeds the sampling; `set_seed` (which the trainer calls) reseeds it and the env.

    Examples:
        >>> from hexrl.envs import HexapodEnv
        >>> env = HexapodEnv(controller="open_loop", num_envs=4, num_threads=1)
        >>> search = RandomSearch(env, hidden=[2, 2], population_size=4, seed=0)
        >>> metrics = search.step()
        >>> search.frames, sorted(metrics)
        (1332, ['train/best_distance', 'train/distance_max', 'train/distance_mean'])
    """

    def __init__(
        self,
        env: HexapodEnv,
        *,
        hidden: list[int] | None = None,
        population_size: int = 200,
        param_range: float = 1.0,
        seed: int | None = None,
    ) -> None:
        check_positive_int("population_size", population_size)
        check_positive_number("param_range", param_range)
        self.env = env
        self.mlp = MLP(observation_dim(env.controller), NUM_JOINTS, hidden or [4, 5])
        self.population_size = population_size
        self.param_range = float(param_range)
        self.frames = 0
        self.best_params: torch.Tensor | None = None
        """`[n]` parameters of the fittest policy so far."""
        self.best_fitness = float("-inf")
        """Its distance in metres."""
        self.best_descriptor: torch.Tensor | None = None
        """`[6]` its contact fractions."""
        self._generator = torch.Generator()
        if seed is not None:
            self._generator.manual_seed(seed)

    def set_seed(self, seed: int) -> None:
        self._generator.manual_seed(seed)
        self.env.set_seed(seed)

    def step(self) -> dict[str, float]:
        uniform = torch.rand(self.population_size, self.mlp.num_params, generator=self._generator)
        params = (2 * uniform - 1) * self.param_range  # [P, n]
        fitness, descriptor, _ = evaluate(self.env, self.mlp, params)  # [P], [P, 6]
        self.frames += self.population_size * EPISODE_STEPS
        best = int(fitness.argmax())  # the first on a tie
        if fitness[best] > self.best_fitness:
            self.best_fitness = float(fitness[best])
            self.best_params = params[best].clone()
            self.best_descriptor = descriptor[best].clone()
        return {
            "train/best_distance": self.best_fitness,
            "train/distance_max": float(fitness[best]),
            "train/distance_mean": float(fitness.mean()),
        }

    def policy(self) -> nn.Module:
        if self.best_params is None:
            raise RuntimeError("RandomSearch.policy() was called before the first step()")
        return self.mlp.module(self.best_params)

    def state_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "generator": self._generator.get_state(),
            "best_params": self.best_params,
            "best_fitness": self.best_fitness,
            "best_descriptor": self.best_descriptor,
            "env": self.env.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        best = state["best_params"]
        if best is not None and tuple(best.shape) != (self.mlp.num_params,):
            raise ValueError(
                f"best_params has shape {list(best.shape)}, but this search's {self.mlp!r} "
                f"has {self.mlp.num_params} parameters"
            )
        self.frames = state["frames"]
        self._generator.set_state(state["generator"])
        self.best_params = best
        self.best_fitness = state["best_fitness"]
        self.best_descriptor = state["best_descriptor"]
        self.env.set_state(state["env"])
