"""Typed run configs: YAML files (the packaged ones in `hexrl/configs/`, which the checkout's
`configs/` links to) merged and validated by OmegaConf.

A run config has one section per component; `algorithm.name` picks the algorithm's section
type. `load_config("configs/random_search/open_loop.yaml", ["seed=3"])` returns a `RunConfig`,
and so does `load_config("random_search/open_loop", ["seed=3"])` (the packaged config's name);
an unknown key, a wrong type or a bad value raises `ConfigError` naming the file (or the
override) and the key's full path, with the nearest valid key where one is close.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from hexrl._checks import at_least, check_choice
from hexrl._packaged import find_config, missing_config_message
from hexrl.algorithms.registry import available_algorithms, get_algorithm, import_plugins
from hexrl.algorithms.registry import section_type as _section_type
from hexrl.envs import DEFAULT_ROBOT
from hexrl.envs.backends import available_backends, check_backend_options
from hexrl.envs.make import GYM_PREFIX, env_names
from hexrl.envs.physics import CONTACTS
from hexrl.envs.robots import available_robots
from hexrl.envs.task import CONTROLLERS


class ConfigError(ValueError):
    """A config file or override is missing, malformed or invalid."""


@dataclass
class EnvConfig:
    """The training env: a robot's `hexrl.envs.LocomotionEnv`, or any Gymnasium env through
    TorchRL."""

    name: str = DEFAULT_ROBOT
    """A registered robot ("hexapod", "ant"), or "gym:<id>" for a registered Gymnasium env
    (e.g. "gym:HalfCheetah-v5"; the override `env=gym:HalfCheetah-v5` sets it), which then
    ignores the robots' keys below but `num_envs`."""
    controller: str = "closed_loop"
    """"open_loop" (observes time modulo 1 s) or "closed_loop" (observes the joint angles)."""
    num_envs: int = 200
    """N, envs stepped together; closed-loop populations are evaluated N at a time."""
    backend: str = "mujoco"
    """The physics backend's registered name: "mujoco" (C, CPU threads) or "warp" (MuJoCo
    Warp: GPU worlds; needs the `warp` extra)."""
    device: str | None = None
    """The backend's device ("cpu", "cuda", "cuda:1"); None: its own default ("cpu" for
    "mujoco", "cuda" for "warp")."""
    reset_noise_scale: float | None = None
    """U(-1, 1) times this is added to the joints at reset; None: the robot's default (the
    hexapod: 0.1 closed loop, 0 open loop, the lab's PPO code's default; the paper's text
    states no reset noise; the Ant: 0)."""
    contact: str = "any"
    """What a leg's contact flag (and so the descriptor) counts: "any" contact of its lower
    leg, as the lab's descriptor code and the shipped configs; "ground": only contacts with
    the floor, as the paper's text words it."""
    num_threads: int | None = None
    """Physics threads of the "mujoco" backend; None: every core this process may use
    (and the only value "warp" takes)."""
    backend_options: dict[str, Any] = field(default_factory=dict)
    """The backend's own options by name (`hexrl.envs.backend_options(backend)`), e.g. Warp's
    `{nconmax: 96, njmax: 256, deterministic: false, use_graph: true}`."""

    @property
    def is_gym(self) -> bool:
        """A Gymnasium env, not a robot of hexrl's."""
        return self.name.startswith(GYM_PREFIX)

    def __post_init__(self) -> None:
        gym = self.name.startswith(GYM_PREFIX) and len(self.name) > len(GYM_PREFIX)
        if not gym and self.name not in available_robots():
            hint = difflib.get_close_matches(self.name, available_robots(), n=1)
            suggestion = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ValueError(
                f"name must be one of {env_names()} (e.g. 'gym:HalfCheetah-v5'), got "
                f"{self.name!r}{suggestion}"
            )
        check_choice("controller", self.controller, CONTROLLERS)
        check_choice("backend", self.backend, available_backends())
        check_choice("contact", self.contact, CONTACTS)
        at_least("num_envs", self.num_envs, 1)
        at_least("reset_noise_scale", self.reset_noise_scale, 0)
        at_least("num_threads", self.num_threads, 1)
        if self.backend == "warp" and self.num_threads is not None:
            raise ValueError(
                f"num_threads is for backend 'mujoco'; backend 'warp' takes none, "
                f"got {self.num_threads}"
            )
        if self.device is not None and self.device.split(":")[0] not in ("cpu", "cuda"):
            raise ValueError(f"device must be 'cpu', 'cuda' or 'cuda:K', got {self.device!r}")
        check_backend_options(self.backend, self.backend_options)


