"""Study specs: YAML files in `configs/study/` checked by dataclasses and OmegaConf.

A spec names, per algorithm, a base run config, a search space and the metrics a comparison
reads; the claims of the paper to check; and budgets, each a preset of the two phases (a
search over sampled configs, then a final phase on fresh seeds). `load_spec(path, overrides)`
returns a `StudySpec` with its budget chosen; an unknown key, a wrong type or a bad value
raises `ConfigError` naming the file (or override), the key's full path and the nearest key.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from hexrl._checks import check_choice
from hexrl._packaged import find_config, missing_config_message
from hexrl.algorithms.registry import available_algorithms, get_algorithm, import_plugins
from hexrl.config import ConfigError, first_line, load_config, read_layers

KINDS = ("uniform", "log_uniform", "int_uniform", "choice")


@dataclass
class SearchParam:
    """How one run-config key is sampled."""

    kind: str = "uniform"
    """"uniform" or "log_uniform" in [low, high]; "int_uniform": an integer in [low, high]
    times `unit`; "choice": one of `values`, each equally likely."""
    low: float | None = None
    """The range's lower end."""
    high: float | None = None
    """The range's upper end."""
    values: list[Any] | None = None
    """The options of a "choice"."""
    unit: int = 1
    """"int_uniform": the value is the integer drawn times this (1024 for Ki frames)."""
    zero_probability: float = 0.0
    """The value is 0 with this probability, sampled otherwise (the paper's entropy
    coefficient: 0 in 75% of configs)."""
    steps_per_env: int | None = None
    """Also sets `env.num_envs` to value / steps_per_env: a PPO batch size tied to the envs,
    so that each env collects whole episodes in every batch."""

    def check(self, key: str) -> None:
        """Raises ValueError naming `key` for an empty or inverted range."""
        check_choice(f"{key}.kind", self.kind, KINDS)
        if self.kind == "choice":
            if not self.values:
                raise ValueError(f"{key}.values must list at least one option, got {self.values}")
            return
        if self.low is None or self.high is None:
            raise ValueError(f"{key}: kind {self.kind!r} needs low and high")
        if not self.low < self.high:
            raise ValueError(
                f"{key}: the range [{self.low}, {self.high}] is empty or inverted "
                "(low must be < high)"
            )
        if self.kind == "log_uniform" and self.low <= 0:
            raise ValueError(f"{key}: log_uniform needs low > 0, got {self.low}")
        if not 0 <= self.zero_probability <= 1:
            raise ValueError(
                f"{key}.zero_probability must be in [0, 1], got {self.zero_probability}"
            )
        if self.unit < 1 or (self.steps_per_env is not None and self.steps_per_env < 1):
            raise ValueError(f"{key}: unit and steps_per_env must be >= 1")


@dataclass
class Metrics:
    """The logged tags a comparison reads for one algorithm."""

    paper: str = ""
    """What the paper compares: MAP-Elites' best distance found, PPO's training episodes.
    "" (the default): the algorithm's headline metric for its base config's env
    (`train/best_<fitness>`, PPO's `train/<fitness>_mean`; the fitness is the task contract's
    `fitness_key`)."""
    evaluated: str | None = ""
    """The evaluation hook's re-run of the current policy (PPO's mean action, the best
    elite from the evaluation's starts); "" (the default): `eval/<fitness>`; None: not
    logged."""
    corrected: str | None = ""
    """The Reevaluation hook's median over the budget's `reevaluation` seeded starts (every
    elite re-run, the corrected archive's best; PPO's mean action; random search's best):
    "" (the default): `corrected/fitness` where the chosen budget re-evaluates, else None
    (not logged)."""


