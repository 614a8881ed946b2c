"""Whole-episode evaluation of policies on a task env (`hexrl.envs.contract`).

A population of P flat-parameter policies `[P, n]` is evaluated one episode each, by the
fastest path the env offers:

- the env's fast path, where every episode sees the same observations (`fixed_observations`:
  an open-loop controller without reset noise): the actions are computed up front and the
  episodes run in one physics call (`run_fixed`);
- otherwise a collector over the env's N slots with a `PopulationPolicy` (slot i acts with
  row i), N policies per collected batch of N x T frames; a last, partial batch is padded
  with copies of its final policy, whose results are dropped. "auto" (the default) takes
  `EpisodeCollector`, a loop over the env's direct step (one per lane of the env, each in a
  thread of its own, where it offers lanes), where the env offers one on the CPU, and
  TorchRL's `Collector` elsewhere; the two give bitwise the same episodes.
  `MultiSyncCollector` splits the slots over worker processes instead, and `rollout` steps
  them with `env.rollout`.
"""

from __future__ import annotations

import copy
import functools
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.data import Unbounded
from torchrl.envs import EnvBase, Transform

from hexrl._checks import at_least, check_choice
from hexrl.algorithms._collector_state import collector_state, load_collector_state
from hexrl.algorithms._episode_collector import EpisodeCollector
from hexrl.envs.contract import has_direct_step, is_task_env, require_task_env, worker_settings
from hexrl.policies import MLP, PopulationPolicy


class SlotIndex(Transform):
    """Writes `"slot"` `[n]` int64, `offset + arange(n)`, at every reset and step: which rows of
    a population a worker process's envs act with (a `PopulationPolicy` reads it).

    Written by hand: TorchRL has no transform for a constant per-env entry (its
    `TensorDictPrimer` fills one value for every env).
    """

    def __init__(self, offset: int, num_envs: int) -> None:
        super().__init__(in_keys=[], out_keys=["slot"])
        self.register_buffer("slot", torch.arange(offset, offset + num_envs))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase):
        return tensordict_reset.set("slot", self.slot.clone())

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase):
        return next_tensordict.set("slot", self.slot.clone())

    def transform_observation_spec(self, observation_spec):
        observation_spec["slot"] = Unbounded(
            shape=self.slot.shape, dtype=torch.int64, device=observation_spec.device
        )
        return observation_spec


class Evaluation(NamedTuple):
    """One episode per policy.

    Attributes:
        fitness: `[P]` float32, the env's fitness (the robots': metres walked along x, up to
            the divergence, if any).
        descriptor: `[P, D]` float32 descriptors of the episodes.
        diverged: `[P]` bool, the physics diverged and ended the episode early.
    """

    fitness: torch.Tensor
    descriptor: torch.Tensor
    diverged: torch.Tensor


COLLECTORS = ("auto", "task", "Collector", "MultiSyncCollector", "rollout")
"""How `Evaluator` steps populations the fast path cannot run: "task" (`EpisodeCollector`, a
loop over the env's direct step), TorchRL's `Collector` in this process, TorchRL's
`MultiSyncCollector` over worker processes, the env's `rollout`, or "auto": "task" where the
env offers the direct step on the CPU, else "Collector"."""


@dataclass
class CollectorOptions:
    """How an evolutionary algorithm's populations are collected (the fields of its config
    that `Evaluator` takes)."""

    collector: str = "auto"
    """"auto" (the default): "task" where the env offers the task contract's direct step on
    the CPU (hexrl's robots), else "Collector"; "task" (`EpisodeCollector`: a loop over the
    env's direct step, one thread per physics thread on the "mujoco" backend, the same
    episodes as "Collector" in less time), "Collector" (TorchRL's,
    in this process), "MultiSyncCollector" (TorchRL's, the env's N slots split over
    `collector_workers` processes) or "rollout" (`env.rollout`, the path before collectors).
    Where the env has a fast path (the open loop without reset noise) it is used instead."""
    collector_workers: int = 2
    """Worker processes of "MultiSyncCollector"; they divide the env's N."""
    samples: int = 1
    """Episodes per policy (Uncertain Quality-Diversity's sampling): each policy is evaluated
    from `samples` starts of the env's reset noise, and its fitness and descriptor are the
    medians of its samples (`hexrl.algorithms.sampling`); every sample's frames are charged.
    1 (the paper's): one episode each."""

    def __post_init__(self) -> None:
        check_choice("collector", self.collector, COLLECTORS)
        at_least("collector_workers", self.collector_workers, 1, integer=True)
        at_least("samples", self.samples, 1, integer=True)
        checks = getattr(super(), "__post_init__", None)
        if checks is not None:  # the next options in a config's bases (`NetOptions`)
            checks()

    def check_num_envs(self, num_envs: int, label: str = "the env's N") -> None:
        """Raises ValueError unless "MultiSyncCollector"'s workers divide the env's N (`label`
        names it in the message)."""
        if self.collector == "MultiSyncCollector" and num_envs % self.collector_workers:
            raise ValueError(
                f"collector_workers ({self.collector_workers}) must divide {label} "
                f"({num_envs}) for MultiSyncCollector"
            )

    def evaluator_options(self) -> dict[str, Any]:
        return {"collector": self.collector, "workers": self.collector_workers}


