"""MAP-Elites over the flattened parameters of MLP policies (paper §3.2, Alg. 2)."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from hexrl._checks import check_choice, check_positive_int, check_positive_number
from hexrl.algorithms import operators
from hexrl.algorithms.archive import GridArchive
from hexrl.algorithms.base import Algorithm
from hexrl.algorithms.evaluation import evaluate
from hexrl.algorithms.picture import archive_image
from hexrl.envs import EPISODE_STEPS, HexapodEnv
from hexrl.envs.physics import NUM_JOINTS, NUM_LEGS
from hexrl.envs.task import observation_dim
from hexrl.policies import MLP

MUTATIONS = ("polynomial", "gaussian", "iso_line")


class MAPElites(Algorithm):
    """MAP-Elites as sferes2's `qd` branch runs it, on a `GridArchive` of MLP policies.

    The first step evaluates `initial_batches` batches of random genomes (the `qd` branch's
    2 x 200). Every later step is one generation: `batch_size` parents drawn uniformly from the
    filled cells (with replacement), mutated, evaluated for one episode each, and offered to
    the archive. Genes live in [0, 1] and map to parameters in [-param_range, param_range]
    (hexapod-facts §8.3); the archive stores the parameters, so an elite is a policy as is.

    Args:
        env: the training env; its controller fixes the policy's input.
        hidden: the MLP's hidden widths; default `[4, 5]`, the paper's closed-loop net.
        bins: archive bins per leg (4: 4,096 cells, the paper's selected "base 4"; or 5).
        batch_size: evaluations per generation (200, as the paper's frame counts imply).
        initial_batches: random batches evaluated by the first step.
        mutation: "polynomial" (sferes2's, the default), "gaussian" or "iso_line".
        mutation_rate: per-gene probability for the polynomial and Gaussian mutations.
        eta: polynomial mutation's distribution index (10, the lab's template).
        sigma: Gaussian mutation's deviation, in gene units.
        sigma_iso, sigma_line: iso+line's deviations.
        param_range: parameters lie in [-param_range, param_range].
        seed: seeds the sampling; `set_seed` (which the trainer calls) reseeds it and the env.

    Examples:
        >>> from hexrl.envs import HexapodEnv
        >>> env = HexapodEnv(controller="open_loop", num_envs=4, num_threads=1)
        >>> me = MAPElites(env, hidden=[2, 2], batch_size=4, seed=0)
        >>> _ = me.step(); _ = me.step()
        >>> me.frames, me.generation, me.archive.num_elites > 0
        (3996, 1, True)
    """

    def __init__(
        self,
        env: HexapodEnv,
        *,
        hidden: list[int] | None = None,
        bins: int = 4,
        batch_size: int = 200,
        initial_batches: int = 2,
        mutation: str = "polynomial",
        mutation_rate: float = 0.188637,
        eta: float = 10.0,
        sigma: float = 0.05,
        sigma_iso: float = 0.01,
        sigma_line: float = 0.2,
        param_range: float = 1.0,
        seed: int | None = None,
    ) -> None:
        check_positive_int("batch_size", batch_size)
        check_positive_int("initial_batches", initial_batches)
        check_choice("mutation", mutation, MUTATIONS)
        check_positive_number("param_range", param_range)
        self.env = env
        self.mlp = MLP(observation_dim(env.controller), NUM_JOINTS, hidden or [4, 5])
        self.archive = GridArchive(
            num_params=self.mlp.num_params, bins=bins, descriptor_dim=NUM_LEGS
        )
        self.batch_size = batch_size
        self.initial_batches = initial_batches
        self.mutation = mutation
        if not 0.0 <= mutation_rate <= 1.0:
            raise ValueError(f"mutation_rate must be in [0, 1], got {mutation_rate}")
        for name, value in (("eta", eta), ("sigma", sigma), ("sigma_iso", sigma_iso),
                            ("sigma_line", sigma_line)):  # fmt: skip
            if not value >= 0:
                raise ValueError(f"{name} must be >= 0, got {value}")
        self._mutation_args = {
            "polynomial": {"rate": mutation_rate, "eta": eta},
            "gaussian": {"rate": mutation_rate, "sigma": sigma},
            "iso_line": {"sigma_iso": sigma_iso, "sigma_line": sigma_line},
        }[mutation]
        self.param_range = float(param_range)
        self.frames = 0
        self.generation = 0
        """Generations after the random start."""
        self._generator = torch.Generator()
        if seed is not None:
            self._generator.manual_seed(seed)

    def set_seed(self, seed: int) -> None:
        self._generator.manual_seed(seed)
        self.env.set_seed(seed)

    def _mutate(self, genes, other, generator) -> torch.Tensor:
        if self.mutation == "iso_line":
            return operators.iso_line(genes, other, generator=generator, **self._mutation_args)
        mutate = getattr(operators, f"{self.mutation}_mutation")
        return mutate(genes, generator=generator, **self._mutation_args)

    def _to_params(self, genes: torch.Tensor) -> torch.Tensor:
        return (2 * genes - 1) * self.param_range

    def _to_genes(self, params: torch.Tensor) -> torch.Tensor:
        return ((params / self.param_range + 1) / 2).clamp(0.0, 1.0)

    def _offspring(self) -> torch.Tensor:
        """`[B, n]` genes: random ones at the start, mutated elites afterwards."""
        g = self._generator
        if self.archive.num_elites == 0:
            shape = (self.initial_batches * self.batch_size, self.mlp.num_params)
            return torch.rand(shape, generator=g)
        parents = self._to_genes(self.archive.sample(self.batch_size, g))
        other = None
        if self.mutation == "iso_line":
            other = self._to_genes(self.archive.sample(self.batch_size, g))
        return self._mutate(parents, other, g)

    def step(self) -> dict[str, float]:
        if self.archive.num_elites:  # past the random start: this step is a generation
            self.generation += 1
        params = self._to_params(self._offspring())  # [B, n]
        fitness, descriptor, _ = evaluate(self.env, self.mlp, params)  # [B], [B, 6]
        rejected = self.archive.num_rejected
        added = self.archive.insert(params, fitness, descriptor)  # [B] bool
        self.frames += len(params) * EPISODE_STEPS
        return {
            **self.archive.stats(),
            "train/best_distance": self.archive.max_fitness,
            "train/distance_max": float(fitness.max()),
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
        return {"archive/picture": archive_image(self.archive)}

    def state_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "generation": self.generation,
            "generator": self._generator.get_state(),
            "archive": self.archive.state_dict(),
            "env": self.env.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.archive.load_state_dict(state["archive"])
        self.frames = state["frames"]
        self.generation = state["generation"]
        self._generator.set_state(state["generator"])
        self.env.set_state(state["env"])
