"""`EpisodeCollector`: a population's episodes from a task env's direct step, one per slot and
batch, in one loop per lane of the env.

Written by hand for the reason `TaskCollector` is: through TorchRL's `Collector` a
closed-loop generation of 200 hexapods ran at about 0.72 of the raw physics on one process,
most of the rest per-step TensorDict work around the env and the policy. The loop here calls
the env's direct step (the task contract's `direct_step` and `direct_reset`) and the
population's forward pass, and keeps each slot's first episode of the batch, as `Evaluator`
reads TorchRL's `Collector`: every slot starts the batch at a reset, a slot whose episode ends
early (a divergence) restarts at once and its later steps are not read, and every slot resets
once at the end of the batch (`Collector`'s automatic reset of the slots that ended at the last
step; `Evaluator`'s reset of those that restarted). Each slot thus draws its reset noise as
it does through `Collector`, and the episodes are bitwise those
(`tests/algorithms/test_evaluation.py`).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import torch

from hexrl.algorithms._collector_state import is_torchrl_state
from hexrl.envs.contract import TaskEnv, has_direct_lanes
from hexrl.policies import PopulationPolicy


class EpisodeCollector:
    """Yields `(fitness [N], descriptor [N, D], diverged [N])` of one episode per slot of
    `env`, slot i acting with row i of `population`; resets every slot when built, as TorchRL's
    `Collector` does.

    Where the env offers lanes (the contract's `direct_lanes`: the "mujoco" backend's, one per
    physics thread), each lane's episodes run in a thread of their own, without the physics
    pool's hand-out at every step; the episodes are the same bits as in one loop over all N.

    Args:
        env: a task env with the contract's direct step (`has_direct_step`), batch `[N]`.
        population: its N slots' policies (`set_population` between batches).
    """

    def __init__(self, env: TaskEnv, population: PopulationPolicy) -> None:
        self.env, self.population = env, population
        self._observation = env.direct_reset(None)

    def __iter__(self) -> EpisodeCollector:
        return self

    def __next__(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        # Built per batch: a lane views the env's state, which `set_state` replaces.
        lanes = self.env.direct_lanes() if has_direct_lanes(self.env) else [self.env]
        if len(lanes) == 1:
            parts = [self._episodes(self.env, slice(None))]
        else:
            with ThreadPoolExecutor(len(lanes) - 1) as threads:
                rest = [threads.submit(self._episodes, lane, lane.rows) for lane in lanes[1:]]
                parts = [self._episodes(lanes[0], lanes[0].rows), *(f.result() for f in rest)]
        self._observation = self.env.direct_reset(None)
        fitness, descriptor, diverged = (torch.cat(part) for part in zip(*parts, strict=True))
        return fitness, descriptor, diverged

    def _episodes(self, lane: Any, rows: slice) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The episodes of the slots `rows`, stepped through `lane` (the env or one of its
        lanes); the results of those rows."""
        # The loop's own bookkeeping in numpy, on the CPU tensors' views: a torch call on
        # these small tensors costs several times numpy's, at every step of every lane.
        last = self.env.episode_steps - 1
        obs, ended = self._observation[rows], None
        with torch.no_grad():  # (grad mode is per thread)
            for t in range(last + 1):
                step = lane.direct_step(self.population(obs, rows))
                terminated = step.terminated.numpy()
                done = terminated | step.truncated.numpy()
                if ended is None:
                    ended = np.zeros_like(done)
                    fitness = step.fitness.numpy().copy()
                    descriptor = step.descriptor.numpy().copy()
                    diverged = terminated.copy()
                # A slot's episode is its first in the batch: read at its first end, or at
                # the batch's last step where it never ended.
                take = ~ended if t == last else done & ~ended
                if t > 0 and take.any():
                    fitness[take] = step.fitness.numpy()[take]
                    descriptor[take] = step.descriptor.numpy()[take]
                    diverged[take] = terminated[take]
                ended |= done
                obs = step.observation
                if t < last and done.any():
                    mask = torch.from_numpy(done)
                    obs = torch.where(mask[:, None], lane.direct_reset(mask), obs)
        return torch.from_numpy(fitness), torch.from_numpy(descriptor), torch.from_numpy(diverged)

    def state_dict(self) -> dict[str, Any]:
        """The observations the next batch starts from (the env's own state is the env's)."""
        return {"by": "EpisodeCollector", "observation": self._observation.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores `state_dict()`'s result, or a TorchRL `Collector`'s (whose carrier holds
        the same observations)."""
        if is_torchrl_state(state):
            self._observation = state["carrier"]["observation"].clone()
        else:
            self._observation = state["observation"].clone()

    def shutdown(self, close_env: bool = False) -> None:
        if close_env:
            self.env.close()
