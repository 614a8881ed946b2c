"""The task contract: what an env offers hexrl's algorithms, hooks and command line.

Everything above `hexrl/envs` (MAP-Elites, random search, PPO, the evaluation, the hooks, the
CLI) reads an env through this contract and its TorchRL specs only, so a new robot is a new env
that implements it, and no algorithm knows which robot it runs. `LocomotionEnv` (the hexapod and
the Ant) implements it; a plain TorchRL env (e.g. a Gymnasium one) that does not still trains
with PPO, which needs the specs alone.

A `TaskEnv` is a TorchRL `EnvBase` of batch `[N]` that

- reads `"action"` `[N, A]` floats (its `action_spec`) and clips them to its range itself;
- writes `"observation"` `[N, O]` floats (its `observation_spec["observation"]`);
- reports each episode's fitness `[N, 1]` under `fitness_key` and its descriptor `[N, D]`
  under `descriptor_key`, valid where `"done"` is set; the descriptor's spec is `Bounded`, and
  its bounds are the descriptor space's (`descriptor_bounds`);
- ends every episode by `episode_steps` control steps; an algorithm charges
  `frames_per_episode` frames per episode, whether it ended early or not (hexrl's choice:
  the paper compares "cumulative episode reward for a fixed amount of simulation frames");
- returns to exactly where it was with `set_state(get_state())`;
- builds a copy of itself with another N and seed (`like`), for evaluations;
- optionally has `settings`, its constructor's keyword arguments, so that worker processes can
  build copies of it (`type(env)(**env.settings)`), which TorchRL's `MultiSyncCollector` needs,
  and `worker_settings(num_envs, workers)`, the settings of one of `workers` such copies with
  `num_envs` envs each (its cores shared out among them; `settings` with `num_envs` and no
  seed where it has none);
- optionally names its fitness's unit, `fitness_unit` (e.g. `"m"`), for labels and printed
  numbers; an env without it leaves it unset (`fitness_unit(env)` is then "");
- optionally reports the torso's orientation under `up_key` (`"up"`): `[N, 1]` float32, the
  vertical component of the torso's up axis, 1 upright and -1 upside down (the paper's
  "tip-over" gait ends below 0); an env without it leaves `up_key` None or unset;
- optionally offers a fast path: where every episode sees the same observations whatever its
  actions (an open-loop controller without reset noise), `fixed_observations()` returns them
  `[T, O]` and `run_fixed(action [B, T, A])` runs B whole episodes at once, bitwise equal to
  stepping them; elsewhere `fixed_observations()` returns None;
- optionally repeats its starts: `like(num_envs, seed=s, starts=K)` gives a copy whose env i
  starts every episode as env `i % K` of `like(K, seed=s)` does (K seeded starts along the
  batch, so that many policies are evaluated from the same K starts; `has_repeated_starts`
  checks for it);
- optionally offers a direct step, for loops written by hand around the env (PPO's
  `TaskCollector`): `direct_reset(mask)` does what `reset` does to the envs `mask` `[N]` bool
  selects (None: all) and returns every env's observation `[N, O]`; `direct_step(action)` does
  what `step` does and returns a `DirectStep` of the entries `step` would write, as plain
  tensors (`has_direct_step` checks for both); and optionally its lanes, `direct_lanes()`:
  contiguous blocks of its envs, in order, each with `rows` (its slice of the N) and the
  direct step over its rows alone (`[n]` masks, `[n, A]` actions), which different threads
  may step at the same time, bitwise as the direct step over all N would
  (`has_direct_lanes`; hexrl's closed-loop evaluations step one lane per physics thread).
"""

from __future__ import annotations

import inspect
from typing import NamedTuple, Protocol

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded
from torchrl.envs import EnvBase


class TaskEnv(Protocol):
    """The contract above, as a protocol for type checkers; `is_task_env` checks it at run
    time."""

    fitness_key: str
    """Where an episode's fitness is reported, e.g. "distance" (metres); metric names use it
    (`train/best_distance`, `eval/distance`)."""
    descriptor_key: str
    """Where an episode's descriptor is reported, e.g. "descriptor"."""
    episode_steps: int
    """T, the most control steps of an episode."""
    frames_per_episode: int
    """The frames an algorithm is charged per episode."""

    def fixed_observations(self) -> torch.Tensor | None:
        """`[T, O]` the observations every episode sees, or None where they depend on the
        actions or the reset noise."""

    def run_fixed(self, action: torch.Tensor) -> TensorDictBase:
        """B whole episodes of `[B, T, A]` actions; returns a TensorDict `[B]` with the
        fitness `[B]` under `fitness_key`, the descriptor `[B, D]` under `descriptor_key`
        and `"diverged"` `[B]` bool."""

    def like(self, num_envs: int, *, seed: int | None = None) -> TaskEnv:
        """A new env of the same task and settings with `num_envs` envs."""

    def get_state(self) -> dict:
        """Everything needed to continue bitwise (weights-only loadable)."""

    def set_state(self, state: dict) -> None:
        """Restores what `get_state` returned."""


