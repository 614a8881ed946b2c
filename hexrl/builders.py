"""Builders: a `RunConfig` into the env, algorithm, hooks and trainer it describes.

Everything they build can also be built directly in Python; the builders are how config files
and `hexrl train` get there.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

from hexrl import hooks as hk
from hexrl.algorithms import Algorithm, MAPElites, RandomSearch
from hexrl.checkpoint import list_checkpoints, write_atomic
from hexrl.config import EnvConfig, RunConfig, config_from_dict, config_to_dict, config_to_yaml
from hexrl.envs import HexapodEnv, make_env
from hexrl.trainer import Trainer


def build_env(config: EnvConfig, *, seed: int | None = None, **overrides: Any) -> HexapodEnv:
    """The env a config describes; keyword `overrides` replace its fields (e.g. num_envs)."""
    kwargs = {
        "controller": config.controller,
        "num_envs": config.num_envs,
        "backend": config.backend,
        "reset_noise_scale": config.reset_noise_scale,
        "num_threads": config.num_threads,
        "seed": seed,
    }
    return make_env("hexapod", **{**kwargs, **overrides})


ALGORITHMS: dict[str, type[Algorithm]] = {"random_search": RandomSearch, "map_elites": MAPElites}
"""The class of each `algorithm.name`; its config section's fields are its keyword arguments."""


def build_algorithm(config: RunConfig) -> Algorithm:
    """The algorithm and its training env."""
    env = build_env(config.env, seed=config.seed)
    kwargs = {
        f.name: getattr(config.algorithm, f.name) for f in dataclasses.fields(config.algorithm)
    }
    del kwargs["name"]
    return ALGORITHMS[config.algorithm.name](env, **kwargs, seed=config.seed)


def build_hooks(config: RunConfig) -> list[hk.Hook]:
    """The hooks a config asks for, in the order they run."""
    hooks: list[hk.Hook] = []
    if config.evaluation.every is not None:
        e = config.evaluation
        hooks.append(hk.Evaluation(e.every, episodes=e.episodes, seed=e.seed))
    if config.log.tensorboard:
        hooks.append(hk.TensorBoard(image_every=config.log.image_every))
    if config.log.metrics_file:
        hooks.append(hk.MetricsFile())
    if config.log.progress:
        hooks.append(hk.Progress())
    s = config.early_stop
    if s.max_seconds is not None or s.metric is not None:
        hooks.append(
            hk.EarlyStop(
                max_seconds=s.max_seconds, metric=s.metric, threshold=s.threshold, mode=s.mode
            )
        )
    hooks.append(hk.Checkpoint(config.checkpoint.every, keep=config.checkpoint.keep))
    return hooks


def build_run(config: RunConfig | dict[str, Any]) -> tuple[Algorithm, list[hk.Hook]]:
    """The algorithm and hooks of a config (a `RunConfig` or its saved dict)."""
    if isinstance(config, dict):
        config = config_from_dict(config)
    return build_algorithm(config), build_hooks(config)


def default_run_dir(config: RunConfig) -> Path:
    """`runs/<algorithm>/<controller>/seed<seed>-<YYYYmmdd-HHMMSS>`."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return (
        Path("runs") / config.algorithm.name / config.env.controller / f"seed{config.seed}-{stamp}"
    )


def build_trainer(config: RunConfig) -> Trainer:
    """A new run: resolves `run_dir`, saves the resolved config there and builds the trainer.

    Raises:
        FileExistsError: `run_dir` already holds a run's checkpoints.
    """
    run_dir = Path(config.run_dir) if config.run_dir is not None else default_run_dir(config)
    if list_checkpoints(run_dir):
        raise FileExistsError(
            f"run_dir {run_dir} already holds a run; continue it with "
            f"`hexrl train --resume {run_dir}` or choose another run_dir"
        )
    config.run_dir = str(run_dir)
    write_atomic(run_dir / "config.yaml", lambda f: f.write(config_to_yaml(config).encode()))
    algorithm, hooks = build_run(config)
    return Trainer(
        algorithm,
        config.total_frames,
        hooks=hooks,
        seed=config.seed,
        run_dir=run_dir,
        config=config_to_dict(config),
    )
