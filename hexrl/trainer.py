"""`Trainer`: the loop every algorithm runs in, with hooks, a frame budget and exact resume."""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hexrl import checkpoint
from hexrl._checks import check_positive_int
from hexrl.algorithms.base import Algorithm
from hexrl.hooks import Hook


class Trainer:
    """Runs `algorithm.step()` until `total_frames` are spent, calling the hooks around it.

    One iteration calls, in order: every hook's `pre_steps_log`, `algorithm.step()`, every
    hook's `post_steps`, then every hook's `post_steps_log` with the iteration's metrics (the
    algorithm's, the hooks' and the trainer's: `time/frames_per_second`, the step's frames over
    its seconds, and `time/elapsed`, seconds so far), and finally writes a checkpoint if
    a hook asked for one, so a checkpoint never precedes data its hooks logged. Names follow
    TorchRL's `Trainer` hook points (see `hexrl.hooks.Hook`).

    Args:
        algorithm: what to train.
        total_frames: the budget in frames (simulated control steps); the last step may
            overshoot it.
        hooks: called in list order at each hook point.
        seed: seeds python's, numpy's and torch's global generators and the algorithm (and
            so its env) before the first step.
        run_dir: where hooks write files and checkpoints go; required for checkpoints.
        config: the resolved config the run was built from, saved in checkpoints so that
            `Trainer.resume` can rebuild it; None for a run composed in Python.

    Examples:
        >>> import hexrl
        >>> env = hexrl.make_env("ant", controller="open_loop", num_envs=4, num_threads=1)
        >>> search = hexrl.algorithms.RandomSearch(env, hidden=[2, 2], population_size=4)
        >>> trainer = hexrl.Trainer(search, total_frames=2500, seed=0)
        >>> metrics = trainer.train()
        >>> trainer.frames, trainer.iteration  # 4 episodes of 250 frames per step
        (3000, 3)
    """

    def __init__(
        self,
        algorithm: Algorithm,
        total_frames: int,
        *,
        hooks: Sequence[Hook] = (),
        seed: int = 0,
        run_dir: str | Path | None = None,
        config: dict[str, Any] | None = None,
    ) -> None:
        if not isinstance(algorithm, Algorithm):
            raise TypeError(
                f"algorithm must be a hexrl.algorithms.Algorithm, got {type(algorithm).__name__}"
            )
        check_positive_int("total_frames", total_frames)
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise TypeError(f"seed must be an int >= 0, got {seed!r} ({type(seed).__name__})")
        if seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed}")
        for i, hook in enumerate(hooks):
            if not isinstance(hook, Hook):
                raise TypeError(f"hooks[{i}] must be a hexrl.hooks.Hook, got {type(hook).__name__}")
        self.algorithm = algorithm
        self.total_frames = total_frames
        self.hooks = list(hooks)
        self.seed = seed
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.config = config
        self.iteration = 0
        """Algorithm steps done."""
        self.elapsed = 0.0
        """Wall-clock seconds spent in iterations, summed over resumed sessions."""
        self.frames_before = 0
        """`frames` before the latest step, so hooks can tell which multiples it crossed."""
        self.metrics: dict[str, float] = {}
        """The latest iteration's metrics so far (hooks see the algorithm's in `post_steps`)."""
        self.stop_reason: str | None = None
        self._seeded = False
        self._checkpoint_keep: int | None = None
        self._checkpoint_now = False
        self._checkpoint_at_end = False
        self._last_checkpoint: int | None = None

    @property
    def frames(self) -> int:
        """Frames the algorithm has spent."""
        return self.algorithm.frames

    @property
    def finished(self) -> bool:
        """The budget is spent or a hook called `stop`."""
        return self.frames >= self.total_frames or self.stop_reason is not None

    def stop(self, reason: str) -> None:
        """Ends training after the current iteration."""
        self.stop_reason = reason

    def request_checkpoint(self, *, keep: int = 3, at_end: bool = False) -> None:
        """Asks for a checkpoint after this iteration's hooks (or, with `at_end`, also one
        when training ends), keeping the newest `keep` files.

        Raises:
            RuntimeError: the trainer has no `run_dir`.
        """
        if self.run_dir is None:
            raise RuntimeError("checkpoints need a run_dir: pass Trainer(..., run_dir=...)")
        check_positive_int("keep", keep)
        self._checkpoint_keep = keep
        if at_end:
            self._checkpoint_at_end = True
        else:
            self._checkpoint_now = True

    def _seed(self) -> None:
        random.seed(self.seed)
        np.random.seed(self.seed)
        torch.manual_seed(self.seed)
        self.algorithm.set_seed(self.seed)
        self._seeded = True

    def train(self) -> dict[str, float]:
        """Trains until the budget is spent or a hook stops it.

        Returns:
            The last iteration's metrics (empty if the budget was already spent).

        Raises:
            FileExistsError: a new run's `run_dir` already holds another run's checkpoints.
        """
        if not self._seeded:
            if self.run_dir is not None and checkpoint.list_checkpoints(self.run_dir):
                raise FileExistsError(
                    f"run_dir {self.run_dir} already holds a run; continue it with "
                    f"Trainer.resume({str(self.run_dir)!r}, ...) (a config's run: "
                    "hexrl.builders.resume or `hexrl train --resume`) or choose another run_dir"
                )
            self._seed()
        for hook in self.hooks:
            hook.setup(self)
        try:
            while not self.finished:
                self._iterate()
            if self._checkpoint_at_end and self._last_checkpoint != self.frames:
                self.save_checkpoint()
        finally:
            for hook in self.hooks:
                hook.shutdown(self)
        return self.metrics

    def _iterate(self) -> None:
        start = time.perf_counter()
        self.frames_before = frames_before = self.frames
        self.metrics = {}
        for hook in self.hooks:
            self.metrics.update(hook.pre_steps_log(self) or {})
        step_start = time.perf_counter()
        self.metrics.update(self.algorithm.step())
        step_seconds = time.perf_counter() - step_start
        if self.frames <= frames_before:
            raise RuntimeError(
                f"{type(self.algorithm).__name__}.step() spent no frames "
                f"(frames stayed at {self.frames}); an algorithm must advance `frames`"
            )
        self.iteration += 1
        for hook in self.hooks:
            self.metrics.update(hook.post_steps(self) or {})
        seconds = time.perf_counter() - start
        self.elapsed += seconds
        self.metrics["time/frames_per_second"] = (self.frames - frames_before) / step_seconds
        self.metrics["time/elapsed"] = self.elapsed
        for hook in self.hooks:
            hook.post_steps_log(self, self.metrics)
        if self._checkpoint_now:
            self.save_checkpoint()

    def save_checkpoint(self) -> Path:
        """Writes a checkpoint now (after every hook's `checkpoint`, which flushes its files).

        Raises:
            RuntimeError: the trainer has no `run_dir`.
        """
        if self.run_dir is None:
            raise RuntimeError("checkpoints need a run_dir: pass Trainer(..., run_dir=...)")
        for hook in self.hooks:
            hook.checkpoint(self)
        payload = {
            "format": checkpoint.FORMAT,
            "frames": self.frames,
            "trainer": {
                "total_frames": self.total_frames,
                "seed": self.seed,
                "iteration": self.iteration,
                "elapsed": self.elapsed,
                "stop_reason": self.stop_reason,
            },
            "algorithm": self.algorithm.state_dict(),
            "hooks": [[type(hook).__name__, hook.state_dict()] for hook in self.hooks],
            "rng": checkpoint.rng_state(),
            "config": self.config,
        }
        path = checkpoint.save(self.run_dir, payload, keep=self._checkpoint_keep or 3)
        self._checkpoint_now = False
        self._last_checkpoint = self.frames
        return path

    def load_checkpoint(self, payload: dict[str, Any]) -> None:
        """Restores a checkpoint's state into this trainer, its algorithm and its hooks.

        Hooks get their states back by position; a hook without state (most) may be added,
        dropped or swapped for another.

        Raises:
            ValueError: a hook with saved state has no hook of its type at its position.
        """
        self.algorithm.load_state_dict(payload["algorithm"])
        for i, (name, state) in enumerate(payload["hooks"]):
            hook = self.hooks[i] if i < len(self.hooks) else None
            if state and (hook is None or type(hook).__name__ != name):
                got = type(hook).__name__ if hook is not None else "no hook"
                raise ValueError(f"hooks[{i}] must be a {name} to take its saved state, got {got}")
            if hook is not None and state:
                hook.load_state_dict(state)
        counters = payload["trainer"]
        self.seed = counters["seed"]
        self.iteration = counters["iteration"]
        self.elapsed = counters["elapsed"]
        self.stop_reason = counters["stop_reason"]  # an early-stopped run stays stopped
        checkpoint.set_rng_state(payload["rng"])
        self._seeded = True
        self._last_checkpoint = self.frames
        self.frames_before = self.frames

    @classmethod
    def resume(
        cls,
        run_dir: str | Path,
        *,
        algorithm: Algorithm | None = None,
        hooks: Sequence[Hook] | None = None,
        total_frames: int | None = None,
        build: Callable[[dict[str, Any]], tuple[Algorithm, list[Hook]]] | None = None,
    ) -> Trainer:
        """Continues a run from its newest readable checkpoint.

        A run built from a config is rebuilt from the config saved in the checkpoint by
        `build` (`hexrl.builders.build_run`; `hexrl.builders.resume(run_dir)` passes it); one
        composed in Python needs `algorithm` and `hooks` built as they were the first time.
        Call `train()` on the result.

        Args:
            run_dir: the run's directory.
            algorithm: the algorithm to load the state into; default: `build(config)`.
            hooks: the hooks; default: `build(config)`'s (or none, with `algorithm`).
            total_frames: a new budget; default: the checkpoint's.
            build: turns the checkpoint's config into the algorithm and hooks.

        Raises:
            CheckpointError: the run has no readable checkpoint.
            ValueError: neither `algorithm` nor (for a run with a config) `build` was given.
        """
        path, payload = checkpoint.load_latest(run_dir)
        counters = payload["trainer"]
        config = payload["config"]
        if algorithm is None:
            if config is None:
                raise ValueError(
                    f"{path} has no config (the run was composed in Python): pass the "
                    "algorithm and hooks to Trainer.resume(run_dir, algorithm=..., hooks=...)"
                )
            if build is None:
                raise ValueError(
                    f"{path} was built from a config: resume it with "
                    "hexrl.builders.resume(run_dir), or pass build=hexrl.builders.build_run "
                    "(or algorithm=...)"
                )
            algorithm, built_hooks = build(config)
            hooks = built_hooks if hooks is None else hooks
        trainer = cls(
            algorithm,
            total_frames or counters["total_frames"],
            hooks=hooks or (),
            seed=counters["seed"],
            run_dir=run_dir,
            config=config,
        )
        trainer.load_checkpoint(payload)
        return trainer
