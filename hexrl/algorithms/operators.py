"""Variation operators on genomes: `[P, n]` genes in [0, 1], one row per individual.

Genes live in [0, 1], as sferes2's `EvoFloat` keeps them (hexapod-facts §6.1); a policy's
parameters are the genes mapped affinely to [-r, r]. Every operator takes the generator it
draws from, so a run is reproducible, and clips its result back into [0, 1]. Powers and
normal draws come from `hexrl.portable`, so a run is the same on every CPU.
"""

from __future__ import annotations

import torch

from hexrl import portable


def _check_rate(rate: float) -> None:
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"rate must be in [0, 1], got {rate}")


def polynomial_mutation(
    genes: torch.Tensor, *, rate: float, eta: float, generator: torch.Generator
) -> torch.Tensor:
    """Polynomial mutation as sferes2 implements it (`evo_float.hpp`).

    Each gene mutates with probability `rate`: with r ~ U(0, 1), it moves by
    delta = (2r)^(1/(eta+1)) - 1 if r < 1/2, else 1 - (2(1 - r))^(1/(eta+1)), then is clipped to
    [0, 1]. delta is not scaled by the distance to the bounds, and E|delta| = 1/(eta + 2).

    Args:
        genes: `[P, n]` genes in [0, 1].
        rate: the per-gene mutation probability (the paper's selected 0.0892 open loop,
            0.1886 closed loop).
        eta: the distribution index eta_m; larger means smaller steps (the lab uses 10).
        generator: the source of randomness.

    Returns:
        `[P, n]` mutated genes in [0, 1].

    Raises:
        ValueError: `rate` outside [0, 1] or `eta` < 0.
    """
    _check_rate(rate)
    if not eta >= 0:
        raise ValueError(f"eta must be >= 0, got {eta}")
    mutate = torch.rand(genes.shape, generator=generator) < rate
    r = torch.rand(genes.shape, generator=generator)
    power = 1.0 / (eta + 1.0)
    below = portable.power(2 * r, power) - 1
    above = 1 - portable.power(2 * (1 - r), power)
    delta = torch.where(r < 0.5, below, above)
    return (genes + mutate * delta).clamp(0.0, 1.0)


def gaussian_mutation(
    genes: torch.Tensor, *, rate: float, sigma: float, generator: torch.Generator
) -> torch.Tensor:
    """Adds N(0, sigma^2) to each gene with probability `rate`, then clips to [0, 1].

    `sigma` is the standard deviation, in gene units. (sferes2 passes sigma^2 where its normal
    distribution expects a deviation, so its effective deviation is sigma^2; hexapod-facts §6.1.)

    Raises:
        ValueError: `rate` outside [0, 1] or `sigma` < 0.
    """
    _check_rate(rate)
    if not sigma >= 0:
        raise ValueError(f"sigma must be >= 0, got {sigma}")
    mutate = torch.rand(genes.shape, generator=generator) < rate
    noise = portable.randn(*genes.shape, generator=generator) * sigma
    return (genes + mutate * noise).clamp(0.0, 1.0)


def iso_line(
    genes: torch.Tensor,
    other: torch.Tensor,
    *,
    sigma_iso: float = 0.01,
    sigma_line: float = 0.2,
    generator: torch.Generator,
) -> torch.Tensor:
    """The iso+line operator of Vassiliades & Mouret (GECCO 2018), clipped to [0, 1].

    child = x + sigma_iso * N(0, I) + sigma_line * N(0, 1) * (y - x): an isotropic Gaussian
    step plus a step along the line to a second elite, one scalar draw per child. The defaults
    are the paper's for a [0, 1] search space.

    Args:
        genes: `[P, n]` first parents x.
        other: `[P, n]` second parents y.
        sigma_iso: the isotropic deviation.
        sigma_line: the deviation along the line.
        generator: the source of randomness.

    Returns:
        `[P, n]` children in [0, 1].

    Raises:
        ValueError: the parents' shapes differ, or a sigma is negative.
    """
    if genes.shape != other.shape:
        raise ValueError(
            f"other must have the shape of genes {list(genes.shape)}, got {list(other.shape)}"
        )
    if not (sigma_iso >= 0 and sigma_line >= 0):
        raise ValueError(f"sigmas must be >= 0, got sigma_iso={sigma_iso}, sigma_line={sigma_line}")
    iso = portable.randn(*genes.shape, generator=generator) * sigma_iso
    line = portable.randn(genes.shape[0], 1, generator=generator) * sigma_line
    return (genes + iso + line * (other - genes)).clamp(0.0, 1.0)
