"""Uncertain QD: medians and spreads of samples, the corrected archive, the reevaluation's
seeded starts, sampling MAP-Elites (frames charged, ME-LS) and the Reevaluation hook."""

from __future__ import annotations

import json
import math

import pytest
import torch

import hexrl
from hexrl import checkpoint
from hexrl.algorithms import GridArchive, MAPElites, RandomSearch
from hexrl.algorithms.evaluation import Evaluation, evaluate_policy
from hexrl.algorithms.sampling import (
    Reevaluator,
    corrected_archive,
    corrected_metrics,
    median,
    spread,
    summarise,
)
from hexrl.hooks import Checkpoint, Hook, MetricsFile, Reevaluation


def test_median_is_the_middle_or_the_mean_of_the_two_middles():
    x = torch.tensor([[3.0, 1.0, 2.0, 9.0], [5.0, -1.0, 0.5, 4.0]])
    assert median(x).tolist() == [2.5, 2.25]  # torch.median would say 2 and 0.5
    assert median(x[:, :3]).tolist() == [2.0, 0.5]
    assert median(torch.tensor([[7.0]])).tolist() == [7.0]
    assert math.isnan(median(torch.tensor([[1.0, float("nan"), 2.0]]))[0])


def test_spread_is_the_mean_pairwise_distance_of_the_descriptors():
    # Three 2-D descriptors at (0, 0), (3, 4), (0, 4): distances 5, 3 and 4, mean 4.
    d = torch.tensor([[[0.0, 0.0], [3.0, 4.0], [0.0, 4.0]], [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]])
    assert spread(d).tolist() == [4.0, 0.0]
    assert spread(d[:, :1]).tolist() == [0.0, 0.0]  # one sample: no pairs


def test_summarise_takes_each_policys_medians_in_repeat_interleave_order():
    result = Evaluation(
        torch.tensor([1.0, 5.0, 2.0, -1.0, -3.0, 0.0]),
        torch.tensor([[0.0], [1.0], [0.5], [0.2], [0.2], [0.8]]),
        torch.tensor([False, False, False, False, True, False]),
    )
    summary, spreads = summarise(result, 3)
    assert summary.fitness.tolist() == [2.0, -1.0]
    assert summary.descriptor.tolist() == [[0.5], pytest.approx([0.2])]
    assert summary.diverged.tolist() == [False, True]
    assert spreads.tolist() == pytest.approx([(1.0 + 0.5 + 0.5) / 3, (0.0 + 0.6 + 0.6) / 3])
    same, zero = summarise(result, 1)
    assert same is result and zero.tolist() == [0.0] * 6


