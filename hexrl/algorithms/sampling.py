"""Several episodes per policy, summarised: the median fitness and descriptor of each
policy's samples, and how far its descriptors spread (Flageat & Cully's Uncertain
Quality-Diversity; QDax's `qdax/utils/sampling.py` and ME-LS's spread); and an archive
corrected by re-evaluating its elites from the same seeded starts (QDax's
`reevaluation_function`, `qdax/utils/uncertainty_metrics.py`).

Every function here uses only sorting, comparisons and IEEE +, -, *, / and sqrt in a fixed
order, so it computes the same bits on every CPU (`hexrl.portable`'s reason).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from hexrl.algorithms._episode_collector import EpisodeCollector
from hexrl.algorithms.archive import GridArchive
from hexrl.algorithms.evaluation import Evaluation, Evaluator
from hexrl.envs.contract import has_direct_step
from hexrl.policies import PopulationPolicy

if TYPE_CHECKING:
    from hexrl.envs.contract import TaskEnv
    from hexrl.policies import MLP


def median(x: torch.Tensor) -> torch.Tensor:
    """The median along the last dimension: the middle value, or the mean of the two middle
    values where there is an even number (`torch.median` takes the lower of the two).

    Args:
        x: `[..., S]` floats, S >= 1; a NaN anywhere in a row makes the row's median NaN.

    Returns:
        `[...]`, `x`'s dtype.
    """
    s = x.shape[-1]
    ordered = x.sort(dim=-1).values
    low, high = ordered[..., (s - 1) // 2], ordered[..., s // 2]
    out = low + (high - low) / 2  # the midpoint without overflow; exact where low == high
    return torch.where(x.isnan().any(-1), torch.nan, out)


def spread(descriptor: torch.Tensor) -> torch.Tensor:
    """The mean Euclidean distance between a policy's sample descriptors, over the
    S (S - 1) / 2 pairs (ME-LS's dispersion); 0 with one sample.

    Args:
        descriptor: `[P, S, D]` floats.

    Returns:
        `[P]` float32.
    """
    p, s, d = descriptor.shape
    x = descriptor.to(torch.float64)
    out = torch.zeros(p, dtype=torch.float64)
    # Loops of known order instead of `torch.cdist` and `sum`, whose reductions follow the
    # SIMD width: S and D are small (samples, legs).
    for i in range(s):
        for j in range(i + 1, s):
            squares = torch.zeros(p, dtype=torch.float64)
            for k in range(d):
                diff = x[:, i, k] - x[:, j, k]
                squares = squares + diff * diff
            out = out + squares.sqrt()
    pairs = s * (s - 1) // 2
    return (out / pairs if pairs else out).to(torch.float32)


def summarise(result: Evaluation, samples: int) -> tuple[Evaluation, torch.Tensor]:
    """P policies' results from their `samples` episodes each, evaluated in a row.

    Args:
        result: `[P * samples]` results, policy i's samples at rows `i * samples` onwards
            (`params.repeat_interleave(samples, 0)`'s order).
        samples: S >= 1.

    Returns:
        `[P]` results (the median fitness, the median of each descriptor dimension, diverged
        if any sample did) and `[P]` the descriptors' `spread`. With S = 1, `result` itself.
    """
    if samples == 1:
        return result, torch.zeros(len(result.fitness))
    fitness = result.fitness.reshape(-1, samples)
    descriptor = result.descriptor.reshape(len(fitness), samples, -1)
    summary = Evaluation(
        median(fitness),
        median(descriptor.transpose(1, 2)),
        result.diverged.reshape(-1, samples).any(1),
    )
    return summary, spread(descriptor)


def evaluate_samples(
    evaluator: Evaluator, params: torch.Tensor, samples: int
) -> tuple[Evaluation, torch.Tensor]:
    """`[P, n]` policies evaluated `samples` times each (`summarise`'s results: `[P]` and
    `[P]` spreads); with one sample, exactly `evaluator(params)`."""
    if samples == 1:
        return summarise(evaluator(params), 1)
    return summarise(evaluator(params.repeat_interleave(samples, 0)), samples)


class Reevaluator:
    """Runs policies from the same `samples` seeded starts of a task env's reset noise, at
    every call: sample k of every policy starts as env k of `env.like(samples, seed=seed)`.

    Args:
        env: a task env with the contract's repeated starts (`has_repeated_starts`); its
            copies `like(chunk * samples, seed=seed, starts=samples)` run the episodes (the
            last batch of a call, if smaller, on a copy of its own size: env i's episodes do
            not depend on the number of envs, so the results are the same bits).
        mlp: the policies' architecture.
        samples: S, starts per policy.
        seed: the starts' seed.
        chunk: policies per batch of episodes.
    """

    def __init__(self, env: TaskEnv, mlp: MLP, samples: int, seed: int, chunk: int) -> None:
        self.samples, self.seed, self.chunk = samples, seed, chunk
        self._source, self._mlp = env, mlp
        self._batches: dict[int, tuple[TaskEnv, Evaluator, PopulationPolicy | None]] = {}

    def _batch(self, rows: int) -> tuple[TaskEnv, Evaluator, PopulationPolicy | None]:
        """The env copy with `rows` envs, its evaluator and, where the copy has a direct step
        on the CPU, the population its faster loop steps; built at first use. Besides the
        full chunk's, one smaller copy is kept (the last batch's size follows the archive)."""
        batch = self._batches.get(rows)
        if batch is None:
            for n in [n for n in self._batches if n != self.chunk * self.samples]:
                self._close(self._batches.pop(n))
            env = self._source.like(rows, seed=self.seed, starts=self.samples)
            # Each batch must start from a reset after `set_seed` (the first draw of every
            # stream, so every batch starts from the same S states): "rollout" resets first,
            # and so does a new `EpisodeCollector`.
            evaluator = Evaluator(env, self._mlp, collector="rollout")
            cpu = env.device is None or env.device.type == "cpu"
            loop = cpu and has_direct_step(env) and env.fixed_observations() is None
            batch = self._batches[rows] = (
                env, evaluator, PopulationPolicy(self._mlp, rows) if loop else None
            )  # fmt: skip
        return batch

    def __call__(self, params: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`[P, n]` policies to `[P, S]` fitness and `[P, S, D]` descriptors."""
        fitness, descriptor = [], []
        for lo in range(0, len(params), self.chunk):
            rows = params[lo : lo + self.chunk].repeat_interleave(self.samples, 0)
            env, evaluator, population = self._batch(len(rows))
            env.set_seed(self.seed)
            if population is None:
                f, d, _ = evaluator(rows)
            else:
                population.set_population(rows)
                f, d, _ = next(EpisodeCollector(env, population))
            fitness.append(f.reshape(-1, self.samples))
            descriptor.append(d.reshape(-1, self.samples, d.shape[-1]))
        return torch.cat(fitness), torch.cat(descriptor)

    @staticmethod
    def _close(batch: tuple[TaskEnv, Evaluator, PopulationPolicy | None]) -> None:
        batch[1].close()
        batch[0].close(raise_if_closed=False)

    def close(self) -> None:
        for batch in self._batches.values():
            self._close(batch)
        self._batches.clear()


def corrected_archive(
    archive: GridArchive, fitness: torch.Tensor, descriptor: torch.Tensor
) -> GridArchive:
    """The archive's E elites placed again at their median fitness and median descriptor over
    S episodes each: a new archive of the same grid, bounds and QD offset, filled by
    insertion, so where two elites' medians fall in one cell the fitter stays.

    Args:
        archive: the archive as logged.
        fitness: `[E, S]`, the elites in the order of their cells (`archive.filled`'s).
        descriptor: `[E, S, D]`, likewise.

    Returns:
        The corrected archive (spreads not kept).
    """
    out = GridArchive(
        num_params=archive.num_params,
        bins=archive.bins,
        descriptor_dim=archive.descriptor_dim,
        qd_offset=archive.qd_offset,
        low=archive.low,
        high=archive.high,
    )
    out.insert(archive.params[archive.filled], median(fitness), median(descriptor.transpose(1, 2)))
    return out


def corrected_metrics(logged: GridArchive, corrected: GridArchive) -> dict[str, float]:
    """`corrected/` metrics of a corrected archive, and `corrected/qd_score_loss`: the percent
    of the logged archive's QD score that the correction takes away (NaN if it is 0)."""
    before, after = logged.qd_score, corrected.qd_score
    return {
        "corrected/fitness": corrected.max_fitness,
        "corrected/max_fitness": corrected.max_fitness,
        "corrected/mean_fitness": corrected.mean_fitness,
        "corrected/num_elites": float(corrected.num_elites),
        "corrected/coverage": corrected.coverage,
        "corrected/qd_score": after,
        "corrected/qd_score_loss": 100 * (before - after) / before if before else float("nan"),
    }
