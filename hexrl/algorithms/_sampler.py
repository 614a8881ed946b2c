"""`GaussianSampler`: PPO's actor as the collector calls it, without the TensorDict modules.

`ProbabilisticActor` draws an action in five nested TensorDict modules, which on a one-env
Gymnasium task cost more per step than the physics. This module runs the same network, builds
the same distribution and takes the same draw with TorchRL's own `sample_and_log_prob`, so the
actions and log-probabilities are bitwise the actor's (tests/algorithms/test_ppo_speed.py),
and the loss still sees the `ProbabilisticActor`.
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import IndependentNormal
from torchrl.modules.distributions.utils import sample_and_log_prob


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
        return sample_and_log_prob(IndependentNormal(loc, scale), reparameterize=True)