class Evaluator:
    """Evaluates populations of one `MLP` family on a task env, one episode per policy.

    Keeps its collector (built on first use) between calls. Callers charge
    `env.frames_per_episode` frames per episode, whether it ended early or not (hexrl's
    choice; the paper compares rewards "for a fixed amount of simulation frames").

    With "Collector" and "rollout" the env's own N slots step the episodes, and each slot draws
    its reset noise once per batch: the two give bitwise the same results. With
    "MultiSyncCollector" each of W worker processes builds the env's twin with N / W envs
    (`type(env)(**env.settings)`, one physics thread per core and worker); the workers are
    reseeded before each batch from `seed` and the batch's number, so their results are
    reproducible and resume exactly, but their reset noise is not the N slots' own (the same
    without reset noise).

    Args:
        env: a task env of batch `[N]`; its controller, seed and reset noise decide the episodes.
        mlp: the policies' architecture.
        collector: one of `COLLECTORS`.
        workers: W, "MultiSyncCollector"'s worker processes (`collector_workers` in configs);
            W divides N.
        seed: "MultiSyncCollector"'s base seed (`set_seed` changes it).

    Examples:
        >>> from hexrl.envs import LocomotionEnv
        >>> env = LocomotionEnv(controller="closed_loop", num_envs=4, num_threads=1, seed=0)
        >>> mlp = MLP(18, 18, [2])
        >>> result = Evaluator(env, mlp)(torch.zeros(6, mlp.num_params))  # 2 batches of 4
        >>> result.fitness.shape, result.descriptor.shape
        (torch.Size([6]), torch.Size([6, 6]))
    """

    def __init__(
        self,
        env: EnvBase,
        mlp: MLP,
        *,
        collector: str = "auto",
        workers: int = 2,
        seed: int = 0,
    ) -> None:
        self.env = require_task_env(env, "Evaluator")
        n = env.batch_size[0]
        CollectorOptions(collector, workers).check_num_envs(n)  # checks them
        on_cpu = env.device is None or env.device.type == "cpu"
        if collector == "auto":
            collector = "task" if has_direct_step(env) and on_cpu else "Collector"
        if collector == "task" and not (has_direct_step(env) and on_cpu):
            raise ValueError(
                f"collector 'task' steps the task contract's direct step on the CPU; "
                f"{type(env).__name__} on {env.device} offers none: use 'Collector'"
            )
        if collector == "MultiSyncCollector":
            if env.device is not None and env.device.type != "cpu":
                raise ValueError(
                    f"MultiSyncCollector runs its worker processes' envs on the CPU; this env "
                    f"is on {env.device} (one process with the GPU backend needs no workers)"
                )
            if not hasattr(env, "settings"):
                raise ValueError(
                    f"MultiSyncCollector builds the env in worker processes from its `settings` "
                    f"(a LocomotionEnv's constructor arguments); {type(env).__name__} has none"
                )
        self.mlp = mlp
        self.collector_name, self.workers = collector, workers
        self.population = PopulationPolicy(mlp, n).to(env.device)
        self._policy = TensorDictModule(self.population, ["observation"], ["action"])
        self._seed, self._batch = seed, 0
        self._collector = None
        self._batches = None

    def set_seed(self, seed: int) -> None:
        """The base seed of "MultiSyncCollector"'s workers; counts batches from 0 again."""
        self._seed, self._batch = seed, 0

    def __call__(self, params: torch.Tensor) -> Evaluation:
        """One episode of each of `[P, n]` float32 policies; results on the CPU."""
        params = params.to(self.env.device)
        observations = self.env.fixed_observations()  # [T, O] or None
        if observations is not None:
            distinct, index = distinct_rows(observations)  # [U, O], [T]
            actions = self.mlp(params, distinct.expand(len(params), *distinct.shape))
            return _fast_path(self.env, actions[:, index])  # [P, T, A] actions
        n = self.env.batch_size[0]
        parts = [self._collect(params[lo : lo + n]) for lo in range(0, len(params), n)]
        return Evaluation(*(torch.cat(part) for part in zip(*parts, strict=True)))

    def _collect(self, params: torch.Tensor) -> Evaluation:
        self.population.set_population(params)
        with torch.no_grad():
            if self.collector_name == "rollout":
                data = self.env.rollout(
                    self.env.episode_steps, self._policy, break_when_any_done=False
                )
                return _episode_results(self.env, data["next"], len(params))
            if self._collector is None:
                self._make_collector()
            if self.collector_name == "task":
                fitness, descriptor, diverged = next(self._batches)
                p = len(params)
                return Evaluation(fitness[:p], descriptor[:p], diverged[:p])
            if self.collector_name == "MultiSyncCollector":
                self._collector.update_policy_weights_()
                self._collector.set_seed(self._seed + self._batch * self.workers)
                self._batch += 1
                data = next(self._batches)["next"]  # [N, T]: the workers' slots in order
                return _episode_results(self.env, data, len(params))
            data = next(self._batches)["next"]
            # A batch is one episode per slot: the collector resets the slots whose episode
            # ended at its last step, and those that ended earlier (a divergence) restarted
            # and are mid-episode, so they start afresh here. Each slot thus draws its reset
            # noise once per batch, as `env.rollout` from a reset would.
            stale = ~data["done"][:, -1, 0]
            if stale.any():
                self._collector.reset(index=stale.to(self.env.device))
        return _episode_results(self.env, data, len(params))

    def _make_collector(self) -> None:
        from torchrl.collectors import Collector, MultiSyncCollector  # on use: a second

        env, n = self.env, self.env.batch_size[0]
        if self.collector_name == "task":
            self._collector = EpisodeCollector(env, self.population)
            self._batches = iter(self._collector)
            return
        kwargs = {
            "frames_per_batch": n * env.episode_steps,
            "total_frames": -1,
            "auto_register_policy_transforms": False,
            "trust_policy": True,
        }
        with warnings.catch_warnings():
            # "The env may hold policy transforms": it holds none.
            warnings.simplefilter("ignore", FutureWarning)
            if self.collector_name == "Collector":
                self._collector = Collector(env, self._policy, **kwargs)
            else:
                per_worker = n // self.workers
                settings = worker_settings(env, per_worker, self.workers)
                makers = [
                    functools.partial(_worker_env, type(env), settings, w * per_worker)
                    for w in range(self.workers)
                ]
                policy = TensorDictModule(self.population, ["observation", "slot"], ["action"])
                self._collector = MultiSyncCollector(
                    makers, policy, reset_at_each_iter=True, cat_results=0, **kwargs
                )
        self._batches = iter(self._collector)

    def state_dict(self) -> dict | None:
        """What the next batch continues from: the collector's carrier and counters
        ("Collector"; None before it is built or with "rollout"), or the workers' base seed and
        batch count ("MultiSyncCollector")."""
        if self.collector_name == "MultiSyncCollector":
            return {"seed": self._seed, "batch": self._batch}
        if self._collector is None:
            return None
        if self.collector_name == "task":
            return self._collector.state_dict()
        return collector_state(self._collector)

    def load_state_dict(self, state: dict | None, env_state: dict) -> None:
        """Restores `state_dict()`'s result, and then the env's state (building the collector
        resets the env; `env_state` puts it back where the checkpoint left it)."""
        self.close()
        if self.collector_name == "MultiSyncCollector":
            if state is not None and "batch" in state:  # else a run saved by another collector
                self._seed, self._batch = state["seed"], state["batch"]
            return
        if state is None:
            return
        self._make_collector()
        self.env.set_state(env_state)
        if self.collector_name == "task":
            self._collector.load_state_dict(state)
        elif state.get("by") == "EpisodeCollector":
            # Its state holds the observations alone; TorchRL's carrier wants more.
            raise ValueError(
                "the state was collected by EpisodeCollector (collector: task or auto); load "
                "it with collector: auto"
            )
        else:
            load_collector_state(self._collector, state)

    def close(self) -> None:
        """Shuts the collector (and its worker processes) down; the env stays open."""
        if self._collector is not None:
            if self.collector_name == "MultiSyncCollector":
                self._collector.shutdown()
            else:
                self._collector.shutdown(close_env=False)
            self._collector = self._batches = None


