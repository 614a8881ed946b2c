"""Closed loop: the uncertain-QD smoke study end to end (the closed-loop base configs of
MAP-Elites, PPO and random search, and MAP-Elites with sampling, through a local Ray), in a file
of its own so that pytest-xdist's `--dist loadfile` can run it beside the open-loop ones; and
the committed closed-loop laptop study's count of elites above PPO's median (the paper's Fig. 1
right), which a smoke study's few generations cannot show."""

from __future__ import annotations

import json
import math

import pytest

from tests.study.test_study import SPECS, _study

RESULTS = SPECS.parents[1] / "results"


def _counts_follow_ppos_median(final: dict, a: str) -> dict:
    """The elites-above entry of `a` over PPO: a count at every frame of the grid where PPO
    has a median, against that median."""
    entry = final["elites_above"][f"{a}>ppo"]
    assert entry["metric"] == "train/distance_mean"
    assert entry["frames"] == final["grid"]
    assert entry["threshold"] == final["algorithms"]["ppo"]["views"]["paper"]["median"]
    series = zip(entry["threshold"], entry["median"], entry["runs"], strict=True)
    for threshold, median, row in series:
        if math.isnan(threshold):
            continue
        assert median is not None and median >= 0
        assert all(count == int(count) >= 0 for count in row)
    return entry


@pytest.mark.slow
def test_the_uncertain_qd_smoke_study_judges_every_algorithm_on_corrected_metrics(tmp_path):
    study_dir = tmp_path / "uqd"
    _study(str(SPECS / "closed_loop_uqd.yaml"), "budgets.smoke.final.replications=1",
           f"study_dir={study_dir}")  # fmt: skip
    stats = json.loads((study_dir / "stats.json").read_text())
    final = stats["phases"]["final"]
    algorithms = final["algorithms"]
    assert set(algorithms) == {"map_elites", "map_elites_sampling", "ppo", "random_search"}
    for name, entry in algorithms.items():
        corrected = entry["views"]["corrected"]
        assert corrected["metric"] == "corrected/fitness", name
        assert corrected["horizon"]["n"] == 1, name  # re-evaluated once, at the run's end
    # Archive records land on the grid: both MAP-Elites count elites above PPO's median.
    for a in ("map_elites", "map_elites_sampling"):
        entry = _counts_follow_ppos_median(final, a)
        assert any(m is not None for m in entry["median"]) and entry["n"][-1] == 1
    rows = (study_dir / "results.csv").read_text().splitlines()
    losses = [r for r in rows if ",corrected/qd_score_loss," in r]
    assert {r.split(",")[1] for r in losses} == {"map_elites", "map_elites_sampling"}
    report = (study_dir / "report.md").read_text()
    assert "`corrected`: the Reevaluation hook's median over 2 seeded starts" in report
    assert "| corrected | `corrected/fitness` |" in report
    assert "p = 0.0006" in report  # the paper's closed-loop test, beside the study's


def test_the_closed_loop_laptop_study_counts_elites_above_ppos_median():
    """`results/closed_loop_laptop/` (its report regenerates byte for byte in
    test_committed.py): every archive of its 10 MAP-Elites runs is counted at every logged
    frame, and the report sets the counts beside the paper's 3 to 25."""
    study = RESULTS / "closed_loop_laptop"
    final = json.loads((study / "stats.json").read_text())["phases"]["final"]
    entry = _counts_follow_ppos_median(final, "map_elites")
    assert entry["n"] == [10] * len(entry["frames"])
    report = (study / "report.md").read_text()
    assert "p = 0.0006" in report and "the paper's 3 to 25." in report
    assert f"the runs of MAP-Elites hold a median of {entry['median'][-1]:g}" in report
    assert "elites above PPO's median (`train/distance_mean`" in report
