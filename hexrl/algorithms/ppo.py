"""PPO as the lab's code ran it (ppo_cpp, a C++ port of Stable-Baselines' PPO2), from TorchRL's
pieces; the paper's text says only that the Python PPO "is ported to C++".

One `step()` is one PPO iteration: TorchRL's `Collector` gathers `frames_per_batch` frames
from the env (on a task env with a direct step `TaskCollector`, on a Gymnasium env
`GymCollector`: the same batches from a loop over the env's tensors or arrays), `GAE`
computes advantages once, and `ClipPPOLoss` is minimised for `num_epochs` passes over
`num_minibatches` minibatches drawn without replacement from a `ReplayBuffer`, with Adam and
a global gradient-norm clip (hexapod-facts §4). For speed, the envs can start out of phase
(`staggered_starts`) and the update can be compiled (`compile`).

The actor's mean network is an `hexrl.policies.MLPPolicy` with a linear head (trained in its
matrix-product mode), so `policy()` is that same module, frozen and exact, behind the frozen
observation normalisation: it replays, exports and renders like an archive elite.

The parts (networks, loss, update, buffer, collector) are built in
`hexrl.algorithms._ppo_parts`; this module holds `PPOConfig`, the algorithm that runs them and
the upgrade of older checkpoints.
"""

from __future__ import annotations

import copy
import math
import re
import time
import warnings
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.envs import EnvBase

from hexrl import portable
from hexrl._checks import at_least, check_choice
from hexrl.algorithms._ppo_parts import LOGGED, build_parts, init_weights
from hexrl.algorithms.base import Algorithm, NetOptions
from hexrl.envs.contract import is_task_env
from hexrl.envs.normalization import NormalizeObservation
from hexrl.policies import NormalizedPolicy

_LOSS_KEYS = (
    "observation",
    "action",
    "action_log_prob",
    "advantage",
    "value_target",
    "state_value",
)
"""What a minibatch needs: `ClipPPOLoss` with precomputed advantages and value clipping."""

COLLECTORS = ("auto", "Collector", "task", "gymnasium")
"""`PPOConfig.collector`'s choices."""


