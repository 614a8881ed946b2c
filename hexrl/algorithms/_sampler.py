"""`GaussianSampler`: PPO's actor as the collector calls it, without the TensorDict modules.

`ProbabilisticActor` draws an action in five nested TensorDict modules, which on a one-env
Gymnasium task cost more per step than the physics. This module runs the same network and
takes the draw `IndependentNormal(loc, scale)` takes through TorchRL's `sample_and_log_prob`
(reparameterised: `loc + eps * scale`, then `Normal.log_prob` summed over the action), written
out because building the two distribution objects every step cost about as much again as the
network. The actions and log-probabilities are bitwise the actor's
(tests/algorithms/test_ppo_speed.py), and the loss still sees the `ProbabilisticActor`.

Both draw their noise with `hexrl.portable.randn` (`PortableNormal` is the actor's
distribution), so a batch's exploration noise is the same on every CPU: torch's float32
`randn` is not.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torchrl.modules import IndependentNormal

from hexrl import portable

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # as `torch.distributions.Normal` has it


class GaussianSampler(nn.Module):
    """`[*B, O]` observations to `[*B, A]` actions drawn from `IndependentNormal(loc, scale)`
    and their `[*B]` log-probabilities, as `ProbabilisticActor` draws them (reparameterised).

    It always draws: it is the collector's policy, which explores. Where the mean is wanted
    (evaluation), PPO's `policy()` is.

    Args:
        net: maps observations to `(loc, scale)`, each `[*B, A]` (the actor's network).
    """

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc, scale = self.net(observation)
        # `Normal.rsample`, then `Normal.log_prob` and `Independent`'s sum, op for op.
        eps = portable.randn(*loc.shape, dtype=loc.dtype, device=loc.device)
        action = loc + eps * scale
        log_prob = -((action - loc) ** 2) / (2 * scale**2) - scale.log() - _LOG_SQRT_2PI
        return action, log_prob.sum(-1)


class PortableNormal(IndependentNormal):
    """TorchRL's `IndependentNormal` whose reparameterised draw takes its noise from
    `hexrl.portable.randn`: `loc + eps * scale`, as `Normal.rsample` computes it."""

    def rsample(self, sample_shape: torch.Size = torch.Size()) -> torch.Tensor:  # noqa: B008
        shape = self._extended_shape(sample_shape)
        loc, scale = self.base_dist.loc, self.base_dist.scale
        eps = portable.randn(*shape, dtype=loc.dtype, device=loc.device)
        return loc + eps * scale