def algorithm_section(name: str) -> type:
    """The dataclass of the `algorithm:` section for `algorithm.name` (its class's `Config`
    and `name`); see `hexrl.algorithms.register_algorithm`."""
    return _section_type(name)


@dataclass
class LogConfig:
    """What the run logs."""

    tensorboard: bool = True
    """Scalars, hyper-parameters and images to `RUN_DIR/tensorboard`."""
    metrics_file: bool = True
    """One JSON line per step to `RUN_DIR/metrics.jsonl`."""
    progress: bool = True
    """A progress bar on a terminal."""
    image_every: int | None = None
    """Frames between image logs; None: at the end only."""
    elites_every: int | None = None
    """Frames between records of the kept solutions' fitnesses (MAP-Elites' elites) in
    `RUN_DIR/elites.jsonl`, and one at the end; None: none."""
    video_every: int | None = None
    """Frames between videos of an episode of the current policy in TensorBoard (an animated
    GIF under `eval/video`, and one at the end; a robot env and `tensorboard: true`); None:
    none."""

    def __post_init__(self) -> None:
        at_least("image_every", self.image_every, 1)
        at_least("elites_every", self.elites_every, 1)
        at_least("video_every", self.video_every, 1)
        if self.video_every is not None and not self.tensorboard:
            raise ValueError(
                f"video_every ({self.video_every}) logs to TensorBoard: it needs tensorboard: true"
            )


@dataclass
class CheckpointConfig:
    """Checkpoints, in `RUN_DIR/checkpoints`; one is always written at the end."""

    every: int | None = 5_000_000
    """Frames between checkpoints; None: only at the end."""
    keep: int = 3
    """The newest files kept."""

    def __post_init__(self) -> None:
        at_least("every", self.every, 1)
        at_least("keep", self.keep, 1)


@dataclass
class EvaluationConfig:
    """Evaluations of the current policy, logged as `eval/<fitness>` (the robots':
    `eval/distance`; a Gymnasium env's: `eval/return`)."""

    every: int | None = None
    """Frames between evaluations; None: no evaluation."""
    episodes: int = 1
    """Episodes per evaluation."""
    seed: int = 0
    """The evaluation env's seed: every evaluation starts from the same states."""

    def __post_init__(self) -> None:
        at_least("every", self.every, 1)
        at_least("episodes", self.episodes, 1)


@dataclass
class ReevaluationConfig:
    """Re-evaluations of what the algorithm found (every elite of an archive, or the current
    policy) from the same seeded starts of the env's reset noise, logged as `corrected/`
    metrics (`hexrl.hooks.Reevaluation`); their frames are not charged to the budget."""

    every: int | None = None
    """Frames between re-evaluations; None: none."""
    samples: int = 32
    """Starts per policy; each elite's corrected fitness and descriptor are its medians."""
    seed: int = 0
    """The starts' seed: every re-evaluation, run and algorithm meets the same starts."""

    def __post_init__(self) -> None:
        at_least("every", self.every, 1)
        at_least("samples", self.samples, 1, integer=True)


@dataclass
class EarlyStopConfig:
    """Ends the run early once any condition holds."""

    max_seconds: float | None = None
    """Wall-clock seconds of training."""
    metric: str | None = None
    """A metric tag, e.g. "eval/distance"; needs `threshold`."""
    threshold: float | None = None
    """Stop when `metric` reaches it."""
    mode: str = "max"
    """"max": stop at metric >= threshold; "min": at metric <= threshold."""

    def __post_init__(self) -> None:
        at_least("max_seconds", self.max_seconds, 0, strict=True)
        if (self.metric is None) != (self.threshold is None):
            raise ValueError(
                f"metric and threshold go together, got metric={self.metric!r}, "
                f"threshold={self.threshold!r}"
            )
        check_choice("mode", self.mode, ["max", "min"])


