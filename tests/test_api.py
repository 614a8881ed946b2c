"""The public API: every exported name exists and says what it is."""

from __future__ import annotations

import inspect

import pytest

import hexrl
import hexrl.algorithms
import hexrl.envs
import hexrl.hooks
import hexrl.policies

MODULES = [hexrl, hexrl.algorithms, hexrl.envs, hexrl.hooks, hexrl.policies]


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_every_exported_name_exists_and_has_a_docstring(module):
    for name in module.__all__:
        obj = getattr(module, name)
        if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.ismodule(obj):
            assert inspect.getdoc(obj), f"{module.__name__}.{name} has no docstring"
