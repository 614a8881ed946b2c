"""Gallery: far-apart elites of an archive, drawn side by side."""

from __future__ import annotations

import numpy as np
import torch

from hexrl.algorithms.archive import GridArchive
from hexrl.render.recording import record_episodes
from hexrl.render.scene import Scene
from hexrl.render.video import episode_frames, frame_stride, tile


def diverse_cells(archive: GridArchive, num: int, *, seed: int = 0) -> list[int]:
    """`num` cells of far-apart elites: the fittest elite of each of `num` k-means clusters of
    the elites' descriptors (scipy's `kmeans2`, k-means++ starts seeded by `seed`), fittest
    first.

    Raises:
        ValueError: `num` below 1, or more than the archive's elites (none: an empty archive).
    """
    from scipy.cluster.vq import kmeans2

    if not isinstance(num, int) or num < 1:
        raise ValueError(f"num must be an int >= 1, got {num!r}")
    cells = archive.filled.nonzero().flatten()
    if len(cells) < num:
        what = "the archive is empty" if not len(cells) else f"the archive has {len(cells)}"
        raise ValueError(f"a gallery of {num} needs {num} elites; {what}")
    descriptor = archive.descriptor[cells].double().numpy()
    fitness = archive.fitness[cells]
    if num == len(cells):
        chosen = cells
    else:
        _, label = kmeans2(descriptor, num, minit="++", seed=seed)
        label = torch.from_numpy(label)
        # A cluster k-means left empty gives no cell; the rest of the fittest fill its place.
        chosen = [cells[label == k][fitness[label == k].argmax()] for k in label.unique()]
        rest = [c for c in cells[fitness.argsort(descending=True)] if c not in chosen]
        chosen = torch.stack([*chosen, *rest[: num - len(chosen)]])
    order = archive.fitness[chosen].argsort(descending=True)
    return chosen[order].tolist()


def gallery_frames(
    algorithm,
    cells: list[int],
    env,
    *,
    width: int = 320,
    height: int = 240,
    fps: float = 30.0,
) -> tuple[np.ndarray, float]:
    """The elites of `cells` walking side by side, each captioned with its cell, descriptor
    and distance: `([F, H', W', 3] uint8, frames per second)`.

    Args:
        algorithm: a MAP-Elites algorithm (its `policy(cell)` and `archive`).
        cells: which elites, e.g. `diverse_cells(algorithm.archive, 6)`.
        env: a robot env with one env per cell (`env.like(len(cells))`).
        width, height: one tile's size.
    """
    if env.batch_size[0] != len(cells):
        raise ValueError(f"env must have one env per cell ({len(cells)}), got {env.batch_size[0]}")
    params = algorithm.archive.params[torch.tensor(cells)]  # [P, n]

    def policy(observation: torch.Tensor) -> torch.Tensor:  # env i acts with elite i
        return algorithm.mlp(params, observation[:, None])[:, 0]

    recording = record_episodes(env, policy)
    _, rate = frame_stride(recording.control_dt, fps)
    videos = []
    with Scene(recording.robot, width=width, height=height) as scene:
        for k, cell in enumerate(cells):
            d = " ".join(f"{x:.2f}" for x in recording.descriptor[k].tolist())
            videos.append(episode_frames(scene, recording, k, fps=fps, title=f"cell {cell}: {d}"))
    return tile(videos), rate
