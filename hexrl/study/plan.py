"""A study's plan: the runs of each phase, each an ordinary run config (base + overrides).

Configs are sampled from the spec's search spaces with a generator seeded by the study's
seed and the algorithm's name, so a spec and a seed give the same configs on any machine.
Every run's config goes through `hexrl.config.load_config`, the checks `hexrl train` applies.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hexrl._packaged import CONFIG_DIR, SUFFIXES, find_config
from hexrl.config import ConfigError, RunConfig, load_config
from hexrl.study.spec import Budget, SearchParam, StudySpec

PHASES = ("search", "final")
BASE = "base"
"""The config id of an algorithm's base config (the paper's selected settings)."""


@dataclass
class Run:
    """One planned run; `run_dir` is relative to the study directory."""

    phase: str
    algorithm: str
    config_id: str
    params: dict[str, Any]
    """The sampled values (empty for the base config): the config's identity."""
    overrides: list[str]
    """Every `key=value` applied to the base config, the study's own included."""
    seed: int
    total_frames: int
    threads: int
    run_dir: str = ""
    base_config: str = ""
    """The base run config: a packaged config's name, or a path relative to the study
    directory (`config_reference`), so the plan holds no machine's absolute paths."""
    base_sha256: str = ""
    """The base config file's hash when planned: a restart refuses an edited one."""

    def __post_init__(self) -> None:
        if not self.run_dir:
            self.run_dir = f"{self.phase}/{self.algorithm}/{self.config_id}/seed{self.seed}"

    @property
    def id(self) -> str:
        return self.run_dir

    def base_path(self, study_dir: Path) -> Path:
        """The base config's file (`resolve_config`)."""
        return resolve_config(self.base_config, study_dir)

    def config(self, study_dir: Path) -> RunConfig:
        """The run's validated config, writing into `study_dir / run_dir`."""
        return load_config(
            self.base_path(study_dir), [*self.overrides, f"run_dir={study_dir / self.run_dir}"]
        )


def config_reference(path: Path, study_dir: Path) -> str:
    """How a plan names a base config: a packaged config by its name ("ppo/open_loop"), any
    other file by its path relative to the study directory."""
    path = Path(path).resolve()
    if path.is_relative_to(CONFIG_DIR):
        return path.relative_to(CONFIG_DIR).with_suffix("").as_posix()
    return os.path.relpath(path, Path(study_dir).resolve())


def resolve_config(reference: str, study_dir: Path) -> Path:
    """The file a plan's `base_config` names: a path (it ends in `.yaml`) relative to the study
    directory, taken lexically (the directory need not exist yet; an absolute path, as older
    plans hold, is itself), or else the packaged config of that name."""
    if Path(reference).suffix in SUFFIXES or Path(reference).is_absolute():
        return Path(os.path.normpath(Path(study_dir) / reference))
    return find_config(reference) or CONFIG_DIR / f"{reference}.yaml"


@dataclass
class Plan:
    """The runs planned so far: the search's, then the final phase's once it is selected."""

    runs: list[Run] = field(default_factory=list)
    selected: dict[str, list[str]] = field(default_factory=dict)
    """Per algorithm, the config ids the final phase runs."""

    def phase(self, name: str) -> list[Run]:
        return [r for r in self.runs if r.phase == name]

    def to_json(self) -> str:
        return json.dumps(
            {"runs": [asdict(r) for r in self.runs], "selected": self.selected}, indent=1
        )

    @classmethod
    def from_json(cls, text: str) -> Plan:
        data = json.loads(text)
        return cls([Run(**r) for r in data["runs"]], data["selected"])


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def format_value(value: Any) -> str:
    """A value as an override's right-hand side (`[4,4]`, `0.0891977`, `4`)."""
    if isinstance(value, list | dict):
        return json.dumps(value, separators=(",", ":"))
    if isinstance(value, float):
        return repr(value)
    return str(value)


def sample(param: SearchParam, rng: np.random.Generator) -> Any:
    """One value of a search parameter."""
    if param.kind == "choice":
        return param.values[int(rng.integers(len(param.values)))]
    if param.zero_probability and rng.random() < param.zero_probability:
        return 0.0
    if param.kind == "uniform":
        return float(rng.uniform(param.low, param.high))
    if param.kind == "log_uniform":
        return float(math.exp(rng.uniform(math.log(param.low), math.log(param.high))))
    return int(rng.integers(int(param.low), int(param.high) + 1)) * param.unit


