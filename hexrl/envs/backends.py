"""The physics backend registry: names to factories, imported when first built.

Kept free of torch and of the backends' modules, so that listing the backends (`hexrl info`)
costs nothing and a backend's dependencies (MuJoCo Warp) load only when it is used.
"""

from __future__ import annotations

import difflib
import importlib
import os
from collections.abc import Callable
from typing import Any

from hexrl._checks import check_choice

_BACKENDS: dict[str, tuple[Callable[..., Any] | str, tuple[str, ...]]] = {
    "mujoco": ("hexrl.envs.mujoco_backend:MujocoBackend", ()),
    "warp": (
        "hexrl.envs.warp_backend:WarpBackend",
        ("nconmax", "njmax", "deterministic", "use_graph"),
    ),
}


def available_cores() -> int:
    """The number of cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def register_backend(
    name: str, factory: Callable[..., Any] | str, options: tuple[str, ...] = ()
) -> None:
    """Makes `factory(num_envs=..., **kwargs)` available as `make_backend(name, ...)`.

    Args:
        name: the backend's name (`env.backend` in configs).
        factory: a callable, or "module:attribute" to import on first use.
        options: the names of its further keyword arguments, which configs reach through
            `env.backend_options`.
    """
    _BACKENDS[name] = (factory, tuple(options))


def available_backends() -> list[str]:
    """The registered backend names."""
    return sorted(_BACKENDS)


def backend_options(name: str) -> tuple[str, ...]:
    """The option names a registered backend takes (`make_backend(..., options=...)`)."""
    check_choice("backend", name, available_backends())
    return _BACKENDS[name][1]


def check_backend_options(name: str, options: dict[str, Any]) -> None:
    """Raises ValueError for an option that backend `name` does not take, naming its options."""
    valid = backend_options(name)
    for key in options:
        if key not in valid:
            hint = difflib.get_close_matches(str(key), valid, n=1)
            suggestion = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ValueError(
                f"backend_options: backend {name!r} takes the options {list(valid)}, got "
                f"{key!r}{suggestion}"
            )


def make_backend(name: str, *, num_envs: int, options: dict | None = None, **kwargs: object):
    """Builds the backend registered under `name`.

    Args:
        name: the backend's registered name.
        num_envs: N.
        options: the backend's own options (e.g. Warp's `nconmax`), by name.
        **kwargs: what every backend takes: `robot`, `contact`, `device`, `num_threads`.

    Raises:
        ValueError: no backend has that name, or an option it does not take.
    """
    options = dict(options or {})
    check_backend_options(name, options)
    factory = _BACKENDS[name][0]
    if isinstance(factory, str):
        module, _, attribute = factory.partition(":")
        factory = getattr(importlib.import_module(module), attribute)
    return factory(num_envs=num_envs, **kwargs, **options)
