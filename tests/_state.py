"""Whole-state comparison for the resume tests: every key, recursively."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase


def differences(a: Any, b: Any, path: str = "") -> list[str]:
    """The paths where two saved states differ (dicts, lists, tuples, tensors, TensorDicts,
    arrays and plain values); tensors must agree in dtype, shape and every bit (NaN equal)."""
    if isinstance(a, TensorDictBase):
        a = a.to_dict()
    if isinstance(b, TensorDictBase):
        b = b.to_dict()
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        if set(a) != set(b):
            return [f"{path or '.'}: keys {sorted(map(str, set(a) ^ set(b)))} on one side only"]
        return [d for k in a for d in differences(a[k], b[k], f"{path}.{k}")]
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} and {len(b)}"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in differences(x, y, f"{path}[{i}]")
        ]
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        same = a.dtype == b.dtype and a.shape == b.shape and torch.equal(_bits(a), _bits(b))
        return [] if same else [f"{path}: tensors differ"]
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return (
            [] if a.dtype == b.dtype and a.tobytes() == b.tobytes() else [f"{path}: arrays differ"]
        )
    if type(a) is not type(b):
        return [f"{path}: {type(a).__name__} and {type(b).__name__}"]
    if isinstance(a, float) and a != a and b != b:
        return []
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def _bits(x: torch.Tensor) -> torch.Tensor:
    return x.detach().cpu().reshape(-1).contiguous().view(torch.uint8)


def assert_same_state(a: Any, b: Any) -> None:
    """Fails naming every path where `a` and `b` differ."""
    found = differences(a, b)
    assert not found, "states differ at:\n" + "\n".join(found[:20])
