"""Hooks: small objects the trainer calls at named points of its loop.

The points keep TorchRL's `Trainer` names where they mean the same thing:

- `setup(trainer)`: once before the first iteration of `train()` (also after a resume).
- `pre_steps_log(trainer) -> dict | None`: before `algorithm.step()`; returned metrics are
  logged with the iteration's.
- `post_steps(trainer) -> dict | None`: after the step; `trainer.metrics` holds the step's
  metrics; returned metrics (e.g. an evaluation's) join them.
- `post_steps_log(trainer, metrics)`: the iteration's complete metrics, to log or act on.
- `checkpoint(trainer)`: a checkpoint is about to be written; flush files to disk.
- `shutdown(trainer)`: once after training, also after an error.

A hook with state of its own returns it from `state_dict()` and gets it back in
`load_state_dict()`. Writing one takes a few lines:

    >>> class PrintHeadline(Hook):
    ...     def post_steps_log(self, trainer, metrics):
    ...         name = trainer.algorithm.headline()  # e.g. train/best_distance
    ...         print(f"{trainer.frames} frames: {name} {metrics.get(name, float('nan')):.2f}")
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm  # not tqdm.auto: in Jupyter it wants ipywidgets, and warns without

from hexrl import portable
from hexrl._checks import check_choice, check_positive_int
from hexrl.algorithms.archive import GridArchive
from hexrl.algorithms.evaluation import evaluate_policy
from hexrl.algorithms.sampling import Reevaluator, corrected_archive, corrected_metrics, median
from hexrl.checkpoint import write_atomic
from hexrl.envs.contract import has_repeated_starts, is_task_env

if TYPE_CHECKING:
    from torchrl.envs import EnvBase

    from hexrl.trainer import Trainer


class Hook:
    """Does nothing at every hook point; subclasses override the points they need."""

    def setup(self, trainer: Trainer) -> None:
        pass

    def pre_steps_log(self, trainer: Trainer) -> dict[str, float] | None:
        return None

    def post_steps(self, trainer: Trainer) -> dict[str, float] | None:
        return None

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        pass

    def checkpoint(self, trainer: Trainer) -> None:
        pass

    def shutdown(self, trainer: Trainer) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


def _run_path(trainer: Trainer, name: str, given: str | Path | None) -> Path:
    if given is not None:
        return Path(given)
    if trainer.run_dir is None:
        raise RuntimeError(f"this hook writes {name!r}: give it a path or the trainer a run_dir")
    return trainer.run_dir / name


class _Every:
    """Due at every multiple of `every` frames, counted from frame 0 (so also after resume)."""

    def __init__(self, name: str, every: int) -> None:
        check_positive_int(name, every)
        self.every = every

    def due(self, frames_before: int, frames: int) -> bool:
        return frames // self.every > frames_before // self.every


class TensorBoard(Hook):
    """Logs every metric as a scalar against frames, the hyper-parameters once, and the
    algorithm's `images()` every `image_every` frames, via TorchRL's `TensorboardLogger`.

    A resumed run purges what the interrupted one logged after its checkpoint, so its curves
    continue at the checkpoint's frame without duplicated points.

    Args:
        log_dir: default `RUN_DIR/tensorboard`.
        image_every: frames between image logs; None: only at the end.
    """

    def __init__(self, log_dir: str | Path | None = None, *, image_every: int | None = None):
        self.log_dir = log_dir
        self.images = _Every("image_every", image_every) if image_every is not None else None
        self.logger = None

    def setup(self, trainer: Trainer) -> None:
        # Imported here: TensorBoard's writer costs a second of import time to every command.
        from hexrl._tensorboard import ResumableTensorboardLogger

        path = _run_path(trainer, "tensorboard", self.log_dir)
        # A fresh run purges nothing; a resumed one everything after its checkpoint's frame.
        purge = trainer.frames + 1 if trainer.frames > 0 else None
        self.logger = ResumableTensorboardLogger(path, purge_step=purge)
        if trainer.frames == 0 and trainer.config is not None:
            self.logger.log_hparams(_flatten(trainer.config))

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        for name, value in metrics.items():
            self.logger.log_scalar(name, value, step=trainer.frames)
        if self.images is not None and self.images.due(trainer.frames_before, trainer.frames):
            self._log_images(trainer)

    def _log_images(self, trainer: Trainer) -> None:
        for name, image in trainer.algorithm.images().items():
            self.logger.experiment.add_image(name, image, global_step=trainer.frames)

    def checkpoint(self, trainer: Trainer) -> None:
        self.logger.experiment.flush()

    def shutdown(self, trainer: Trainer) -> None:
        if self.logger is not None:
            self._log_images(trainer)
            self.logger.experiment.close()


def _flatten(config: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """`{"a": {"b": 1}}` to `{"a/b": 1}`; lists and None become strings (TensorBoard's
    hyper-parameters are numbers, strings or booleans)."""
    flat: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}/"))
        else:
            ok = isinstance(value, int | float | str | bool)
            flat[f"{prefix}{key}"] = value if ok else str(value)
    return flat


class _JsonLines(Hook):
    """Appends JSON records to a `RUN_DIR` file, one per line, that a resumed run cuts back
    to its checkpoint's frame.

    Written by hand, not with TorchRL's `CSVLogger`, which keeps one file per scalar and can't
    be cut back to a checkpoint: a resumed run drops the lines logged after its checkpoint.
    """

    filename = ""

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = path
        self._file = None

    def setup(self, trainer: Trainer) -> None:
        path = _run_path(trainer, self.filename, self.path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists():
            self._truncate(path, trainer.frames)
        self._file = path.open("a")

    @staticmethod
    def _truncate(path: Path, frames: int) -> None:
        kept = []
        for line in path.read_text().splitlines(keepends=True):
            try:
                record = json.loads(line)
            except json.JSONDecodeError:  # the half-written last line of a killed run
                continue
            if line.endswith("\n") and record["frames"] <= frames:
                kept.append(line)
        write_atomic(path, lambda f: f.write("".join(kept).encode()))

    def write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()

    def checkpoint(self, trainer: Trainer) -> None:
        os.fsync(self._file.fileno())

    def shutdown(self, trainer: Trainer) -> None:
        if self._file is not None:
            self._file.close()


class MetricsFile(_JsonLines):
    """Appends one JSON line per iteration (`frames`, `iteration` and every metric) to
    `RUN_DIR/metrics.jsonl`; `pandas.read_json(path, lines=True)` loads it. A resumed run
    drops the lines logged after its checkpoint.

    Args:
        path: default `RUN_DIR/metrics.jsonl`.
    """

    filename = "metrics.jsonl"

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        self.write({"frames": trainer.frames, "iteration": trainer.iteration, **metrics})


class EliteLog(_JsonLines):
    """Every `every` frames and at the end, appends the fitnesses of the solutions the
    algorithm keeps (`Algorithm.elite_fitness()`: MAP-Elites' elites, descending) to
    `RUN_DIR/elites.jsonl` as `{"frames": F, "fitness": [...]}`; nothing for an algorithm
    that keeps one policy. A study counts from it how many elites beat PPO's median at each
    frame, which the newest checkpoints alone can't tell.

    Args:
        every: frames between records.
        path: default `RUN_DIR/elites.jsonl`.
    """

    filename = "elites.jsonl"

    def __init__(self, every: int, path: str | Path | None = None) -> None:
        super().__init__(path)
        self.schedule = _Every("every", every)

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        if not (self.schedule.due(trainer.frames_before, trainer.frames) or trainer.finished):
            return
        fitness = trainer.algorithm.elite_fitness()
        if fitness is not None:
            self.write({"frames": trainer.frames, "fitness": fitness.tolist()})


class Progress(Hook):
    """A tqdm bar: frames done of the total, frames/s, ETA and the latest value of `metric`.

    Silent when stderr is not a terminal (tqdm's `disable=None`), so logs stay clean.

    Args:
        metric: the metric shown after the bar; default the algorithm's headline metric
            (`Algorithm.headline()`, e.g. `train/best_distance` for MAP-Elites on a robot).
        disable: True hides the bar, False forces it; None decides by the terminal.
    """

    def __init__(self, metric: str | None = None, *, disable: bool | None = None):
        self.metric = metric
        self.disable = disable
        self._bar = None

    def setup(self, trainer: Trainer) -> None:
        if self.metric is None:
            self.metric = trainer.algorithm.headline()
        self._bar = tqdm(
            total=trainer.total_frames,
            initial=trainer.frames,
            unit="frame",
            unit_scale=True,
            dynamic_ncols=True,
            disable=self.disable,
        )

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        if trainer.frames > self._bar.total:  # the last step overshoots the budget
            self._bar.total = trainer.frames
        if self.metric in metrics:
            self._bar.set_postfix_str(f"{self.metric} {metrics[self.metric]:.3f}", refresh=False)
        self._bar.update(trainer.frames - self._bar.n)

    def shutdown(self, trainer: Trainer) -> None:
        if self._bar is not None:
            self._bar.close()


class Checkpoint(Hook):
    """Checkpoints every `every` frames (None: never in between) and when training ends,
    keeping the newest `keep`.

    The trainer writes it after the iteration's hooks ran (`Trainer.save_checkpoint`): the
    algorithm's state, the trainer's counters, every generator's state and the config, to
    `RUN_DIR/checkpoints/frames_<frames>.pt`, atomically.
    """

    def __init__(self, every: int | None, *, keep: int = 3) -> None:
        self.schedule = _Every("every", every) if every is not None else None
        check_positive_int("keep", keep)
        self.keep = keep

    def setup(self, trainer: Trainer) -> None:
        trainer.request_checkpoint(keep=self.keep, at_end=True)

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        if self.schedule is not None and self.schedule.due(trainer.frames_before, trainer.frames):
            trainer.request_checkpoint(keep=self.keep)


class Evaluation(Hook):
    """Every `every` frames, runs the algorithm's current (deterministic) policy for
    `episodes` episodes and returns `eval/<metric>` (their mean) and `eval/<metric>_min`.

    By default the evaluation env is the training task env's copy with `episodes` envs
    (`env.like`: the same robot, controller, backend and reset noise), and the metric is its
    fitness (the robots': distance in metres). It is reseeded with `seed` before each
    evaluation: every evaluation starts from the same states, so the numbers are comparable
    across time and bitwise reproducible. Its frames are not charged to the budget.

    Args:
        every: frames between evaluations.
        episodes: episodes per evaluation (one env each).
        seed: the evaluation env's seed.
        make_env: builds the evaluation env of batch `[episodes]` from `episodes`; default the
            training env's `like(episodes)`; needed for an env off the task contract.
        fitness_key: where that env reports an episode's score at its `done`; default the
            task env's `fitness_key`.
        metric: the metric's name after `eval/`; default `fitness_key`.
        max_steps: the longest episode; default the task env's `episode_steps`.
    """

    def __init__(
        self,
        every: int,
        *,
        episodes: int = 1,
        seed: int = 0,
        make_env: Callable[[int], EnvBase] | None = None,
        fitness_key: str | None = None,
        metric: str | None = None,
        max_steps: int | None = None,
    ) -> None:
        self.schedule = _Every("every", every)
        check_positive_int("episodes", episodes)
        if max_steps is not None:
            check_positive_int("max_steps", max_steps)
        self.episodes = episodes
        self.seed = seed
        self.make_env = make_env
        self.fitness_key, self.metric, self.max_steps = fitness_key, metric, max_steps
        self.env = None

    def setup(self, trainer: Trainer) -> None:
        if self.make_env is not None:
            self.env = self.make_env(self.episodes)
        else:
            train_env = trainer.algorithm.env
            if not is_task_env(train_env):
                raise ValueError(
                    f"Evaluation needs make_env for {type(train_env).__name__}, which does not "
                    "implement the task contract (hexrl.envs.contract)"
                )
            self.env = train_env.like(self.episodes)
        task = is_task_env(self.env)
        self.fitness_key = self.fitness_key or (self.env.fitness_key if task else None)
        self.max_steps = self.max_steps or (self.env.episode_steps if task else None)
        if self.fitness_key is None or self.max_steps is None:
            raise ValueError(
                f"Evaluation needs fitness_key and max_steps for {type(self.env).__name__}, "
                "which does not implement the task contract (hexrl.envs.contract)"
            )
        self.metric = self.metric or self.fitness_key

    def post_steps(self, trainer: Trainer) -> dict[str, float] | None:
        if not (self.schedule.due(trainer.frames_before, trainer.frames) or trainer.finished):
            return None
        self.env.set_seed(self.seed)
        score = evaluate_policy(
            self.env,
            trainer.algorithm.policy(),
            fitness_key=self.fitness_key,
            max_steps=self.max_steps,
        ).fitness
        name = f"eval/{self.metric}"
        return {name: portable.mean(score), f"{name}_min": float(score.min())}

    def shutdown(self, trainer: Trainer) -> None:
        if self.env is not None:
            self.env.close(raise_if_closed=False)


class Reevaluation(Hook):
    """Every `every` frames (and at the end), runs what the algorithm has found from the same
    `samples` seeded starts of the env's reset noise and logs `corrected/` metrics: what its
    policies do, not what one noisy episode each made them look (Flageat & Cully's Uncertain
    Quality-Diversity; QDax's `reevaluation_function`, whose default summary is the median).

    With an archive (MAP-Elites): every elite runs from each start, and a corrected archive
    (the same grid and QD offset) takes each elite at its median fitness and median
    descriptor, the fitter staying where two land in one cell
    (`hexrl.algorithms.sampling.corrected_archive`): `corrected/max_fitness`,
    `corrected/mean_fitness`, `corrected/num_elites`, `corrected/coverage`,
    `corrected/qd_score`, `corrected/qd_score_loss` (the percent of the logged archive's QD
    score the correction takes away) and `corrected/fitness` (the corrected archive's best).
    Otherwise the algorithm's `policy()` (PPO's mean action, random search's best) runs from
    the same starts: `corrected/fitness`, their median, and `corrected/fitness_mean`.

    Sample k always starts as env k of the training env's `like(samples, seed=seed)`, so every
    call, run and algorithm meets the same starts. Its frames are not charged to the budget;
    `corrected/frames` says how many one call simulated, `time/reevaluation_seconds` how long
    it took.

    Args:
        every: frames between reevaluations.
        samples: starts per policy (the Uncertain QD papers use 512 for final archives).
        seed: the starts' seed.
        chunk: elites per batch of episodes (`chunk * samples` envs); default about 256
            envs' worth.
    """

    def __init__(
        self, every: int, *, samples: int = 32, seed: int = 0, chunk: int | None = None
    ) -> None:
        self.schedule = _Every("every", every)
        check_positive_int("samples", samples)
        if chunk is not None:
            check_positive_int("chunk", chunk)
        self.samples, self.seed = samples, seed
        self.chunk = chunk or max(1, 256 // samples)
        self.reevaluator = self.env = None

    def setup(self, trainer: Trainer) -> None:
        algorithm = trainer.algorithm
        if not has_repeated_starts(algorithm.env):
            raise ValueError(
                f"Reevaluation needs a task env with repeated starts (hexrl.envs.contract), "
                f"got {type(algorithm.env).__name__}"
            )
        if isinstance(getattr(algorithm, "archive", None), GridArchive):
            self.reevaluator = Reevaluator(
                algorithm.env, algorithm.mlp, self.samples, self.seed, self.chunk
            )
        else:
            self.env = algorithm.env.like(self.samples, seed=self.seed)

    def post_steps(self, trainer: Trainer) -> dict[str, float] | None:
        if not (self.schedule.due(trainer.frames_before, trainer.frames) or trainer.finished):
            return None
        start = time.perf_counter()
        frames = trainer.algorithm.env.frames_per_episode * self.samples
        if self.reevaluator is not None:
            archive = trainer.algorithm.archive
            if not archive.num_elites:
                return None
            fitness, descriptor = self.reevaluator(archive.params[archive.filled])
            corrected = corrected_archive(archive, fitness, descriptor)
            metrics = corrected_metrics(archive, corrected)
            metrics["corrected/frames"] = float(frames * len(fitness))
        else:
            self.env.set_seed(self.seed)
            fitness = evaluate_policy(self.env, trainer.algorithm.policy()).fitness  # [S]
            metrics = {
                "corrected/fitness": float(median(fitness)),
                "corrected/fitness_mean": portable.mean(fitness),
                "corrected/frames": float(frames),
            }
        return {**metrics, "time/reevaluation_seconds": time.perf_counter() - start}

    def shutdown(self, trainer: Trainer) -> None:
        if self.reevaluator is not None:
            self.reevaluator.close()
        if self.env is not None:
            self.env.close(raise_if_closed=False)


class Video(Hook):
    """Every `every` frames (and at the end), renders one episode of the algorithm's current
    policy and logs it to TensorBoard as an animated GIF under `tag` (TensorBoard's Images
    tab plays it), captioned with the time and the distance walked.

    The episode runs on a one-env copy of the training env (`env.like(1)`) reseeded with
    `seed` each time, as `Evaluation`'s do; its frames are not charged to the budget. Needs a
    `TensorBoard` hook in the same trainer and a robot env (`LocomotionEnv`).

    Args:
        every: frames between videos.
        seed: the episode env's seed.
        width, height: the frames' size in pixels (small: a GIF of 167 frames of 240 x 180
            is about 1 MB).
        fps: the frame rate to approach, at real-time speed (`hexrl.render.frame_stride`).
        tag: the TensorBoard tag.
    """

    def __init__(
        self,
        every: int,
        *,
        seed: int = 0,
        width: int = 240,
        height: int = 180,
        fps: float = 30.0,
        tag: str = "eval/video",
    ) -> None:
        self.schedule = _Every("every", every)
        self.seed, self.size, self.fps, self.tag = seed, (width, height), fps, tag
        self.env = self.scene = self.tensorboard = None

    def setup(self, trainer: Trainer) -> None:
        from hexrl.envs.locomotion import LocomotionEnv
        from hexrl.render.scene import Scene

        self.tensorboard = next((h for h in trainer.hooks if isinstance(h, TensorBoard)), None)
        if self.tensorboard is None:
            raise ValueError("the Video hook logs to TensorBoard: add a TensorBoard hook too")
        env = trainer.algorithm.env
        if not isinstance(env, LocomotionEnv):
            raise ValueError(
                f"the Video hook draws hexrl's robots, the training env is {type(env).__name__}"
            )
        self.env = env.like(1)
        width, height = self.size
        self.scene = Scene(env.robot, width=width, height=height)

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        if not (self.schedule.due(trainer.frames_before, trainer.frames) or trainer.finished):
            return
        from tensorboard.compat.proto.summary_pb2 import Summary

        from hexrl.render.recording import record_episodes
        from hexrl.render.video import encode, episode_frames, frame_stride

        self.env.set_seed(self.seed)
        recording = record_episodes(self.env, trainer.algorithm.policy())
        frames = episode_frames(self.scene, recording, 0, fps=self.fps)
        _, rate = frame_stride(recording.control_dt, self.fps)
        _, height, width, channels = frames.shape
        # The summary torch's `SummaryWriter.add_video` writes, encoded with imageio: torch
        # encodes with `moviepy.editor`, which moviepy 2 no longer has.
        image = Summary.Image(height=height, width=width, colorspace=channels,
                              encoded_image_string=encode(frames, ".gif", rate))  # fmt: skip
        summary = Summary(value=[Summary.Value(tag=self.tag, image=image)])
        # SummaryWriter's public file_writer, which add_video writes through too.
        self.tensorboard.logger.experiment.file_writer.add_summary(summary, trainer.frames)

    def shutdown(self, trainer: Trainer) -> None:
        if self.scene is not None:
            self.scene.close()
        if self.env is not None:
            self.env.close(raise_if_closed=False)


class EarlyStop(Hook):
    """Stops training once any condition holds: frames, wall-clock seconds (summed over
    resumed sessions), or `metric` reaching `threshold`.

    Args:
        max_frames: stop after this many frames.
        max_seconds: stop after this many seconds of training.
        metric: a metric tag, e.g. "eval/distance"; needs `threshold`.
        threshold: stop when `metric` is >= it (`mode="max"`) or <= it (`mode="min"`).
        mode: "max" or "min".
    """

    def __init__(
        self,
        *,
        max_frames: int | None = None,
        max_seconds: float | None = None,
        metric: str | None = None,
        threshold: float | None = None,
        mode: str = "max",
    ) -> None:
        if max_frames is not None:
            check_positive_int("max_frames", max_frames)
        if max_seconds is not None and not max_seconds > 0:
            raise ValueError(f"max_seconds must be > 0, got {max_seconds!r}")
        if (metric is None) != (threshold is None):
            raise ValueError(
                f"metric and threshold go together, got metric={metric!r}, threshold={threshold!r}"
            )
        check_choice("mode", mode, ["max", "min"])
        self.max_frames, self.max_seconds = max_frames, max_seconds
        self.metric, self.threshold, self.mode = metric, threshold, mode

    def post_steps_log(self, trainer: Trainer, metrics: dict[str, float]) -> None:
        if self.max_frames is not None and trainer.frames >= self.max_frames:
            trainer.stop(f"max_frames: {trainer.frames} >= {self.max_frames}")
        elif self.max_seconds is not None and trainer.elapsed >= self.max_seconds:
            trainer.stop(f"max_seconds: {trainer.elapsed:.1f} >= {self.max_seconds}")
        elif self.metric is not None and self.metric in metrics:
            value = metrics[self.metric]
            reached = value >= self.threshold if self.mode == "max" else value <= self.threshold
            if reached and math.isfinite(value):
                trainer.stop(f"{self.metric}: {value} reached {self.threshold}")


__all__ = [
    "Checkpoint",
    "EarlyStop",
    "EliteLog",
    "Evaluation",
    "Hook",
    "MetricsFile",
    "Progress",
    "TensorBoard",
    "Video",
]
