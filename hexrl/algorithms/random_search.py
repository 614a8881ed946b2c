"""Random search: a control that MAP-Elites and PPO should beat (the paper runs none)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import torch
from torch import nn

from hexrl import portable
from hexrl._checks import at_least
from hexrl.algorithms.base import NetOptions, PopulationAlgorithm
from hexrl.algorithms.evaluation import CollectorOptions, Evaluator
from hexrl.algorithms.sampling import evaluate_samples
from hexrl.envs.contract import action_dim, observation_dim, require_task_env
from hexrl.policies import MLP

if TYPE_CHECKING:
    from hexrl.envs.contract import TaskEnv


@dataclass
class RandomSearchConfig(CollectorOptions, NetOptions):
    """`RandomSearch`'s parameters."""

    population_size: int = 200
    """P, random policies per step (the paper's MAP-Elites batch is 200)."""
    param_range: float = 1.0
    """Parameters are drawn from U(-param_range, param_range)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        at_least("population_size", self.population_size, 1, integer=True)
        at_least("param_range", self.param_range, 0, strict=True)


class RandomSearch(PopulationAlgorithm):
    """Samples a population of random policies per step and keeps the fittest seen so far.

    Each parameter is drawn from U(-param_range, param_range), the weight range MAP-Elites'
    genes map to (hexapod-facts §8.3), so the two explore the same space. A step evaluates one
    generation of `population_size` policies for one episode each (or `samples`, summarised by
    their medians), charged the env's `frames_per_episode` (the hexapod's 333) per episode.

    Args:
        env: the training env, a task env (`hexrl.envs.contract`); its controller fixes the
            policy's input.
        seed: seeds the sampling; `set_seed` (which the trainer calls) reseeds it and the env.
        **params: the fields of `RandomSearchConfig` (`hidden`, `population_size`,
            `param_range`, and `CollectorOptions`' `collector` and `collector_workers`).

    Examples:
        >>> from hexrl.envs import LocomotionEnv
        >>> env = LocomotionEnv(controller="open_loop", num_envs=4, num_threads=1)
        >>> search = RandomSearch(env, hidden=[2, 2], population_size=4, seed=0)
        >>> metrics = search.step()
        >>> search.frames, sorted(metrics)
        (1332, ['train/best_distance', 'train/distance_max', 'train/distance_mean'])
    """

    Config = RandomSearchConfig

    def __init__(self, env: TaskEnv, *, seed: int | None = None, **params: Any) -> None:
        self.config = self.configure(params)
        self.env = require_task_env(env, "RandomSearch")
        self.mlp = MLP(observation_dim(env), action_dim(env), self.config.hidden)
        self.population_size = self.config.population_size
        self.param_range = float(self.config.param_range)
        self.fitness_name = env.fitness_key
        """Metric names use it: `train/best_<fitness_name>`."""
        self.evaluator = Evaluator(env, self.mlp, **self.config.evaluator_options(), seed=seed or 0)
        self.frames = 0
        self.best_params: torch.Tensor | None = None
        """`[n]` parameters of the fittest policy so far."""
        self.best_fitness = float("-inf")
        """Its fitness (the robots': distance in metres)."""
        self.best_descriptor: torch.Tensor | None = None
        """`[D]` its descriptor."""
        self._start_generator(seed)

    def step(self) -> dict[str, float]:
        uniform = torch.rand(self.population_size, self.mlp.num_params, generator=self._generator)
        params = (2 * uniform - 1) * self.param_range  # [P, n]
        samples = self.config.samples
        (fitness, descriptor, _), _ = evaluate_samples(self.evaluator, params, samples)
        self.frames += self.population_size * samples * self.env.frames_per_episode
        best = int(fitness.argmax())  # the first on a tie
        if fitness[best] > self.best_fitness:
            self.best_fitness = float(fitness[best])
            self.best_params = params[best].clone()
            self.best_descriptor = descriptor[best].clone()
        name = self.fitness_name
        return {
            f"train/best_{name}": self.best_fitness,
            f"train/{name}_max": float(fitness[best]),
            f"train/{name}_mean": portable.mean(fitness),
        }

    def policy(self, cell: int | None = None) -> nn.Module:
        self._one_policy(cell)
        if self.best_params is None:
            raise RuntimeError("RandomSearch.policy() was called before the first step()")
        return self.mlp.module(self.best_params)

    def close(self) -> None:
        self.evaluator.close()

    def state_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "generator": self._generator.get_state(),
            "best_params": self.best_params,
            "best_fitness": self.best_fitness,
            "best_descriptor": self.best_descriptor,
            "env": self.env.get_state(),
            "evaluator": self.evaluator.state_dict(),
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
        # A checkpoint from before collectors has none: its episodes had ended, as after a reset.
        self.evaluator.load_state_dict(state.get("evaluator"), state["env"])
