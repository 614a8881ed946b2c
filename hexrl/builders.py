"""Builders: a `RunConfig` into the env, algorithm, hooks and trainer it describes.

Everything they build can also be built directly in Python; the builders are how config files
and `hexrl train` get there.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from torchrl.data import Bounded
from torchrl.envs import (
    ClipTransform,
    Compose,
    DoubleToFloat,
    EnvBase,
    RewardSum,
    TransformedEnv,
)

from hexrl import hooks as hk
from hexrl.algorithms import Algorithm, get_algorithm
from hexrl.checkpoint import list_checkpoints, write_atomic
from hexrl.config import EnvConfig, RunConfig, config_from_dict, config_to_dict, config_to_yaml
from hexrl.envs import LocomotionEnv, get_robot, make_env
from hexrl.trainer import Trainer

if TYPE_CHECKING:
    from hexrl.final import FinalRun


def build_env(config: EnvConfig, *, seed: int | None = None, **overrides: Any) -> EnvBase:
    """The env a config describes; keyword `overrides` replace its fields (e.g. num_envs).

    A robot's name gives its `LocomotionEnv`. A Gymnasium env (`name="gym:<id>"`) comes as
    `make_env` gives it (one `GymEnv`, or Gymnasium's sync vector env of `num_envs`), with
    float32 observations and actions clipped to the action spec's bounds: hexrl's algorithms
    rely on the env to clip, as the task envs do.
    """
    if config.is_gym:
        return _gym_env(config.name, overrides.get("num_envs", config.num_envs), seed)
    kwargs = {
        "controller": config.controller,
        "num_envs": config.num_envs,
        "backend": config.backend,
        "reset_noise_scale": config.reset_noise_scale,
        "num_threads": config.num_threads,
        "contact": config.contact,
        "backend_options": dict(config.backend_options),
        "seed": seed,
    }
    if config.device is not None:
        kwargs["device"] = config.device
    return make_env(config.name, **{**kwargs, **overrides})


def _gym_env(name: str, num_envs: int, seed: int | None) -> EnvBase:
    env = make_env(name, num_envs=num_envs)
    spec = env.action_spec
    transforms = [DoubleToFloat()]
    if isinstance(spec, Bounded):
        low, high = spec.space.low, spec.space.high
        if not ((low == low.flatten()[0]).all() and (high == high.flatten()[0]).all()):
            # TorchRL's ClipTransform takes one bound for all dimensions.
            raise ValueError(
                f"env {name!r}: its action bounds differ across dimensions "
                f"(low {low.tolist()}, high {high.tolist()}); hexrl clips with one bound"
            )
        low, high = float(low.flatten()[0]), float(high.flatten()[0])
        transforms.append(ClipTransform(in_keys_inv=["action"], low=low, high=high))
    env = TransformedEnv(env, Compose(*transforms))
    if seed is not None:
        env.set_seed(seed)
    return env


def episode_steps(config: EnvConfig) -> int:
    """The longest episode of the env a config describes (a robot's, or Gymnasium's time
    limit)."""
    if not config.is_gym:
        return get_robot(config.name).episode_steps
    import gymnasium

    return gymnasium.spec(config.name[len("gym:") :]).max_episode_steps or 1000


def fitness_name(config: EnvConfig) -> str:
    """What the env's episodes score, as metric names use it: a task env's fitness key
    (the robots': "distance"), or "return" for a Gymnasium env."""
    return "return" if config.is_gym else LocomotionEnv.fitness_key


def fitness_unit(config: EnvConfig) -> str:
    """The unit of the env's fitness (the task contract's `fitness_unit`: the robots' "m"),
    or "" for a Gymnasium env's return."""
    return "" if config.is_gym else LocomotionEnv.fitness_unit


def build_algorithm(config: RunConfig) -> Algorithm:
    """The algorithm and its training env."""
    cls = get_algorithm(config.algorithm.name)
    env = build_env(config.env, seed=config.seed)
    params = {f.name: getattr(config.algorithm, f.name) for f in dataclasses.fields(cls.Config)}
    return cls(env, **params, seed=config.seed)


def build_hooks(config: RunConfig) -> list[hk.Hook]:
    """The hooks a config asks for, in the order they run."""
    hooks: list[hk.Hook] = []
    if config.evaluation.every is not None:
        e = config.evaluation
        if not config.env.is_gym:  # a task env: the hook copies the training env (`like`)
            hooks.append(hk.Evaluation(e.every, episodes=e.episodes, seed=e.seed))
        else:
            hooks.append(
                hk.Evaluation(
                    e.every,
                    episodes=e.episodes,
                    seed=e.seed,
                    make_env=lambda n: TransformedEnv(
                        build_env(config.env, num_envs=n), RewardSum(), auto_unwrap=False
                    ),
                    fitness_key="episode_reward",
                    metric="return",
                    max_steps=episode_steps(config.env),
                )
            )
    r = config.reevaluation
    if r.every is not None:
        hooks.append(hk.Reevaluation(r.every, samples=r.samples, seed=r.seed))
    if config.log.tensorboard:
        hooks.append(hk.TensorBoard(image_every=config.log.image_every))
    if config.log.video_every is not None:
        hooks.append(hk.Video(config.log.video_every))
    if config.log.metrics_file:
        hooks.append(hk.MetricsFile())
    if config.log.elites_every is not None:
        hooks.append(hk.EliteLog(config.log.elites_every))
    if config.log.progress:
        hooks.append(hk.Progress(headline_metric(config)))
    s = config.early_stop
    if s.max_seconds is not None or s.metric is not None:
        hooks.append(
            hk.EarlyStop(
                max_seconds=s.max_seconds, metric=s.metric, threshold=s.threshold, mode=s.mode
            )
        )
    hooks.append(hk.Checkpoint(config.checkpoint.every, keep=config.checkpoint.keep))
    return hooks


def headline_metric(config: RunConfig) -> str:
    """A run's headline metric (the progress bar's, and what a comparison of runs reads):
    its algorithm's (`Algorithm.headline_metric`) for its env's fitness: the best distance
    found, or PPO's training episodes' mean distance (return off the task contract)."""
    return get_algorithm(config.algorithm.name).headline_metric(fitness_name(config.env))


def build_run(config: RunConfig | dict[str, Any]) -> tuple[Algorithm, list[hk.Hook]]:
    """The algorithm and hooks of a config (a `RunConfig` or its saved dict)."""
    if isinstance(config, dict):
        config = config_from_dict(config)
    return build_algorithm(config), build_hooks(config)


def load_run(run_dir: str | Path) -> tuple[Algorithm | FinalRun, RunConfig, Path]:
    """What `hexrl evaluate`, `export` and `render` replay: the algorithm of a run's newest
    readable checkpoint with its state loaded, or, for a run kept without checkpoints (a
    committed study's), its `final.pt` (`hexrl.final.FinalRun`); the run's config; and the
    file's path.

    Raises:
        CheckpointError: the run has neither a readable checkpoint nor a `final.pt`.
        ValueError: the file has no config (a run composed in Python).
    """
    from hexrl import checkpoint
    from hexrl.final import FINAL, FinalRun

    final = Path(run_dir) / FINAL
    if final.is_file() and not checkpoint.list_checkpoints(run_dir):
        run = FinalRun(final)
        if run.config is None:
            raise ValueError(f"{final} has no config (the run was composed in Python)")
        return run, config_from_dict(run.config, source=str(final)), final
    path, payload = checkpoint.load_latest(run_dir)
    if payload["config"] is None:
        raise ValueError(f"{path} has no config (the run was composed in Python)")
    config = config_from_dict(payload["config"], source=str(path))
    algorithm = build_algorithm(config)
    algorithm.load_state_dict(payload["algorithm"])
    return algorithm, config, path


def resume(run_dir: str | Path, **kwargs: Any) -> Trainer:
    """`Trainer.resume(run_dir, build=build_run, ...)`: continues a run, rebuilding what its
    checkpoint's config describes."""
    return Trainer.resume(run_dir, build=build_run, **kwargs)


def default_run_dir(config: RunConfig) -> Path:
    """`runs/<algorithm>/<robot>/<controller>/seed<seed>-<YYYYmmdd-HHMMSS>`, or
    `runs/<algorithm>/<gym id>/seed<seed>-...` for a Gymnasium env."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    e = config.env
    env = Path(e.name[4:].replace("/", "-")) if e.is_gym else Path(e.name, e.controller)
    return Path("runs") / config.algorithm.name / env / f"seed{config.seed}-{stamp}"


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