@dataclass
class PPOConfig(NetOptions):
    """`PPO`'s parameters; the defaults are PPO2's, the configs carry the paper's selection."""

    frames_per_batch: int = 32768
    """Frames collected per iteration (the paper's Table 1: 32 Ki); a multiple of the env's N and
    of `num_minibatches`."""
    num_minibatches: int = 32
    """Minibatches per epoch (paper: 32)."""
    num_epochs: int = 10
    """Passes over each batch (paper: 10)."""
    learning_rate: float = 3e-4
    """Adam's step size, constant (as the lab's code; the paper's text states no schedule)."""
    clip_epsilon: float = 0.2
    """The clip range of the probability ratio, and of the value change."""
    value_coeff: float = 0.5
    """PPO2's `vf_coef`: the loss adds `value_coeff * ½(V - target)²`."""
    entropy_coeff: float = 0.0
    """The weight of the entropy bonus (0: none)."""
    gamma: float = 0.99
    """The discount."""
    lmbda: float = 0.95
    """GAE's λ."""
    max_grad_norm: float = 0.5
    """The global gradient-norm clip."""
    adam_eps: float = 1e-5
    """Adam's ε (PPO2: 1e-5)."""
    log_std_init: float = 0.0
    """The initial log-std of every action."""
    bootstrap_truncated: bool = False
    """False (the lab's code): an episode's time limit is treated as terminal, no value is
    bootstrapped there. True: truncation bootstraps, which is correct for a time limit that
    the observation does not show."""
    normalize_observations: bool = True
    """Running normalisation of observations, clipped to ±10 (frozen in `policy()`)."""
    normalize_rewards: bool = True
    """Rewards divided by the running deviation of the discounted return, clipped to ±10."""
    staggered_starts: bool = False
    """Cut env i's first episode short, after `T - floor(i T / N)` of its T steps, so that the
    N envs' episodes run out of phase and a batch of fewer than T steps per env still sees
    every step of the episode (`hexrl.envs.StaggeredStarts`; a task env only). Not the lab's
    code's: its committed run used one env (the paper's text: "several actors"). The
    shortened first episodes are trained on and charged, but not counted in `train/`
    metrics."""
    compile: bool = False
    """Compile each minibatch's update with `torch.compile`: one graph of `ClipPPOLoss`, its
    gradients (`torch.func.grad`) and the gradient-norm clip, then Adam's fused step
    (`hexrl.algorithms._compile`; needs a C++ compiler, and the first iteration spends seconds
    compiling). The same update, in other kernels: runs are reproducible and resume bitwise,
    but are not bitwise those of `compile: false`."""

    collector: str = "auto"
    """How batches are collected: "Collector" (TorchRL's `Collector`), "task"
    (`TaskCollector`: a task env stepped in one loop over its direct step), "gymnasium"
    (`GymCollector`: a Gymnasium env stepped in one loop over its arrays), or "auto": "task"
    or "gymnasium" where the env is one that loop can step (a task env with the contract's
    direct step, such as a `LocomotionEnv`, or `hexrl.make_env("gym:...")`, on the CPU),
    "Collector" otherwise. The loops give the
    `Collector`'s batches bitwise, in less time."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choice("collector", self.collector, COLLECTORS)
        for name in ("frames_per_batch", "num_minibatches", "num_epochs"):
            at_least(name, getattr(self, name), 1, integer=True)
        for name in ("learning_rate", "clip_epsilon", "max_grad_norm", "adam_eps"):
            at_least(name, getattr(self, name), 0, strict=True)
        for name in ("value_coeff", "entropy_coeff"):
            at_least(name, getattr(self, name), 0)
        for name in ("gamma", "lmbda"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 <= value <= 1):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        if self.frames_per_batch % self.num_minibatches:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be divisible by "
                f"num_minibatches ({self.num_minibatches})"
            )

    def check_env(self, *, task_env: bool) -> None:
        """Raises ValueError if `staggered_starts` is set for an env that is not a task env."""
        if self.staggered_starts and not task_env:
            raise ValueError(
                "staggered_starts needs a task env (episodes of a fixed length); "
                "set staggered_starts=false"
            )

    def check_num_envs(self, num_envs: int, label: str = "the env's N") -> None:
        """Raises ValueError unless `frames_per_batch` is a multiple of the env's N (`label`
        names it in the message)."""
        if self.frames_per_batch % num_envs:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of {label} "
                f"({num_envs})"
            )


class PPO(Algorithm):
    """Proximal Policy Optimization with the paper's PPO2 settings.

    Separate actor and critic MLPs with the same hidden widths (tanh); a Gaussian policy with a
    state-independent log-std (starting at `log_std_init`), whose unbounded samples the env
    clips; value clipping with the policy's clip range; advantages normalised per minibatch;
    constant learning rate and clip range. Observations and rewards are normalised with running
    statistics (`NormalizeObservation`, `ScaleReward`), which `policy()` freezes.

    Args:
        env: a TorchRL env with a continuous action spec and an `"observation"` vector, batch
            `[N]` or `[]` (a task env such as a `LocomotionEnv` of any robot, or a Gymnasium env
            through `hexrl.make_env`); it must clip actions to its range itself, as the task
            envs do.
        seed: seeds the initial weights; `set_seed` (which the trainer calls) re-draws them.
        **params: the fields of `PPOConfig`.

    Examples:
        >>> from hexrl.envs import LocomotionEnv
        >>> env = LocomotionEnv(controller="closed_loop", num_envs=4, num_threads=1)
        >>> ppo = PPO(env, hidden=[4, 5], frames_per_batch=64, num_minibatches=2, num_epochs=1)
        >>> metrics = ppo.step()
        >>> ppo.frames, "ppo/policy_loss" in metrics
        (64, True)
    """

    Config = PPOConfig
    needs_task_env = False

    def __init__(self, env: EnvBase, *, seed: int | None = None, **params: Any) -> None:
        self.config = c = self.configure(params)
        c.check_num_envs(env.batch_size.numel())
        self.env = env
        self.frames = 0
        self.iterations = 0
        self.hidden = list(c.hidden)
        self.frames_per_batch = c.frames_per_batch
        self.num_minibatches, self.num_epochs = c.num_minibatches, c.num_epochs
        self.learning_rate, self.max_grad_norm = float(c.learning_rate), float(c.max_grad_norm)
        self.log_std_init = float(c.log_std_init)
        self.fitness_name = env.fitness_key if is_task_env(env) else None
        """The task env's fitness (its episodes' metrics: `train/<fitness_name>_mean`); None
        off the task contract (then `train/return_mean`)."""
        self._device = env.device if env.device is not None else torch.device("cpu")
        self.parts = p = build_parts(env, c)
        """Everything PPO is built from (`hexrl.algorithms._ppo_parts`); the attributes below
        are its entries."""
        self.train_env, self.stagger, self.collector = p.train_env, p.stagger, p.collector
        self.mean, self.value, self.scale = p.mean, p.value, p.scale
        self.actor, self.critic, self.loss, self.gae = p.actor, p.critic, p.loss, p.gae
        self.optimizer, self.buffer, self._update = p.optimizer, p.buffer, p.update
        self._batches = iter(self.collector)
        self._fresh_episodes = False
        init_weights(p, self.log_std_init, seed)

    def set_seed(self, seed: int) -> None:
        init_weights(self.parts, self.log_std_init, seed)
        self.env.set_seed(seed)
        if self.stagger is not None:
            self.stagger.restart()
        self.collector.reset()

    def step(self) -> dict[str, float]:
        # Torch runs on one thread here: the physics pool already uses every core, and
        # torch's OpenMP workers waiting beside it slowed both collection and the updates
        # (on 2 cores, 32 Ki frames of the closed-loop config: 5.4-8.0 s of collection and
        # 2.5-3.2 s of updates with 2 torch threads, 3.8 s and 1.7 s with one).
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return self._iterate()
        finally:
            torch.set_num_threads(threads)

    def _iterate(self) -> dict[str, float]:
        if self._fresh_episodes:
            warnings.warn(
                "this PPO was loaded from a state without the env's (a Gymnasium env's can't "
                "be saved): training goes on with new episodes, not bitwise as it would have",
                stacklevel=3,
            )
            self._fresh_episodes = False
        start = time.perf_counter()
        data = next(self._batches)  # [N, T] (or [T] for an unbatched env)
        collected = time.perf_counter()
        with torch.no_grad():
            self.gae(data)
        self.buffer.empty()
        self.buffer.extend(data.select(*_LOSS_KEYS).reshape(-1))
        sums = torch.zeros(len(LOGGED), device=self._device)
        size = self.frames_per_batch // self.num_minibatches
        for _ in range(self.num_epochs):
            for minibatch in self.buffer.sample().split(size):
                sums += self._update(minibatch)
        self.collector.update_policy_weights_()
        self.frames += data.numel()
        self.iterations += 1
        steps = self.num_epochs * self.num_minibatches
        means = [total / steps for total in sums.tolist()]
        metrics = {
            **{f"ppo/{name}": mean for name, mean in zip(LOGGED.values(), means, strict=True)},
            "ppo/entropy": self.entropy(),
            "ppo/explained_variance": _explained_variance(data),
            "ppo/learning_rate": self.learning_rate,
            "ppo/action_std": float(self.scale.state_independent_scale.detach().exp().mean()),
            "time/collect_seconds": collected - start,
            "time/update_seconds": time.perf_counter() - collected,
        }
        metrics.update(_episode_metrics(data, self.fitness_name))
        return metrics

    def entropy(self) -> float:
        """The policy's entropy in nats; state-independent, as its deviation is."""
        log_std = self.scale.state_independent_scale.detach().to(torch.float64)
        return float(log_std.sum() + 0.5 * len(log_std) * (1 + math.log(2 * math.pi)))

    @classmethod
    def headline_metric(cls, fitness: str) -> str:
        """Its training episodes' mean fitness, `train/<fitness>_mean` (the paper's)."""
        return f"train/{fitness}_mean"

    def policy(self, cell: int | None = None) -> nn.Module:
        self._one_policy(cell)
        mean = copy.deepcopy(self.mean).cpu().requires_grad_(False)
        mean.exact = True
        norm = self._observation_norm()
        if norm is None:
            return mean
        stats = norm.stats
        return NormalizedPolicy(mean, stats.mean.cpu(), stats.var.cpu(), norm.clip).eval()

    def _observation_norm(self) -> NormalizeObservation | None:
        for transform in self.train_env.transform:
            if isinstance(transform, NormalizeObservation):
                return transform
        return None

    def close(self) -> None:
        self.collector.shutdown(close_env=False)

    def state_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "iterations": self.iterations,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "transforms": self.train_env.transform.state_dict(),
            "env": self.env.get_state() if is_task_env(self.env) else None,
            "collector": self.collector.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        state = _upgrade(state, list(self.env.batch_size))
        self.frames, self.iterations = state["frames"], state["iterations"]
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.train_env.transform.load_state_dict(state["transforms"])
        if state["env"] is None:  # an env that can't be saved: its episodes start afresh
            self.collector.load_state_dict(state["collector"], carrier=False)
            self.collector.reset()
            self._fresh_episodes = True
            return
        self.env.set_state(state["env"])
        self.collector.load_state_dict(state["collector"])