@dataclass
class AlgorithmEntry:
    """One algorithm of the study."""

    config: str = ""
    """Its base run config, relative to the spec file (e.g. `../map_elites/open_loop.yaml`)."""
    algorithm: str = ""
    """The registered algorithm; "" (the default): the entry's key. Another key with the same
    algorithm enters a variant, e.g. `map_elites_sampling: {algorithm: map_elites, ...}`."""
    label: str = ""
    """Its name in figures and the report; default the algorithm's name."""
    metrics: Metrics = field(default_factory=Metrics)
    """The logged tags its comparisons read."""
    search: dict[str, SearchParam] = field(default_factory=dict)
    """Run-config keys (dotted, e.g. `algorithm.learning_rate`) and how each is sampled;
    empty: the base config only."""


@dataclass
class SearchPhase:
    """Phase 1: sampled configs for a short horizon with a few replications."""

    frames: int = 0
    """The horizon, frames per run."""
    configs: dict[str, int] = field(default_factory=dict)
    """Configs sampled per algorithm (1 for one without a search space)."""
    replications: dict[str, int] = field(default_factory=dict)
    """Runs per config, per algorithm."""


@dataclass
class FinalPhase:
    """Phase 2: the selected configs for the long horizon, on fresh seeds."""

    frames: int = 0
    """The horizon, frames per run."""
    select: str = "best"
    """"best": the `top` configs of the search by median of the paper's metric; "base":
    the base configs (the paper's selected settings), whatever the search found."""
    top: int = 1
    """Configs taken from the search per algorithm (all it has, if fewer). A stopped or
    finished study may raise it: the same command then runs the added finalists only."""
    replications: int = 20
    """Runs per selected config; raising it, like `top`, adds runs to a study."""


@dataclass
class Budget:
    """A preset of the phases and how the runs log."""

    search: SearchPhase | None = None
    """None: no search (the final phase then runs the base configs)."""
    final: FinalPhase = field(default_factory=FinalPhase)
    """The final phase (always run)."""
    log_every: int = 1_000_000
    """Frames between evaluations, elite records and the statistics' grid points."""
    checkpoint_every: int = 1_000_000
    """Frames between each run's checkpoints (a restarted study resumes from them)."""
    threads_per_run: int = 1
    """Physics threads of each run; runs at once x threads = the cores Ray was given."""
    reevaluation: int | None = None
    """Starts per policy of each run's Reevaluation hook (`reevaluation.samples`): the
    `corrected` view, every run and algorithm from the same seeded starts; None (the
    default): no re-evaluation. Its frames are not charged to the runs."""
    reevaluation_every: int | None = None
    """Frames between re-evaluations (a multiple of `log_every` puts them on the statistics'
    grid); None (the default): once, at each run's end (re-running every elite of an archive
    costs about as many frames as its elites times `reevaluation`)."""
    overrides: dict[str, list[str]] = field(default_factory=dict)
    """Per algorithm, `key=value` overrides applied after sampling (e.g. smaller
    populations for a smoke test); they win over the search space."""
    note: str = ""
    """What this budget is, for the report."""


@dataclass
class Claim:
    """One claim of the paper, checked by the report."""

    kind: str = "greater"
    """The test that decides it: one of `hexrl.study.claims.KINDS` (the claim kinds below)."""
    text: str = ""
    """The paper's words and numbers."""
    note: str = ""
    """What the verdict hinges on beyond the paper's text (hexrl's own settings), shown with it."""
    a: str = "map_elites"
    """The algorithm the claim is about."""
    b: str = "ppo"
    """The algorithm it is compared with (unused by kinds that read `a` alone)."""
    metric: str = "paper"
    """Which of the algorithms' `metrics` the claim reads: "paper", "evaluated" or
    "corrected"."""
    paper_frames: int = 0
    """The frames the paper's numbers are at."""
    paper_a: float | None = None
    """The paper's number for `a` (m), shown beside the verdict."""
    paper_b: float | None = None
    """The paper's number for `b` (m)."""
    paper_p: float | None = None
    """The paper's p-value."""
    paper_n: int | None = None
    """The paper's runs per algorithm."""
    threshold: float | None = None
    """first_above: the distance (m); fewer_drops: the fall (m) that counts as a drop."""
    low: float | None = None
    """elites_above: the lower end of the paper's range of counts."""
    high: float | None = None
    """elites_above: its upper end."""
    param: str | None = None
    """increases_with: the searched run-config key (e.g. `algorithm.frames_per_batch`)."""


