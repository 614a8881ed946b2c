"""Argument checks shared by the public entry points; each error names the argument."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # torch is imported where a tensor is checked: `hexrl info` needs none
    import torch


def check_choice(name: str, value: object, choices: Iterable[str]) -> None:
    """Raises ValueError unless `value` is one of `choices`, suggesting the nearest one."""
    choices = list(choices)
    if value in choices:
        return
    hint = difflib.get_close_matches(str(value), choices, n=1)
    suggestion = f"; did you mean {hint[0]!r}?" if hint else ""
    raise ValueError(f"{name} must be one of {choices}, got {value!r}{suggestion}")


def check_positive_int(name: str, value: object) -> None:
    """Raises TypeError for a non-integer and ValueError for an integer below 1."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an int >= 1, got {value!r} ({type(value).__name__})")
    if value < 1:
        raise ValueError(f"{name} must be >= 1, got {value}")


def check_positive_number(name: str, value: object) -> None:
    """Raises ValueError unless `value` is a real number > 0."""
    if isinstance(value, bool) or not (isinstance(value, int | float) and value > 0):
        raise ValueError(f"{name} must be a number > 0, got {value!r}")


def check_tensor(
    name: str, x: object, shape: tuple[int, ...], device: torch.device, *, finite: bool = True
) -> torch.Tensor:
    """Checks that `x` is a floating-point tensor of `shape` on `device`, and finite if
    `finite` (reading that back from a GPU waits for it, so hot paths there skip it).

    Returns:
        `x` itself.

    Raises:
        TypeError: `x` is not a tensor, or not floating point.
        ValueError: wrong shape, wrong device, or a NaN or infinite entry.
    """
    import torch

    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if tuple(x.shape) != shape:
        raise ValueError(f"{name} must have shape {list(shape)}, got {list(x.shape)}")
    if not x.dtype.is_floating_point:
        raise TypeError(f"{name} must be a floating-point tensor, got dtype {x.dtype}")
    if x.device != device:
        raise ValueError(f"{name} must be on device {device}, got {x.device}")
    if finite and not _all_finite(x):
        bad = (~torch.isfinite(x)).nonzero()[0].tolist()
        raise ValueError(f"{name} must be finite, got {x[tuple(bad)].item()} at index {bad}")
    return x


def _all_finite(x: torch.Tensor) -> bool:
    import numpy as np
    import torch

    # numpy's check where it reads the dtype: a tenth of torch's time on a small CPU tensor,
    # which every control step pays.
    if x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64):
        return bool(np.isfinite(x.detach().numpy()).all())
    return bool(torch.isfinite(x).all())


def at_least(
    name: str, value: float | None, low: float, *, strict: bool = False, integer: bool = False
) -> None:
    """Raises unless `value` (None passes) is >= `low` (> with `strict`), and an int with
    `integer`."""
    if value is None:
        return
    if integer and (isinstance(value, bool) or not isinstance(value, int)):
        raise TypeError(f"{name} must be an int >= {low}, got {value!r} ({type(value).__name__})")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if strict and not value > low:
        raise ValueError(f"{name} must be a number > {low}, got {value}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")


def check_hidden(hidden: list[int]) -> None:
    """Hidden widths: a non-empty list of ints >= 1."""
    if isinstance(hidden, str | bytes) or not isinstance(hidden, list | tuple):
        raise TypeError(f"hidden must be a list of ints, got {hidden!r}")
    if not hidden:
        raise ValueError("hidden must list at least one layer width, got []")
    for i, width in enumerate(hidden):
        at_least(f"hidden[{i}]", width, 1, integer=True)
