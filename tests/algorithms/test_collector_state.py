"""The one adapter over TorchRL `Collector` internals fails loudly when TorchRL changes them."""

from __future__ import annotations

import pytest
import torch

from hexrl.algorithms._collector_state import (
    check_internals,
    collector_state,
    load_collector_state,
)
from hexrl.algorithms.evaluation import Evaluator
from hexrl.envs import HexapodEnv
from hexrl.policies import MLP


def test_a_real_collector_has_the_private_state_and_it_round_trips():
    env = HexapodEnv(controller="closed_loop", num_envs=2, num_threads=1, seed=0)
    evaluator = Evaluator(env, MLP(18, 18, [2]), collector="Collector")
    evaluator(torch.zeros(2, evaluator.mlp.num_params))
    collector = evaluator._collector  # the TorchRL Collector this torchrl release builds
    check_internals(collector)
    state = collector_state(collector)
    assert state["frames"] == 2 * 333 and state["carrier_batch"] == [2]
    carrier = collector._carrier.clone()
    collector._carrier.zero_()
    load_collector_state(collector, state)
    assert (collector._carrier == carrier).all()


def test_a_collector_without_that_state_is_an_error_naming_torchrl_and_the_attribute():
    class Renamed:
        _frames, _iter = 0, 0

    with pytest.raises(RuntimeError, match=r"TorchRL .*'s Renamed has changed: .*'_carrier'"):
        collector_state(Renamed())
