"""Flat-parameter MLPs: layout, shapes and bitwise agreement of every evaluation path."""

from __future__ import annotations

import copy
import warnings

import pytest
import torch
from torch import nn

from hexrl import portable
from hexrl.envs import EPISODE_STEPS, clock
from hexrl.policies import MLP, MLPPolicy, PopulationPolicy


@pytest.mark.parametrize(
    ("observation_dim", "hidden", "expected"),
    [(1, [2, 2], 64), (1, [3, 4], 112), (1, [6, 4], 130), (18, [4, 5], 209)],
)
def test_num_params_matches_the_papers_networks(observation_dim, hidden, expected):
    assert MLP(observation_dim, 18, hidden).num_params == expected  # hexapod-facts §4 table


def test_params_are_laid_out_like_parameters_to_vector_of_a_sequential():
    mlp = MLP(3, 2, [4])
    reference = nn.Sequential(nn.Linear(3, 4), nn.Tanh(), nn.Linear(4, 2), nn.Tanh())
    params = nn.utils.parameters_to_vector(reference.parameters()).detach()
    observation = torch.randn(5, 3, generator=torch.Generator().manual_seed(0))
    actions = mlp(params[None], observation[None])[0]
    torch.testing.assert_close(actions, reference(observation))


def test_a_population_row_the_module_and_single_steps_agree_bitwise():
    mlp = MLP(1, 18, [4, 4])
    params = torch.rand(7, mlp.num_params, generator=torch.Generator().manual_seed(1)) * 2 - 1
    t = clock(torch.arange(EPISODE_STEPS))  # [T, 1]
    population = mlp(params, t.expand(7, -1, -1))  # [7, T, 18]
    policy = mlp.module(params[3])
    assert torch.equal(policy(t), population[3])
    one_at_a_time = torch.cat([policy(t[i : i + 1]) for i in range(EPISODE_STEPS)])
    assert torch.equal(one_at_a_time, population[3])
    assert torch.equal(mlp(params[3:4], t[None])[0], population[3])
    assert policy(t[5]).shape == (18,) and torch.equal(policy(t[5]), population[3, 5])  # [O]


def test_module_scripts_and_converts_to_a_plain_sequential():
    mlp = MLP(18, 18, [4, 5])
    params = torch.rand(mlp.num_params, generator=torch.Generator().manual_seed(2)) - 0.5
    policy = mlp.module(params)
    observation = torch.randn(9, 18, generator=torch.Generator().manual_seed(3))
    with warnings.catch_warnings():  # TorchScript is deprecated from torch 2.13 on
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(policy)
    assert torch.equal(scripted(observation), policy(observation))
    assert torch.equal(scripted(observation[0]), policy(observation)[0])  # one, unbatched
    sequential = policy.to_sequential()
    assert [type(m) for m in sequential] == [nn.Linear, nn.Tanh] * 3
    torch.testing.assert_close(sequential(observation), policy(observation))
    assert isinstance(policy, MLPPolicy) and not any(p.requires_grad for p in policy.parameters())


def test_actions_lie_in_the_open_unit_interval():
    mlp = MLP(18, 18, [4, 5])
    params = torch.randn(3, mlp.num_params) * 10
    actions = mlp(params, torch.randn(3, 11, 18))
    assert actions.shape == (3, 11, 18) and actions.abs().max() <= 1


def test_bad_architectures_and_params_name_the_argument():
    with pytest.raises(ValueError, match=r"hidden\[1\] must be >= 1, got 0"):
        MLP(1, 18, [4, 0])
    with pytest.raises(TypeError, match="hidden must be a sequence of ints"):
        MLP(1, 18, 4)
    with pytest.raises(TypeError, match="observation_dim must be an int"):
        MLP(1.5, 18, [4])
    with pytest.raises(ValueError, match=r"params must have shape \[64\].*got \[65\]"):
        MLP(1, 18, [2, 2]).module(torch.zeros(65))


def test_a_linear_head_drops_only_the_last_tanh():
    mlp = MLP(18, 18, [4, 5], head="linear")
    g = torch.Generator().manual_seed(0)
    params = torch.randn(3, mlp.num_params, generator=g) * 3
    obs = torch.randn(3, 7, 18, generator=g)
    out = mlp(params, obs)
    assert out.abs().max() > 1  # not squashed
    tanh = MLP(18, 18, [4, 5])(params, obs)
    assert torch.equal(tanh, portable.tanh(out))  # the same layers, the tanh head on top
    policy = mlp.module(params[1])
    assert torch.equal(policy(obs[1]), out[1])  # bitwise, as for the tanh head
    # torch's own tanh and matmul: close, not bitwise (outputs of up to about 30 here, whose
    # float32 sums differ by up to 7e-5 over 3,000 random draws).
    torch.testing.assert_close(policy.to_sequential()(obs[1]), out[1], rtol=1e-5, atol=1e-4)
    assert repr(mlp) == "MLP(18, 18, [4, 5], head='linear')"
    with pytest.raises(ValueError, match=r"head must be one of \['tanh', 'linear'\], got 'relu'"):
        MLP(18, 18, [4], head="relu")


@pytest.mark.parametrize(
    ("observation_dim", "hidden", "head"),
    [(18, [4, 5], "tanh"), (1, [4, 4], "tanh"), (3, [6], "linear")],
)
def test_the_numpy_population_pass_is_the_torch_pass_bit_for_bit(observation_dim, hidden, head):
    """On the CPU a population runs in numpy (`MLP._numpy_forward`); the torch operations
    (`linear`, `portable.tanh`: the module's, and a GPU's) give the same bits."""
    mlp = MLP(observation_dim, 18, hidden, head=head)
    g = torch.Generator().manual_seed(3)
    for p, b in [(200, 1), (7, 333), (1, 1), (200, 333)]:  # the last in blocks
        params = torch.randn(p, mlp.num_params, generator=g) * 2
        observation = torch.randn(p, b, observation_dim, generator=g) * 2
        h = mlp._torch_forward(params, observation)
        assert torch.equal(mlp(params, observation), h), (p, b)


def test_a_population_lays_out_its_weights_again_when_they_change():
    """`PopulationPolicy` keeps the numpy pass's weights between steps (per block of rows):
    `set_population` and `load_state_dict` must reach the next forward pass."""
    mlp = MLP(18, 18, [4, 5])
    g = torch.Generator().manual_seed(0)
    first, second = (torch.randn(6, mlp.num_params, generator=g) for _ in range(2))
    observation = torch.randn(6, 18, generator=g)
    population = PopulationPolicy(mlp, 6)
    for params in (first, second, first):
        population.set_population(params)
        expected = mlp(params, observation[:, None])[:, 0]
        assert torch.equal(population(observation), expected)
        assert torch.equal(population(observation[2:5], slice(2, 5)), expected[2:5])
    other = PopulationPolicy(mlp, 6)
    other.set_population(second)
    population.load_state_dict(other.state_dict())
    assert torch.equal(population(observation), mlp(second, observation[:, None])[:, 0])
    twin = copy.deepcopy(population)  # a copy lays out its own
    assert twin._weights == {} and torch.equal(twin(observation), population(observation))
