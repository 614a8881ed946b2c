"""Random search and population evaluation."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule

from hexrl.algorithms import RandomSearch, evaluate, evaluate_policy
from hexrl.envs import EPISODE_STEPS
from hexrl.policies import MLP


def _params(mlp: MLP, num: int, seed: int = 0) -> torch.Tensor:
    return torch.rand(num, mlp.num_params, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def test_open_loop_fast_path_matches_stepping_each_policy_through_the_env(make_hexapod):
    env = make_hexapod(controller="open_loop", num_envs=2)
    mlp = MLP(1, 18, [2, 2])
    params = _params(mlp, 3)
    fast = evaluate(env, mlp, params)
    for i in range(3):
        policy = TensorDictModule(mlp.module(params[i]), ["observation"], ["action"])
        stepped = make_hexapod(controller="open_loop").rollout(EPISODE_STEPS, policy)["next"]
        assert stepped["distance"][0, -1, 0] == fast.fitness[i]
        assert torch.equal(stepped["descriptor"][0, -1], fast.descriptor[i])
        one = evaluate_policy(
            make_hexapod(controller="open_loop", num_envs=2), mlp.module(params[i])
        )
        assert one.fitness.tolist() == [fast.fitness[i].item()] * 2


def test_closed_loop_population_does_not_depend_on_the_number_of_envs(make_hexapod):
    mlp = MLP(18, 18, [4, 5])
    params = _params(mlp, 6, seed=1)
    # With no reset noise every episode starts alike, so only the batching differs: 6 policies
    # on 4 envs (a padded second batch) against 6 on 8 (one padded batch).
    small = evaluate(make_hexapod(num_envs=4, reset_noise_scale=0.0), mlp, params)
    large = evaluate(make_hexapod(num_envs=8, reset_noise_scale=0.0), mlp, params)
    assert torch.equal(small.fitness, large.fitness)
    assert torch.equal(small.descriptor, large.descriptor)
    assert small.fitness.shape == (6,) and small.descriptor.shape == (6, 6)


def test_step_charges_333_frames_per_policy_and_keeps_the_fittest(make_hexapod):
    search = RandomSearch(
        make_hexapod(controller="open_loop", num_envs=5), hidden=[2, 2], population_size=5, seed=0
    )
    maxima = [search.step()["train/distance_max"] for _ in range(3)]
    assert search.frames == 3 * 5 * EPISODE_STEPS
    assert search.best_fitness == max(maxima)
    replay = evaluate(search.env, search.mlp, search.best_params[None])
    assert replay.fitness[0] == search.best_fitness
    assert torch.equal(replay.descriptor[0], search.best_descriptor)


def test_policy_replays_the_best_distance_bitwise(make_hexapod):
    search = RandomSearch(
        make_hexapod(num_envs=4, reset_noise_scale=0.0), population_size=4, seed=3
    )
    search.step()
    result = evaluate_policy(make_hexapod(reset_noise_scale=0.0), search.policy())
    assert result.fitness[0] == search.best_fitness


def test_same_seed_same_search_and_state_dict_round_trips(make_hexapod):
    def make(seed):
        return RandomSearch(make_hexapod(num_envs=3), hidden=[2], population_size=3, seed=seed)

    a, b = make(7), make(7)
    a.step()
    b.load_state_dict(a.state_dict())
    metrics_a, metrics_b = a.step(), b.step()
    assert metrics_a == metrics_b and torch.equal(a.best_params, b.best_params)
    other = make(8)
    other.step(), other.step()
    assert not torch.equal(other.best_params, a.best_params)


def test_policy_before_a_step_and_bad_arguments_raise(make_hexapod):
    env = make_hexapod()
    with pytest.raises(RuntimeError, match=r"policy\(\) was called before the first step"):
        RandomSearch(env).policy()
    with pytest.raises(ValueError, match="population_size must be >= 1, got 0"):
        RandomSearch(env, population_size=0)
    with pytest.raises(ValueError, match="param_range must be a number > 0, got -1"):
        RandomSearch(env, param_range=-1)
    search = RandomSearch(env, hidden=[2], population_size=1)
    state = RandomSearch(env, hidden=[3], population_size=1)
    state.step()
    with pytest.raises(ValueError, match="best_params has shape"):
        search.load_state_dict(state.state_dict())
