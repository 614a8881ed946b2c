"""Policies as flat parameter vectors: one `[P, n]` tensor evaluates P MLPs at once.

An `MLP` is an architecture, not a module: its weights come in as rows of a `[P, n]` tensor,
laid out as `torch.nn.utils.parameters_to_vector` lays out the equivalent `nn.Sequential`
(each layer's weight `[out, in]` row-major, then its bias). So a population member, an archive
elite and an exported policy are the same numbers, and P = 1 is the single policy.

Both the population and the single-policy module (`MLPPolicy`) compute each layer with
`linear`, whose result does not depend on the batch shape: a policy's actions, and so its
distance, are bitwise the same whether it ran in a population, alone, or one step at a time.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch
from torch import nn

from hexrl._checks import check_positive_int


def linear(h: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """`h @ weight.T + bias`, summed in a fixed order (bias, then input 0, 1, ...).

    Written out because float32 matrix products round differently for different batch
    shapes (`bmm` over a population, `mm` over one policy's steps, a single row): with separate
    multiplies and adds every element is rounded the same way whatever the shape. The inputs
    are at most 18 wide, so the loop is short.

    Args:
        h: `[..., B, I]` inputs.
        weight: `[..., O, I]`, broadcast against `h`'s leading dims.
        bias: `[..., O]`.

    Returns:
        `[..., B, O]`.
    """
    out = bias.unsqueeze(-2)
    for k in range(h.shape[-1]):
        out = out + h[..., k : k + 1] * weight[..., :, k].unsqueeze(-2)
    return out


class MLPPolicy(nn.Module):
    """One tanh MLP as a module: observations `[..., B, O]` to actions `[..., B, A]`.

    Its layers are `nn.Linear` (the usual state-dict keys) computed with `linear`, so it is
    bitwise equal to the same parameters evaluated in an `MLP` population, and it compiles with
    `torch.jit.script` for use without hexrl.
    """

    def __init__(self, sizes: list[int]) -> None:
        super().__init__()
        self.layers = nn.ModuleList(nn.Linear(i, o) for i, o in itertools.pairwise(sizes))

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        h = observation
        for layer in self.layers:
            h = torch.tanh(linear(h, layer.weight, layer.bias))
        return h

    def to_sequential(self) -> nn.Sequential:
        """The same weights in a plain `nn.Sequential` of `Linear` and `Tanh`; it agrees with
        this module to float32 rounding (its matrix products round by batch shape)."""
        layers: list[nn.Module] = []
        for layer in self.layers:
            copy = nn.Linear(layer.in_features, layer.out_features)
            copy.load_state_dict(layer.state_dict())
            layers += [copy, nn.Tanh()]
        return nn.Sequential(*layers).requires_grad_(False)


class MLP:
    """A tanh MLP from O observations to A actions, its weights given per call.

    Every layer, the output one included, is a linear map followed by tanh, so actions lie in
    (-1, 1), the env's action range (hexapod-facts §8.3).

    Args:
        observation_dim: O, 1 (open loop: the clock) or 18 (closed loop: joint angles).
        action_dim: A, 18 joint targets.
        hidden: the hidden layer widths, e.g. `[4, 5]` (the paper's closed-loop net).

    Examples:
        >>> mlp = MLP(18, 18, [4, 5])
        >>> mlp.num_params
        209
        >>> params = torch.zeros(3, mlp.num_params)
        >>> mlp(params, torch.ones(3, 7, 18)).shape
        torch.Size([3, 7, 18])
    """

    def __init__(self, observation_dim: int, action_dim: int, hidden: Sequence[int]) -> None:
        check_positive_int("observation_dim", observation_dim)
        check_positive_int("action_dim", action_dim)
        if isinstance(hidden, str | bytes) or not isinstance(hidden, Sequence):
            raise TypeError(f"hidden must be a sequence of ints, got {hidden!r}")
        for i, width in enumerate(hidden):
            check_positive_int(f"hidden[{i}]", width)
        self.observation_dim = observation_dim
        self.action_dim = action_dim
        self.hidden = list(hidden)
        sizes = [observation_dim, *self.hidden, action_dim]
        self.layers = list(itertools.pairwise(sizes))
        """`(in, out)` per linear layer."""
        self.num_params = sum(i * o + o for i, o in self.layers)
        """n, the length of one policy's parameter vector."""

    def __repr__(self) -> str:
        return f"MLP({self.observation_dim}, {self.action_dim}, {self.hidden})"

    def __call__(self, params: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        """Runs P policies on their own batches of observations.

        Args:
            params: `[P, n]` float32 parameters, one policy per row (trusted: hot path).
            observation: `[P, B, O]` float32, B observations per policy.

        Returns:
            `[P, B, A]` float32 actions in (-1, 1).
        """
        h, at = observation, 0
        for i, o in self.layers:
            weight = params[:, at : at + i * o].view(-1, o, i)
            bias = params[:, at + i * o : at + i * o + o]
            at += i * o + o
            h = torch.tanh(linear(h, weight, bias))
        return h

    def module(self, params: torch.Tensor) -> MLPPolicy:
        """The policy with parameters `[n]` as a module, bitwise equal to its population row.

        Raises:
            ValueError: `params` is not `[n]`.
        """
        if tuple(params.shape) != (self.num_params,):
            raise ValueError(
                f"params must have shape [{self.num_params}] for {self!r}, got {list(params.shape)}"
            )
        net = MLPPolicy([self.observation_dim, *self.hidden, self.action_dim])
        with torch.no_grad():
            sizes = [p.numel() for p in net.parameters()]
            for param, chunk in zip(net.parameters(), params.split(sizes), strict=True):
                param.copy_(chunk.view_as(param))
        return net.requires_grad_(False)


__all__ = ["MLP", "MLPPolicy", "linear"]
