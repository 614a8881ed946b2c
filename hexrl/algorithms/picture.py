"""The archive as a picture: the 6-D grid drawn as nested 2-D grids (the paper's Fig. 3).

Legs pair up by level: legs 0 and 1 choose the outer square (rows, columns), legs 2 and 3 the
square inside it, legs 4 and 5 the cell. Colour is the elite's distance (viridis, from the
archive's lowest to its highest); empty cells are light grey.
"""

from __future__ import annotations

from pathlib import Path

import torch

from hexrl.algorithms.archive import GridArchive
from hexrl.checkpoint import write_atomic

_EMPTY = 0.9
"""Grey level of an empty cell."""


def _grid(archive: GridArchive) -> torch.Tensor:
    """`[b^L, b^L]` fitness (NaN where empty), L = D / 2 levels, outer level first."""
    d, b = archive.descriptor_dim, archive.bins
    if d % 2:
        raise ValueError(f"the picture pairs descriptor dimensions: D must be even, got {d}")
    fitness = torch.where(archive.filled, archive.fitness, float("nan"))
    rows, cols = list(range(0, d, 2)), list(range(1, d, 2))
    side = b ** (d // 2)
    return fitness.view([b] * d).permute(*rows, *cols).reshape(side, side)


def archive_image(archive: GridArchive, cell_pixels: int = 4) -> torch.Tensor:
    """The archive as a `[3, H, W]` float image in [0, 1], H = W = cell_pixels * b^3 for 6-D.

    White lines separate the outer squares, grey ones the middle ones.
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
    b, side = archive.bins, grid.shape[0]
    # (cells between lines, width in pixels, grey level): the middle squares' lines first, so
    # that the outer squares' lines, which fall on some of them, are drawn over them.
    for every, width, grey in ((side // b**2, 1, 0.6), (side // b, 2, 1.0)):
        for k in range(every, side, every):
            at = k * cell_pixels
            image[at : at + width, :] = grey
            image[:, at : at + width] = grey
    return image.permute(2, 0, 1).contiguous()


def archive_figure(archive: GridArchive, *, title: str = ""):
    """The picture with a colour bar (metres), as a matplotlib `Figure` (no pyplot, so no
    display or global state is involved)."""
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
    ax.set_xlabel("legs 1, 3, 5: outer, middle, inner columns")
    ax.set_ylabel("legs 0, 2, 4: outer, middle, inner rows")
    mappable = cm.ScalarMappable(colors.Normalize(low, high), cmap="viridis")
    fig.colorbar(mappable, ax=ax, label="distance (m)")
    ax.set_title(title or f"{archive.num_elites} elites, coverage {archive.coverage:.1%}")
    return fig


def save_archive_figure(archive: GridArchive, path: str | Path, *, title: str = "") -> Path:
    """Writes `archive_figure` to a PNG file, atomically."""
    fig = archive_figure(archive, title=title)
    path = Path(path)
    write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=120, bbox_inches="tight"))
    return path
