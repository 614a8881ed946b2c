"""A (1 + lambda) hill climber, defined and registered outside the hexrl package."""

from dataclasses import dataclass, field

import torch

from hexrl.algorithms import Algorithm, Evaluator, register_algorithm
from hexrl.envs.contract import action_dim, observation_dim
from hexrl.policies import MLP


@dataclass
class HillClimberConfig:
    hidden: list[int] = field(default_factory=lambda: [2])
    population_size: int = 4
    sigma: float = 0.5

    def __post_init__(self):
        if not self.sigma > 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma}")


class HillClimber(Algorithm):
    Config = HillClimberConfig
    KEYS = ("frames", "best", "best_fitness")

    def __init__(self, env, *, seed=None, **params):
        self.config, self.env, self.frames = self.configure(params), env, 0
        self.mlp = MLP(observation_dim(env), action_dim(env), self.config.hidden)
        self.evaluator, self.generator = Evaluator(env, self.mlp), torch.Generator()
        self.best, self.best_fitness = torch.zeros(self.mlp.num_params), float("-inf")

    def set_seed(self, seed):
        self.generator.manual_seed(seed), self.env.set_seed(seed)

    def step(self):
        noise = torch.randn(self.config.population_size, len(self.best), generator=self.generator)
        params = self.best + self.config.sigma * noise
        fitness = self.evaluator(params).fitness
        self.frames += len(params) * self.env.frames_per_episode
        if fitness.max() > self.best_fitness:
            self.best_fitness, self.best = float(fitness.max()), params[fitness.argmax()]
        return {f"train/best_{self.env.fitness_key}": self.best_fitness}

    def policy(self, cell=None):
        self._one_policy(cell)
        return self.mlp.module(self.best)

    def state_dict(self):
        return {**{k: getattr(self, k) for k in self.KEYS}, "rng": self.generator.get_state(),
                "env": self.env.get_state(), "evaluator": self.evaluator.state_dict()}  # fmt: skip

    def load_state_dict(self, state):
        self.frames, self.best, self.best_fitness = (state[k] for k in self.KEYS)
        self.generator.set_state(state["rng"]), self.env.set_state(state["env"])
        self.evaluator.load_state_dict(state["evaluator"], state["env"])


register_algorithm("hill_climber", HillClimber)
