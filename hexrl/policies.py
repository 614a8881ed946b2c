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
import json
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hexrl import portable
from hexrl._checks import check_choice, check_positive_int

_BLOCK = 4096
"""(policy, step) pairs `MLP` computes at once on the CPU."""

HEADS = ("tanh", "linear")
"""What follows the last linear layer: tanh (actions in (-1, 1), MAP-Elites' and random
search's nets) or nothing (PPO's Gaussian mean, clipped by the env, as in the lab's code)."""


def linear(h: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """`h @ weight.T + bias`: exact products, summed in float64 in a fixed order (bias, then
    input 0, 1, ...), rounded once to float32.

    Written out because float32 matrix products round differently for different batch
    shapes (`bmm` over a population, `mm` over one policy's steps, a single row) and CPUs
    (their blocking follows the SIMD width). A product of two float32 numbers is exact in
    float64, and each addition here is one IEEE operation, so every element rounds the same
    way whatever the shape, the device or the CPU. The inputs are at most 18 wide, so the loop
    is short. `MLP` computes the same numbers with numpy on the CPU (`_numpy_forward`).

    Args:
        h: `[..., B, I]` float32 inputs.
        weight: `[..., O, I]` float32, broadcast against `h`'s leading dims.
        bias: `[..., O]` float32.

    Returns:
        `[..., B, O]` float32.
    """
    products = h.to(torch.float64).unsqueeze(-2) * weight.to(torch.float64).unsqueeze(-3)
    out = bias.to(torch.float64).unsqueeze(-2)
    for k in range(h.shape[-1]):
        out = out + products[..., k]
    return out.to(torch.float32)


class MLPPolicy(nn.Module):
    """One MLP as a module: observations `[..., B, O]` to actions `[..., B, A]`.

    Its layers are `nn.Linear` (the usual state-dict keys) computed with `linear` and
    `hexrl.portable.tanh`, so it is bitwise equal to the same parameters evaluated in an `MLP`
    population on any CPU, and it compiles with `torch.jit.script` for use without hexrl (tanh's
    table is a buffer, outside the state dict). Hidden layers are tanh; `head` is "tanh" or
    "linear" (see `HEADS`).

    With `exact=False` the layers are computed as matrix products (`torch.nn.functional.linear`,
    as `nn.Linear` does), which train faster and round by batch shape: PPO trains its networks
    so, and its `policy()` is the same module switched back to `exact=True`.
    """

    def __init__(self, sizes: list[int], head: str = "tanh", *, exact: bool = True) -> None:
        super().__init__()
        check_choice("head", head, HEADS)
        self.layers = nn.ModuleList(nn.Linear(i, o) for i, o in itertools.pairwise(sizes))
        self.head = head
        self.exact = exact
        self.register_buffer("tanh_table", portable.TANH_TABLE, persistent=False)  # shared

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        single = observation.dim() == 1  # one observation [O], as an unbatched env gives it
        h = observation.unsqueeze(0) if single else observation
        last = len(self.layers) - 1
        for k, layer in enumerate(self.layers):
            if self.exact:
                h = linear(h, layer.weight, layer.bias)
            else:
                h = nn.functional.linear(h, layer.weight, layer.bias)
            if k < last or self.head == "tanh":
                h = portable.tanh_from(h, self.tanh_table) if self.exact else torch.tanh(h)
        return h.squeeze(0) if single else h

    def to_sequential(self) -> nn.Sequential:
        """The same weights in a plain `nn.Sequential` of `Linear` and `Tanh`; it agrees with
        this module to float32 rounding (its matrix products round by batch shape)."""
        layers: list[nn.Module] = []
        for layer in self.layers:
            copy = nn.Linear(layer.in_features, layer.out_features)
            copy.load_state_dict(layer.state_dict())
            layers += [copy, nn.Tanh()]
        if self.head == "linear":
            layers.pop()
        return nn.Sequential(*layers).requires_grad_(False)


class MLP:
    """An MLP from O observations to A actions, its weights given per call.

    Every layer is a linear map followed by tanh; with the default `head="tanh"` the output
    layer too, so actions lie in (-1, 1), the env's action range (hexapod-facts §8.3).

    Args:
        observation_dim: O, 1 (open loop: the clock) or 18 (closed loop: joint angles).
        action_dim: A, 18 joint targets.
        hidden: the hidden layer widths, e.g. `[4, 5]` (the paper's closed-loop net).
        head: "tanh" or "linear", what follows the last linear layer (see `HEADS`).

    Examples:
        >>> mlp = MLP(18, 18, [4, 5])
        >>> mlp.num_params
        209
        >>> params = torch.zeros(3, mlp.num_params)
        >>> mlp(params, torch.ones(3, 7, 18)).shape
        torch.Size([3, 7, 18])
    """

    def __init__(
        self, observation_dim: int, action_dim: int, hidden: Sequence[int], head: str = "tanh"
    ) -> None:
        check_positive_int("observation_dim", observation_dim)
        check_choice("head", head, HEADS)
        check_positive_int("action_dim", action_dim)
        if isinstance(hidden, str | bytes) or not isinstance(hidden, Sequence):
            raise TypeError(f"hidden must be a sequence of ints, got {hidden!r}")
        for i, width in enumerate(hidden):
            check_positive_int(f"hidden[{i}]", width)
        self.observation_dim = observation_dim
        self.action_dim = action_dim
        self.hidden = list(hidden)
        self.head = head
        sizes = [observation_dim, *self.hidden, action_dim]
        self.layers = list(itertools.pairwise(sizes))
        """`(in, out)` per linear layer."""
        self.num_params = sum(i * o + o for i, o in self.layers)
        """n, the length of one policy's parameter vector."""

    def __repr__(self) -> str:
        head = "" if self.head == "tanh" else f", head={self.head!r}"
        return f"MLP({self.observation_dim}, {self.action_dim}, {self.hidden}{head})"

    def __call__(self, params: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        """Runs P policies on their own batches of observations.

        Args:
            params: `[P, n]` float32 parameters, one policy per row (trusted: hot path).
            observation: `[P, B, O]` float32, B observations per policy.

        Returns:
            `[P, B, A]` float32 actions, in (-1, 1) with the tanh head.
        """
        if params.device.type == "cpu" and observation.device.type == "cpu":
            # Blocks of about _BLOCK (policy, step) pairs keep numpy's temporaries in the
            # cache (whole open-loop episodes are P x 333 pairs); each element is computed
            # alone, so the blocks change no bit.
            p, b = observation.shape[0], observation.shape[1]
            step = max(1, _BLOCK // max(p, 1))
            weights = self.numpy_weights(params)
            if b <= step:
                return self._numpy_forward(params, observation, weights)
            blocks = [
                self._numpy_forward(params, observation[:, s : s + step], weights)
                for s in range(0, b, step)
            ]
            return torch.cat(blocks, dim=1)
        return self._torch_forward(params, observation)

    def _torch_forward(self, params: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        """`__call__` in torch operations (`linear`, `portable.tanh`): a GPU's path, and the
        reference `_numpy_forward` equals bit for bit."""
        h, at = observation, 0
        for k, (i, o) in enumerate(self.layers):
            weight = params[:, at : at + i * o].view(-1, o, i)
            bias = params[:, at + i * o : at + i * o + o]
            at += i * o + o
            h = linear(h, weight, bias)
            if k < len(self.layers) - 1 or self.head == "tanh":
                h = portable.tanh(h)
        return h

    def numpy_weights(self, params: torch.Tensor) -> list[tuple[np.ndarray, np.ndarray]]:
        """`[P, n]` CPU parameters as the numpy forward pass reads them: per layer, the
        weights `[I, O, P]` and the biases `[O, P]` in float64. A population that runs many
        steps (`PopulationPolicy`) lays them out once."""
        p, flat, at, weights = params.shape[0], params.detach().numpy(), 0, []
        for i, o in self.layers:
            weight = flat[:, at : at + i * o].reshape(p, o, i).transpose(2, 1, 0)
            bias = flat[:, at + i * o : at + i * o + o].T
            weights.append((weight.astype(np.float64), bias.astype(np.float64)))
            at += i * o + o
        return weights

    def _numpy_forward(
        self,
        params: torch.Tensor | None,
        observation: torch.Tensor,
        weights: list[tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> torch.Tensor:
        """`__call__` on the CPU: `linear` and `portable.tanh`'s operations, one for one, in
        numpy, laid out `[features, P, B]` so that every operation runs along the population
        (`weights`: `numpy_weights(params)`, if already laid out).

        Written apart because a torch call costs about 4 microseconds here and numpy's about
        1, and a step of a population is dozens of small operations: this runs the closed-loop
        [4, 5] net over 200 policies about 3 times faster than the torch operations. The
        results are the same bits (`tests/test_policies.py`).
        """
        if weights is None:
            weights = self.numpy_weights(params)
        h = observation.detach().numpy().transpose(2, 0, 1).astype(np.float64)  # [O, P, B]
        last = len(weights) - 1
        for k, (weight, bias) in enumerate(weights):
            products = h[:, None] * weight[..., None]  # [I, O, P, B]
            out = products[0] + bias[..., None]  # [O, P, B]: bias + the first product
            for j in range(1, len(products)):
                out += products[j]
            h = out.astype(np.float32)
            if k < last or self.head == "tanh":
                h = portable.tanh_numpy(h)
            if k < last:
                h = h.astype(np.float64)
        return torch.from_numpy(np.ascontiguousarray(h.transpose(1, 2, 0)))

    def module(self, params: torch.Tensor) -> MLPPolicy:
        """The policy with parameters `[n]` as a module, bitwise equal to its population row.

        Raises:
            ValueError: `params` is not `[n]`.
        """
        if tuple(params.shape) != (self.num_params,):
            raise ValueError(
                f"params must have shape [{self.num_params}] for {self!r}, got {list(params.shape)}"
            )
        net = MLPPolicy([self.observation_dim, *self.hidden, self.action_dim], self.head)
        with torch.no_grad():
            sizes = [p.numel() for p in net.parameters()]
            for param, chunk in zip(net.parameters(), params.split(sizes), strict=True):
                param.copy_(chunk.view_as(param))
        return net.requires_grad_(False)


class PopulationPolicy(nn.Module):
    """P policies of one `MLP` family as one module over N env slots: env slot i acts with
    row i of a `[N, n]` parameter buffer, so a TorchRL collector steps a whole population
    (and worker processes, each with some of the slots, pass theirs as `slot`).

    Observations `[N, O]` to actions `[N, A]`, bitwise equal to each row's `MLP.module`.

    Args:
        mlp: the policies' architecture.
        num_slots: N, the env batch it acts for.

    Examples:
        >>> mlp = MLP(1, 2, [3])
        >>> population = PopulationPolicy(mlp, num_slots=4)
        >>> population.set_population(torch.randn(3, mlp.num_params))  # the last row pads
        >>> population(torch.zeros(4, 1)).shape
        torch.Size([4, 2])
    """

    def __init__(self, mlp: MLP, num_slots: int) -> None:
        super().__init__()
        check_positive_int("num_slots", num_slots)
        self.mlp = mlp
        self.register_buffer("params", torch.zeros(num_slots, mlp.num_params))
        self._weights: dict = {}
        self._weights_version: tuple[int, int] | None = None

    def __getstate__(self) -> dict:
        # Copies and pickles lay their weights out again: the cache is keyed on this tensor.
        return {**super().__getstate__(), "_weights": {}, "_weights_version": None}

    def set_population(self, params: torch.Tensor) -> None:
        """Loads `[P, n]` parameters, P <= N, in place; slots past P repeat the last row.

        Raises:
            ValueError: `params` is not `[P, n]` with 1 <= P <= N.
        """
        n = self.params.shape[0]
        if not (
            params.dim() == 2
            and 1 <= params.shape[0] <= n
            and params.shape[1] == self.mlp.num_params
        ):
            raise ValueError(
                f"params must have shape [P, {self.mlp.num_params}] with 1 <= P <= {n}, "
                f"got {list(params.shape)}"
            )
        p = params.shape[0]
        with torch.no_grad():
            self.params[:p].copy_(params)
            self.params[p:].copy_(params[-1:].expand(n - p, -1))

    def forward(
        self, observation: torch.Tensor, slot: torch.Tensor | slice | None = None
    ) -> torch.Tensor:
        """`[N, O]` observations to `[N, A]` actions; with `slot` (`[n]` int64 rows, a worker's
        envs, or a slice of them), row `slot[i]` acts for observation i."""
        on_cpu = self.params.device.type == "cpu" and observation.device.type == "cpu"
        if on_cpu and (slot is None or isinstance(slot, slice)):
            slot = slice(None) if slot is None else slot
            weights = self._numpy_weights(slot)
            return self.mlp._numpy_forward(None, observation[:, None, :], weights)[:, 0]
        params = self.params if slot is None else self.params[slot]
        return self.mlp(params, observation[:, None, :])[:, 0]

    def _numpy_weights(self, rows: slice) -> list[tuple[np.ndarray, np.ndarray]]:
        # Laid out once per block of rows (a lane's) and again whenever the parameters
        # change: `set_population` and `load_state_dict` write them in place, which bumps
        # the tensor's version (a write through `.data` would not: those two are the ways in).
        # (Lanes call this from their threads at once: at worst one lays out twice.)
        if self.params.is_inference():  # made in inference mode: no version to key on
            return self.mlp.numpy_weights(self.params[rows])
        version = (self.params.data_ptr(), self.params._version)
        cache = self._weights if self._weights_version == version else None
        if cache is None:
            cache = {}
            self._weights, self._weights_version = cache, version
        key = rows.indices(len(self.params))
        weights = cache.get(key)
        if weights is None:
            weights = cache[key] = self.mlp.numpy_weights(self.params[rows])
        return weights


class NormalizedPolicy(nn.Module):
    """A policy behind a frozen observation normalisation, as PPO trained it.

    `policy(clamp((obs - mean) / sqrt(var + 1e-8), -clip, clip))`, computed in float64 and
    cast back, exactly as `hexrl.envs.normalization.NormalizeObservation` does in training.

    Args:
        policy: maps normalised observations `[..., O]` to actions.
        mean: `[O]` float64 running mean of the observations.
        var: `[O]` float64 running variance.
        clip: the bound of the normalised observation.
    """

    def __init__(self, policy: nn.Module, mean: torch.Tensor, var: torch.Tensor, clip: float):
        super().__init__()
        self.policy = policy
        self.register_buffer("mean", mean.detach().to(torch.float64).clone())
        self.register_buffer("std", (var.detach().to(torch.float64) + 1e-8).sqrt())
        self.clip = float(clip)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        scaled = (observation.to(torch.float64) - self.mean) / self.std
        return self.policy(scaled.clamp(-self.clip, self.clip).to(observation.dtype))


EXPORT_FORMATS = ("torchscript", "state_dict")
"""`export_policy`'s formats."""


EXPORT_METADATA = "hexrl.json"
"""The TorchScript file's extra file holding what the policy drives (`export_policy`'s
`env`): `torch.jit.load(path, _extra_files={EXPORT_METADATA: ""})`."""


def export_policy(
    policy: nn.Module,
    path: str | Path,
    *,
    format: str = "torchscript",
    observation: str = "",
    env: dict[str, str] | None = None,
) -> Path:
    """Writes an `MLPPolicy` (or a `NormalizedPolicy` over one) as a file that loads without
    hexrl, atomically.

    Args:
        policy: what `Algorithm.policy()` returns.
        path: the file to write.
        format: "torchscript" (`torch.jit.load` runs it, the same arithmetic) or "state_dict"
            (`{"state_dict", "layers", "activation", "head", "observation"}`, plus
            `"observation_norm"` `{mean, std, clip}` behind a normalisation: the network sees
            `clamp((obs - mean) / std, -clip, clip)`); its state dict loads into the
            `nn.Sequential` of `MLPPolicy.to_sequential()`.
        observation: what the policy observes (e.g. "clock", "joint_angles"), recorded in the
            state-dict format.
        env: what it drives, e.g. `{"robot": "hexapod", "controller": "closed_loop"}`
            (`hexrl render` reads it): the JSON extra file `EXPORT_METADATA` of the TorchScript
            file, the `"env"` entry of the state-dict format.

    Raises:
        ValueError: an unknown format, or a policy that is not an (optionally normalised)
            `MLPPolicy`.
    """
    from hexrl.checkpoint import write_atomic

    check_choice("format", format, EXPORT_FORMATS)
    net = policy.policy if isinstance(policy, NormalizedPolicy) else policy
    if not isinstance(net, MLPPolicy):
        raise ValueError(
            f"policy must be an MLPPolicy or a NormalizedPolicy over one, got {policy!r}"
        )
    path = Path(path)
    if format == "torchscript":
        with warnings.catch_warnings():
            # TorchScript is deprecated in torch 2.13, but it is still the one format that
            # loads with nothing but torch (`torch.jit.load`) and runs the same arithmetic.
            warnings.simplefilter("ignore", DeprecationWarning)
            scripted = torch.jit.script(policy)
            extra = {EXPORT_METADATA: json.dumps(env or {})}
            write_atomic(path, lambda f: torch.jit.save(scripted, f, _extra_files=extra))
        return path
    payload = {
        "state_dict": net.to_sequential().state_dict(),
        "layers": [[m.in_features, m.out_features] for m in net.layers],
        "activation": "tanh",
        "head": net.head,
        "observation": observation,
        "env": dict(env or {}),
    }
    if isinstance(policy, NormalizedPolicy):
        payload["observation_norm"] = {"mean": policy.mean, "std": policy.std, "clip": policy.clip}
    write_atomic(path, lambda f: torch.save(payload, f))
    return path


__all__ = [
    "EXPORT_FORMATS",
    "EXPORT_METADATA",
    "HEADS",
    "MLP",
    "MLPPolicy",
    "NormalizedPolicy",
    "PopulationPolicy",
    "export_policy",
    "linear",
]
