"""Typed run configs: YAML files in `configs/` merged and validated by OmegaConf.

A run config has one section per component; `algorithm.name` picks the algorithm's section
type. `load_config("configs/random_search/open_loop.yaml", ["seed=3"])` returns a `RunConfig`;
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

from hexrl._checks import check_choice
from hexrl.envs.physics import CONTACTS, available_backends
from hexrl.envs.task import CONTROLLERS


class ConfigError(ValueError):
    """A config file or override is missing, malformed or invalid."""


def _at_least(name: str, value: float | None, low: float, *, strict: bool = False) -> None:
    if value is None:
        return
    if value < low or (strict and value == low):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low}, got {value}")


def _check_hidden(hidden: list[int]) -> None:
    if not hidden:
        raise ValueError("hidden must list at least one layer width, got []")
    for i, width in enumerate(hidden):
        _at_least(f"hidden[{i}]", width, 1)


@dataclass
class EnvConfig:
    """The training env: `hexrl.HexapodEnv`, or any Gymnasium env through TorchRL."""

    name: str = "hexapod"
    """"hexapod", or "gym:<id>" for a registered Gymnasium env (e.g. "gym:HalfCheetah-v5";
    the override `env=gym:HalfCheetah-v5` sets it), which then ignores the hexapod's keys
    below but `num_envs`."""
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
    """U(-1, 1) times this is added to the joints at reset; None: 0.1 closed loop, 0 open
    loop (the paper's PPO code's default; the paper's text states no reset noise)."""
    contact: str = "any"
    """What a leg's contact flag (and so the descriptor) counts: "any" contact of its lower
    leg, as the lab's descriptor code and the shipped configs; "ground": only contacts with
    the floor, as the paper's text words it."""
    num_threads: int | None = None
    """Physics threads of the "mujoco" backend; None: every core this process may use
    (and the only value "warp" takes)."""

    def __post_init__(self) -> None:
        if self.name != "hexapod" and not (self.name.startswith("gym:") and len(self.name) > 4):
            raise ValueError(
                f"name must be 'hexapod' or 'gym:<gymnasium id>' (e.g. 'gym:HalfCheetah-v5'), "
                f"got {self.name!r}"
            )
        check_choice("controller", self.controller, CONTROLLERS)
        check_choice("backend", self.backend, available_backends())
        check_choice("contact", self.contact, CONTACTS)
        _at_least("num_envs", self.num_envs, 1)
        _at_least("reset_noise_scale", self.reset_noise_scale, 0)
        _at_least("num_threads", self.num_threads, 1)
        if self.backend == "warp" and self.num_threads is not None:
            raise ValueError(
                f"num_threads is for backend 'mujoco'; backend 'warp' takes none, "
                f"got {self.num_threads}"
            )
        if self.device is not None and self.device.split(":")[0] not in ("cpu", "cuda"):
            raise ValueError(f"device must be 'cpu', 'cuda' or 'cuda:K', got {self.device!r}")


@dataclass
class RandomSearchConfig:
    """`hexrl.algorithms.RandomSearch`."""

    name: str = "random_search"
    """The algorithm."""
    hidden: list[int] = field(default_factory=lambda: [4, 5])
    """The MLP's hidden widths (the paper's closed-loop net is [4, 5])."""
    population_size: int = 200
    """P, random policies per step (the paper's MAP-Elites batch)."""
    param_range: float = 1.0
    """Parameters are drawn from U(-param_range, param_range)."""

    def __post_init__(self) -> None:
        _check_hidden(self.hidden)
        _at_least("population_size", self.population_size, 1)
        _at_least("param_range", self.param_range, 0, strict=True)


@dataclass
class MAPElitesConfig:
    """`hexrl.algorithms.MAPElites`; defaults are the paper's selected closed-loop settings."""

    name: str = "map_elites"
    """The algorithm."""
    hidden: list[int] = field(default_factory=lambda: [4, 5])
    """The MLP's hidden widths."""
    bins: int = 4
    """Archive bins per leg ("base" in the paper's table): 4 gives 4,096 cells, 5 gives 15,625."""
    batch_size: int = 200
    """Evaluations per generation."""
    initial_batches: int = 2
    """Random batches evaluated first (sferes2's qd branch: 2)."""
    mutation: str = "polynomial"
    """"polynomial", "gaussian" or "iso_line"."""
    mutation_rate: float = 0.188637
    """Per-gene mutation probability (paper: 0.0891977 open loop, 0.188637 closed loop)."""
    eta: float = 10.0
    """Polynomial mutation's distribution index."""
    sigma: float = 0.05
    """Gaussian mutation's deviation, gene units."""
    sigma_iso: float = 0.01
    """iso+line's isotropic deviation."""
    sigma_line: float = 0.2
    """iso+line's deviation along the line."""
    param_range: float = 1.0
    """Genes in [0, 1] map to parameters in [-param_range, param_range]."""

    def __post_init__(self) -> None:
        _check_hidden(self.hidden)
        for name in ("bins", "batch_size", "initial_batches"):
            _at_least(name, getattr(self, name), 1)
        check_choice("mutation", self.mutation, ["polynomial", "gaussian", "iso_line"])
        if not 0 <= self.mutation_rate <= 1:
            raise ValueError(f"mutation_rate must be in [0, 1], got {self.mutation_rate}")
        for name in ("eta", "sigma", "sigma_iso", "sigma_line"):
            _at_least(name, getattr(self, name), 0)
        _at_least("param_range", self.param_range, 0, strict=True)


@dataclass
class PPOConfig:
    """`hexrl.algorithms.PPO`; defaults are PPO2's, the configs carry the paper's selection."""

    name: str = "ppo"
    """The algorithm."""
    hidden: list[int] = field(default_factory=lambda: [4, 5])
    """Hidden widths of the policy and the value MLPs."""
    frames_per_batch: int = 32768
    """Frames collected per iteration; a multiple of `env.num_envs` and `num_minibatches`."""
    num_minibatches: int = 32
    """Minibatches per epoch."""
    num_epochs: int = 10
    """Passes over each batch."""
    learning_rate: float = 3e-4
    """Adam's step size (constant, as the paper)."""
    clip_epsilon: float = 0.2
    """The clip range of the probability ratio and of the value change."""
    value_coeff: float = 0.5
    """PPO2's vf_coef: the loss adds value_coeff * ½(V - target)²."""
    entropy_coeff: float = 0.0
    """The entropy bonus's weight."""
    gamma: float = 0.99
    """The discount."""
    lmbda: float = 0.95
    """GAE's λ."""
    max_grad_norm: float = 0.5
    """The global gradient-norm clip."""
    adam_eps: float = 1e-5
    """Adam's ε."""
    log_std_init: float = 0.0
    """The initial log-std of the Gaussian policy."""
    bootstrap_truncated: bool = False
    """False, as the paper's code: the 5 s time limit is terminal (no bootstrap). True:
    bootstrap the value at a time limit, the correct treatment."""
    normalize_observations: bool = True
    """Running observation normalisation, clipped to ±10 (frozen in `policy()`)."""
    normalize_rewards: bool = True
    """Rewards over the running deviation of the discounted return, clipped to ±10."""

    def __post_init__(self) -> None:
        _check_hidden(self.hidden)
        for name in ("frames_per_batch", "num_minibatches", "num_epochs"):
            _at_least(name, getattr(self, name), 1)
        for name in ("learning_rate", "clip_epsilon", "max_grad_norm", "adam_eps"):
            _at_least(name, getattr(self, name), 0, strict=True)
        for name in ("value_coeff", "entropy_coeff"):
            _at_least(name, getattr(self, name), 0)
        for name in ("gamma", "lmbda"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.frames_per_batch % self.num_minibatches:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be divisible by "
                f"num_minibatches ({self.num_minibatches})"
            )


ALGORITHM_CONFIGS: dict[str, type] = {
    "random_search": RandomSearchConfig,
    "map_elites": MAPElitesConfig,
    "ppo": PPOConfig,
}
"""The section type of each `algorithm.name`."""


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

    def __post_init__(self) -> None:
        _at_least("image_every", self.image_every, 1)
        _at_least("elites_every", self.elites_every, 1)


@dataclass
class CheckpointConfig:
    """Checkpoints, in `RUN_DIR/checkpoints`; one is always written at the end."""

    every: int | None = 5_000_000
    """Frames between checkpoints; None: only at the end."""
    keep: int = 3
    """The newest files kept."""

    def __post_init__(self) -> None:
        _at_least("every", self.every, 1)
        _at_least("keep", self.keep, 1)


@dataclass
class EvaluationConfig:
    """Evaluations of the current policy, logged as `eval/distance`."""

    every: int | None = None
    """Frames between evaluations; None: no evaluation."""
    episodes: int = 1
    """Episodes per evaluation."""
    seed: int = 0
    """The evaluation env's seed: every evaluation starts from the same states."""

    def __post_init__(self) -> None:
        _at_least("every", self.every, 1)
        _at_least("episodes", self.episodes, 1)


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
        _at_least("max_seconds", self.max_seconds, 0, strict=True)
        if (self.metric is None) != (self.threshold is None):
            raise ValueError(
                f"metric and threshold go together, got metric={self.metric!r}, "
                f"threshold={self.threshold!r}"
            )
        check_choice("mode", self.mode, ["max", "min"])


@dataclass
class RunConfig:
    """One training run."""

    algorithm: Any = field(default_factory=RandomSearchConfig)
    """The algorithm's section; its `name` picks its type (`ALGORITHM_CONFIGS`)."""
    seed: int = 0
    """Seeds every generator: python, numpy, torch, the algorithm's and the env's."""
    total_frames: int = 10_000_000
    """The budget in frames (simulated control steps); `2e7` is accepted."""
    run_dir: str | None = None
    """Where the run writes; None: `runs/<algorithm>/<controller or gym id>/seed<seed>-<time>`."""
    env: EnvConfig = field(default_factory=EnvConfig)
    log: LogConfig = field(default_factory=LogConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    early_stop: EarlyStopConfig = field(default_factory=EarlyStopConfig)

    def __post_init__(self) -> None:
        _at_least("seed", self.seed, 0)
        _at_least("total_frames", self.total_frames, 1)

    def check_sections(self) -> None:
        """Checks what ties two sections together (the defaults alone need not fit)."""
        if self.env.name != "hexapod" and not isinstance(self.algorithm, PPOConfig):
            raise ValueError(
                f"env.name {self.env.name!r} needs algorithm.name 'ppo': "
                f"{self.algorithm.name} evolves hexapod controllers"
            )
        if isinstance(self.algorithm, PPOConfig):
            batch, n = self.algorithm.frames_per_batch, self.env.num_envs
            if batch % n:
                raise ValueError(
                    f"algorithm.frames_per_batch ({batch}) must be a multiple of env.num_envs ({n})"
                )


def load_config(path: str | Path, overrides: Sequence[str] = ()) -> RunConfig:
    """Reads a YAML run config, applies `key=value` overrides and validates the result.

    Args:
        path: the YAML file.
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

    Raises:
        ConfigError: the file is missing, not YAML or not a mapping, or an override is not
            `key=value`.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} {path} does not exist")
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
        section = data.get("algorithm")
        if isinstance(section, dict) and "name" in section:
            name, source = section["name"], where
    try:
        check_choice("algorithm.name", name, ALGORITHM_CONFIGS)
    except ValueError as error:
        raise ConfigError(f"{source}: {error}") from None
    return name, source


def _validate(layers: list[tuple[str, dict]]) -> RunConfig:
    name, _ = _algorithm_name(layers)
    merged: DictConfig = OmegaConf.structured(RunConfig(algorithm=ALGORITHM_CONFIGS[name]()))
    for source, data in layers:
        data = _integral_floats_to_int(data, RunConfig, name)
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
            hint = ALGORITHM_CONFIGS[algorithm]
        if dataclasses.is_dataclass(hint):
            value = _integral_floats_to_int(value, hint, algorithm)
        elif hint in (int, int | None) and isinstance(value, float) and value.is_integer():
            value = int(value)
        out[key] = value
    return out