@dataclass
class StudySpec:
    """A study: algorithms, claims, budgets, and the chosen budget."""

    name: str = ""
    """Names the study (default study_dir: `studies/<name>-<budget>`)."""
    controller: str = "open_loop"
    """The controller every base config must use."""
    seed: int = 0
    """Seeds the config sampling and offsets the runs' seeds."""
    budget: str = "smoke"
    """Which of `budgets` to run."""
    study_dir: str | None = None
    """Where the study writes; None: `studies/<name>-<budget>`."""
    algorithms: dict[str, AlgorithmEntry] = field(default_factory=dict)
    """The algorithms compared, by registered name (`map_elites`, `ppo`, ...), or by a name
    of the spec's own for a variant (its entry's `algorithm` names the registered one)."""
    claims: list[Claim] = field(default_factory=list)
    """The paper's claims the report tests; a continued study takes the spec's latest."""
    budgets: dict[str, Budget] = field(default_factory=dict)
    """Presets of the phases, by name (`smoke`, `laptop`, `paper`)."""
    overrides: list[str] = field(default_factory=list)
    """`key=value` run-config overrides for every run of every algorithm, before the
    budget's own (e.g. `["env.reset_noise_scale=0"]`: the paper's text's deterministic
    environment)."""
    source: str = ""
    """The spec file (set by `load_spec`)."""

    @property
    def chosen(self) -> Budget:
        return self.budgets[self.budget]

    def base_config(self, algorithm: str) -> Path:
        """The path of an algorithm's base run config: relative to the spec file, or else the
        packaged config of that name (a spec copied out of the package still finds
        `../ppo/open_loop.yaml`)."""
        here, config = Path(self.source).parent, self.algorithms[algorithm].config
        return (find_config(config, relative_to=here) or here / config).resolve()

    def fitness(self, algorithm: str) -> tuple[str, str]:
        """The fitness key and unit of an algorithm's base config's env (the task contract's
        `fitness_key` and `fitness_unit`; a Gymnasium env's "return" and "")."""
        return _fitness(str(self.base_config(algorithm)))

    def quantity(self) -> str:
        """What the study's values are, with their unit, as figures label them (the first
        algorithm's fitness: "distance (m)" for the robots)."""
        fitness, unit = self.fitness(next(iter(self.algorithms)))
        return f"{fitness} ({unit})" if unit else fitness

    def registered(self, algorithm: str) -> str:
        """The registered algorithm an entry runs (its `algorithm`, else its key)."""
        return self.algorithms[algorithm].algorithm or algorithm

    def label(self, algorithm: str) -> str:
        return self.algorithms[algorithm].label or algorithm

    def resolved_dir(self) -> Path:
        return Path(self.study_dir or f"studies/{self.name}-{self.budget}")


@functools.lru_cache(maxsize=64)
def _fitness(base: str) -> tuple[str, str]:
    from hexrl.builders import fitness_name, fitness_unit  # torch: only where it is asked

    env = load_config(base, []).env
    return fitness_name(env), fitness_unit(env)


def fill_defaults(spec: StudySpec) -> None:
    """Fills the metrics a spec leaves "" from each algorithm's env and class."""
    for name, entry in spec.algorithms.items():
        fitness, _ = spec.fitness(name)
        if not entry.metrics.paper:
            entry.metrics.paper = get_algorithm(spec.registered(name)).headline_metric(fitness)
        if entry.metrics.evaluated == "":
            entry.metrics.evaluated = f"eval/{fitness}"
        if entry.metrics.corrected == "":
            reevaluates = spec.budget in spec.budgets and spec.chosen.reevaluation is not None
            entry.metrics.corrected = "corrected/fitness" if reevaluates else None


