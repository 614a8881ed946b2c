"""The committed studies (`results/*/`): from what a study keeps (each run's metrics, result,
config and final.pt; `.gitignore` leaves out checkpoints and TensorBoard logs), a fresh clone
writes the same report, statistics, results and figures, byte for byte, and replays the runs.
A study still running when it was committed reports its finished runs, and continues with the
command that started it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from hexrl.cli import main

RESULTS = Path(__file__).parents[2] / "results"
STUDIES = sorted(p.parent for p in RESULTS.glob("*/plan.json"))
OPEN_LOOP = [
    s for s in STUDIES if yaml.safe_load((s / "spec.yaml").read_text())["controller"] == "open_loop"
]


def _outputs(study_dir: Path) -> dict[str, bytes]:
    names = ["report.md", "stats.json", "results.csv"]
    names += sorted(str(p.relative_to(study_dir)) for p in (study_dir / "figures").iterdir())
    return {name: (study_dir / name).read_bytes() for name in names}


@pytest.mark.parametrize("study", STUDIES, ids=lambda p: p.name)
def test_a_committed_study_reports_the_same_bytes(study, tmp_path):
    ignore = shutil.ignore_patterns("checkpoints", "tensorboard", "driver.json", ".lock")
    copy = Path(shutil.copytree(study, tmp_path / study.name, ignore=ignore))
    assert main(["report", str(copy)]) == 0
    assert _outputs(copy) == _outputs(study)


@pytest.mark.parametrize("study", STUDIES, ids=lambda p: p.name)
def test_a_committed_study_keeps_every_finished_run_and_no_machines_paths(study):
    plan = json.loads((study / "plan.json").read_text())
    finished = [r for r in plan["runs"] if (study / r["run_dir"] / "result.json").is_file()]
    assert finished
    for run in plan["runs"]:
        assert not Path(run["base_config"]).is_absolute(), run["base_config"]
    for run in finished:
        for name in ("metrics.jsonl", "config.yaml", "final.pt"):
            assert (study / run["run_dir"] / name).is_file(), study / run["run_dir"] / name


@pytest.mark.slow
@pytest.mark.parametrize("study", OPEN_LOOP, ids=lambda p: p.name)
def test_an_open_loop_map_elites_run_replays_its_best_distance(study, capsys):
    """Open loop has no reset noise: replaying the best elite walks its archive distance."""
    plan = json.loads((study / "plan.json").read_text())
    run = next(r for r in plan["runs"] if r["phase"] == "final" and r["algorithm"] == "map_elites")
    run_dir = study / run["run_dir"]
    result = json.loads((run_dir / "result.json").read_text())
    assert main(["evaluate", str(run_dir), "--episodes", "1"]) == 0
    distance = float(capsys.readouterr().out.splitlines()[-1].split()[2])
    assert distance == pytest.approx(result["metrics"]["train/best_distance"], abs=5e-4)


def test_each_final_pose_is_replayed_once_and_a_run_without_a_policy_is_left_out(tmp_path):
    study = next(s for s in STUDIES if s.name == "closed_loop_laptop")
    copy = Path(shutil.copytree(study, tmp_path / study.name))
    ppo = copy / "final" / "ppo" / "base"
    kept = json.loads((study / "final" / "ppo" / "base" / "seed0" / "result.json").read_text())
    for seed, drop_policy in ((0, False), (1, True)):
        result = json.loads((ppo / f"seed{seed}" / "result.json").read_text())
        del result["final_up"]
        (ppo / f"seed{seed}" / "result.json").write_text(json.dumps(result, indent=1))
        if drop_policy:
            (ppo / f"seed{seed}" / "final.pt").unlink()
    assert main(["report", str(copy)]) == 0
    # seed 0 is replayed to the committed value; seed 1, with no policy left, goes without
    assert json.loads((ppo / "seed0" / "result.json").read_text()) == kept
    assert "final_up" not in json.loads((ppo / "seed1" / "result.json").read_text())
    stats = json.loads((copy / "stats.json").read_text())
    assert stats["phases"]["final"]["algorithms"]["ppo"]["final_up"][1] is None