def sample_configs(spec: StudySpec, algorithm: str, count: int) -> list[dict[str, Any]]:
    """`count` configs of an algorithm's search space, as `{key: value}`; seeded by the
    study's seed and the algorithm's name (not its position in the spec)."""
    space = spec.algorithms[algorithm].search
    if not space:
        return [{}]
    rng = np.random.default_rng([spec.seed, zlib.crc32(algorithm.encode())])
    return [{key: sample(param, rng) for key, param in space.items()} for _ in range(count)]


def param_overrides(spec: StudySpec, algorithm: str, params: dict[str, Any]) -> list[str]:
    """The `key=value` overrides of sampled values, the ties to `env.num_envs` included."""
    out = []
    for key, value in params.items():
        out.append(f"{key}={format_value(value)}")
        tie = spec.algorithms[algorithm].search[key].steps_per_env
        if tie is not None:
            if value % tie:
                raise ConfigError(
                    f"{spec.source}: algorithms.{algorithm}.search.{key}: value {value} is not "
                    f"a multiple of steps_per_env {tie}"
                )
            out.append(f"env.num_envs={value // tie}")
    return out


def step_frames(config: RunConfig) -> tuple[int, int]:
    """Frames of an algorithm's first step and of each later one (what a budget must fit)."""
    from hexrl.builders import episode_steps  # the env's episode length, from its config

    a, episode = config.algorithm, episode_steps(config.env)
    if a.name == "ppo":
        return a.frames_per_batch, a.frames_per_batch
    if a.name == "map_elites":
        return a.initial_batches * a.batch_size * episode, a.batch_size * episode
    return a.population_size * episode, a.population_size * episode


def whole_steps(frames: int, first: int, each: int) -> int:
    """The most frames of whole steps that fit in `frames` (no run spends more than its
    phase's horizon, so every run's last values count at the horizon)."""
    return first + (frames - first) // each * each


@functools.lru_cache(maxsize=4096)
def _probe(base: str, sha256: str, overrides: tuple[str, ...]) -> RunConfig:
    """`load_config(base, overrides)`, the checks `hexrl train` applies, once per base file
    content and overrides: a config's replications differ only in their seed, and a budget of
    the paper's size plans 2,143 runs (98 s of checks here, 46 ms each, before this cache).
    Callers only read the result."""
    return load_config(base, list(overrides))


def _make_run(
    spec: StudySpec,
    phase: str,
    algorithm: str,
    config_id: str,
    params: dict[str, Any],
    seed: int,
    frames: int,
) -> Run:
    budget = spec.chosen
    fixed = budget.overrides.get(algorithm, [])
    # A budget's overrides win over the search; the run's params show only what was sampled
    # and kept.
    fixed_keys = {item.partition("=")[0].strip() for item in fixed}
    params = {k: v for k, v in params.items() if k not in fixed_keys}
    overrides = [
        *param_overrides(spec, algorithm, params),
        *spec.overrides,
        *fixed,
        f"seed={seed}",
        f"evaluation.every={budget.log_every}",
        f"log.elites_every={budget.log_every}",
        f"checkpoint.every={budget.checkpoint_every}",
        "log.progress=false",
    ]
    base = str(spec.base_config(algorithm))
    sha256 = file_sha256(base)
    reference = config_reference(Path(base), spec.resolved_dir())
    # The seed (seed_base + k, never negative) changes no check: the seed's replications share one.
    unseeded = tuple(o for o in overrides if not o.startswith("seed="))
    runs = _probe(base, sha256, ()).algorithm.name  # before the overrides, which it may lack
    if runs != spec.registered(algorithm):
        raise ConfigError(
            f"{spec.source}: algorithms.{algorithm}.config {base} runs algorithm "
            f"{runs!r}, the entry's is {spec.registered(algorithm)!r}"
        )
    probe = _probe(base, sha256, unseeded)
    if probe.env.controller != spec.controller:
        raise ConfigError(
            f"{spec.source}: algorithms.{algorithm}.config {base} runs controller "
            f"{probe.env.controller!r}, the study's is {spec.controller!r}"
        )
    if probe.env.backend == "mujoco":
        overrides.append(f"env.num_threads={budget.threads_per_run}")
    first, each = step_frames(probe)
    if probe.algorithm.name == "map_elites" and (
        budget.log_every % each or budget.log_every < first
    ):
        # Archive records and evaluations come at the first step past each multiple of
        # log_every; on generation boundaries they land on the statistics' grid exactly.
        raise ConfigError(
            f"{spec.source}: budgets.{spec.budget}.log_every ({budget.log_every:,}) must be a "
            f"multiple of a {algorithm} generation ({each:,} frames) and at least its random "
            f"start ({first:,}), so that its archive records land on the statistics' grid"
        )
    where = f"{spec.source}: budgets.{spec.budget}.{phase}.frames"
    if frames < first:
        raise ConfigError(
            f"{where} is {frames:,}, smaller than one step of {algorithm} config {config_id} "
            f"({first:,} frames: one PPO batch or one generation of evaluations)"
        )
    total = whole_steps(frames, first, each)
    overrides += _reevaluation(budget, total)
    run = Run(
        phase,
        algorithm,
        config_id,
        params,
        [*overrides, f"total_frames={total}"],
        seed,
        total,
        budget.threads_per_run,
        base_config=reference,
        base_sha256=sha256,
    )
    return run


