"""The paper's figures from a study's statistics (`stats.json`), with matplotlib.

Each is a function returning a `matplotlib.figure.Figure` (a notebook shows it once
`%matplotlib inline` has run); `save` writes one as PNG and SVG. They need no pyplot and no
display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from hexrl.checkpoint import write_atomic
from hexrl.study.stats import VIEWS

COLOURS = {"map_elites": "tab:blue", "ppo": "tab:orange", "random_search": "tab:gray"}
VIEW_TITLES = {
    "paper": "the paper's measure (MAP-Elites: the archive's best; PPO: training episodes)",
    "evaluated": "re-evaluated (best elite, PPO's mean action)",
    "corrected": "corrected (every elite's median over the seeded starts; PPO's mean action)",
}


def _colour(name: str) -> str:
    return COLOURS.get(name, "tab:green")


def curves(
    stats: dict[str, Any], labels: dict[str, str], *, quantity: str, phase: str = "final"
) -> Figure:
    """Median (line) and inter-quartile range (band) of each algorithm against frames, one
    panel per view (the paper's Fig. 1 left); `quantity` labels the values' axis (e.g.
    "distance (m)")."""
    algorithms = stats["phases"][phase]["algorithms"]
    views = [v for v in VIEWS if any(v in a["views"] for a in algorithms.values())]
    fig = Figure(figsize=(6.0 * len(views), 4.2), layout="constrained")
    axes = fig.subplots(1, len(views), squeeze=False)[0]
    for ax, view in zip(axes, views, strict=True):
        for name, entry in algorithms.items():
            if view not in entry["views"]:
                continue
            v = entry["views"][view]
            _band(ax, v, _colour(name), f"{labels[name]} ({v['metric']}, n={max(v['n'])})")
        ax.set_xlabel("frames (millions)")
        ax.set_ylabel(f"{quantity} per episode")
        ax.set_title(VIEW_TITLES[view], fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def elites_above(
    stats: dict[str, Any], labels: dict[str, str], *, phase: str = "final"
) -> Figure | None:
    """How many of each archive's elites beat another algorithm's median at each frame
    (median and IQR over runs; the paper's Fig. 1 right); None when no run kept elites."""
    entries = stats["phases"][phase]["elites_above"]
    if not entries:
        return None
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    for entry in entries.values():
        label = f"{labels[entry['a']]} elites above {labels[entry['b']]}'s median"
        _band(ax, entry, _colour(entry["b"]), label)
    ax.set_xlabel("frames (millions)")
    ax.set_ylabel("elites")
    ax.set_yscale("symlog", linthresh=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def search_boxes(stats: dict[str, Any], labels: dict[str, str]) -> Figure | None:
    """Box plots of the search's per-config medians at a quarter, half and all of its
    horizon, per algorithm (the paper's Fig. 2 left); None without a search."""
    search = stats["phases"].get("search")
    if search is None:
        return None
    table = search["configs"]
    marks = table["frames"]
    names = [n for n, e in table["algorithms"].items() if len(e["configs"]) > 1]
    if not names:
        return None
    fig = Figure(figsize=(2.2 * len(marks) * len(names) + 1.5, 4.2), layout="constrained")
    ax = fig.subplots()
    positions, data, colours, ticks = [], [], [], []
    for j, f in enumerate(marks):
        for i, name in enumerate(names):
            values = [c["medians"][j] for c in table["algorithms"][name]["configs"]]
            data.append([v for v in values if v is not None])
            positions.append(j * (len(names) + 1) + i)
            colours.append(_colour(name))
        ticks.append((j * (len(names) + 1) + (len(names) - 1) / 2, f"{f / 1e6:g}M frames"))
    boxes = ax.boxplot(data, positions=positions, widths=0.7, patch_artist=True)
    for patch, colour in zip(boxes["boxes"], colours, strict=True):
        patch.set_facecolor(colour)
        patch.set_alpha(0.5)
    ax.set_xticks([t for t, _ in ticks], [s for _, s in ticks])
    ax.set_ylabel("median over replications (m)")
    handles = [boxes["boxes"][i] for i in range(len(names))]
    ax.legend(
        handles,
        [f"{labels[n]} ({len(table['algorithms'][n]['configs'])} configs)" for n in names],
        fontsize=8,
    )
    ax.grid(alpha=0.3, axis="y")
    return fig


def profile(
    stats: dict[str, Any], labels: dict[str, str], *, quantity: str, phase: str = "final"
) -> Figure:
    """Performance profiles (rliable's): the fraction of each algorithm's runs whose paper
    metric ends above each value, with its 95% bootstrap band."""
    data = stats["phases"][phase]["profile"]
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    for name, entry in data["algorithms"].items():
        colour = _colour(name)
        ax.step(
            data["tau"],
            entry["fraction"],
            color=colour,
            lw=2,
            where="post",
            label=f"{labels.get(name, name)} (n={entry['n']})",
        )
        ax.fill_between(
            data["tau"],
            entry["ci_low"],
            entry["ci_high"],
            color=colour,
            alpha=0.2,
            lw=0,
            step="post",
        )
    ax.set_xlabel(f"{quantity} per episode at {stats['phases'][phase]['horizon'] / 1e6:g}M frames")
    ax.set_ylabel("fraction of runs above")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def save(fig: Figure, stem: Path) -> list[Path]:
    """Writes `stem.png` and `stem.svg`, atomically, the same bytes each time for the same
    figure: no date in the SVG, and its element ids salted with a constant (matplotlib salts
    them with a random UUID by default)."""
    import matplotlib

    paths = []
    svg = {"metadata": {"Date": None}}
    for suffix, options in ((".png", {"dpi": 120}), (".svg", svg)):
        path = stem.with_suffix(suffix)
        with matplotlib.rc_context({"svg.hashsalt": "hexrl"}):
            write_atomic(
                path,
                lambda f, fmt=suffix[1:], o=options: fig.savefig(
                    f, format=fmt, bbox_inches="tight", **o
                ),
            )
        paths.append(path)
    return paths


def _band(ax, series: dict[str, Any], colour: str, label: str) -> None:
    """A median line and its inter-quartile band against frames (millions)."""
    frames = [f / 1e6 for f in series["frames"]]
    ax.plot(frames, [_nan(x) for x in series["median"]], color=colour, lw=2, label=label)
    q1, q3 = [_nan(x) for x in series["q1"]], [_nan(x) for x in series["q3"]]
    ax.fill_between(frames, q1, q3, color=colour, alpha=0.25, lw=0)


def _nan(x: float | None) -> float:
    return float("nan") if x is None else x
