"""The one place that reads TorchRL internals TorchRL does not expose.

A bitwise resume of PPO needs the collector's carrier (the envs' current step: observations,
episode returns, done flags, trajectory ids), which `Collector.state_dict` leaves out, its
frame and iteration counters, and its trajectory-id counter (the next id it hands out). They
are private attributes (`_carrier`, `_frames`, `_iter`, `_traj_pool`) in TorchRL 0.14;
`check_internals` fails loudly, naming TorchRL's version, if a release renames them.

hexrl's hand-written loops (`hexrl.algorithms._loop_collector`) also call transforms' tensor
functions and read the Gymnasium env inside a `GymWrapper` (`private`), with the same check.
"""

from __future__ import annotations

from typing import Any

import torchrl
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors.utils import _TrajectoryPool

_INTERNALS = {
    "_carrier": TensorDictBase,
    "_frames": int,
    "_iter": int,
    "_traj_pool": _TrajectoryPool,
}


def check_internals(collector: Any) -> None:
    """Raises RuntimeError unless `collector` has the private state this module reads."""
    for name, kind in _INTERNALS.items():
        value = getattr(collector, name, None)
        if not isinstance(value, kind):
            got = "missing" if value is None else type(value).__name__
            raise RuntimeError(
                f"TorchRL {torchrl.__version__}'s {type(collector).__name__} has changed: "
                f"hexrl resumes PPO bitwise from its private {name!r} ({kind.__name__}), which "
                f"is {got}; hexrl/algorithms/_collector_state.py must follow the new release"
            )


def private(owner: Any, name: str) -> Any:
    """`owner`'s private attribute `name` that TorchRL 0.14 has and hexrl's loops use (a
    `GymWrapper`'s `_env`, a transform's `_apply_transform` or `_inv_apply_transform`).

    Raises:
        RuntimeError: a release removed it; the message names the file to follow it.
    """
    value = getattr(owner, name, None)
    if value is None:
        raise RuntimeError(
            f"TorchRL {torchrl.__version__}'s {type(owner).__name__} has changed: hexrl's "
            f"hand-written collectors use its private {name!r}, which is missing; "
            "hexrl/algorithms/_collector_state.py must follow the new release"
        )
    return value


def collector_state(collector: Any) -> dict[str, Any]:
    """The collector's counters and carrier, as plain dicts and tensors."""
    check_internals(collector)
    return {
        "frames": collector._frames,
        "iter": collector._iter,
        "carrier": collector._carrier.clone().to_dict(),  # a copy: the carrier is live
        "carrier_batch": list(collector._carrier.batch_size),
        "traj_pool": collector._traj_pool.state_dict(),
    }


def is_torchrl_state(state: dict[str, Any]) -> bool:
    """Whether `state` is `collector_state`'s (TorchRL's `Collector`: its `iter` is the last
    batch's index, from 0) rather than a hand-written loop's (`iter` counts batches)."""
    return "carrier" in state and "by" not in state


def load_collector_state(collector: Any, state: dict[str, Any], *, carrier: bool = True) -> None:
    """Restores what `collector_state` returned (the carrier only if `carrier`)."""
    check_internals(collector)
    collector._frames, collector._iter = state["frames"], state["iter"]
    if not is_torchrl_state(state):  # hexrl's loops count batches; TorchRL indexes the last
        collector._iter -= 1
    if carrier:
        collector._carrier = TensorDict(state["carrier"], batch_size=state["carrier_batch"])
    if "traj_pool" in state:  # checkpoints from before it was saved number afresh
        collector._traj_pool.load_state_dict(state["traj_pool"])