def seed_base(spec: StudySpec) -> int:
    return spec.seed * 10_000


def plan_search(spec: StudySpec) -> Plan:
    """The search phase's runs (none when the budget has no search)."""
    search = spec.chosen.search
    plan = Plan()
    if search is None:
        return plan
    for algorithm in spec.algorithms:
        configs = sample_configs(spec, algorithm, search.configs[algorithm])
        for i, params in enumerate(configs):
            config_id = f"c{i:03d}" if params else BASE
            for k in range(search.replications[algorithm]):
                seed = seed_base(spec) + k
                plan.runs.append(
                    _make_run(spec, "search", algorithm, config_id, params, seed, search.frames)
                )
    return plan


def plan_final(spec: StudySpec, plan: Plan, selected: dict[str, list[str]]) -> Plan:
    """Adds the final phase's runs of the `selected` config ids, on seeds the search did not
    use."""
    final = spec.chosen.final
    search = spec.chosen.search
    first_seed = seed_base(spec) + (max(search.replications.values()) if search else 0)
    params_of = {(r.algorithm, r.config_id): r.params for r in plan.phase("search")}
    runs = [r for r in plan.runs if r.phase != "final"]
    for algorithm, ids in selected.items():
        for config_id in ids:
            params = params_of.get((algorithm, config_id), {})
            for k in range(final.replications):
                runs.append(
                    _make_run(
                        spec, "final", algorithm, config_id, params, first_seed + k, final.frames
                    )
                )
    return Plan(runs, selected)


def planned_frames(spec: StudySpec) -> dict[str, dict[str, int]]:
    """Per phase and algorithm, the runs and frames the budget plans (the final phase's
    configs counted before the search has picked them), for `--dry-run`."""
    budget = spec.chosen
    out: dict[str, dict[str, int]] = {}
    search = plan_search(spec)
    for algorithm in spec.algorithms:
        runs = [r for r in search.runs if r.algorithm == algorithm]
        out.setdefault("search", {})[algorithm] = len(runs)
        out.setdefault("search_frames", {})[algorithm] = sum(r.total_frames for r in runs)
        top = budget.final.top if budget.final.select == "best" else 1
        ids = [BASE] if budget.final.select == "base" else sorted({r.config_id for r in runs})[:top]
        final = plan_final(spec, search, {algorithm: ids}).phase("final")
        out.setdefault("final", {})[algorithm] = len(final)
        out.setdefault("final_frames", {})[algorithm] = sum(r.total_frames for r in final)
    return out


def _reevaluation(budget: Budget, total: int) -> list[str]:
    """The Reevaluation hook's overrides where the budget re-evaluates: every
    `reevaluation_every` frames, or once at the run's `total`."""
    if budget.reevaluation is None:
        return []
    every = budget.reevaluation_every or total
    return [f"reevaluation.every={every}", f"reevaluation.samples={budget.reevaluation}"]