def load_spec(path: str | Path, overrides: Sequence[str] = ()) -> StudySpec:
    """Reads a study spec (a file, or a packaged spec's name such as "study/open_loop"),
    applies `key=value` overrides (`budget=laptop`, `seed=1`, `study_dir=...`) and checks it.

    Raises:
        ConfigError: the file is missing or not YAML, a key is unknown, a value has the
            wrong type or is out of range, a range is empty or inverted, a budget names an
            unknown algorithm or is smaller than one step of a run.
    """
    path = find_config(path) or Path(path)  # read_layers names what is missing
    layers = read_layers(path, overrides, what="study spec")
    merged: DictConfig = OmegaConf.structured(StudySpec)
    for source, layer in layers:
        try:
            merged = OmegaConf.merge(merged, _integral_floats_to_int(layer, StudySpec))
        except ConfigKeyError as error:
            raise ConfigError(f"{source}: {_unknown_key(error)}") from None
        except OmegaConfBaseException as error:
            raise ConfigError(f"{source}: {error.full_key}: {first_line(error)}") from None
        except TypeError as error:  # OmegaConf's merge of a mapping into a list
            raise ConfigError(f"{source}: {error} (a list, such as claims, is set whole)") from None
    spec: StudySpec = OmegaConf.to_object(merged)
    spec.source = str(path.resolve())
    try:
        _check(spec)
    except ValueError as error:
        raise ConfigError(f"{' + '.join(s for s, _ in layers)}: {error}") from None
    fill_defaults(spec)
    return spec


def _check(spec: StudySpec) -> None:
    if not spec.name:
        raise ValueError("name must be set (it names the study directory)")
    if spec.seed < 0:
        raise ValueError(f"seed must be >= 0, got {spec.seed}")
    if not spec.algorithms:
        raise ValueError("algorithms must name at least one algorithm")
    for name, entry in spec.algorithms.items():
        if not entry.config:
            raise ValueError(f"algorithms.{name}.config must name a base run config")
        base = spec.base_config(name)
        if not base.is_file():
            missing = missing_config_message(entry.config, "base config")
            raise ValueError(f"algorithms.{name}.config: {missing}; looked for {base}")
        # The base config's plugins may register the algorithm this key names.
        plugins = (yaml.safe_load(base.read_text()) or {}).get("plugins") or []
        import_plugins(plugins if isinstance(plugins, list) else [])
        if entry.algorithm:
            check_choice(f"algorithms.{name}.algorithm", entry.algorithm, available_algorithms())
        else:
            check_choice("algorithms key", name, available_algorithms())
        for key, param in entry.search.items():
            param.check(f"algorithms.{name}.search.{key}")
    check_choice("budget", spec.budget, spec.budgets)
    for name, budget in spec.budgets.items():
        _check_budget(spec, f"budgets.{name}", budget)
    from hexrl.study.claims import KINDS as CLAIMS  # claims reads stats, which reads specs

    for i, claim in enumerate(spec.claims):
        where = f"claims[{i}]"
        check_choice(f"{where}.kind", claim.kind, CLAIMS)
        for side in ("a", "b") if CLAIMS[claim.kind].pair else ("a",):
            check_choice(f"{where}.{side}", getattr(claim, side), spec.algorithms)
        check_choice(f"{where}.metric", claim.metric, ["paper", "evaluated", "corrected"])
        for key in CLAIMS[claim.kind].needs:
            if getattr(claim, key) is None:
                raise ValueError(f"{where}: kind {claim.kind!r} needs {key}")
        if claim.kind == "elites_above" and claim.metric != "paper":
            raise ValueError(
                f"{where}: elites_above counts against {claim.b}'s paper metric (the "
                f"paper's Fig. 1 right); metric must be 'paper', got {claim.metric!r}"
            )