def _worker_env(cls: type, settings: dict[str, Any], offset: int) -> EnvBase:
    """A worker process's env: `cls(**settings)` writing its population rows as `"slot"`."""
    from torchrl.envs import TransformedEnv

    env = cls(**settings)
    return TransformedEnv(env, SlotIndex(offset, env.batch_size[0]))


def evaluate(env: EnvBase, mlp: MLP, params: torch.Tensor) -> Evaluation:
    """One episode of each of `[P, n]` policies through a one-off `Evaluator`."""
    evaluator = Evaluator(env, mlp)
    try:
        return evaluator(params)
    finally:
        evaluator.close()


def evaluate_policy(
    env: EnvBase,
    policy: Callable[[torch.Tensor], torch.Tensor],
    *,
    fitness_key: str | None = None,
    max_steps: int | None = None,
) -> Evaluation:
    """Runs one episode in each of the env's N envs with one policy, through `env.rollout`.

    On a task env's fast path (every episode sees the same observations) the N episodes are
    the same one: it runs once, bitwise equal to stepping, and is repeated N times. Any other
    TorchRL env of batch `[N]` that reports `fitness_key` at its `done` works too; where it
    reports no descriptor, the descriptors are `[N, 0]`.

    Args:
        env: the env; its seed and reset noise decide the N starting states.
        policy: maps observations `[N, O]` to actions `[N, A]`, e.g. `Algorithm.policy()`;
            a module runs on a copy moved to the env's device.
        fitness_key: where the env reports the episode's score; default the task env's.
        max_steps: the longest episode; default the task env's `episode_steps`.

    Returns:
        The N episodes' results, on the CPU.
    """
    n = env.batch_size[0] if env.batch_size else 1  # an unbatched env is one episode
    if isinstance(policy, torch.nn.Module) and env.device != torch.device("cpu"):
        policy = copy.deepcopy(policy).to(env.device)
    task = is_task_env(env)
    if not task and (fitness_key is None or max_steps is None):
        raise ValueError(
            f"{type(env).__name__} does not implement the task contract: pass fitness_key and "
            "max_steps"
        )
    fitness_key = fitness_key or env.fitness_key
    max_steps = max_steps or env.episode_steps
    observations = env.fixed_observations() if task else None
    if observations is not None:
        with torch.no_grad():
            one = _fast_path(env, policy(observations)[None])  # [1, T, A] actions
        return Evaluation(*(x.expand(n, *x.shape[1:]) for x in one))
    module = TensorDictModule(policy, in_keys=["observation"], out_keys=["action"])
    with torch.no_grad():
        data = env.rollout(max_steps, module, break_when_any_done=False)["next"]
    if not env.batch_size:
        data = data.unsqueeze(0)  # [T] to [1, T]
    descriptor_key = env.descriptor_key if task else "descriptor"
    return _episode_results(env, data, n, fitness_key, descriptor_key)


