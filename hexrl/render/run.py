"""A run's policy, or its archive's gallery, as a video file: what `hexrl render` does."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hexrl.render.recording import record_episodes
from hexrl.render.scene import Scene
from hexrl.render.video import check_video_path, episode_frames, frame_stride, write_video


def _env_for(config, episodes: int, seed: int):
    from hexrl.builders import build_env

    if config.env.is_gym:
        raise ValueError(
            f"render draws hexrl's robots; {config.env.name} is a Gymnasium env: record it with "
            "gymnasium.wrappers.RecordVideo on gymnasium.make(id, render_mode='rgb_array')"
        )
    threads = {"num_threads": 1} if config.env.backend == "mujoco" else {}  # a few episodes
    return build_env(config.env, seed=seed, num_envs=episodes, **threads)


def load_policy_file(path: str | Path) -> tuple[torch.nn.Module, dict[str, Any]]:
    """An exported TorchScript policy (`hexrl export`) and what it drives (`{"robot",
    "controller"}`, empty for a file exported without it).

    Raises:
        ValueError: not a TorchScript file.
    """
    from hexrl.policies import EXPORT_METADATA

    extra = {EXPORT_METADATA: ""}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # TorchScript, as in export
            module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
    except RuntimeError as error:
        raise ValueError(
            f"{path} is not a TorchScript policy (`hexrl export RUN_DIR` writes one): {error}"
        ) from error
    return module, json.loads(extra[EXPORT_METADATA] or "{}")


def render_policy(
    source: str | Path,
    out: str | Path,
    *,
    cell: int | None = None,
    episodes: int = 1,
    seed: int = 0,
    width: int = 480,
    height: int = 360,
    fps: float = 30.0,
    robot: str | None = None,
    controller: str | None = None,
) -> Path:
    """Renders `episodes` episodes of a run's best policy (or `cell`'s elite), or of an
    exported `policy.pt`, one after another, as `out` (.mp4 or .gif) at real-time speed.

    Args:
        source: a run directory (its newest checkpoint), or a TorchScript policy file.
        out: the video file, written atomically.
        cell: a MAP-Elites cell whose elite to render instead of the best.
        episodes: episodes, from the env's seeded starts (identical without reset noise).
        seed: seeds the env's reset noise.
        width, height: the frames' size in pixels.
        fps: the frame rate to approach (`frame_stride`).
        robot, controller: for a policy file exported without them; default the file's.

    Raises:
        ValueError: a bad argument, an empty cell, a policy file that does not say what it
            drives, an unwritable `out`.
        RenderError: no OpenGL context.
    """
    from hexrl.config import EnvConfig, RunConfig

    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    out = check_video_path(out)
    source = Path(source)
    if source.is_file():
        if cell is not None:
            raise ValueError(f"cell is for a run directory; {source} is one policy")
        policy, drives = load_policy_file(source)
        robot, controller = robot or drives.get("robot"), controller or drives.get("controller")
        if robot is None or controller is None:
            raise ValueError(
                f"{source} does not say which robot and controller it drives (exported before "
                "hexrl recorded them): pass robot and controller (--robot, --controller)"
            )
        config = RunConfig(env=EnvConfig(name=robot, controller=controller))
        name = source.name
    else:
        from hexrl.builders import load_run

        algorithm, config, _ = load_run(source)
        try:
            policy = algorithm.policy(cell)  # a module of its own
        finally:
            algorithm.close()  # its training env's threads and collectors
        best = "best" if cell is None else f"cell {cell}"
        name = f"{config.algorithm.name} {best}, {config.env.controller.replace('_', ' ')}"
    env = _env_for(config, episodes, seed)
    try:
        recording = record_episodes(env, policy)
    finally:
        env.close()
    _, rate = frame_stride(recording.control_dt, fps)
    with Scene(recording.robot, width=width, height=height) as scene:
        videos = [
            episode_frames(scene, recording, k, fps=fps,
                           title=name if episodes == 1 else f"{name}: episode {k + 1}")
            for k in range(episodes)
        ]  # fmt: skip
    return write_video(out, np.concatenate(videos), rate)


def render_gallery(
    run_dir: str | Path,
    out: str | Path,
    num: int,
    *,
    seed: int = 0,
    width: int = 320,
    height: int = 240,
    fps: float = 30.0,
) -> tuple[Path, list[int]]:
    """Renders `num` far-apart elites of a MAP-Elites run's archive side by side (the fittest
    of `num` descriptor clusters, `diverse_cells`) as `out`; returns it and the cells.

    Raises:
        ValueError: a run without an archive, more elites asked for than it holds, an
            unwritable `out`.
    """
    from hexrl.builders import load_run
    from hexrl.render.gallery import diverse_cells, gallery_frames

    out = check_video_path(out)
    algorithm, config, _ = load_run(run_dir)
    if getattr(algorithm, "archive", None) is None:
        algorithm.close()
        raise ValueError(
            f"a gallery needs an archive of elites (MAP-Elites); {run_dir} ran "
            f"{config.algorithm.name}"
        )
    env = None
    try:
        cells = diverse_cells(algorithm.archive, num, seed=seed)
        env = _env_for(config, num, seed)
        frames, rate = gallery_frames(algorithm, cells, env, width=width, height=height, fps=fps)
    finally:
        algorithm.close()  # its training env's threads and collectors
        if env is not None:
            env.close()
    return write_video(out, frames, rate), cells
