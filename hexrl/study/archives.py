"""A study's archives read back from its run directories: the median run's archive, and the
archives as logged against the Reevaluation hook's corrected ones."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hexrl.algorithms.archive import GridArchive
from hexrl.study.results import ARCHIVE_METRICS, RunRecord
from hexrl.study.stats import mann_whitney


def median_archive(
    stats: dict[str, Any], records: list[RunRecord], study_dir: Path
) -> tuple[GridArchive, RunRecord] | None:
    """The archive of the final phase's median MAP-Elites run (by the paper's metric at the
    horizon; the lower of the two middle runs for an even n), from its `final.pt` (or, for a
    study from before it, its newest checkpoint), and that run; None without either."""
    import torch

    from hexrl.checkpoint import load_latest
    from hexrl.final import FINAL, FinalRun

    entry = stats["phases"]["final"]["algorithms"].get("map_elites")
    if entry is None or "paper" not in entry["views"]:
        return None
    horizon = stats["phases"]["final"]["horizon"]
    metric = entry["views"]["paper"]["metric"]
    runs = [
        r
        for r in records
        if r.run.phase == "final"
        and r.run.algorithm == "map_elites"
        and r.run.config_id == entry["config_id"]
        and r.result is not None
    ]
    if not runs:
        return None
    runs.sort(key=lambda r: (r.value_at(metric, horizon), r.run.seed))
    median = runs[(len(runs) - 1) // 2]
    run_dir = study_dir / median.run.run_dir
    if (run_dir / FINAL).is_file():  # what a committed study keeps
        archive = FinalRun(run_dir / FINAL).archive
    else:  # a study from before final.pt: its newest checkpoint
        _, payload = load_latest(run_dir)
        state = payload["algorithm"]["archive"]
        bins = payload["config"]["algorithm"]["bins"]
        archive = GridArchive(
            num_params=state["params"].shape[1],
            bins=bins,
            descriptor_dim=round(math.log(state["params"].shape[0], bins)),
        )
        archive.load_state_dict(
            {k: v.clone() if isinstance(v, torch.Tensor) else v for k, v in state.items()}
        )
    return archive, median


def corrected_archives(
    stats: dict[str, Any], records: list[RunRecord], study_dir: Path
) -> dict[str, Any] | None:
    """The final phase's archives as logged against the Reevaluation hook's corrected ones, at
    the horizon, for each algorithm whose selected runs logged `corrected/qd_score`; None
    without any.

    Returns `horizon`; `offsets`, the runs' `qd_offset`s; `lowest`, the lowest logged elite;
    `anchor`, an offset a unit or more below it; per algorithm (`algorithms`), per run in
    seed order: each of `ARCHIVE_METRICS` (`values`), both QD scores at the anchor
    (`anchored`), the correction's loss there in percent (`loss`) and the frames the hook
    simulated (`frames`); and `test`, the U test of two algorithms' losses (None unless
    exactly two)."""
    final = stats["phases"].get("final")
    if final is None:
        return None
    horizon = final["horizon"]
    found = {}
    for name, entry in final["algorithms"].items():
        runs = [
            r
            for r in records
            if r.run.phase == "final"
            and r.run.algorithm == name
            and r.run.config_id == entry["config_id"]
            and r.result is not None
            and "corrected/qd_score" in r.series
        ]
        if runs:
            found[name] = sorted(runs, key=lambda r: r.run.seed)
    if not found:
        return None
    offsets = sorted(
        {_qd_offset(study_dir / r.run.run_dir) for runs in found.values() for r in runs}
    )
    lowest = min(
        (
            float(e[-1])
            for runs in found.values()
            for r in runs
            if (e := r.elites_at(horizon)) is not None and len(e)
        ),
        default=offsets[0],
    )
    # below the lowest logged elite, where every elite adds to the score; a unit lower, so
    # that the corrected archives' medians stay above it too
    anchor = math.floor(lowest) - 1.0
    algorithms = {}
    for name, runs in found.items():
        values = {key: [r.value_at(key, horizon) for r in runs] for key in ARCHIVE_METRICS}
        # sum(f - o) over n elites is n (mean - o): the score at any offset, from the logged
        # count and mean, for the logged and the corrected archive alike
        anchored = {
            side: [
                n * (m - anchor)
                for n, m in zip(
                    values[f"{side}/num_elites"], values[f"{side}/mean_fitness"], strict=True
                )
            ]
            for side in ("archive", "corrected")
        }
        loss = [
            100 * (1 - c / a)
            for a, c in zip(anchored["archive"], anchored["corrected"], strict=True)
        ]
        frames = [
            float(logged[at <= horizon].sum())
            for r in runs
            for at, logged in [r.series.get("corrected/frames", (np.zeros(0), np.zeros(0)))]
        ]
        algorithms[name] = {"values": values, "anchored": anchored, "loss": loss, "frames": frames}
    losses = [a["loss"] for a in algorithms.values()]
    return {
        "horizon": horizon,
        "offsets": offsets,
        "lowest": lowest,
        "anchor": anchor,
        "algorithms": algorithms,
        "test": mann_whitney(*losses) if len(losses) == 2 else None,
    }


def _qd_offset(run_dir: Path) -> float:
    """The `qd_offset` a run's archive scored against (its resolved config.yaml)."""
    return float(yaml.safe_load((run_dir / "config.yaml").read_text())["algorithm"]["qd_offset"])