@dataclass
class RunConfig:
    """One training run."""

    algorithm: Any = field(default_factory=lambda: algorithm_section("random_search")())
    """The algorithm's section; its `name` picks its class (`hexrl.algorithms.get_algorithm`),
    whose `Config` gives the other keys."""
    plugins: list[str] = field(default_factory=list)
    """Modules imported before the config is read: each may register algorithms, robots or
    backends (`hexrl.algorithms.register_algorithm`), which the config may then name."""
    seed: int = 0
    """Seeds every generator: python, numpy, torch, the algorithm's and the env's."""
    total_frames: int = 10_000_000
    """The budget in frames (simulated control steps); `2e7` is accepted."""
    run_dir: str | None = None
    """Where the run writes; None: `runs/<algorithm>/<robot>/<controller>/seed<seed>-<time>`
    (`runs/<algorithm>/<gym id>/...` for a Gymnasium env)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    log: LogConfig = field(default_factory=LogConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    reevaluation: ReevaluationConfig = field(default_factory=ReevaluationConfig)
    early_stop: EarlyStopConfig = field(default_factory=EarlyStopConfig)

    def __post_init__(self) -> None:
        at_least("seed", self.seed, 0)
        at_least("total_frames", self.total_frames, 1)

    def check_sections(self) -> None:
        """Checks what ties two sections together (the defaults alone need not fit)."""
        cls = get_algorithm(self.algorithm.name)
        if self.env.is_gym and cls.needs_task_env:
            raise ValueError(
                f"env.name {self.env.name!r} is not a task env (no fitness or descriptor per "
                f"episode): algorithm {self.algorithm.name!r} needs one of {available_robots()}"
            )
        if self.env.is_gym and self.log.video_every is not None:
            raise ValueError(
                f"log.video_every draws hexrl's robots; env.name {self.env.name!r} is a "
                "Gymnasium env (record it with gymnasium.wrappers.RecordVideo)"
            )
        check_env = getattr(self.algorithm, "check_env", None)
        if check_env is not None:
            try:
                check_env(task_env=not self.env.is_gym)
            except ValueError as error:
                raise ValueError(f"algorithm.{error}; env.name is {self.env.name!r}") from None
        # Parameters that must fit the env's N: PPO's batch, MultiSyncCollector's workers.
        check = getattr(self.algorithm, "check_num_envs", None)
        if check is not None:
            try:
                check(self.env.num_envs, "env.num_envs")
            except ValueError as error:
                raise ValueError(f"algorithm.{error}") from None


def load_config(path: str | Path, overrides: Sequence[str] = ()) -> RunConfig:
    """Reads a YAML run config, applies `key=value` overrides and validates the result.

    Args:
        path: the YAML file, or a packaged config's name (e.g. "map_elites/open_loop"; a file
            of that path wins).
        overrides: dotted `key=value` strings, e.g. `["seed=3", "algorithm.hidden=[2,2]"]`;
            `env=NAME` is short for `env.name=NAME`.

    Raises:
        ConfigError: the file is missing or not YAML, an override is not `key=value`, a key
            is unknown, a value has the wrong type or is out of range.
    """

    def shorthand(item: str) -> str:
        key, _, value = item.partition("=")
        return f"env.name={value}" if key.strip() == "env" else item

    return _validate(read_layers(path, overrides, what="config file", rewrite=shorthand))


def read_layers(
    path: str | Path,
    overrides: Sequence[str] = (),
    *,
    what: str = "config file",
    rewrite: Callable[[str], str] | None = None,
) -> list[tuple[str, dict[str, Any]]]:
    """A YAML file and `key=value` overrides as `(source, data)` layers to merge in order;
    `rewrite` may turn an override into another dotted one first (e.g. a shorthand).

    `path` is a file, or else the name of a packaged config (`hexrl configs` lists them), e.g.
    "map_elites/open_loop" or "configs/map_elites/open_loop.yaml".

    Raises:
        ConfigError: the file is missing (and no packaged config has its name), not YAML or not
            a mapping, or an override is not `key=value`.
    """
    found = find_config(path)
    if found is None:
        raise ConfigError(missing_config_message(path, what))
    path = found
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as error:
        raise ConfigError(f"{path} is not valid YAML: {error}") from error
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a mapping of keys, got {type(data).__name__}")
    layers = [(str(path), data)]
    for item in overrides:
        if "=" not in item or item.startswith("="):
            raise ConfigError(f"override {item!r} must look like key=value, e.g. seed=3")
        dotted = rewrite(item) if rewrite is not None else item
        try:
            layers.append(
                (f"override {item!r}", OmegaConf.to_container(OmegaConf.from_dotlist([dotted])))
            )
        except OmegaConfBaseException as error:
            raise ConfigError(f"override {item!r}: {first_line(error)}") from error
    return layers


def config_from_dict(data: dict[str, Any], source: str = "config") -> RunConfig:
    """Validates a plain dict (such as a checkpoint's saved config) into a `RunConfig`."""
    return _validate([(source, data)])


def config_to_dict(config: RunConfig) -> dict[str, Any]:
    """The config as plain dicts, lists and scalars."""
    return OmegaConf.to_container(OmegaConf.structured(config))


def config_to_yaml(config: RunConfig) -> str:
    """The config as YAML text, as saved to `RUN_DIR/config.yaml`."""
    return OmegaConf.to_yaml(OmegaConf.structured(config))


def _algorithm_name(layers: list[tuple[str, dict]]) -> tuple[str, str]:
    name, source = "random_search", "default"
    for where, data in layers:
        plugins = data.get("plugins")
        if plugins:
            if not (isinstance(plugins, list) and all(isinstance(m, str) for m in plugins)):
                raise ConfigError(
                    f"{where}: plugins must be a list of module names, got {plugins!r}"
                )
            try:
                import_plugins(plugins)
            except ValueError as error:
                raise ConfigError(f"{where}: {error}") from None
        section = data.get("algorithm")
        if isinstance(section, dict) and "name" in section:
            name, source = section["name"], where
    try:
        check_choice("algorithm.name", name, available_algorithms())
    except ValueError as error:
        raise ConfigError(f"{source}: {error}") from None
    return name, source


def _validate(layers: list[tuple[str, dict]]) -> RunConfig:
    name, _ = _algorithm_name(layers)
    schema: DictConfig = OmegaConf.structured(RunConfig(algorithm=algorithm_section(name)()))
    datas = [_integral_floats_to_int(data, RunConfig, name) for _, data in layers]
    try:
        # Every layer in one merge: each merge copies the whole config, and a merge per layer
        # was half of load_config's time (a study plans a config per run).
        merged = OmegaConf.merge(schema, *datas)
    except OmegaConfBaseException:
        merged = schema  # the layers again, one at a time, to name the one at fault
        for (source, _), data in zip(layers, datas, strict=True):
            try:
                merged = OmegaConf.merge(merged, data)
            except ConfigKeyError as error:
                raise ConfigError(f"{source}: {_unknown_key(error, merged)}") from None
            except OmegaConfBaseException as error:
                raise ConfigError(f"{source}: {error.full_key}: {first_line(error)}") from None
    where = " + ".join(source for source, data in layers if data)
    sections = {}
    for f in dataclasses.fields(RunConfig):
        node = merged[f.name]
        if isinstance(node, DictConfig):
            try:
                sections[f.name] = OmegaConf.to_object(node)
            except ValueError as error:
                raise ConfigError(f"{where}: {f.name}.{error}") from None
    scalars = {k: merged[k] for k in merged if k not in sections}
    try:
        config = RunConfig(**sections, **scalars)
        config.check_sections()
    except ValueError as error:
        raise ConfigError(f"{where}: {error}") from None
    return config


def _unknown_key(error: ConfigKeyError, merged: DictConfig) -> str:
    full_key = str(error.full_key)
    parent, _, key = full_key.rpartition(".")
    node = OmegaConf.select(merged, parent) if parent else merged
    valid = list(node.keys()) if isinstance(node, DictConfig) else []
    hint = difflib.get_close_matches(key, valid, n=1)
    suggestion = f"; did you mean {(parent + '.' if parent else '') + hint[0]!r}?" if hint else ""
    return f"unknown key {full_key!r}{suggestion} (valid keys here: {valid})"


def first_line(error: Exception) -> str:
    return str(error).strip().splitlines()[0]


def _integral_floats_to_int(data: Any, schema: type, algorithm: str) -> Any:
    """Turns `2e7` (YAML reads it as a float) into an int where the schema wants an int;
    OmegaConf rejects every float for an int field."""
    if not isinstance(data, dict):
        return data
    hints = typing.get_type_hints(schema)
    out = {}
    for key, value in data.items():
        hint = hints.get(key)
        if key == "algorithm" and schema is RunConfig:
            hint = algorithm_section(algorithm)
        if dataclasses.is_dataclass(hint):
            value = _integral_floats_to_int(value, hint, algorithm)
        elif hint in (int, int | None) and isinstance(value, float) and value.is_integer():
            value = int(value)
        out[key] = value
    return out
