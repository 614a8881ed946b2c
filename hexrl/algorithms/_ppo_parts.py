"""What `PPO` is built from, made from a `PPOConfig`: the transforms between the env and the
collector, the actor and critic networks, `ClipPPOLoss` and `GAE`, Adam and the minibatch
update, the minibatch buffer and the collector. `hexrl.algorithms.ppo` runs them."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import torch
from tensordict import TensorDictBase
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer, Unbounded
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs import Compose, EnvBase, RewardSum, TransformedEnv
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from hexrl import portable
from hexrl.algorithms._compile import compile_update
from hexrl.algorithms._gym_collector import GymCollector, gym_pipeline
from hexrl.algorithms._sampler import GaussianSampler, PortableNormal
from hexrl.algorithms._task_collector import TaskCollector, task_pipeline
from hexrl.algorithms._torchrl_collector import TorchRLCollector
from hexrl.envs.normalization import NormalizeObservation, ScaleReward
from hexrl.envs.stagger import StaggeredStarts
from hexrl.policies import MLPPolicy

if TYPE_CHECKING:
    from hexrl.algorithms.ppo import PPOConfig

LOGGED = {
    "loss_objective": "policy_loss",
    "loss_critic": "value_loss",
    "kl_approx": "kl_approx",
    "clip_fraction": "clip_fraction",
}
"""`ClipPPOLoss`'s outputs averaged over an iteration's minibatches, and their `ppo/` names."""


class PPOCollector(Protocol):
    """What PPO asks of a collector (`TaskCollector`, `GymCollector`, `TorchRLCollector`)."""

    policy: nn.Module

    def __iter__(self) -> PPOCollector: ...

    def __next__(self) -> TensorDictBase:
        """One batch, `[N, T]` (`[T]` for an unbatched env), as TorchRL's `Collector`
        yields it."""

    def reset(self) -> None:
        """Starts every env's episode afresh."""

    def update_policy_weights_(self) -> None: ...

    def shutdown(self, close_env: bool = False) -> None: ...

    def state_dict(self) -> dict[str, Any]:
        """What the next batch continues from, besides the env's own state."""

    def load_state_dict(self, state: dict[str, Any], *, carrier: bool = True) -> None:
        """Restores a collector's `state_dict()` (any of the three's); with `carrier=False`
        its counters only (the env's episodes start afresh)."""


@dataclass
class PPOParts:
    """A PPO's modules and machinery; `PPO` keeps each under the same name."""

    train_env: TransformedEnv
    """The env PPO collects from: the env plus episode returns and the normalisations."""
    stagger: StaggeredStarts | None
    """The `StaggeredStarts` transform (`staggered_starts`), else None."""
    mean: MLPPolicy
    """The actor's mean network (matrix products in training; `policy()` runs it exact)."""
    value: MLPPolicy
    scale: AddStateIndependentNormalScale
    actor: ProbabilisticActor
    critic: ValueOperator
    loss: ClipPPOLoss
    gae: GAE
    optimizer: torch.optim.Adam
    update: Callable[[TensorDictBase], torch.Tensor]
    """One minibatch's update; returns `[4]` the values `LOGGED` names."""
    buffer: ReplayBuffer
    collector: PPOCollector


def build_parts(env: EnvBase, c: PPOConfig) -> PPOParts:
    """PPO's parts for `env`, on the env's device, with `c`'s settings (weights not yet
    drawn: `init_weights`)."""
    device = env.device if env.device is not None else torch.device("cpu")
    action_dim = continuous_action_dim(env)
    observation_dim = env.observation_spec["observation"].shape[-1]
    transforms = _transforms(env, c, observation_dim)
    train_env = TransformedEnv(env, Compose(*transforms).to(device), auto_unwrap=False)
    mean = MLPPolicy([observation_dim, *c.hidden, action_dim], "linear", exact=False)
    value = MLPPolicy([observation_dim, *c.hidden, 1], "linear", exact=False)
    scale = AddStateIndependentNormalScale(action_dim, init_value=float(c.log_std_init))
    for module in (mean, value, scale):
        module.to(device)  # the env's: collection and updates stay on one device
    net = nn.Sequential(mean, scale)
    actor = ProbabilisticActor(
        TensorDictModule(net, ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=PortableNormal,
        return_log_prob=True,
    )
    critic = ValueOperator(value, in_keys=["observation"])
    loss = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=c.clip_epsilon,
        clip_value=True,
        entropy_bonus=c.entropy_coeff > 0,
        entropy_coeff=c.entropy_coeff,
        # TorchRL's "l2" is (V - target)² without PPO2's ½.
        critic_coeff=c.value_coeff / 2,
        loss_critic_type="l2",
        normalize_advantage=True,
        # Computed once per batch by `PPO.step` instead, as PPO2 logs it.
        log_explained_variance=False,
        # The modules are used as they are: no per-call parameter swapping.
        functional=False,
    )
    gae = GAE(gamma=c.gamma, lmbda=c.lmbda, value_network=critic)
    if not c.bootstrap_truncated:
        gae.set_keys(terminated="done")
    optimizer = torch.optim.Adam(
        list(loss.parameters()), lr=float(c.learning_rate), eps=c.adam_eps, fused=True
    )
    losses = _losses_of(loss)
    if c.compile:
        update = compile_update(loss, losses, optimizer, float(c.max_grad_norm))
    else:
        update = _eager_update(loss, losses, optimizer, float(c.max_grad_norm))
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(c.frames_per_batch, device=device),
        sampler=SamplerWithoutReplacement(),
        # One sample is an epoch, the batch permuted, which `PPO.step` splits into
        # minibatches: those that sampling them one by one gives, gathered in one go.
        batch_size=c.frames_per_batch,
    )
    # The actor's draw, without its TensorDict modules (the loss keeps those).
    collector = _collector(train_env, GaussianSampler(net), c)
    stagger = next((t for t in transforms if isinstance(t, StaggeredStarts)), None)
    return PPOParts(
        train_env, stagger, mean, value, scale, actor, critic, loss, gae, optimizer, update,
        buffer, collector,
    )  # fmt: skip