def _check_budget(spec: StudySpec, where: str, budget: Budget) -> None:
    for key in ("log_every", "checkpoint_every", "threads_per_run"):
        if getattr(budget, key) < 1:
            raise ValueError(f"{where}.{key} must be >= 1, got {getattr(budget, key)}")
    for name in budget.overrides:
        check_choice(f"{where}.overrides key", name, spec.algorithms)
    for key in ("reevaluation", "reevaluation_every"):
        value = getattr(budget, key)
        if value is not None and value < 1:
            raise ValueError(f"{where}.{key} must be >= 1 or null, got {value}")
    if budget.search is not None:
        s = budget.search
        for key in ("configs", "replications"):
            table = getattr(s, key)
            for name, count in table.items():
                check_choice(f"{where}.search.{key} key", name, spec.algorithms)
                if count < 1:
                    raise ValueError(f"{where}.search.{key}.{name} must be >= 1, got {count}")
            missing = [n for n in spec.algorithms if n not in table]
            if missing:
                raise ValueError(f"{where}.search.{key} lacks {missing}")
        for name, count in s.configs.items():
            if not spec.algorithms[name].search and count != 1:
                raise ValueError(
                    f"{where}.search.configs.{name} is {count}, but algorithms.{name} has no "
                    "search space: its only config is the base one (set it to 1)"
                )
        if s.frames < 1:
            raise ValueError(f"{where}.search.frames must be >= 1, got {s.frames}")
    f = budget.final
    check_choice(f"{where}.final.select", f.select, ["best", "base"])
    if f.select == "best" and budget.search is None:
        raise ValueError(f"{where}.final.select is 'best' but {where} has no search")
    for key in ("frames", "top", "replications"):
        if getattr(f, key) < 1:
            raise ValueError(f"{where}.final.{key} must be >= 1, got {getattr(f, key)}")


def _unknown_key(error: ConfigKeyError) -> str:
    """The unknown key's full path, the valid keys beside it and the nearest one (found in
    the schema: the merged config may not hold the key's parent yet)."""
    full_key = str(error.full_key)
    parent, _, key = full_key.rpartition(".")
    schema: Any = StudySpec
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", parent):
        schema = _unwrap(schema)
        if typing.get_origin(schema) in (dict, list):
            schema = typing.get_args(schema)[-1]
        elif dataclasses.is_dataclass(schema):
            schema = typing.get_type_hints(schema).get(part)
    schema = _unwrap(schema)
    valid = [f.name for f in dataclasses.fields(schema)] if dataclasses.is_dataclass(schema) else []
    hint = difflib.get_close_matches(key, valid, n=1)
    suggestion = f"; did you mean {(parent + '.' if parent else '') + hint[0]!r}?" if hint else ""
    return f"unknown key {full_key!r}{suggestion} (valid keys here: {valid})"


def _unwrap(schema: Any) -> Any:
    """`X | None` to X."""
    args = [a for a in typing.get_args(schema) if a is not type(None)]
    if typing.get_origin(schema) in (typing.Union, type(int | None)) and len(args) == 1:
        return args[0]
    return schema


def spec_to_dict(spec: StudySpec) -> dict[str, Any]:
    """The spec as plain data, without its source path (two copies of one spec in different
    places are the same study)."""
    data = OmegaConf.to_container(OmegaConf.structured(spec))
    data.pop("source")
    return data


def _integral_floats_to_int(data: Any, schema: Any) -> Any:
    """Turns `2e7` (YAML reads it as a float) into an int where the schema wants an int."""
    origin = typing.get_origin(schema)
    if origin is dict and isinstance(data, dict):
        value_type = typing.get_args(schema)[1]
        return {k: _integral_floats_to_int(v, value_type) for k, v in data.items()}
    if origin is list and isinstance(data, list):
        item_type = typing.get_args(schema)[0]
        return [_integral_floats_to_int(v, item_type) for v in data]
    if typing.get_origin(schema) in (typing.Union, type(int | None)):
        args = [a for a in typing.get_args(schema) if a is not type(None)]
        return _integral_floats_to_int(data, args[0]) if len(args) == 1 else data
    if dataclasses.is_dataclass(schema) and isinstance(data, dict):
        hints = typing.get_type_hints(schema)
        return {
            k: _integral_floats_to_int(v, hints[k]) if k in hints else v for k, v in data.items()
        }
    if schema is int and isinstance(data, float) and math.isfinite(data) and data.is_integer():
        return int(data)
    return data