_OLD_LAYER = {
    "actor": re.compile(r"^(module\.0\.module\.0\.)(\d+)\.(weight|bias)$"),
    "critic": re.compile(r"^(module\.)(\d+)\.(weight|bias)$"),
}
"""Before the networks were `MLPPolicy`s (hexrl 0.1.0 up to its task contract), their linear
layers were `nn.Sequential` items 0, 2, 4, ...; now they are `layers.0`, `layers.1`, ..."""


def _upgrade(state: dict[str, Any], batch: list[int]) -> dict[str, Any]:
    """A PPO state from before the task contract, in today's layout (a newer one as it is):
    the networks' layer names, and the collector's carrier moved into its state."""
    if "carrier" not in state:
        return state
    state = dict(state)
    for net, pattern in _OLD_LAYER.items():
        state[net] = {
            pattern.sub(lambda m: f"{m[1]}layers.{int(m[2]) // 2}.{m[3]}", key): value
            for key, value in state[net].items()
        }
    collector = state["collector"]
    state["collector"] = {
        "frames": collector["frames"],
        "iter": collector["iter"],
        "carrier": state.pop("carrier"),
        "carrier_batch": batch,
    }
    return state


def _explained_variance(data: TensorDictBase) -> float:
    """1 - Var(target - V) / Var(target) over the batch, with the values it was collected
    with (PPO2's diagnostic)."""
    target, value = data["value_target"].flatten(), data["state_value"].flatten()
    var = target.var(correction=0)
    return float("nan") if var == 0 else float(1 - (target - value).var(correction=0) / var)


def _episode_metrics(data: TensorDictBase, fitness: str | None) -> dict[str, float]:
    """Mean and max of the episodes that ended in this batch: the task env's fitness (the
    robots' distance), or the undiscounted, unnormalised return off the task contract; none
    if none ended. Staggered envs' first episodes (`"shortened"`) are left out."""
    done = data["next", "done"].squeeze(-1)
    if ("next", "shortened") in data.keys(True):
        done = done & ~data["next", "shortened"].squeeze(-1)
    if not done.any():
        return {}
    name, key = (
        (fitness, ("next", fitness))
        if fitness is not None
        else ("return", ("next", "episode_reward"))
    )
    values = data[key].squeeze(-1)[done]
    return {
        f"train/{name}_mean": portable.mean(values),
        f"train/{name}_max": float(values.max()),
        "train/episodes": float(done.sum()),
    }