def test_the_corrected_archive_is_a_hand_computation():
    # bins 2 in 2-D: cells 0 (low, low), 1 (low, high), 2 (high, low), 3 (high, high).
    archive = GridArchive(num_params=1, bins=2, descriptor_dim=2, qd_offset=-1.0)
    archive.insert(
        torch.tensor([[10.0], [20.0], [30.0]]),
        torch.tensor([3.0, 2.0, 1.0]),
        torch.tensor([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
    )
    # Elite 0 walks less than logged and stays; elite 1 drifts into cell 3 and beats elite 2
    # there; elite 2 stays in cell 3 with its median fitness 0.5.
    fitness = torch.tensor([[1.0, 2.0, 0.0], [1.5, 0.5, 1.0], [0.5, 0.0, 2.0]])
    descriptor = torch.tensor(
        [
            [[0.1, 0.1], [0.2, 0.3], [0.0, 0.0]],
            [[0.9, 0.9], [0.8, 0.7], [0.1, 1.0]],
            [[1.0, 1.0], [1.0, 0.9], [0.9, 1.0]],
        ]
    )
    corrected = corrected_archive(archive, fitness, descriptor)
    assert corrected.filled.tolist() == [True, False, False, True]
    assert corrected.fitness[[0, 3]].tolist() == [1.0, 1.0]
    assert corrected.params[[0, 3]].flatten().tolist() == [10.0, 20.0]
    assert corrected.descriptor[3].tolist() == pytest.approx([0.8, 0.9])
    assert corrected.qd_offset == -1.0
    metrics = corrected_metrics(archive, corrected)
    # Logged QD score (3 + 1) + (2 + 1) + (1 + 1) = 9; corrected (1 + 1) + (1 + 1) = 4.
    assert metrics["corrected/qd_score"] == 4.0
    assert metrics["corrected/qd_score_loss"] == pytest.approx(100 * 5 / 9)
    assert metrics["corrected/coverage"] == 0.5 and metrics["corrected/num_elites"] == 2
    assert metrics["corrected/max_fitness"] == metrics["corrected/fitness"] == 1.0


def test_low_spread_insertion_needs_more_fitness_and_no_more_spread():
    archive = GridArchive(num_params=1, bins=2, descriptor_dim=1, low_spread=True)
    d = torch.tensor([[0.0]])
    assert archive.insert(torch.ones(1, 1), torch.tensor([1.0]), d, torch.tensor([0.3])).item()
    fitter_wider = archive.insert(torch.ones(1, 1), torch.tensor([2.0]), d, torch.tensor([0.4]))
    fitter_tighter = archive.insert(
        2 * torch.ones(1, 1), torch.tensor([2.0]), d, torch.tensor([0.3])
    )
    assert not fitter_wider.item() and fitter_tighter.item()
    assert archive.fitness[0].item() == 2.0 and archive.spread[0].item() == pytest.approx(0.3)
    # In one batch, the fittest of those that pass the spread test wins.
    added = archive.insert(
        torch.tensor([[3.0], [4.0], [5.0]]),
        torch.tensor([9.0, 5.0, 4.0]),
        torch.zeros(3, 1),
        torch.tensor([0.5, 0.1, 0.2]),
    )
    assert added.tolist() == [False, True, False] and archive.params[0].item() == 4.0
    state = archive.state_dict()
    other = GridArchive(num_params=1, bins=2, descriptor_dim=1, low_spread=True)
    other.load_state_dict(state)
    assert torch.equal(other.spread, archive.spread)
    with pytest.raises(ValueError, match="spread must be given with low_spread=True"):
        archive.insert(torch.ones(1, 1), torch.tensor([1.0]), d)
    with pytest.raises(ValueError, match="only then, got a tensor with low_spread=False"):
        GridArchive(num_params=1, bins=2, descriptor_dim=1).insert(
            torch.ones(1, 1), torch.tensor([1.0]), d, torch.tensor([0.1])
        )
    with pytest.raises(ValueError, match="an archive without spreads"):
        other.load_state_dict(GridArchive(num_params=1, bins=2, descriptor_dim=1).state_dict())


def test_the_reevaluators_starts_are_the_same_in_every_call_and_run(make_hexapod):
    env = make_hexapod(controller="closed_loop", num_envs=4, seed=1)
    me = MAPElites(env, hidden=[2], batch_size=4, seed=0)
    params = me._to_params(
        torch.rand(3, me.mlp.num_params, generator=torch.Generator().manual_seed(2))
    )
    # chunk 2 of 3 policies: two batches, each from the same 4 starts.
    first = Reevaluator(env, me.mlp, samples=4, seed=7, chunk=2)
    second = Reevaluator(env, me.mlp, samples=4, seed=7, chunk=3)
    a, b, c = first(params), first(params), second(params)
    assert torch.equal(a[0], b[0]) and torch.equal(a[0], c[0]) and torch.equal(a[1], c[1])
    assert a[0].shape == (3, 4) and a[1].shape == (3, 4, 6)
    assert len(set(a[0][0].tolist())) == 4  # four different starts
    assert sorted(first._batches) == [4, 8]  # the last batch of 1 on a copy of its size
    # Sample k is the policy's episode from env k of `like(4, seed=7)`.
    alone = env.like(4, seed=7)
    for i in range(3):
        alone.set_seed(7)
        episode = evaluate_policy(alone, me.mlp.module(params[i]))
        assert torch.equal(episode.fitness, a[0][i])
    for r in (first, second):
        r.close()
    alone.close()


@pytest.mark.parametrize("algorithm", ["map_elites", "random_search"])
def test_samples_charge_every_episode(make_hexapod, algorithm):
    env = make_hexapod(controller="closed_loop", num_envs=6, seed=0)
    if algorithm == "map_elites":
        algo = MAPElites(env, hidden=[2], batch_size=3, initial_batches=1, samples=2, seed=0)
    else:
        algo = RandomSearch(env, hidden=[2], population_size=3, samples=2, seed=0)
    metrics = algo.step()
    assert algo.frames == 3 * 2 * 333
    best = metrics["train/best_distance"]
    assert math.isfinite(best)
    with pytest.raises(ValueError, match="samples must be"):
        MAPElites(env, hidden=[2], samples=0)


def test_low_spread_needs_samples():
    with pytest.raises(ValueError, match=r"low_spread .* needs samples >= 2, got samples=1"):
        MAPElites.Config(low_spread=True)
    with pytest.raises(ValueError, match="qd_offset must be a finite number, got inf"):
        MAPElites.Config(qd_offset=float("inf"))


def test_me_ls_keeps_spreads_and_samples_one_is_todays_map_elites(make_hexapod):
    def run(**kwargs):
        env = make_hexapod(controller="closed_loop", num_envs=4, seed=0)
        me = MAPElites(env, hidden=[2], batch_size=4, initial_batches=1, bins=2, seed=0, **kwargs)
        for _ in range(3):
            me.step()
        return me

    ls = run(samples=2, low_spread=True)
    filled = ls.archive.filled
    assert (
        torch.isfinite(ls.archive.spread[filled]).all() and (ls.archive.spread[filled] >= 0).all()
    )
    assert torch.isinf(ls.archive.spread[~filled]).all()
    one, plain = run(samples=1), run()
    assert torch.equal(one.archive.fitness, plain.archive.fitness)
    assert torch.equal(one.archive.params, plain.archive.params)


class _Keep(Hook):
    def __init__(self):
        self.records = []

    def post_steps_log(self, trainer, metrics):
        self.records.append(dict(metrics))


def test_reevaluation_logs_a_corrected_archive_and_resumes_bitwise(make_hexapod, tmp_path):
    def build():
        env = make_hexapod(controller="closed_loop", num_envs=4, seed=0)
        return MAPElites(env, hidden=[2], batch_size=4, initial_batches=1, bins=2, seed=0)

    step = 4 * 333
    keep = _Keep()
    hooks = [Reevaluation(2 * step, samples=3, seed=5), MetricsFile(), Checkpoint(2 * step), keep]
    me = build()
    hexrl.Trainer(me, 4 * step, hooks=hooks, run_dir=tmp_path / "straight").train()
    corrected = [m for m in keep.records if "corrected/qd_score" in m]
    assert len(corrected) == 2
    last = corrected[-1]
    assert last["corrected/frames"] == me.archive.num_elites * 3 * 333
    assert last["corrected/num_elites"] <= me.archive.num_elites
    assert last["corrected/max_fitness"] == last["corrected/fitness"]
    # The hook's episodes are not charged: the run spent its 4 steps' frames.
    assert me.frames == 4 * step
    # Resumed from the checkpoint at 2 steps (the one at the end removed), the corrected
    # metrics after it come again, bitwise.
    run = tmp_path / "straight"
    checkpoint.list_checkpoints(run)[-1].unlink()
    hooks = [Reevaluation(2 * step, samples=3, seed=5), MetricsFile(), Checkpoint(2 * step)]
    resumed = hexrl.Trainer.resume(run, algorithm=build(), hooks=hooks)
    assert resumed.frames == 2 * step
    resumed.train()
    lines = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    again = [m for m in lines if "corrected/qd_score" in m]
    assert [{k: v for k, v in m.items() if k.startswith("corrected/")} for m in again] == [
        {k: v for k, v in m.items() if k.startswith("corrected/")} for m in corrected
    ]


def test_reevaluation_of_a_policy_without_an_archive(make_ppo):
    keep = _Keep()
    ppo = make_ppo()
    hexrl.Trainer(ppo, 64, hooks=[Reevaluation(64, samples=4, seed=2), keep]).train()
    (metrics,) = [m for m in keep.records if "corrected/fitness" in m]
    env = ppo.env.like(4, seed=2)
    fitness = evaluate_policy(env, ppo.policy()).fitness
    assert metrics["corrected/fitness"] == float(median(fitness))
    assert metrics["corrected/frames"] == 4 * 333
    env.close()
