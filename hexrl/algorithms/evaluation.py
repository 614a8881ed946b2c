"""Whole-episode evaluation of policies on a task env (`hexrl.envs.contract`).

A population of P flat-parameter policies `[P, n]` is evaluated one episode each, by the
fastest path the env offers:

- the env's fast path, where every episode sees the same observations (`fixed_observations`:
  an open-loop controller without reset noise): the actions are computed up front and the
  episodes run in one physics call (`run_fixed`);
- otherwise a TorchRL `Collector` over the env's N slots with a `PopulationPolicy` (slot i acts
  with row i), N policies per collected batch of N x T frames; a last, partial batch is padded
  with copies of its final policy, whose results are dropped.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Callable
from typing import NamedTuple

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.envs import EnvBase

from hexrl.algorithms._collector_state import collector_state, load_collector_state
from hexrl.envs.contract import is_task_env, require_task_env
from hexrl.policies import MLP, PopulationPolicy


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


class Evaluator:
    """Evaluates populations of one `MLP` family on a task env, one episode per policy.

    Keeps its collector (built on first use) between calls. Callers charge
    `env.frames_per_episode` frames per episode, as the paper counts, whether it ended early
    or not.

    Args:
        env: a task env of batch `[N]`; its controller, seed and reset noise decide the episodes.
        mlp: the policies' architecture.

    Examples:
        >>> from hexrl.envs import LocomotionEnv
        >>> env = LocomotionEnv(controller="closed_loop", num_envs=4, num_threads=1, seed=0)
        >>> mlp = MLP(18, 18, [2])
        >>> result = Evaluator(env, mlp)(torch.zeros(6, mlp.num_params))  # 2 batches of 4
        >>> result.fitness.shape, result.descriptor.shape
        (torch.Size([6]), torch.Size([6, 6]))
    """

    def __init__(self, env: EnvBase, mlp: MLP) -> None:
        self.env = require_task_env(env, "Evaluator")
        self.mlp = mlp
        self.population = PopulationPolicy(mlp, env.batch_size[0]).to(env.device)
        self._collector = None
        self._batches = None

    def __call__(self, params: torch.Tensor) -> Evaluation:
        """One episode of each of `[P, n]` float32 policies; results on the CPU."""
        params = params.to(self.env.device)
        observations = self.env.fixed_observations()  # [T, O] or None
        if observations is not None:
            actions = self.mlp(params, observations.expand(len(params), *observations.shape))
            return _fast_path(self.env, actions)  # [P, T, A] actions
        n = self.env.batch_size[0]
        parts = [self._collect(params[lo : lo + n]) for lo in range(0, len(params), n)]
        return Evaluation(*(torch.cat(part) for part in zip(*parts, strict=True)))

    def _collect(self, params: torch.Tensor) -> Evaluation:
        self.population.set_population(params)
        if self._collector is None:
            self._make_collector()
        with torch.no_grad():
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
        from torchrl.collectors import Collector  # imported on use: it costs a second

        env = self.env
        with warnings.catch_warnings():
            # "The env may hold policy transforms": it holds none.
            warnings.simplefilter("ignore", FutureWarning)
            self._collector = Collector(
                env,
                TensorDictModule(self.population, in_keys=["observation"], out_keys=["action"]),
                frames_per_batch=env.batch_size[0] * env.episode_steps,
                total_frames=-1,
                auto_register_policy_transforms=False,
                trust_policy=True,
            )
        self._batches = iter(self._collector)

    def state_dict(self) -> dict | None:
        """The collector's carrier and counters (None before it is built): with the env's
        state, what the next batch continues from."""
        return None if self._collector is None else collector_state(self._collector)

    def load_state_dict(self, state: dict | None, env_state: dict) -> None:
        """Restores `state_dict()`'s result, and then the env's state (building the collector
        resets the env; `env_state` puts it back where the checkpoint left it)."""
        self.close()
        if state is None:
            return
        self._make_collector()
        self.env.set_state(env_state)
        load_collector_state(self._collector, state)

    def close(self) -> None:
        """Shuts the collector down (the env stays open)."""
        if self._collector is not None:
            self._collector.shutdown(close_env=False)
            self._collector = self._batches = None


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
    n = env.batch_size[0]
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
    descriptor_key = env.descriptor_key if task else "descriptor"
    return _episode_results(env, data, n, fitness_key, descriptor_key)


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
