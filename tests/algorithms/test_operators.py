"""Variation operators: their statistics, bounds and seeding."""

from __future__ import annotations

import pytest
import torch

from hexrl.algorithms.operators import gaussian_mutation, iso_line, polynomial_mutation


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


@pytest.mark.parametrize("eta", [5.0, 10.0, 20.0])
def test_polynomial_mean_step_is_one_over_eta_plus_two(eta):
    genes = torch.full((1000, 200), 0.5)  # far enough from the bounds for clipping to be rare
    step = polynomial_mutation(genes, rate=1.0, eta=eta, generator=_gen()) - genes
    assert step.abs().mean().item() == pytest.approx(1 / (eta + 2), rel=0.02)
    assert step.mean().item() == pytest.approx(0.0, abs=2e-3)  # symmetric


def test_polynomial_mutates_each_gene_with_probability_rate_and_stays_in_bounds():
    genes = torch.rand(500, 100, generator=_gen(1))
    child = polynomial_mutation(genes, rate=0.1, eta=1.0, generator=_gen(2))
    changed = (child != genes).float().mean().item()
    assert changed == pytest.approx(0.1, abs=0.005)
    assert child.min() >= 0 and child.max() <= 1
    assert torch.equal(child, polynomial_mutation(genes, rate=0.1, eta=1.0, generator=_gen(2)))


def test_gaussian_mutation_has_the_given_deviation():
    genes = torch.full((1000, 100), 0.5)
    step = gaussian_mutation(genes, rate=1.0, sigma=0.05, generator=_gen()) - genes
    assert step.std().item() == pytest.approx(0.05, rel=0.01)
    child = gaussian_mutation(torch.zeros(10, 10), rate=1.0, sigma=1.0, generator=_gen())
    assert child.min() >= 0 and child.max() <= 1


def test_iso_line_steps_along_the_line_and_isotropically():
    n = 50
    x = torch.full((20000, n), 0.4)
    y = x.clone()
    y[:, 0] += 0.2  # the line runs along gene 0, 0.2 long
    step = iso_line(x, y, sigma_iso=0.01, sigma_line=0.2, generator=_gen()) - x
    # Along the line: 0.01² + (0.2 · 0.2)²; across it: 0.01².
    assert step[:, 0].var().item() == pytest.approx(0.01**2 + 0.04**2, rel=0.03)
    assert step[:, 1:].var().item() == pytest.approx(0.01**2, rel=0.03)


def test_bad_operator_arguments_are_named():
    genes = torch.zeros(2, 3)
    with pytest.raises(ValueError, match="rate must be in"):
        polynomial_mutation(genes, rate=1.5, eta=10, generator=_gen())
    with pytest.raises(ValueError, match="eta must be >= 0, got -1"):
        polynomial_mutation(genes, rate=0.1, eta=-1, generator=_gen())
    with pytest.raises(ValueError, match="sigma must be >= 0"):
        gaussian_mutation(genes, rate=0.1, sigma=-0.1, generator=_gen())
    with pytest.raises(ValueError, match=r"other must have the shape of genes \[2, 3\]"):
        iso_line(genes, torch.zeros(2, 4), generator=_gen())