def distinct_rows(rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The distinct rows of `[T, O]` observations (equal as bits, so 0.0 and -0.0 stay
    apart), `[U, O]`, and where each of the T rows is among them, `[T]` int64.

    An MLP computes each (policy, observation) pair alone, so its actions for the U distinct
    rows, indexed by the T positions, are bitwise its actions for the T rows. The hexapod's
    open-loop clock repeats every 200 steps (15 ms steps in a 1 s period: 200 distinct times
    in a 333-step episode), so a population's forward pass shrinks by 40%.
    """
    bits = rows.contiguous().view(_SAME_WIDTH_INT[rows.dtype])
    distinct, index = torch.unique(bits, dim=0, return_inverse=True)
    return distinct.view(rows.dtype), index


_SAME_WIDTH_INT = {
    torch.float16: torch.int16,
    torch.bfloat16: torch.int16,
    torch.float32: torch.int32,
    torch.float64: torch.int64,
}


def _fast_path(env, action: torch.Tensor) -> Evaluation:
    out = env.run_fixed(action).cpu()
    return Evaluation(out[env.fitness_key], out[env.descriptor_key], out["diverged"])


def _episode_results(
    env,
    data: TensorDictBase,
    p: int,
    fitness_key: str | None = None,
    descriptor_key: str | None = None,
) -> Evaluation:
    """The first p slots' episodes from `[N, T]` steps (`"next"` entries): an env that ended
    early (diverged) restarts and keeps going, so its episode is the one up to its first done,
    or the whole rollout if it never ended."""
    data = data.cpu()
    fitness_key = fitness_key or env.fitness_key
    descriptor_key = descriptor_key or env.descriptor_key
    done = data["done"][:p, :, 0]  # [p, T]
    last = torch.where(done.any(1), done.to(torch.int64).argmax(1), done.shape[1] - 1)
    rows = torch.arange(p)
    diverged = data.get("diverged", None)
    descriptor = data.get(descriptor_key, None)
    return Evaluation(
        data[fitness_key][rows, last, 0],
        descriptor[rows, last] if descriptor is not None else torch.zeros(p, 0),
        diverged[rows, last, 0] if diverged is not None else torch.zeros(p, dtype=torch.bool),
    )
