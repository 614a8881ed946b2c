"""The archive as a picture: a D-dimensional grid drawn as nested 2-D grids (as the
archive in the paper's Fig. 2, right).

Descriptor dimensions pair up by level: dimensions 0 and 1 choose the outer square (rows,
columns), 2 and 3 the square inside it, and so on; an odd last dimension splits the innermost
level into rows only. For the hexapod's 6-D descriptor that is legs 0 and 1 outer, 2 and 3
middle, 4 and 5 the cell; for the Ant's 4-D one, two levels. Colour is the elite's fitness
(viridis, from the archive's lowest to its highest); empty cells are light grey.
"""

from __future__ import annotations

from pathlib import Path

import torch

from hexrl.algorithms.archive import GridArchive
from hexrl.checkpoint import write_atomic

_EMPTY = 0.9
"""Grey level of an empty cell."""


def _grid(archive: GridArchive) -> torch.Tensor:
    """`[b^R, b^C]` fitness (NaN where empty), R = ceil(D / 2) row levels and C = floor(D / 2)
    column levels, outer level first."""
    d, b = archive.descriptor_dim, archive.bins
    fitness = torch.where(archive.filled, archive.fitness, float("nan"))
    rows, cols = list(range(0, d, 2)), list(range(1, d, 2))
    return fitness.view([b] * d).permute(*rows, *cols).reshape(b ** len(rows), b ** len(cols))


def archive_image(archive: GridArchive, cell_pixels: int = 4) -> torch.Tensor:
    """The archive as a `[3, H, W]` float image in [0, 1], H = cell_pixels * b^ceil(D/2) and
    W = cell_pixels * b^floor(D/2) (for 6-D, b^3 cells a side).

    White lines separate the outer squares, grey ones the squares of the levels inside them.
    """
    from matplotlib import colormaps  # imported on use: matplotlib's import is slow

    grid = _grid(archive)
    filled = ~torch.isnan(grid)
    low = grid[filled].min() if filled.any() else torch.tensor(0.0)
    high = grid[filled].max() if filled.any() else torch.tensor(1.0)
    scaled = ((grid - low) / (high - low).clamp(min=1e-9)).nan_to_num(0.0)
    rgb = torch.from_numpy(colormaps["viridis"](scaled.numpy())[..., :3]).to(torch.float32)
    rgb[~filled] = _EMPTY
    image = rgb.repeat_interleave(cell_pixels, 0).repeat_interleave(cell_pixels, 1)
    b = archive.bins
    levels = (archive.descriptor_dim + 1) // 2
    # Inner levels' lines first, so that the outer squares' lines, which fall on some of them,
    # are drawn over them: (level, width in pixels, grey level); the innermost has none.
    for level in range(levels - 2, -1, -1):
        width, grey = (2, 1.0) if level == 0 else (1, 0.6)
        for axis, side in ((0, grid.shape[0]), (1, grid.shape[1])):
            every = side // b ** (level + 1)  # cells between this level's lines
            if every < 1 or side <= every:
                continue
            for k in range(every, side, every):
                at = k * cell_pixels
                if axis == 0:
                    image[at : at + width, :] = grey
                else:
                    image[:, at : at + width] = grey
    return image.permute(2, 0, 1).contiguous()


def archive_figure(
    archive: GridArchive, *, title: str = "", fitness: str = "fitness", unit: str = ""
):
    """The picture with a colour bar labelled `fitness` and its `unit` (the task contract's
    `fitness_key` and `fitness_unit`, e.g. "distance (m)"), as a matplotlib `Figure` (no
    pyplot, so no display or global state is involved)."""
    from matplotlib import cm, colors
    from matplotlib.figure import Figure

    image = archive_image(archive).permute(1, 2, 0).numpy()
    grid = _grid(archive)
    filled = ~torch.isnan(grid)
    low = float(grid[filled].min()) if filled.any() else 0.0
    high = float(grid[filled].max()) if filled.any() else 1.0
    fig = Figure(figsize=(6.4, 5.6))
    ax = fig.subplots()
    ax.imshow(image)
    ax.set_xticks([]), ax.set_yticks([])
    d = archive.descriptor_dim
    ax.set_xlabel(f"descriptor dims {', '.join(map(str, range(1, d, 2)))}: outer to inner columns")
    ax.set_ylabel(f"dims {', '.join(map(str, range(0, d, 2)))}: outer to inner rows")
    mappable = cm.ScalarMappable(colors.Normalize(low, high), cmap="viridis")
    fig.colorbar(mappable, ax=ax, label=f"{fitness} ({unit})" if unit else fitness)
    ax.set_title(title or f"{archive.num_elites} elites, coverage {archive.coverage:.1%}")
    return fig


def save_figure(fig, path: str | Path) -> Path:
    """Writes a matplotlib figure to a PNG file, atomically."""
    path = Path(path)
    write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=120, bbox_inches="tight"))
    return path


def save_archive_figure(archive: GridArchive, path: str | Path, *, title: str = "") -> Path:
    """Writes `archive_figure` to a PNG file, atomically."""
    return save_figure(archive_figure(archive, title=title), path)