def init_weights(parts: PPOParts, log_std_init: float, seed: int | None) -> None:
    """PPO2's initialisation: orthogonal, gain sqrt(2) on hidden layers, 0.01 on the policy
    head and 1 on the value head, zero biases, log-std at `log_std_init`; Adam's moments
    cleared. The orthogonal matrices are `hexrl.portable.orthogonal`'s, the same on every
    CPU."""
    generator = torch.Generator()
    if seed is None:
        generator.seed()
    else:
        generator.manual_seed(seed)
    for net, head_gain in ((parts.mean, 0.01), (parts.value, 1.0)):
        linears = net.layers
        for k, linear in enumerate(linears):
            gain = head_gain if k == len(linears) - 1 else math.sqrt(2)
            # Drawn on the CPU (the generator's device), then copied to the weights'.
            weight = portable.orthogonal(*linear.weight.shape, gain, generator=generator)
            with torch.no_grad():
                linear.weight.copy_(weight)
            nn.init.zeros_(linear.bias)
    with torch.no_grad():
        parts.scale.state_independent_scale.fill_(log_std_init)
    parts.optimizer.state.clear()


def continuous_action_dim(env: EnvBase) -> int:
    """A, from the env's action spec.

    Raises:
        ValueError: the spec is not continuous.
    """
    spec = env.action_spec
    if not (isinstance(spec, Bounded | Unbounded) and spec.dtype.is_floating_point):
        raise ValueError(
            f"PPO needs a continuous action spec (Bounded or Unbounded floats), but the env's "
            f"action_spec is {type(spec).__name__} of {spec.dtype}"
        )
    return spec.shape[-1]


def _losses_of(loss: ClipPPOLoss) -> Callable[[TensorDictBase], tuple[torch.Tensor, ...]]:
    """`losses(minibatch)`: the loss to minimise, and `[4]` the detached values `LOGGED`
    names (a function of its own, which `compile_update` traces)."""

    def losses(batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        out = loss(batch)
        total = out["loss_objective"] + out["loss_critic"]
        if loss.entropy_bonus:
            total = total + out["loss_entropy"]
        return total, torch.stack([out[key].detach() for key in LOGGED])

    return losses


def _eager_update(
    loss: ClipPPOLoss, losses: Callable, optimizer: torch.optim.Optimizer, max_grad_norm: float
) -> Callable[[TensorDictBase], torch.Tensor]:
    """One minibatch's update in eager mode: the loss, its backward, the global-norm clip and
    Adam's step (`compile: true` makes one graph of the same with `compile_update`)."""
    params = list(loss.parameters())

    def update(batch: TensorDictBase) -> torch.Tensor:
        total, logged = losses(batch)
        optimizer.zero_grad()
        total.backward()
        nn.utils.clip_grad_norm_(params, max_grad_norm, foreach=True)
        optimizer.step()
        return logged

    return update


_LOOPS = {"task": (task_pipeline, TaskCollector), "gymnasium": (gym_pipeline, GymCollector)}
"""The collectors written as loops, each after what says whether it can step an env (the
pipeline, or why not)."""


def _collector(env: EnvBase, sampler: GaussianSampler, c: PPOConfig) -> PPOCollector:
    """`c.collector`'s collector of `c.frames_per_batch` frames from `env` with `sampler`."""
    choice = c.collector
    if choice == "auto":
        fits = (n for n, (take_apart, _) in _LOOPS.items() if not isinstance(take_apart(env), str))
        choice = next(fits, "Collector")
    if choice in _LOOPS:
        try:
            return _LOOPS[choice][1](env, sampler, c.frames_per_batch)
        except ValueError as error:
            raise ValueError(f"collector={choice!r}: {error}; use collector='Collector'") from None
    return TorchRLCollector(env, sampler, c.frames_per_batch)


def _transforms(env: EnvBase, c: PPOConfig, observation_dim: int) -> list:
    """What PPO puts between the env and the collector, in order: the staggered starts (which
    end episodes, so the others see those ends), episode returns, the normalisations."""
    num_envs = env.batch_size.numel()
    transforms = []
    if c.staggered_starts:
        steps = getattr(env, "episode_steps", None)
        if not isinstance(steps, int):
            raise ValueError(
                "staggered_starts needs a task env (episodes of a fixed length, "
                f"`episode_steps`); {type(env).__name__} has none"
            )
        transforms.append(StaggeredStarts(num_envs, steps))
    transforms.append(RewardSum())
    if c.normalize_observations:
        transforms.append(NormalizeObservation((observation_dim,)))
    if c.normalize_rewards:
        transforms.append(ScaleReward(num_envs, gamma=c.gamma))
    return transforms
