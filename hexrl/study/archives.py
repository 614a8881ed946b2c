"""A study's archives read back from its run directories."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hexrl.algorithms.archive import GridArchive
from hexrl.study.results import RunRecord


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
