"""Running normalisation of observations and rewards, as PPO2's `VecNormalize` does it.

TorchRL's `VecNormV2` differs in the three ways the paper's numbers depend on: it scales a
reward by the reward's own running deviation (and subtracts its mean), where PPO2 divides by
the deviation of the running *discounted return*; it clips nothing; and it keeps E[x²] - E[x]²
in float32. So the two transforms here are written out (hexapod-facts §3): float64 statistics
with the parallel-variance update, starting from count 1e-6, mean 0 and variance 1, then
`(x - mean) / sqrt(var + 1e-8)` clipped to ±10.

Both keep their statistics in buffers: the transforms' `state_dict` (and so a collector's or a
checkpoint's) carries them, and `freeze()` stops the updates for evaluation.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.envs.transforms import Transform

from hexrl._checks import check_positive_number

_COUNT0 = 1e-6
_EPS = 1e-8


class RunningMeanStd(nn.Module):
    """Mean and variance of every sample seen so far, in float64.

    Args:
        shape: the shape of one sample, e.g. `(18,)`; `()` for scalars.

    Examples:
        >>> stats = RunningMeanStd((2,))
        >>> stats.update(torch.tensor([[1.0, 2.0], [3.0, 6.0]]))
        >>> [round(x, 4) for x in stats.mean.tolist() + stats.var.tolist()]
        [2.0, 4.0, 1.0, 4.0]
    """

    def __init__(self, shape: tuple[int, ...]) -> None:
        super().__init__()
        shape = tuple(shape)
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(_COUNT0, dtype=torch.float64))

    def update(self, batch: torch.Tensor) -> None:
        """Adds `[B, *shape]` samples (Chan et al.'s parallel update of mean and variance)."""
        batch = batch.to(torch.float64)
        n = batch.shape[0]
        total = self.count + n
        if n == 1:  # a sample's own mean is itself and its variance 0 (and x + 0 is x)
            delta = batch[0] - self.mean
            m2 = self.var * self.count + delta.square() * self.count * n / total
        else:
            delta = batch.mean(0) - self.mean
            var = batch.var(0, correction=0)
            m2 = self.var * self.count + var * n + delta.square() * self.count * n / total
        self.mean += delta * n / total
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def normalize(self, x: torch.Tensor, clip: float) -> torch.Tensor:
        """`(x - mean) / sqrt(var + 1e-8)` clipped to ±clip, in x's dtype."""
        scaled = (x.to(torch.float64) - self.mean) / (self.var + _EPS).sqrt()
        return scaled.clamp(-clip, clip).to(x.dtype)


class _Freezable(Transform):
    """A transform whose statistics can stop updating."""

    def __init__(self, in_key: str) -> None:
        super().__init__(in_keys=[in_key], out_keys=[in_key])
        self.frozen = False

    def freeze(self) -> _Freezable:
        """Stops updating the statistics (normalisation goes on); returns self."""
        self.frozen = True
        return self

    def unfreeze(self) -> _Freezable:
        """Resumes updating the statistics; returns self."""
        self.frozen = False
        return self


class NormalizeObservation(_Freezable):
    """Normalises an observation by its running mean and deviation, clipped to ±clip.

    The statistics are updated with the N observations of every step (not at reset, whose
    observations are normalised with the current statistics).

    Args:
        shape: one observation's shape, e.g. `(18,)`.
        in_key: the observation's key; it is replaced by its normalised value.
        clip: the bound of the normalised value.

    Keys: `in_key` `[*batch, *shape]` float32 in, the same shape and dtype out.
    """

    def __init__(
        self, shape: tuple[int, ...], *, in_key: str = "observation", clip: float = 10.0
    ) -> None:
        super().__init__(in_key)
        check_positive_number("clip", clip)
        self.clip = float(clip)
        self.stats = RunningMeanStd(shape)

    def observe(self, obs: torch.Tensor) -> torch.Tensor:
        """A step's `[*batch, *shape]` observations, normalised after they update the
        statistics (unless frozen)."""
        if not self.frozen:
            self.stats.update(obs.reshape(-1, *self.stats.mean.shape))
        return self.stats.normalize(obs, self.clip)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        key = self.in_keys[0]
        next_tensordict.set(key, self.observe(next_tensordict.get(key)))
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        key = self.in_keys[0]
        tensordict_reset.set(key, self.stats.normalize(tensordict_reset.get(key), self.clip))
        return tensordict_reset


class ScaleReward(_Freezable):
    """Divides the reward by the running deviation of the discounted return, clipped to ±clip.

    Each env keeps its discounted return `G <- gamma * G + r`; every step the N returns update
    the statistics, and `G` restarts from 0 where the episode ended and at reset. The reward's
    mean is not subtracted, so its sign is kept.

    Args:
        num_envs: N, the env's batch size.
        gamma: the discount of the return whose deviation scales the reward.
        clip: the bound of the scaled reward.

    Keys: `"reward"` `[N, 1]` float32 in and out; reads `"done"` `[N, 1]`.
    """

    def __init__(self, num_envs: int, *, gamma: float = 0.99, clip: float = 10.0) -> None:
        super().__init__("reward")
        check_positive_number("clip", clip)
        if not 0 <= gamma <= 1:
            raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
        self.gamma, self.clip = float(gamma), float(clip)
        self.stats = RunningMeanStd(())
        self.register_buffer("returns", torch.zeros(num_envs, dtype=torch.float64))

    def scale(self, reward: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
        """A step's `[N, 1]` rewards, scaled after their returns update the statistics
        (unless frozen); the returns of the envs whose episode is `done` `[N, 1]` restart."""
        if not self.frozen:
            self.returns.mul_(self.gamma).add_(reward.reshape(-1).to(torch.float64))
            self.stats.update(self.returns)
        scale = (self.stats.var + _EPS).sqrt()
        scaled = (reward.to(torch.float64) / scale).clamp(-self.clip, self.clip)
        self.returns.masked_fill_(done.reshape(-1), 0.0)
        return scaled.to(reward.dtype)

    def reset_returns(self, mask: torch.Tensor | None) -> None:
        """Restarts the returns of the envs `mask` `[N]` selects (None: all)."""
        if mask is None:
            self.returns.zero_()
        else:
            self.returns.masked_fill_(mask.reshape(-1), 0.0)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        scaled = self.scale(next_tensordict.get("reward"), next_tensordict.get("done"))
        next_tensordict.set("reward", scaled)
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        self.reset_returns(tensordict.get("_reset", None) if tensordict is not None else None)
        return tensordict_reset
