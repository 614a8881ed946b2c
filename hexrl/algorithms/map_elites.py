"""MAP-Elites over the flattened parameters of MLP policies (paper §3.2, Alg. 2)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import torch
from torch import nn

import hexrl.algorithms.operators as operators
from hexrl._checks import at_least, check_choice
from hexrl.algorithms.archive import GridArchive
from hexrl.algorithms.base import NetOptions, PopulationAlgorithm
from hexrl.algorithms.evaluation import CollectorOptions, Evaluator
from hexrl.algorithms.sampling import evaluate_samples
from hexrl.envs.contract import (
    action_dim,
    descriptor_bounds,
    descriptor_dim,
    fitness_unit,
    observation_dim,
    require_task_env,
)
from hexrl.policies import MLP

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from hexrl.envs.contract import TaskEnv

MUTATIONS = ("polynomial", "gaussian", "iso_line")


@dataclass
class MAPElitesConfig(CollectorOptions, NetOptions):
    """`MAPElites`' parameters; the defaults are the paper's selected closed-loop settings."""

    bins: int = 4
    """Archive bins per descriptor dimension ("base" in the paper's table): for the hexapod's
    6-D descriptor 4 gives 4,096 cells (the paper's selected "base 4"), 5 gives 15,625."""
    batch_size: int = 200
    """Evaluations per generation (200, as the paper's frame counts imply)."""
    initial_batches: int = 2
    """Random batches evaluated by the first step (sferes2's qd branch: 2 x 200)."""
    mutation: str = "polynomial"
    """"polynomial" (sferes2's), "gaussian" or "iso_line"."""
    mutation_rate: float = 0.188637
    """Per-gene mutation probability of the polynomial and Gaussian mutations (paper:
    0.0891977 open loop, 0.188637 closed loop)."""
    eta: float = 10.0
    """Polynomial mutation's distribution index (10, the lab's template)."""
    sigma: float = 0.05
    """Gaussian mutation's deviation, in gene units."""
    sigma_iso: float = 0.01
    """iso+line's isotropic deviation."""
    sigma_line: float = 0.2
    """iso+line's deviation along the line."""
    param_range: float = 1.0
    """Genes in [0, 1] map to parameters in [-param_range, param_range]."""
    low_spread: bool = False
    """MAP-Elites Low-Spread (ME-LS, Mace et al. 2023): an offspring replaces an elite only if
    it is fitter and its descriptors spread no more over its `samples` episodes
    (`GridArchive`'s low spread); needs `samples` >= 2. hexrl's ME-LS summarises the samples
    by their medians, as the rest of hexrl does; QDax's takes the mean fitness and the most
    frequent cell."""
    qd_offset: float = 0.0
    """Subtracted from each elite's fitness in the QD score (pyribs' `qd_score_offset`): set
    it below the lowest fitness an elite can have, so that every elite adds to the score."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("bins", "batch_size", "initial_batches"):
            at_least(name, getattr(self, name), 1, integer=True)
        check_choice("mutation", self.mutation, MUTATIONS)
        if not 0 <= self.mutation_rate <= 1:
            raise ValueError(f"mutation_rate must be in [0, 1], got {self.mutation_rate}")
        for name in ("eta", "sigma", "sigma_iso", "sigma_line"):
            at_least(name, getattr(self, name), 0)
        at_least("param_range", self.param_range, 0, strict=True)
        if self.low_spread and self.samples < 2:
            raise ValueError(
                f"low_spread compares the spread of several samples: it needs samples >= 2, "
                f"got samples={self.samples}"
            )
        if not (isinstance(self.qd_offset, int | float) and math.isfinite(self.qd_offset)):
            raise ValueError(f"qd_offset must be a finite number, got {self.qd_offset!r}")


class MAPElites(PopulationAlgorithm):
    """MAP-Elites as sferes2's `qd` branch runs it, on a `GridArchive` of MLP policies.

    The first step evaluates `initial_batches` batches of random genomes (the `qd` branch's
    2 x 200). Every later step is one generation: `batch_size` parents drawn uniformly from the
    filled cells (with replacement), mutated, evaluated for one episode each (or `samples`
    episodes, summarised by their medians: Uncertain QD's sampling; with `low_spread`, ME-LS),
    and offered to the archive. Genes live in [0, 1] and map to parameters in
    [-param_range, param_range] (hexapod-facts §8.3); the archive stores the parameters, so
    an elite is a policy as is.

    It reads the env through the task contract (`hexrl.envs.contract`) only: the policy's
    sizes come from the env's specs, the archive's dimensions and bounds from its descriptor's
    spec, the fitness and descriptor from its keys, the frames from `frames_per_episode`.

    Args:
        env: the training env, a task env; its controller fixes the policy's input.
        seed: seeds the sampling; `set_seed` (which the trainer calls) reseeds it and the env.
        **params: the fields of `MAPElitesConfig` (`hidden`, `bins`, `batch_size`,
            `initial_batches`, `mutation`, `mutation_rate`, `eta`, `sigma`, `sigma_iso`,
            `sigma_line`, `param_range`, and `CollectorOptions`' `collector` and
            `collector_workers`).

    Examples:
        >>> from hexrl.envs import LocomotionEnv
        >>> env = LocomotionEnv(controller="open_loop", num_envs=4, num_threads=1)
        >>> me = MAPElites(env, hidden=[2, 2], batch_size=4, seed=0)
        >>> _ = me.step(); _ = me.step()
        >>> me.frames, me.generation, me.archive.num_elites > 0
        (3996, 1, True)
    """

    Config = MAPElitesConfig

    def __init__(self, env: TaskEnv, *, seed: int | None = None, **params: Any) -> None:
        self.config = self.configure(params)
        self.env = require_task_env(env, "MAPElites")
        c = self.config
        self.mlp = MLP(observation_dim(env), action_dim(env), c.hidden)
        low, high = descriptor_bounds(env)
        self.archive = GridArchive(
            num_params=self.mlp.num_params,
            bins=c.bins,
            descriptor_dim=descriptor_dim(env),
            low=low,
            high=high,
            qd_offset=c.qd_offset,
            low_spread=c.low_spread,
        )
        self.fitness_name = env.fitness_key
        """Metric names use it: `train/best_<fitness_name>`."""
        self._mutation_args = {
            "polynomial": {"rate": c.mutation_rate, "eta": c.eta},
            "gaussian": {"rate": c.mutation_rate, "sigma": c.sigma},
            "iso_line": {"sigma_iso": c.sigma_iso, "sigma_line": c.sigma_line},
        }[c.mutation]
        self.param_range = float(c.param_range)
        self.frames = 0
        self.generation = 0
        """Generations after the random start."""
        self.evaluator = Evaluator(env, self.mlp, **self.config.evaluator_options(), seed=seed or 0)
        self._start_generator(seed)

    def _mutate(self, genes, other, generator) -> torch.Tensor:
        mutation = self.config.mutation
        if mutation == "iso_line":
            return operators.iso_line(genes, other, generator=generator, **self._mutation_args)
        mutate = getattr(operators, f"{mutation}_mutation")
        return mutate(genes, generator=generator, **self._mutation_args)

    def _to_params(self, genes: torch.Tensor) -> torch.Tensor:
        return (2 * genes - 1) * self.param_range

    def _to_genes(self, params: torch.Tensor) -> torch.Tensor:
        return ((params / self.param_range + 1) / 2).clamp(0.0, 1.0)

    def _offspring(self) -> torch.Tensor:
        """`[B, n]` genes: random ones at the start, mutated elites afterwards."""
        g, c = self._generator, self.config
        if self.archive.num_elites == 0:
            shape = (c.initial_batches * c.batch_size, self.mlp.num_params)
            return torch.rand(shape, generator=g)
        parents = self._to_genes(self.archive.sample(c.batch_size, g))
        other = None
        if c.mutation == "iso_line":
            other = self._to_genes(self.archive.sample(c.batch_size, g))
        return self._mutate(parents, other, g)

    def step(self) -> dict[str, float]:
        if self.archive.num_elites:  # past the random start: this step is a generation
            self.generation += 1
        params = self._to_params(self._offspring())  # [B, n]
        samples = self.config.samples
        (fitness, descriptor, _), spread = evaluate_samples(self.evaluator, params, samples)
        rejected = self.archive.num_rejected
        added = self.archive.insert(  # [B] bool
            params, fitness, descriptor, spread if self.config.low_spread else None
        )
        self.frames += len(params) * samples * self.env.frames_per_episode
        name = self.fitness_name
        return {
            **self.archive.stats(),
            f"train/best_{name}": self.archive.max_fitness,
            f"train/{name}_max": float(fitness.max()),
            "me/added": float(added.float().mean()),
            "me/rejected": float(self.archive.num_rejected - rejected),
            "me/generation": float(self.generation),
        }

    def policy(self, cell: int | None = None) -> nn.Module:
        """The elite of `cell` (default: the fittest) as a module.

        Raises:
            RuntimeError: the archive is empty (before the first step).
            ValueError: `cell` holds no elite.
        """
        if self.archive.num_elites == 0:
            raise RuntimeError("MAPElites.policy() was called before the first step()")
        cell = self.archive.best() if cell is None else cell
        if not (0 <= cell < self.archive.num_cells and self.archive.filled[cell]):
            raise ValueError(f"cell {cell} holds no elite")
        return self.mlp.module(self.archive.params[cell])

    def elite_fitness(self) -> torch.Tensor:
        return self.archive.fitness[self.archive.filled].sort(descending=True).values

    def images(self) -> dict[str, torch.Tensor]:
        from hexrl.algorithms.picture import archive_image

        return {"archive/picture": archive_image(self.archive)}

    def figure(self, *, title: str = "") -> Figure:
        from hexrl.algorithms.picture import archive_figure

        return archive_figure(
            self.archive, title=title, fitness=self.fitness_name, unit=fitness_unit(self.env)
        )

    def close(self) -> None:
        self.evaluator.close()

    def state_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "generation": self.generation,
            "generator": self._generator.get_state(),
            "archive": self.archive.state_dict(),
            "env": self.env.get_state(),
            "evaluator": self.evaluator.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.archive.load_state_dict(state["archive"])
        self.frames = state["frames"]
        self.generation = state["generation"]
        self._generator.set_state(state["generator"])
        self.env.set_state(state["env"])
        # A checkpoint from before collectors has none: its episodes had ended, as after a reset.
        self.evaluator.load_state_dict(state.get("evaluator"), state["env"])
