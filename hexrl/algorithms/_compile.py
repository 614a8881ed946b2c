"""`compile_update`: one PPO minibatch update (`ClipPPOLoss`, its gradients and the
gradient-norm clip) compiled into one graph with `torch.compile`, then Adam's fused step.

On the paper's closed-loop settings a minibatch is 1,024 frames through [5, 5] networks: the
arithmetic takes microseconds, and what an update costs is the calls around it. Compiling the
loss alone left its backward to the autograd engine and the clip and Adam to eager calls:
about 1.3-1.6 ms a minibatch on this project's 2-core machine. Here the gradients come from
`torch.func.grad` over the loss's parameters (`torch.func.functional_call`), so the forward,
the backward and the clip are traced into one program, called once a minibatch; Adam's step
stays PPO's own fused `torch.optim.Adam` (`Optimizer.step` breaks Dynamo's graph on purpose,
and its state, so checkpoints, stay those of eager mode). The loss is `ClipPPOLoss` itself.
On those settings: 0.36-0.40 s for an iteration's 320 minibatches, against 0.50-0.55 s with
the loss alone compiled and 0.95-1.0 s eager.

`ClipPPOLoss` keeps its value-clipping range in a buffer and branches on it
(`if self.clip_value:`); Dynamo cannot trace a branch on a tensor's value, so the loss would
fall apart into several graphs. Held as a Python float, the range is a constant of one graph.
The float is the buffer's value, so the loss is the same.

Dynamo keeps the graphs it compiles per code object, and compiles one at most 8 times
(`recompile_limit`); with `fullgraph=True` the ninth is an error. Every PPO's update is a new
variant (its modules, its clip range), and a study's worker process trains PPO
after PPO, so each PPO compiles a function with a code object of its own.
"""

from __future__ import annotations

import types
from collections.abc import Callable

import torch
import torchrl
from tensordict import TensorDictBase
from torch import nn
from torchrl.objectives import ClipPPOLoss


class _Losses(nn.Module):
    """`losses(batch)` as a module over `loss`'s parameters, for `functional_call`, which
    cannot take `ClipPPOLoss` itself (its `named_parameters` has no `remove_duplicate`)."""

    def __init__(self, loss: ClipPPOLoss, losses: Callable) -> None:
        super().__init__()
        self.loss = loss
        self.losses = losses

    def forward(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        return self.losses(batch)


def compile_update(
    loss: ClipPPOLoss,
    losses: Callable[[TensorDictBase], tuple[torch.Tensor, torch.Tensor]],
    optimizer: torch.optim.Optimizer,
    max_grad_norm: float,
) -> Callable[[TensorDictBase], torch.Tensor]:
    """The compiled minibatch update: `update(batch)` sets each parameter's `.grad` to the
    gradient of `losses(batch)[0]`, clips them to a global norm of `max_grad_norm`
    (`nn.utils.clip_grad_norm_`), steps `optimizer` and returns `losses(batch)[1]`.

    Args:
        loss: the `ClipPPOLoss` that `losses` calls; its parameters are the optimiser's.
        losses: a minibatch `[B]` to the scalar to minimise and the detached values to log.
        optimizer: the optimiser of `loss.parameters()`.
        max_grad_norm: the bound of the gradients' global 2-norm.

    Raises:
        RuntimeError: this TorchRL's `ClipPPOLoss` keeps no `clip_value` buffer (the release
            changed what this works around; compile without it, or pin torchrl 0.14).
    """
    value = loss._buffers.pop("clip_value", None)
    if value is None:
        raise RuntimeError(
            f"torchrl {torchrl.__version__}: ClipPPOLoss has no 'clip_value' buffer, which "
            "hexrl's compiled update expects (tested with torchrl 0.14); set compile: false"
        )
    object.__setattr__(loss, "clip_value", float(value))
    module = _Losses(loss, losses)
    names, params = zip(*module.named_parameters(), strict=True)

    def objective(weights: dict[str, torch.Tensor], batch: TensorDictBase):
        return torch.func.functional_call(module, weights, (batch,))

    gradient = torch.func.grad(objective, has_aux=True)

    def gradients(batch: TensorDictBase) -> torch.Tensor:
        weights = {name: p.detach() for name, p in zip(names, params, strict=True)}
        grads, logged = gradient(weights, batch)
        for name, p in zip(names, params, strict=True):
            p.grad = grads[name]
        nn.utils.clip_grad_norm_(params, max_grad_norm, foreach=True)
        return logged

    # Static shapes: Dynamo would make the minibatch dimension dynamic once it met a second
    # size at this code's file and line (every PPO's copy shares them), so a PPO's kernels
    # would depend on the PPOs its process trained before, and the entropy bonus's Monte Carlo
    # draw (`randn` of that size) can't be traced with a symbolic size.
    compiled = torch.compile(_own_code(gradients), fullgraph=True, dynamic=False)

    def update(batch: TensorDictBase) -> torch.Tensor:
        logged = compiled(batch)
        optimizer.step()
        return logged

    return update


def _own_code(fn: Callable) -> Callable:
    """`fn` (a function or a bound method) as a function with a copy of its code object."""
    bound = getattr(fn, "__self__", None)
    func = getattr(fn, "__func__", fn)
    copy = types.FunctionType(
        func.__code__.replace(),
        func.__globals__,
        func.__name__,
        func.__defaults__,
        func.__closure__,
    )
    return copy if bound is None else types.MethodType(copy, bound)
