"""Whole-episode evaluation of a population of flat-parameter policies."""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import NamedTuple

import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import EnvBase

from hexrl.envs import EPISODE_STEPS, HexapodEnv
from hexrl.envs.task import clock
from hexrl.policies import MLP


class Evaluation(NamedTuple):
    """One episode per policy.

    Attributes:
        fitness: `[P]` float32 metres walked along x (up to the divergence, if any).
        descriptor: `[P, 6]` float32 per-leg contact fractions of the episode.
        diverged: `[P]` bool, the physics diverged and ended the episode early.
    """

    fitness: torch.Tensor
    descriptor: torch.Tensor
    diverged: torch.Tensor


def evaluate(
    env: EnvBase,
    mlp: MLP,
    params: torch.Tensor,
    *,
    max_steps: int = EPISODE_STEPS,
    fitness_key: str = "distance",
    descriptor_key: str = "descriptor",
) -> Evaluation:
    """Runs one episode of each of P policies and returns their fitness and descriptors.

    Open-loop hexapod policies without reset noise see the same clock every episode, so their
    actions are computed up front and the whole episode runs in one physics call
    (`run_open_loop`). Otherwise the env's N envs step P policies at a time through
    `env.rollout`; a last, partial batch is padded with copies of its final policy, whose
    results are dropped. That path takes any TorchRL env of batch `[N]` that reads
    `"action"`, writes `"observation"`, and reports the episode's fitness `[N, 1]` and
    descriptor `[N, D]` under the given keys where `"done"` is set.

    Args:
        env: the env whose controller and reset noise the episodes use.
        mlp: the policies' architecture.
        params: `[P, n]` float32 parameters.
        max_steps: the episode length (an episode also ends at its first `done`).
        fitness_key: where the env reports the episode's fitness.
        descriptor_key: where it reports the episode's descriptor.

    Returns:
        The P episodes' results, on the CPU wherever the env runs. Callers charge `max_steps`
        frames per episode, as the paper counts, whether it ended early or not.
    """
    params = params.to(env.device)
    if _is_fixed_open_loop(env):
        t = clock(torch.arange(EPISODE_STEPS, device=env.device))  # [T, 1]
        return _run_open_loop(env, mlp(params, t.expand(len(params), *t.shape)))  # [P, T, 18]
    n = env.batch_size[0]
    keys = (max_steps, fitness_key, descriptor_key)
    results = [
        _rollout_population(env, mlp, params[lo : lo + n], keys) for lo in range(0, len(params), n)
    ]
    return Evaluation(*(torch.cat(parts) for parts in zip(*results, strict=True)))


def evaluate_policy(
    env: EnvBase,
    policy: Callable[[torch.Tensor], torch.Tensor],
    *,
    fitness_key: str = "distance",
    max_steps: int = EPISODE_STEPS,
) -> Evaluation:
    """Runs one episode in each of the env's N envs with one policy, through `env.rollout`.

    Open loop without reset noise, the N hexapod episodes are the same one: it runs once,
    through the fast path (bitwise equal to stepping), and is repeated N times. Any other
    TorchRL env of batch `[N]` that reports `fitness_key` at its `done` works too; where it
    reports no `"descriptor"`, the descriptors are `[N, 0]`.

    Args:
        env: the env; its seed and reset noise decide the N starting states.
        policy: maps observations `[N, O]` to actions `[N, A]`, e.g. `Algorithm.policy()`;
            a module runs on a copy moved to the env's device.
        fitness_key: where the env reports the episode's score.
        max_steps: the longest episode.

    Returns:
        The N episodes' results, on the CPU.
    """
    n = env.batch_size[0]
    if isinstance(policy, torch.nn.Module) and env.device != torch.device("cpu"):
        policy = copy.deepcopy(policy).to(env.device)
    if _is_fixed_open_loop(env):
        with torch.no_grad():
            action = policy(clock(torch.arange(EPISODE_STEPS, device=env.device)))  # [T, 18]
        one = _run_open_loop(env, action[None])
        return Evaluation(*(x.expand(n, *x.shape[1:]) for x in one))
    return _rollout(env, policy, n, (max_steps, fitness_key, "descriptor"))


def _is_fixed_open_loop(env: EnvBase) -> bool:
    return (
        isinstance(env, HexapodEnv)
        and env.controller == "open_loop"
        and env.task.reset_noise_scale == 0
    )


def _run_open_loop(env: HexapodEnv, action: torch.Tensor) -> Evaluation:
    out = env.run_open_loop(action).cpu()
    return Evaluation(out["distance"], out["descriptor"], out["diverged"])


def _rollout(
    env: EnvBase,
    act: Callable[[torch.Tensor], torch.Tensor],
    p: int,
    keys: tuple[int, str, str] = (EPISODE_STEPS, "distance", "descriptor"),
) -> Evaluation:
    """Steps the env's N envs through one episode and keeps the first p results."""
    max_steps, fitness_key, descriptor_key = keys
    module = TensorDictModule(act, in_keys=["observation"], out_keys=["action"])
    with torch.no_grad():
        td = env.rollout(max_steps, module, break_when_any_done=False)["next"].cpu()
    # An env that ended early (diverged) restarts and keeps going: its episode is the one up
    # to its first done, or the whole rollout if it never ended.
    done = td["done"][:p, :, 0]  # [p, T]
    last = torch.where(done.any(1), done.to(torch.int64).argmax(1), done.shape[1] - 1)
    rows = torch.arange(p)
    diverged = td.get("diverged", None)
    descriptor = td.get(descriptor_key, None)
    return Evaluation(
        td[fitness_key][rows, last, 0],
        descriptor[rows, last] if descriptor is not None else torch.zeros(p, 0),
        diverged[rows, last, 0] if diverged is not None else torch.zeros(p, dtype=torch.bool),
    )


def _rollout_population(
    env: EnvBase, mlp: MLP, params: torch.Tensor, keys: tuple[int, str, str]
) -> Evaluation:
    n, p = env.batch_size[0], len(params)
    if p < n:
        params = torch.cat([params, params[-1:].expand(n - p, -1)])

    def act(observation: torch.Tensor) -> torch.Tensor:  # [N, O] -> [N, 18]
        return mlp(params, observation[:, None, :])[:, 0]

    return _rollout(env, act, p, keys)
