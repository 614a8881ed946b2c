"""Shared factories: small, seeded envs and action sequences."""

from __future__ import annotations

import compileall
import functools
import sys
from pathlib import Path

import pytest
import torch

import hexrl

collect_ignore = ["data"]  # plugin modules the tests import under their own names


def pytest_configure(config: pytest.Config) -> None:
    """Where bytecode is not written (PYTHONDONTWRITEBYTECODE, as on this project's CI
    machines), every process the suite starts (about a hundred: Ray workers, notebook
    kernels, subprocesses) would compile hexrl's sources again, some 1.2 CPU-s each: the
    controller compiles them once, before the workers start, and every process reads them."""
    if sys.dont_write_bytecode and not hasattr(config, "workerinput"):
        compileall.compile_dir(Path(hexrl.__file__).parent, quiet=1)


def random_actions(batch: int, steps: int, seed: int = 0, scale: float = 1.0) -> torch.Tensor:
    """`[batch, steps, 18]` float32 actions, uniform in [-scale, scale]."""
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(batch, steps, 18, generator=g) * 2 - 1) * scale


def step_through(env: hexrl.HexapodEnv, action: torch.Tensor):
    """Resets `env` and steps it through `[N, T, 18]` actions; returns the stacked `next` tds."""
    td = env.reset()
    outs = []
    for t in range(action.shape[1]):
        td["action"] = action[:, t]
        td = env.step(td)
        outs.append(td["next"].clone())
        td = td["next"]
    return torch.stack(outs, dim=1)


@pytest.fixture
def make_robot():
    """Builds a robot's env, `make_robot(name, **kwargs)` (one thread unless asked), and closes
    it after the test."""
    envs = []

    def make(name: str, **kwargs):
        kwargs.setdefault("num_threads", 1)
        env = hexrl.make_env(name, **kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close(raise_if_closed=False)


@pytest.fixture
def make_hexapod(make_robot):
    """Builds HexapodEnvs (one thread unless asked) and closes them after the test."""
    return functools.partial(make_robot, "hexapod")


@pytest.fixture
def make_search(make_hexapod):
    """Builds small RandomSearch instances (4 envs and 4 policies of 64 params by default)."""

    def make(controller: str = "open_loop", num_envs: int = 4, **kwargs):
        from hexrl.algorithms import RandomSearch

        kwargs.setdefault("hidden", [2, 2] if controller == "open_loop" else [2])
        kwargs.setdefault("population_size", num_envs)
        env = make_hexapod(controller=controller, num_envs=num_envs)
        return RandomSearch(env, **kwargs)

    return make


@pytest.fixture
def make_ppo(make_hexapod):
    """Builds small PPOs: 4 hexapods, batches of 64 frames (16 steps of each env) in 2 epochs
    of 4 minibatches, [3, 4] nets."""

    def make(controller: str = "closed_loop", num_envs: int = 4, **kwargs):
        from hexrl.algorithms import PPO

        kwargs.setdefault("hidden", [3, 4])
        kwargs.setdefault("frames_per_batch", 64)
        kwargs.setdefault("num_minibatches", 4)
        kwargs.setdefault("num_epochs", 2)
        kwargs.setdefault("learning_rate", 1e-3)
        return PPO(make_hexapod(controller=controller, num_envs=num_envs), **kwargs)

    return make
