"""`TorchRLCollector`: TorchRL's `Collector` behind the interface of hexrl's loops
(`LoopCollector`), so that PPO collects from, saves and restores every collector alike."""

from __future__ import annotations

import warnings
from typing import Any

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from hexrl.algorithms._collector_state import collector_state, load_collector_state


class TorchRLCollector:
    """TorchRL's `Collector` of `frames_per_batch` frames a batch from `env`, acting with
    `policy` (`[N, O]` observations to `[N, A]` actions and `[N]` log-probabilities, PPO's
    `GaussianSampler`), with the loops' `state_dict`: its counters, its carrier (the envs'
    current step) and its trajectory ids (`hexrl.algorithms._collector_state`).

    Attributes:
        collector: the TorchRL `Collector` itself.
        policy: `policy`, as given.
    """

    def __init__(self, env: EnvBase, policy: nn.Module, frames_per_batch: int) -> None:
        self.policy = policy
        with warnings.catch_warnings():
            # The collector warns that the env may hold policy transforms; it holds none.
            warnings.simplefilter("ignore", FutureWarning)
            self.collector = Collector(
                env,
                TensorDictModule(policy, ["observation"], ["action", "action_log_prob"]),
                frames_per_batch=frames_per_batch,
                total_frames=-1,
                auto_register_policy_transforms=False,
                trust_policy=True,
            )
        self._batches = iter(self.collector)

    def __iter__(self) -> TorchRLCollector:
        return self

    def __next__(self) -> TensorDictBase:
        return next(self._batches)

    def reset(self) -> None:
        """Starts every env's episode afresh (`Collector.reset`)."""
        self.collector.reset()

    def update_policy_weights_(self) -> None:
        self.collector.update_policy_weights_()

    def shutdown(self, close_env: bool = False) -> None:
        self.collector.shutdown(close_env=close_env)

    def state_dict(self) -> dict[str, Any]:
        """The counters, carrier and trajectory ids, as plain dicts and tensors."""
        return collector_state(self.collector)

    def load_state_dict(self, state: dict[str, Any], *, carrier: bool = True) -> None:
        """Restores `state_dict()`'s result, or a loop's counters (a `GymCollector`'s, whose
        episodes can't be saved: with `carrier=False`, the counters alone).

        Raises:
            ValueError: `carrier` and a `TaskCollector`'s state, whose carrier this can't
                continue from.
        """
        if carrier and state.get("by") == "TaskCollector":
            raise ValueError(
                "the state was collected by TaskCollector (collector: task or auto), whose "
                "carrier TorchRL's Collector can't continue from; load it with collector: auto"
            )
        load_collector_state(self.collector, state, carrier=carrier)
