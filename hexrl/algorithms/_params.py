"""Checks for the fields of algorithm `Config` dataclasses; each error names the field."""

from __future__ import annotations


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
