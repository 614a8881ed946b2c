"""The closed-loop smoke study end to end, in a file of its own so that pytest-xdist's
`--dist loadfile` can run it beside the open-loop ones."""

from __future__ import annotations

import json

import pytest

from tests.study.test_study import SPECS, _study

pytestmark = pytest.mark.slow


def test_the_closed_loop_smoke_study_counts_elites_above_ppos_median(tmp_path):
    study_dir = tmp_path / "closed"
    # The final phase alone, one seed each (3 runs, not 16): the open-loop smoke study covers
    # the search and the statistics across seeds.
    _study(str(SPECS / "closed_loop.yaml"), "budgets.smoke.search=null",
           "budgets.smoke.final.select=base", "budgets.smoke.final.replications=1",
           f"study_dir={study_dir}")  # fmt: skip
    stats = json.loads((study_dir / "stats.json").read_text())
    entry = stats["phases"]["final"]["elites_above"]["map_elites>ppo"]
    assert len(entry["median"]) == len(entry["frames"]) == len(entry["threshold"])
    # Archive records land on the grid: a count at every frame PPO has a median.
    assert entry["median"] and all(m is not None and m >= 0 for m in entry["median"])
    report = (study_dir / "report.md").read_text()
    assert "p = 0.0006" in report and "the paper's 3 to 25." in report
    assert "the runs of MAP-Elites hold a median of" in report
    assert "elites above PPO's median (`train/distance_mean`" in report


def test_the_uncertain_qd_smoke_study_judges_every_algorithm_on_corrected_metrics(tmp_path):
    study_dir = tmp_path / "uqd"
    _study(str(SPECS / "closed_loop_uqd.yaml"), "budgets.smoke.final.replications=1",
           f"study_dir={study_dir}")  # fmt: skip
    stats = json.loads((study_dir / "stats.json").read_text())
    algorithms = stats["phases"]["final"]["algorithms"]
    assert set(algorithms) == {"map_elites", "map_elites_sampling", "ppo", "random_search"}
    for name, entry in algorithms.items():
        corrected = entry["views"]["corrected"]
        assert corrected["metric"] == "corrected/fitness", name
        assert corrected["horizon"]["n"] == 1, name  # re-evaluated once, at the run's end
    rows = (study_dir / "results.csv").read_text().splitlines()
    losses = [r for r in rows if ",corrected/qd_score_loss," in r]
    assert {r.split(",")[1] for r in losses} == {"map_elites", "map_elites_sampling"}
    report = (study_dir / "report.md").read_text()
    assert "`corrected`: the Reevaluation hook's median over 2 seeded starts" in report
    assert "| corrected | `corrected/fitness` |" in report