class DirectStep(NamedTuple):
    """What `direct_step` returns for N envs: the entries `step` writes under `"next"`, as
    tensors of the batch `[N]` without the trailing 1.

    Attributes:
        observation: `[N, O]` float32, after the step.
        reward: `[N]` float32.
        terminated: `[N]` bool, the episode ended early (e.g. the physics diverged).
        truncated: `[N]` bool, the episode reached `episode_steps`.
        fitness: `[N]` float32, what `step` reports under `fitness_key`.
        descriptor: `[N, D]` float32, what `step` reports under `descriptor_key`.
    """

    observation: torch.Tensor
    reward: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    fitness: torch.Tensor
    descriptor: torch.Tensor


def has_direct_step(env: object) -> bool:
    """Whether `env` implements the task contract and its optional direct step."""
    return is_task_env(env) and all(
        callable(getattr(env, name, None)) for name in ("direct_reset", "direct_step")
    )


def has_direct_lanes(env: object) -> bool:
    """Whether `env` has the direct step and offers its lanes (`direct_lanes`)."""
    return has_direct_step(env) and callable(getattr(env, "direct_lanes", None))


def has_repeated_starts(env: object) -> bool:
    """Whether `env` implements the task contract and its `like` takes `starts`."""
    if not is_task_env(env):
        return False
    return "starts" in inspect.signature(env.like).parameters


_NAMES = (
    "fitness_key",
    "descriptor_key",
    "episode_steps",
    "frames_per_episode",
    "fixed_observations",
    "run_fixed",
    "like",
    "get_state",
    "set_state",
)


def is_task_env(env: object) -> bool:
    """Whether `env` is a TorchRL env that implements the task contract (its class or the
    instance defines every name of `TaskEnv`; a wrapper that forwards attributes, such as a
    `TransformedEnv`, does not count)."""
    return isinstance(env, EnvBase) and not _missing(env)


def _missing(env: object) -> list[str]:
    missing = []
    for name in _NAMES:
        try:
            inspect.getattr_static(env, name)
        except AttributeError:
            missing.append(name)
    return missing


def require_task_env(env: object, who: str) -> TaskEnv:
    """`env` itself, if it implements the contract.

    Raises:
        TypeError: it does not; the message says what is missing.
    """
    if is_task_env(env):
        return env
    missing = _missing(env) if isinstance(env, EnvBase) else ["EnvBase"]
    raise TypeError(
        f"{who} needs an env that implements hexrl's task contract (hexrl.envs.contract: a "
        f"fitness and a descriptor per episode), got {type(env).__name__}, which lacks "
        f"{missing}"
    )


def fitness_unit(env: object) -> str:
    """The unit of the env's fitness (the contract's optional `fitness_unit`, e.g. "m"), or
    "" where it names none."""
    return getattr(env, "fitness_unit", None) or ""


def worker_settings(env: object, num_envs: int, workers: int) -> dict:
    """The settings of one of `workers` copies of `env` with `num_envs` envs each, in other
    processes: the env's own `worker_settings`, or its `settings` with that N and no seed."""
    own = getattr(env, "worker_settings", None)
    if own is not None:
        return own(num_envs, workers)
    return {**env.settings, "num_envs": num_envs, "seed": None}


def up_key(env: object) -> str | None:
    """Where the env reports its torso's up axis (the contract's optional key), or None."""
    key = getattr(env, "up_key", None)
    spec = getattr(env, "observation_spec", None)
    return key if key is not None and spec is not None and key in spec else None


def observation_dim(env: EnvBase) -> int:
    """O, from the env's `observation_spec["observation"]`."""
    return env.observation_spec["observation"].shape[-1]


def action_dim(env: EnvBase) -> int:
    """A, from the env's `action_spec`."""
    return env.action_spec.shape[-1]


def descriptor_dim(env: TaskEnv) -> int:
    """D, from the spec of the env's descriptor."""
    return env.observation_spec[env.descriptor_key].shape[-1]


def descriptor_bounds(env: TaskEnv) -> tuple[torch.Tensor, torch.Tensor]:
    """`[D]` float32 lower and upper bounds of the descriptor space, from its `Bounded` spec.

    Raises:
        TypeError: the descriptor's spec is not `Bounded`.
    """
    spec = env.observation_spec[env.descriptor_key]
    if not isinstance(spec, Bounded):
        raise TypeError(
            f"the descriptor {env.descriptor_key!r} must have a Bounded spec (its bounds are "
            f"the archive's), got {type(spec).__name__}"
        )
    low, high = spec.space.low, spec.space.high
    return low.reshape(-1, low.shape[-1])[0].float().cpu(), high.reshape(-1, high.shape[-1])[
        0
    ].float().cpu()
