"""`GridArchive`: MAP-Elites' grid of elites, held as tensors and filled without Python loops."""

from __future__ import annotations

from typing import Any

import torch

from hexrl import portable
from hexrl._checks import check_positive_int


class GridArchive:
    """A grid over descriptors in a box, [0, 1]^D by default, with `bins` cells per dimension,
    one elite per cell.

    **Binning** (the sferes2 `qd` branch's grid, hexapod-facts §6.1): dimension k of a
    descriptor d, scaled to u_k = (d_k - low_k) / (high_k - low_k) in [0, 1], goes to bin
    `floor(u_k * (bins - 1) + 1/2)`, i.e. `u_k * (bins - 1)` rounded half up. Bin centres sit
    at 0, 1/(bins-1), ..., 1, so u = 0 is bin 0, u = 1 is bin bins - 1, and a value exactly on
    an edge, (j + 1/2)/(bins - 1), goes to the upper bin j + 1.
    With 5 bins the edges are 0.125, 0.375, 0.625, 0.875; with 4, 1/6, 1/2, 5/6. The cell is the
    row-major index of the D bins, dimension 0 most significant.

    **Insertion**: a candidate enters an empty cell, or replaces the elite only if its fitness
    is strictly higher. Within one batch the fittest candidate of each cell competes, ties going
    to the lowest index; the others are not inserted. A non-finite fitness (NaN, ±inf) is
    rejected and counted in `num_rejected`, never inserted.

    **Low spread** (`low_spread=True`: MAP-Elites Low-Spread, Mace et al. 2023, as QDax's
    `MELSRepertoire` inserts): each candidate comes with the spread of its descriptors over
    several episodes (`hexrl.algorithms.sampling.spread`), and replaces an elite only if its
    fitness is strictly higher *and* its spread is no larger than the elite's; an empty cell
    takes any. Among a batch's candidates for one cell that pass, the fittest competes as
    above.

    Args:
        num_params: n, the length of a policy's parameter vector.
        bins: bins per dimension (4 or 5 in the paper: 4,096 or 15,625 cells for D = 6).
        descriptor_dim: D, e.g. 6 per-leg contact fractions for the hexapod, 4 for the Ant.
        qd_offset: subtracted from every elite's fitness in `qd_score`, so that an archive of
            backward walkers does not score below an empty one; 0 by default (distances in
            metres, as pyribs' `qd_score_offset`).
        low, high: `[D]` bounds of the descriptor space (a task env's `descriptor_bounds`);
            default 0 and 1.
        low_spread: insert by fitness and spread (above); `insert` then needs `spread`.

    Examples:
        >>> archive = GridArchive(num_params=3, bins=5)
        >>> d = torch.tensor([[0.0, 0.125, 0.3, 0.5, 0.9, 1.0]])  # bins 0, 1, 1, 2, 4, 4
        >>> archive.cell_of(d).tolist()
        [824]
        >>> fitness = torch.tensor([1.0, 3.0, 3.0])
        >>> added = archive.insert(torch.eye(3), fitness, torch.full((3, 6), 0.5))
        >>> added.tolist(), archive.num_elites
        ([False, True, False], 1)
    """

    def __init__(
        self,
        *,
        num_params: int,
        bins: int,
        descriptor_dim: int = 6,
        qd_offset: float = 0.0,
        low: torch.Tensor | None = None,
        high: torch.Tensor | None = None,
        low_spread: bool = False,
    ) -> None:
        check_positive_int("num_params", num_params)
        check_positive_int("bins", bins)
        check_positive_int("descriptor_dim", descriptor_dim)
        self.low = torch.zeros(descriptor_dim) if low is None else torch.as_tensor(low).float()
        """`[D]` float32 lower bounds of the descriptor space."""
        self.high = torch.ones(descriptor_dim) if high is None else torch.as_tensor(high).float()
        """`[D]` float32 upper bounds."""
        for name, x in (("low", self.low), ("high", self.high)):
            if tuple(x.shape) != (descriptor_dim,):
                raise ValueError(f"{name} must have shape [{descriptor_dim}], got {list(x.shape)}")
        if not (self.high > self.low).all():
            raise ValueError(
                f"high must exceed low in every dimension, got low {self.low.tolist()}, "
                f"high {self.high.tolist()}"
            )
        self.num_params = num_params
        self.bins = bins
        self.descriptor_dim = descriptor_dim
        self.qd_offset = float(qd_offset)
        self.num_cells = bins**descriptor_dim
        """C, the number of cells."""
        self._strides = bins ** torch.arange(descriptor_dim - 1, -1, -1)  # [D]
        c = self.num_cells
        self.fitness = torch.full((c,), float("-inf"))
        """`[C]` float32 elite fitness; -inf in empty cells."""
        self.descriptor = torch.zeros(c, descriptor_dim)
        """`[C, D]` float32 elite descriptors; zeros in empty cells."""
        self.params = torch.zeros(c, num_params)
        """`[C, n]` float32 elite parameters; zeros in empty cells."""
        self.filled = torch.zeros(c, dtype=torch.bool)
        """`[C]` bool, the cell holds an elite."""
        self.num_rejected = 0
        """Candidates refused for a non-finite fitness, over the archive's life."""
        self.low_spread = bool(low_spread)
        self.spread = torch.full((c,), float("inf")) if self.low_spread else None
        """`[C]` float32 the elites' descriptor spreads, inf in empty cells (`low_spread`);
        else None."""

    def cell_of(self, descriptor: torch.Tensor) -> torch.Tensor:
        """`[P, D]` descriptors in [low, high] to `[P]` int64 cell indices (binning above)."""
        low, high = self.low.to(torch.float64), self.high.to(torch.float64)
        unit = (descriptor.to(torch.float64) - low) / (high - low)  # exactly d on [0, 1]
        bins = torch.floor(unit * (self.bins - 1) + 0.5).to(torch.int64)
        return (bins * self._strides).sum(-1)

    def _check(self, params: torch.Tensor, fitness: torch.Tensor, descriptor: torch.Tensor) -> None:
        for name, x in (("params", params), ("fitness", fitness), ("descriptor", descriptor)):
            if not isinstance(x, torch.Tensor):
                raise TypeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
        if fitness.dim() != 1:
            raise ValueError(f"fitness must have shape [P], got {list(fitness.shape)}")
        p = len(fitness)
        for name, x, shape in (
            ("params", params, (p, self.num_params)),
            ("descriptor", descriptor, (p, self.descriptor_dim)),
        ):
            if tuple(x.shape) != shape:
                raise ValueError(f"{name} must have shape {list(shape)}, got {list(x.shape)}")
        outside = ~((descriptor >= self.low) & (descriptor <= self.high))  # NaN is outside
        if outside.any():
            i, k = outside.nonzero()[0].tolist()
            raise ValueError(
                f"descriptor must lie in [{self.low[k].item():g}, {self.high[k].item():g}], got "
                f"{descriptor[i, k].item()} at [{i}, {k}]"
            )

    def insert(
        self,
        params: torch.Tensor,
        fitness: torch.Tensor,
        descriptor: torch.Tensor,
        spread: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Offers candidates to the archive; each may become the elite of its cell.

        Args:
            params: `[P, n]` flat policy parameters.
            fitness: `[P]` distance walked along x, metres.
            descriptor: `[P, D]` descriptors in [low, high] (the robots': per-leg contact
                fractions in [0, 1]).
            spread: `[P]` the candidates' descriptor spreads; needed with `low_spread`,
                refused without.

        Returns:
            `[P]` bool, True where the candidate became an elite.

        Raises:
            ValueError: a shape differs from `[P, n]`, `[P]`, `[P, D]`, or a descriptor lies
                outside [low, high] (or is NaN); `spread` missing with `low_spread`, or given
                without it.
        """
        self._check(params, fitness, descriptor)
        if (spread is None) == self.low_spread:
            raise ValueError(
                "spread must be given with low_spread=True and only then, got "
                f"{'None' if spread is None else 'a tensor'} with low_spread={self.low_spread}"
            )
        fitness = fitness.to(torch.float32)
        index = torch.arange(len(fitness))
        valid = torch.isfinite(fitness)
        self.num_rejected += int((~valid).sum())
        cells = self.cell_of(descriptor)
        if spread is not None:
            if tuple(spread.shape) != tuple(fitness.shape):
                raise ValueError(
                    f"spread must have shape {list(fitness.shape)}, got {list(spread.shape)}"
                )
            spread = spread.to(torch.float32)
            valid = valid & (spread <= self.spread[cells])
        # The fittest valid candidate of each cell, then the lowest index among equals.
        best = torch.full((self.num_cells,), float("-inf"))
        best.scatter_reduce_(0, cells[valid], fitness[valid], "amax")
        top = valid & (fitness == best[cells])
        first = torch.full((self.num_cells,), len(fitness), dtype=torch.int64)
        first.scatter_reduce_(0, cells[top], index[top], "amin")
        added = top & (index == first[cells]) & (fitness > self.fitness[cells])
        won = cells[added]
        self.fitness[won] = fitness[added]
        self.descriptor[won] = descriptor[added].to(torch.float32)
        self.params[won] = params[added].to(torch.float32)
        self.filled[won] = True
        if spread is not None:
            self.spread[won] = spread[added]
        return added

    def sample(self, num: int, generator: torch.Generator) -> torch.Tensor:
        """`[num, n]` parameters of elites drawn uniformly from the filled cells, with
        replacement.

        Raises:
            RuntimeError: the archive is empty.
        """
        cells = self.filled.nonzero().flatten()
        if len(cells) == 0:
            raise RuntimeError("sample() was called on an empty archive: insert() first")
        pick = torch.randint(len(cells), (num,), generator=generator)
        return self.params[cells[pick]]

    @property
    def num_elites(self) -> int:
        """Filled cells."""
        return int(self.filled.sum())

    @property
    def coverage(self) -> float:
        """The fraction of cells filled, in [0, 1]."""
        return self.num_elites / self.num_cells

    @property
    def qd_score(self) -> float:
        """Sum over filled cells of `fitness - qd_offset` (0 when empty)."""
        return portable.total(self.fitness[self.filled] - self.qd_offset)

    @property
    def max_fitness(self) -> float:
        """The best elite's fitness; -inf when empty."""
        return float(self.fitness.max())

    @property
    def mean_fitness(self) -> float:
        """The elites' mean fitness; NaN when empty."""
        return portable.mean(self.fitness[self.filled])

    def count_above(self, threshold: float) -> int:
        """Elites with fitness strictly above `threshold` (e.g. PPO's median distance)."""
        return int((self.fitness > threshold).sum())

    def best(self) -> int:
        """The cell of the fittest elite (the lowest cell on a tie).

        Raises:
            RuntimeError: the archive is empty.
        """
        if not self.num_elites:
            raise RuntimeError("best() was called on an empty archive")
        return int(self.fitness.argmax())

    def stats(self) -> dict[str, float]:
        """The statistics above as `archive/` metrics."""
        return {
            "archive/num_elites": float(self.num_elites),
            "archive/coverage": self.coverage,
            "archive/qd_score": self.qd_score,
            "archive/max_fitness": self.max_fitness,
            "archive/mean_fitness": self.mean_fitness,
        }

    def state_dict(self) -> dict[str, Any]:
        """The archive's tensors and counters (weights-only loadable)."""
        return {
            "fitness": self.fitness.clone(),
            "descriptor": self.descriptor.clone(),
            "params": self.params.clone(),
            "filled": self.filled.clone(),
            "num_rejected": self.num_rejected,
            **({"spread": self.spread.clone()} if self.low_spread else {}),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores what `state_dict` returned, for an archive of the same shape.

        Raises:
            ValueError: the state's params are not `[C, n]` for this archive.
        """
        expected = (self.num_cells, self.num_params)
        if tuple(state["params"].shape) != expected:
            raise ValueError(
                f"the state's params have shape {list(state['params'].shape)}, "
                f"this archive's are {list(expected)}"
            )
        self.fitness = state["fitness"].clone()
        self.descriptor = state["descriptor"].clone()
        self.params = state["params"].clone()
        self.filled = state["filled"].clone()
        self.num_rejected = state["num_rejected"]
        if self.low_spread:
            if "spread" not in state:
                raise ValueError(
                    "the state is of an archive without spreads; this one has low_spread=True"
                )
            self.spread = state["spread"].clone()
