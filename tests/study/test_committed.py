"""The committed studies (`results/*/`): from what a study keeps (each run's metrics, result,
config and final.pt; `.gitignore` leaves out checkpoints and TensorBoard logs), a fresh clone
writes the same report, statistics, results and figures, byte for byte, and replays the runs.
A study still running when it was committed reports its finished runs, and continues with the
command that started it."""

from __future__ import annotations

import json
import re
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


@pytest.mark.slow
def test_a_committed_run_exports_and_renders_from_what_it_keeps(tmp_path, capsys):
    """`hexrl export` and `hexrl render` replay a committed run from its final.pt alone (no
    checkpoints), and write nothing into the committed directory."""
    import imageio.v3 as iio

    import hexrl
    from hexrl.render import load_policy_file, record_episodes

    study = OPEN_LOOP[0]
    plan = json.loads((study / "plan.json").read_text())
    run = next(r for r in plan["runs"] if r["phase"] == "final" and r["algorithm"] == "map_elites")
    run_dir = study / run["run_dir"]
    before = {p: p.read_bytes() for p in sorted(run_dir.rglob("*")) if p.is_file()}
    assert not (run_dir / "checkpoints").exists()
    assert main(["export", str(run_dir), "-o", str(tmp_path / "policy.pt")]) == 0
    policy, drives = load_policy_file(tmp_path / "policy.pt")
    assert drives == {"robot": "hexapod", "controller": "open_loop"}
    env = hexrl.make_env("hexapod", controller="open_loop", num_envs=1, num_threads=1)
    walked = float(record_episodes(env, policy).distance[0, -1])
    result = json.loads((run_dir / "result.json").read_text())
    assert walked == pytest.approx(result["metrics"]["train/best_distance"], abs=1e-6)
    out = tmp_path / "gait.gif"
    assert main(["render", str(run_dir), "--out", str(out), "--width", "64", "--height", "48"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(out)
    video = iio.imread(out, extension=".gif")
    assert video.shape == (333 // 2 + 1, 48, 64, 3) and all(f.std() > 5 for f in video)
    after = {p: p.read_bytes() for p in sorted(run_dir.rglob("*")) if p.is_file()}
    assert after == before


SEARCHED = [s for s in STUDIES if s.name.endswith("_search")]


@pytest.mark.slow
@pytest.mark.parametrize("study", SEARCHED, ids=lambda p: p.name)
def test_a_committed_map_elites_run_reruns_to_its_logged_bits_on_this_cpu(study, tmp_path):
    """A committed run's config.yaml, trained again here for its random start and its first
    generation of offspring, logs every committed value bitwise (the search studies were
    recorded on an AVX2-only AMD EPYC: the test checks their bits travel to this CPU)."""
    plan = json.loads((study / "plan.json").read_text())
    run = next(r for r in plan["runs"] if r["phase"] == "final" and r["algorithm"] == "map_elites")
    run_dir = study / run["run_dir"]
    recorded_on = json.loads((run_dir / "result.json").read_text())["machine"]["torch_capability"]
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    first = config["algorithm"]["initial_batches"] * config["algorithm"]["batch_size"] * 333
    frames = first + config["algorithm"]["batch_size"] * 333  # the random start, one generation
    argv = [str(run_dir / "config.yaml"), f"total_frames={frames}", f"run_dir={tmp_path / 'run'}"]
    assert main(["train", *argv, "log.tensorboard=false"]) == 0

    def lines(path: Path) -> list[dict]:
        return [json.loads(line) for line in path.read_text().splitlines()]

    committed = [r for r in lines(run_dir / "metrics.jsonl") if r["frames"] <= frames]
    rerun = lines(tmp_path / "run" / "metrics.jsonl")
    assert [r["frames"] for r in committed] == [r["frames"] for r in rerun] == [first, frames]
    for was, now in zip(committed, rerun, strict=True):
        logged = {k: v for k, v in was.items() if not k.startswith("time/")}
        assert {k: now.get(k) for k in logged} == logged, f"recorded on {recorded_on}"
    elites = lines(run_dir / "elites.jsonl")[0]
    assert lines(tmp_path / "run" / "elites.jsonl")[0] == elites


def test_hexrl_compare_on_a_committed_study_agrees_with_its_stats(capsys):
    """`hexrl compare` of a committed study's final runs, from their metrics files alone, gives
    the medians and U test its stats.json holds."""
    study = next(s for s in STUDIES if s.name == "open_loop_laptop")
    final = json.loads((study / "stats.json").read_text())["phases"]["final"]
    test = next(t for t in final["tests"] if (t["a"], t["b"]) == ("map_elites", "ppo"))
    runs = sorted(str(p) for p in study.glob("final/map_elites/*/seed*"))
    runs += sorted(str(p) for p in study.glob("final/ppo/*/seed*"))
    assert main(["compare", *runs]) == 0
    out = capsys.readouterr().out
    for name in ("map_elites", "ppo"):
        view = final["algorithms"][name]["views"]["paper"]
        row = next(line.split() for line in out.splitlines() if line.startswith(name + " "))
        assert row[1:4] == [view["metric"], "10", f"{view['median'][-1]:.3f}"]
    u = test["mann_whitney"]
    assert f"Mann-Whitney U={u['u']:.1f} p={u['p']:.3g}" in out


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


def test_a_corrected_archives_score_follows_from_its_count_and_mean_at_any_offset():
    """The report's "Corrected archives" re-anchor QD scores with sum(f - o) = n (mean - o): on
    every logged line of the committed UQD study, the logged and the corrected archive alike."""
    study = RESULTS / "closed_loop_uqd_laptop"
    checked = 0
    for path in sorted(study.glob("final/map_elites*/*/seed*/metrics.jsonl")):
        config = yaml.safe_load((path.parent / "config.yaml").read_text())
        offset = float(config["algorithm"]["qd_offset"])
        for line in path.read_text().splitlines():
            row = json.loads(line)
            if "corrected/qd_score" not in row:
                continue
            for side in ("archive", "corrected"):
                n, mean = row[f"{side}/num_elites"], row[f"{side}/mean_fitness"]
                assert n * (mean - offset) == pytest.approx(row[f"{side}/qd_score"], rel=1e-6)
            loss = 100 * (1 - row["corrected/qd_score"] / row["archive/qd_score"])
            assert loss == pytest.approx(row["corrected/qd_score_loss"], rel=1e-6)
            checked += 1
    assert checked >= 20  # two MAP-Elites variants, 10 seeds each


def test_the_uqd_report_compares_the_losses_below_every_elite():
    """The report's anchor lies below every logged elite, and its p is the exact U test of the
    per-run losses recomputed here from each run's last logged line."""
    from scipy.stats import mannwhitneyu

    study = RESULTS / "closed_loop_uqd_laptop"
    report = (study / "report.md").read_text()
    anchor = float(re.search(r"QD score, loss \(offset (-?[\d.]+) m\)", report)[1])
    losses = {}
    for variant in ("map_elites", "map_elites_sampling"):
        losses[variant] = []
        for path in sorted(study.glob(f"final/{variant}/base/seed*/metrics.jsonl")):
            row = [json.loads(x) for x in path.read_text().splitlines() if "corrected/qd" in x][-1]
            score = {s: row[f"{s}/num_elites"] * (row[f"{s}/mean_fitness"] - anchor)
                     for s in ("archive", "corrected")}  # fmt: skip
            losses[variant].append(100 * (1 - score["corrected"] / score["archive"]))
        lowest = min(
            json.loads(line)["fitness"][-1]
            for path in study.glob(f"final/{variant}/base/seed*/elites.jsonl")
            for line in path.read_text().splitlines()[-1:]
        )
        assert anchor < lowest
    assert [len(v) for v in losses.values()] == [10, 10]
    p = mannwhitneyu(*losses.values(), alternative="two-sided", method="exact").pvalue
    assert f"Mann-Whitney (exact) p = {p:.2g}," in report


def test_without_reset_noise_the_corrected_archive_is_the_logged_one():
    """With no reset noise every start is the same, so re-running each elite from the 8 seeded
    starts gives back its logged fitness and descriptor: on every committed MAP-Elites run
    without noise that was re-evaluated, the corrected archive equals the logged one bitwise (no
    loss), and for it and random search the corrected best is the best found."""
    checked = {"map_elites": 0, "random_search": 0}
    for path in sorted(RESULTS.glob("*/final/*/*/seed*/metrics.jsonl")):
        config = yaml.safe_load((path.parent / "config.yaml").read_text())
        name = config["algorithm"]["name"]
        if config["env"]["reset_noise_scale"] != 0 or name not in checked:
            continue
        rows = [json.loads(x) for x in path.read_text().splitlines()]
        rows = [row for row in rows if "corrected/fitness" in row]
        for row in rows:
            assert row["corrected/fitness"] == row["train/best_distance"], path
            if name == "map_elites":
                for key in ("num_elites", "coverage", "qd_score", "max_fitness", "mean_fitness"):
                    assert row[f"corrected/{key}"] == row[f"archive/{key}"], (path, key)
                assert row["corrected/qd_score_loss"] == 0.0
        checked[name] += len(rows)
    # results/closed_loop_noise0_laptop: 10 runs of each
    assert checked["map_elites"] >= 10 and checked["random_search"] >= 10, checked
