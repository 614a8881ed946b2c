"""GridArchive: binning rule, batched insertion against a naive loop, statistics, bad input."""

from __future__ import annotations

import pytest
import torch

from hexrl.algorithms.archive import GridArchive


@pytest.fixture
def tiny_archive():
    """2 bins in each of 2 dimensions: 4 cells, parameters of length 3."""
    return GridArchive(num_params=3, bins=2, descriptor_dim=2)


def _bins(archive: GridArchive, values: list[float]) -> list[int]:
    d = torch.tensor(values)[:, None].expand(-1, archive.descriptor_dim)
    return (archive.cell_of(d) // archive._strides[0]).tolist()  # dimension 0's bin


def test_binning_puts_0_and_1_in_the_end_bins_and_an_edge_in_the_upper_bin():
    five = GridArchive(num_params=1, bins=5)
    assert _bins(five, [0.0, 0.1249, 0.125, 0.375, 0.5, 0.625, 0.875, 1.0]) == [
        0,
        0,
        1,
        2,
        2,
        3,
        4,
        4,
    ]
    four = GridArchive(num_params=1, bins=4)
    assert _bins(four, [0.0, 0.16, 0.17, 0.5, 0.83, 0.84, 1.0]) == [0, 0, 1, 2, 2, 3, 3]
    assert five.num_cells == 15_625 and four.num_cells == 4_096


def test_cells_are_row_major_with_dimension_0_most_significant(tiny_archive):
    d = torch.tensor([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    assert tiny_archive.cell_of(d).tolist() == [0, 1, 2, 3]


def test_insert_same_cell_keeps_the_fittest_and_the_first_on_a_tie(tiny_archive):
    params = torch.eye(3)
    fitness = torch.tensor([1.0, 3.0, 3.0])
    descriptor = torch.full((3, 2), 0.2)  # all in cell 0
    assert tiny_archive.insert(params, fitness, descriptor).tolist() == [False, True, False]
    assert tiny_archive.num_elites == 1 and torch.equal(tiny_archive.params[0], params[1])
    # An equal fitness does not replace the elite; a strictly higher one does.
    assert tiny_archive.insert(params[:1], torch.tensor([3.0]), descriptor[:1]).tolist() == [False]
    assert tiny_archive.insert(params[:1], torch.tensor([3.5]), descriptor[:1]).tolist() == [True]
    assert torch.equal(tiny_archive.params[0], params[0]) and tiny_archive.fitness[0] == 3.5


def test_insert_matches_a_naive_loop_on_random_batches():
    g = torch.Generator().manual_seed(0)
    archive = GridArchive(num_params=4, bins=3, descriptor_dim=3)
    naive_fitness = torch.full((27,), float("-inf"))
    naive_params = torch.zeros(27, 4)
    for _ in range(20):
        params = torch.rand(50, 4, generator=g)
        fitness = torch.randint(0, 6, (50,), generator=g).float()  # many ties
        descriptor = torch.rand(50, 3, generator=g)
        cells = archive.cell_of(descriptor)
        expected = torch.zeros(50, dtype=torch.bool)
        best = {}
        for i in range(50):  # the batch's winner per cell: fittest, then lowest index
            c = int(cells[i])
            if c not in best or fitness[i] > fitness[best[c]]:
                best[c] = i
        for c, i in best.items():
            if fitness[i] > naive_fitness[c]:
                naive_fitness[c], naive_params[c], expected[i] = fitness[i], params[i], True
        assert torch.equal(archive.insert(params, fitness, descriptor), expected)
    assert torch.equal(archive.fitness, naive_fitness)
    assert torch.equal(archive.params, naive_params)
    assert torch.equal(archive.filled, torch.isfinite(naive_fitness))


def test_non_finite_fitness_is_rejected_and_counted(tiny_archive):
    fitness = torch.tensor([float("nan"), float("inf"), 1.0])
    added = tiny_archive.insert(torch.zeros(3, 3), fitness, torch.zeros(3, 2))
    assert added.tolist() == [False, False, True]
    assert tiny_archive.num_rejected == 2 and tiny_archive.max_fitness == 1.0


def test_statistics_on_a_hand_filled_archive():
    archive = GridArchive(num_params=1, bins=2, descriptor_dim=2, qd_offset=-1.0)
    assert (
        archive.num_elites == 0 and archive.qd_score == 0 and archive.max_fitness == float("-inf")
    )
    descriptor = torch.tensor([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    archive.insert(torch.zeros(3, 1), torch.tensor([2.0, -0.5, 1.0]), descriptor)
    assert archive.num_elites == 3 and archive.coverage == 0.75
    assert archive.qd_score == pytest.approx((2 + 1) + (-0.5 + 1) + (1 + 1))
    assert archive.max_fitness == 2.0 and archive.mean_fitness == pytest.approx(2.5 / 3)
    assert archive.count_above(0.5) == 2 and archive.best() == 0
    assert archive.stats()["archive/coverage"] == 0.75


def test_sample_draws_only_filled_cells_and_is_seeded(tiny_archive):
    with pytest.raises(RuntimeError, match="empty archive"):
        tiny_archive.sample(2, torch.Generator())
    params = torch.tensor([[1.0, 1, 1], [2.0, 2, 2]])
    tiny_archive.insert(params, torch.tensor([1.0, 1.0]), torch.tensor([[0.0, 1.0], [1.0, 0.0]]))
    draws = tiny_archive.sample(100, torch.Generator().manual_seed(1))
    assert set(draws[:, 0].tolist()) == {1.0, 2.0}
    assert torch.equal(draws, tiny_archive.sample(100, torch.Generator().manual_seed(1)))


def test_state_dict_round_trips(tiny_archive):
    tiny_archive.insert(torch.ones(2, 3), torch.tensor([1.0, float("nan")]), torch.zeros(2, 2))
    copy = GridArchive(num_params=3, bins=2, descriptor_dim=2)
    copy.load_state_dict(tiny_archive.state_dict())
    assert torch.equal(copy.fitness, tiny_archive.fitness) and copy.num_rejected == 1
    with pytest.raises(ValueError, match=r"the state's params have shape \[4, 3\]"):
        GridArchive(num_params=4, bins=2, descriptor_dim=2).load_state_dict(copy.state_dict())


def test_bad_input_names_the_argument(tiny_archive):
    ok = (torch.zeros(2, 3), torch.zeros(2), torch.zeros(2, 2))
    with pytest.raises(ValueError, match=r"descriptor must lie in \[0, 1\], got 1.5 at \[1, 0\]"):
        tiny_archive.insert(ok[0], ok[1], torch.tensor([[0.0, 0.0], [1.5, 0.0]]))
    with pytest.raises(ValueError, match=r"descriptor must lie in \[0, 1\], got nan"):
        tiny_archive.insert(ok[0], ok[1], torch.tensor([[0.0, float("nan")], [0.0, 0.0]]))
    with pytest.raises(ValueError, match=r"params must have shape \[2, 3\], got \[2, 4\]"):
        tiny_archive.insert(torch.zeros(2, 4), ok[1], ok[2])
    with pytest.raises(ValueError, match=r"fitness must have shape \[P\], got \[2, 1\]"):
        tiny_archive.insert(ok[0], torch.zeros(2, 1), ok[2])
    with pytest.raises(ValueError, match="bins must be >= 1, got 0"):
        GridArchive(num_params=3, bins=0)
