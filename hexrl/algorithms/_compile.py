"""`compile_losses`: `ClipPPOLoss` compiled into one graph with `torch.compile`.

`ClipPPOLoss` keeps its value-clipping range in a buffer and branches on it
(`if self.clip_value:`); Dynamo cannot trace a branch on a tensor's value, so the loss falls
apart into several graphs and compiling it gains nothing (on the paper's closed-loop settings:
0.85 s for 320 minibatches against 0.90 s eager). Held as a Python float, the range is a
constant of one graph: 0.53 s. The float is the buffer's value, so the loss is the same.

Dynamo keeps the graphs it compiles per code object, and compiles one at most 8 times
(`recompile_limit`); with `fullgraph=True` the ninth is an error. Every PPO's loss is a new
variant (its modules, its clip range), and a study's worker process trains PPO after PPO, so
each PPO compiles a copy of the function with a code object of its own.
"""

from __future__ import annotations

import types
from collections.abc import Callable

import torch
import torchrl
from torchrl.objectives import ClipPPOLoss


def compile_losses(loss: ClipPPOLoss, fn: Callable) -> Callable:
    """`torch.compile(fn, fullgraph=True)` for a `fn` that calls `loss`, once `loss` holds its
    value-clipping range as a float.

    Raises:
        RuntimeError: this TorchRL's `ClipPPOLoss` keeps no `clip_value` buffer (the release
            changed what this works around; compile without it, or pin torchrl 0.14).
    """
    value = loss._buffers.pop("clip_value", None)
    if value is None:
        raise RuntimeError(
            f"torchrl {torchrl.__version__}: ClipPPOLoss has no 'clip_value' buffer, which "
            "hexrl's compiled loss expects (tested with torchrl 0.14); set compile: false"
        )
    object.__setattr__(loss, "clip_value", float(value))
    return torch.compile(_own_code(fn), fullgraph=True)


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
