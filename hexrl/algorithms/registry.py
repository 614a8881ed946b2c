"""The algorithm registry: one record per algorithm, the name a run config's `algorithm.name`
gives it.

An algorithm's record is its class (a `hexrl.algorithms.Algorithm`): its parameters
(`Config`), its headline metric (`headline_metric`), its policy export (`policy`) and its
picture (`figure`). Registering a class from outside the package makes it a config's
`algorithm.name`; a run config's `plugins:` list names the modules that register theirs, which
reading the config imports first (`hexrl.config.load_config`, and `config_from_dict` when a
checkpoint's config is rebuilt on resume).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib

from hexrl._checks import check_choice
from hexrl.algorithms.base import Algorithm

_ALGORITHMS: dict[str, type[Algorithm]] = {}


def register_algorithm(name: str, cls: type[Algorithm], *, replace: bool = False) -> None:
    """Makes `cls` the algorithm of `algorithm.name: <name>` in run configs.

    Args:
        name: the name configs give it.
        cls: the class.
        replace: take the name from the class that has it (a notebook cell run again after
            its class was edited); by default a taken name is an error.

    Raises:
        TypeError: `cls` is not an `Algorithm` with a dataclass `Config`.
        ValueError: `name` is taken by another class (without `replace`), or its `Config` has
            a field `name`.
    """
    if not (isinstance(cls, type) and issubclass(cls, Algorithm)):
        raise TypeError(f"cls must be a subclass of hexrl.algorithms.Algorithm, got {cls!r}")
    if not dataclasses.is_dataclass(getattr(cls, "Config", None)):
        raise TypeError(f"{cls.__name__}.Config must be a dataclass of its parameters")
    if "name" in {f.name for f in dataclasses.fields(cls.Config)}:
        raise ValueError(f"{cls.__name__}.Config may not have a field 'name': it is the section's")
    if not replace and _ALGORITHMS.get(name, cls) is not cls:
        raise ValueError(
            f"algorithm name {name!r} is taken by {_ALGORITHMS[name].__name__} "
            "(replace=True takes it over)"
        )
    _ALGORITHMS[name] = cls


def available_algorithms() -> list[str]:
    """The registered names."""
    return sorted(_ALGORITHMS)


def get_algorithm(name: str) -> type[Algorithm]:
    """The class registered under `name`.

    Raises:
        ValueError: no algorithm has that name.
    """
    check_choice("algorithm.name", name, available_algorithms())
    return _ALGORITHMS[name]


@functools.cache
def _section_type(cls: type[Algorithm], name: str) -> type:
    return dataclasses.make_dataclass(
        f"{cls.Config.__name__}Section",
        [("name", str, dataclasses.field(default=name))],
        bases=(cls.Config,),
        # The fields of Config come first, then `name`; kw_only keeps defaults in any order.
        kw_only=True,
    )


def section_type(name: str) -> type:
    """The dataclass of a run config's `algorithm:` section for `name`: its `Config`'s fields
    and `name`."""
    return _section_type(get_algorithm(name), name)


def import_plugins(modules: list[str]) -> None:
    """Imports the named modules (each registers its algorithms, robots or backends).

    Raises:
        ValueError: a module that can't be imported, with the reason.
    """
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise ValueError(f"plugins: can't import {module!r}: {error}") from None
