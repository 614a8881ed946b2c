"""Smoke studies end to end on a local Ray: runs, results, statistics, figures, report, a
driver killed with SIGKILL and restarted, and the study's refusals. The uninterrupted smoke
study is the one notebooks/05_study_laptop.ipynb runs: the notebook runs here, once."""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from scipy import stats as st

from hexrl.cli import main
from hexrl.study.local_ray import TOKEN
from hexrl.study.state import study_lock
from tests._notebooks import STUDY_NOTEBOOK, run_notebook

SPECS = Path(__file__).parents[2] / "configs" / "study"
OPEN = str(SPECS / "open_loop.yaml")
pytestmark = pytest.mark.slow


def _study(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    out = subprocess.run(
        [sys.executable, "-m", "hexrl", "study", *args], capture_output=True, text=True
    )
    if check and out.returncode != 0:
        raise AssertionError(f"hexrl study {args} failed:\n{out.stderr[-3000:]}")
    return out


def _refused(capsys, *args: str) -> str:
    """`hexrl study ARGS` in this process, which must refuse it (exit code 2) before it
    starts anything; returns its stderr."""
    capsys.readouterr()
    assert main(["study", *args]) == 2
    return capsys.readouterr().err


@pytest.fixture(scope="module")
def smoke() -> Iterator[Path]:
    """The open-loop smoke study, run once, uninterrupted, by notebooks/05_study_laptop.ipynb:
    `run_study` in its kernel runs the study `hexrl study configs/study/open_loop.yaml` does
    (the same stats.json), and `run_notebook` checks the notebook's outputs as
    tests/test_notebooks.py does the other notebooks'."""
    tmp = Path(tempfile.mkdtemp(prefix="nb"))  # short: Ray's socket paths go under it
    try:
        files = run_notebook(STUDY_NOTEBOOK, tmp)
        (study_dir,) = {p.parent for p in files if p.parent.name == "open_loop-smoke"}
        assert study_dir.is_relative_to(tmp)
        yield study_dir
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


_DRIVER_FILES = shutil.ignore_patterns(".lock", "driver.json")
"""What a copy of a study leaves out: its driver's, which a copy's driver writes anew."""


def _files(run_dir: Path) -> dict[str, tuple[int, str]]:
    return {
        str(p.relative_to(run_dir)): (
            p.stat().st_mtime_ns,
            hashlib.sha256(p.read_bytes()).hexdigest(),
        )
        for p in sorted(run_dir.rglob("*"))
        if p.is_file()
    }


def _token_pids(token: str) -> list[int]:
    """The processes that carry a driver's token in their environment."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            if f"{TOKEN}={token}".encode() in (proc / "environ").read_bytes().split(b"\0"):
                pids.append(int(proc.name))
        except (OSError, ValueError):
            continue
    return pids


def _signal(pids: list[int], sig: int) -> None:
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):  # it ended since it was listed
            os.kill(pid, sig)


def _gone(token: str, most: float = 120.0) -> None:
    """Waits until no process carries the driver's token: then nothing writes to the study
    directory any more (a killed process's files are closed when it is gone)."""
    deadline = time.monotonic() + most
    while _token_pids(token):
        assert time.monotonic() < deadline, f"processes {_token_pids(token)} outlived the kill"
        time.sleep(0.05)


def test_the_smoke_study_runs_every_phase_into_ordinary_run_directories(smoke, capsys):
    plan = json.loads((smoke / "plan.json").read_text())
    phases = {r["phase"] for r in plan["runs"]}
    assert phases == {"search", "final"} and len(plan["runs"]) == 16
    assert set(plan["selected"]) == {"map_elites", "ppo", "random_search"}
    for run in plan["runs"]:
        run_dir = smoke / run["run_dir"]
        assert (
            run["run_dir"]
            == f"{run['phase']}/{run['algorithm']}/{run['config_id']}/seed{run['seed']}"
        )
        result = json.loads((run_dir / "result.json").read_text())
        assert result["frames"] == run["total_frames"] and result["frames_per_second"] > 0
        for name in ("config.yaml", "metrics.jsonl", "tensorboard", "checkpoints"):
            assert (run_dir / name).exists(), (run_dir, name)
    for stem in ("curves", "elites_above", "archive", "search"):
        for suffix in (".png", ".svg"):
            assert (smoke / "figures" / f"{stem}{suffix}").stat().st_size > 1000
    report = (smoke / "report.md").read_text()
    for heading in ("## Budget", "## Results at", "### Tests at equal frames",
                    "## The paper's claims", "## Selected configs", "## Search",
                    "## Seeds, versions, hardware"):  # fmt: skip
        assert heading in report
    assert "p = 0.00014" in report and "ray " in report
    # The search picked the final configs: the report names the rule and sets the picked
    # values beside the base config's (the paper's Table 1).
    assert "The rule (hexrl's): each algorithm's best config by the search's median" in report
    table = report.split("## Selected configs")[1].split("##")[0]
    ppo_row = next(line for line in table.splitlines() if line.startswith("| PPO |"))
    picked, base = ppo_row.split(" | ")[2:4]
    assert "`algorithm.learning_rate` = " in picked and picked != base
    assert base.startswith("`algorithm.learning_rate` = 0.0027175, ")  # ppo/open_loop.yaml
    # A study's run is a run: evaluate replays its best policy.
    elite = next(
        r for r in plan["runs"] if r["phase"] == "final" and r["algorithm"] == "map_elites"
    )
    assert main(["evaluate", str(smoke / elite["run_dir"])]) == 0
    result = json.loads((smoke / elite["run_dir"] / "result.json").read_text())
    distance = float(capsys.readouterr().out.splitlines()[-1].split()[2])
    assert distance == pytest.approx(result["metrics"]["train/best_distance"], abs=5e-4)


def test_results_csv_gives_the_statistics_back_with_scipy(smoke):
    stats = json.loads((smoke / "stats.json").read_text())
    final = stats["phases"]["final"]
    horizon = final["horizon"]
    rows = list(csv.DictReader((smoke / "results.csv").open()))
    assert list(rows[0]) == ["phase", "algorithm", "config_id", "overrides", "seed", "frames",
                             "metric", "value"]  # fmt: skip

    def at_horizon(algorithm: str, metric: str) -> list[float]:
        config = final["algorithms"][algorithm]["config_id"]
        last: dict[int, tuple[int, float]] = {}
        for r in rows:
            if (r["phase"], r["algorithm"], r["config_id"], r["metric"]) != (
                "final",
                algorithm,
                config,
                metric,
            ) or int(r["frames"]) > horizon:
                continue
            seed, frames = int(r["seed"]), int(r["frames"])
            if seed not in last or frames > last[seed][0]:
                last[seed] = (frames, float(r["value"]))
        return [last[s][1] for s in sorted(last)]

    me = at_horizon("map_elites", "train/best_distance")
    ppo = at_horizon("ppo", "train/distance_mean")
    test = next(
        t for t in final["tests"] if (t["a"], t["b"], t["view"]) == ("map_elites", "ppo", "paper")
    )
    assert test["summary_a"]["median"] == pytest.approx(float(st.scoreatpercentile(me, 50)))
    assert test["wilcoxon"]["p"] == pytest.approx(st.wilcoxon(me, ppo).pvalue)
    assert test["mann_whitney"]["p"] == pytest.approx(
        st.mannwhitneyu(me, ppo, alternative="two-sided").pvalue
    )
    assert final["algorithms"]["map_elites"]["views"]["paper"]["horizon"]["values"] == me
    assert any(r["metric"] == "run/train_seconds" for r in rows)


def test_a_killed_driver_restarts_without_redoing_runs_and_ends_with_the_same_stats(
    smoke, tmp_path
):
    # The smoke study as its driver left it after the search: the final phase's runs, and
    # what the study writes at its end, not there yet (the search's runs are finished runs
    # the driver must leave alone, as those it finishes itself before the kill).
    study_dir = Path(shutil.copytree(smoke, tmp_path / "killed", ignore=_DRIVER_FILES))
    shutil.rmtree(study_dir / "final")
    shutil.rmtree(study_dir / "figures")
    for name in ("stats.json", "results.csv", "report.md"):
        (study_dir / name).unlink()
    args = [sys.executable, "-m", "hexrl", "study", OPEN, "budget=smoke", f"study_dir={study_dir}"]
    driver = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # A guard against a hung driver, not a timing: the loop waits on the files the runs write.
    deadline = time.time() + 900

    def midway() -> list[Path]:  # runs with a checkpoint and no result yet
        return [
            p.parent.parent
            for p in study_dir.glob("*/*/*/*/checkpoints/*.pt")
            if not (p.parent.parent / "result.json").exists()
        ]

    token = None
    while True:
        while not list(study_dir.glob("final/*/*/*/result.json")) or not midway():
            assert time.time() < deadline and driver.poll() is None, "no runs finished in time"
            time.sleep(0.05)
        # Freeze the study, then look again: a run seen midway may have ended before the
        # freeze, and a frozen study's files do not change (they are written by renames).
        token = token or json.loads((study_dir / "driver.json").read_text())["token"]
        frozen = [driver.pid, *_token_pids(token)]
        _signal(frozen, signal.SIGSTOP)
        if midway():
            break
        _signal(frozen, signal.SIGCONT)
    # The local Ray's workers run at the driver's priority (Ray's default of niceness 15
    # would let any other work on the machine starve the runs).
    nice = {}
    for pid in frozen:
        with contextlib.suppress(ProcessLookupError):  # it ended since it was listed
            nice[pid] = os.getpriority(os.PRIO_PROCESS, pid)
    assert set(nice.values()) == {os.getpriority(os.PRIO_PROCESS, 0)}, nice
    driver.send_signal(signal.SIGKILL)
    # Ray stops a dead driver's workers within seconds, time enough for a smoke run to end;
    # killing them too keeps runs caught midway (as when a machine is lost with the driver).
    for pid in _token_pids(token):
        os.kill(pid, signal.SIGKILL)
    driver.wait()
    _gone(token)
    resumed = set(midway())
    assert resumed, "no run was caught between checkpoints"
    finished = {p.parent: _files(p.parent) for p in study_dir.glob("*/*/*/*/result.json")}
    assert len(finished) >= 10 + 1  # the search's, and a final run the killed driver ended
    _study(OPEN, "budget=smoke", f"study_dir={study_dir}")
    for run_dir, files in finished.items():
        assert _files(run_dir) == files, f"{run_dir} was touched again"
    # A run caught between checkpoints continued from one instead of starting over.
    results = [json.loads((d / "result.json").read_text()) for d in resumed]
    assert any(r["resumed_at"] > 0 for r in results), results
    assert (study_dir / "stats.json").read_text() == (smoke / "stats.json").read_text()
    assert _token_pids(token) == [], "processes of the killed driver's Ray are still running"
    sessions = json.loads((study_dir / "sessions.json").read_text())
    assert len(sessions) == 1 + 2 and all(s["end"] >= s["start"] for s in sessions)


def test_a_study_directory_holding_another_spec_is_refused(smoke, capsys):
    before = (smoke / "spec.yaml").read_text()
    err = _refused(capsys, OPEN, "budget=smoke", "seed=1", f"study_dir={smoke}")
    assert f"{smoke} holds a different study (keys that differ: ['seed'])" in err
    assert "to start anew, pass another study_dir" in err
    assert (smoke / "spec.yaml").read_text() == before


def test_a_grown_final_phase_runs_only_the_added_finalists(smoke, tmp_path):
    from hexrl.study import load_spec
    from hexrl.study.plan import Plan, plan_final, plan_search

    study_dir = tmp_path / "grown"
    shutil.copytree(smoke, study_dir, ignore=_DRIVER_FILES)
    finished = {p.parent: _files(p.parent) for p in study_dir.glob("*/*/*/*/result.json")}
    out = _study(OPEN, "budget=smoke", "budgets.smoke.final.top=2", f"study_dir={study_dir}")
    assert "final phase grown: 4 runs added" in (study_dir / "study.log").read_text(), out.stderr
    for run_dir, files in finished.items():
        assert _files(run_dir) == files, f"{run_dir} was touched again"
    plan = Plan.from_json((study_dir / "plan.json").read_text())
    before = json.loads((smoke / "plan.json").read_text())["selected"]
    assert {name: ids[:1] for name, ids in plan.selected.items()} == before
    spec = load_spec(OPEN, ["budget=smoke", "budgets.smoke.final.top=2", f"study_dir={study_dir}"])
    fresh = plan_final(spec, plan_search(spec), plan.selected)
    assert sorted(map(str, map(vars, plan.runs))) == sorted(map(str, map(vars, fresh.runs)))
    recorded = yaml.safe_load((study_dir / "spec.yaml").read_text())
    assert recorded["budgets"]["smoke"]["final"]["top"] == 2
    assert all(
        len(ids) == (1 if name == "random_search" else 2) for name, ids in plan.selected.items()
    )
    report = (study_dir / "report.md").read_text()
    assert "By the open-loop rule, the best of these finalists" in report
    assert "the final phase ran 1 config of PPO" not in report


def test_two_drivers_on_one_study_refuse(smoke, capsys):
    with study_lock(smoke):  # an flock: a second open file, even in this process, is refused
        err = _refused(capsys, OPEN, "budget=smoke", f"study_dir={smoke}")
    assert f"another driver (pid {os.getpid()})" in err


def test_an_unreachable_ray_address_is_an_error_before_anything_is_written(tmp_path, capsys):
    never = tmp_path / "never"
    err = _refused(capsys, OPEN, f"study_dir={never}", "--address", "ray://127.0.0.1:1")
    assert "cannot reach Ray at 'ray://127.0.0.1:1'" in err
    assert not never.exists()


def test_more_threads_per_run_than_a_local_ray_has_cpus_is_an_error_before_anything(
    tmp_path, capsys
):
    study_dir = tmp_path / "s"
    args = [OPEN, f"study_dir={study_dir}", "budgets.smoke.threads_per_run=2", "--cores", "1"]
    err = _refused(capsys, *args)
    assert "threads_per_run is 2, but Ray has 1 CPUs: no run could be scheduled" in err
    assert not study_dir.exists()  # nothing written, no Ray started


def test_compare_groups_runs_by_algorithm_and_needs_common_frames(smoke, capsys):
    runs = sorted(str(p) for p in smoke.glob("final/*/*/seed*"))
    assert main(["compare", *runs]) == 0
    out = capsys.readouterr().out
    assert out.startswith("at ") and "map_elites vs ppo: Wilcoxon n=2" in out
    assert main(["compare", *runs, "--at", "100"]) == 2
    assert "the runs have no common frames at 100" in capsys.readouterr().err
    assert main(["compare", *runs, "--at", "1e9"]) == 2
    assert "--at 1,000,000,000 is past the end of" in capsys.readouterr().err
    groups = [f"me={smoke}/final/map_elites/*", f"rs={smoke}/final/random_search/*"]
    me_rs = [r for r in runs if "ppo" not in r]
    assert main(["compare", *me_rs, "--group", groups[0], "--group", groups[1]]) == 0
    assert "me vs rs" in capsys.readouterr().out


def test_report_rewrites_the_same_statistics(smoke):
    before = (smoke / "stats.json").read_text()
    assert main(["report", str(smoke)]) == 0
    assert (smoke / "stats.json").read_text() == before
    assert math.isfinite(json.loads(before)["phases"]["final"]["horizon"])


def test_a_restart_stops_the_processes_a_killed_driver_left(tmp_path):
    from hexrl.study.local_ray import _running, stop_leftovers

    (tmp_path / "driver.json").write_text(json.dumps({"pid": 1, "token": "t0ken"}))
    env = {**os.environ, TOKEN: "t0ken"}
    left = subprocess.Popen(["sleep", "60"], env=env)
    other = subprocess.Popen(["sleep", "60"])
    try:
        assert stop_leftovers(tmp_path) == [left.pid]
        # Killed and not yet reaped by this process (a zombie): stopped, and not waited for.
        assert not _running(left.pid) and _running(other.pid)
        assert left.wait(timeout=10) == -signal.SIGKILL and other.poll() is None
    finally:
        other.kill()
        left.kill()


def _outputs(study_dir: Path) -> dict[str, bytes]:
    names = ["report.md", "stats.json", "results.csv"]
    names += sorted(str(p.relative_to(study_dir)) for p in (study_dir / "figures").iterdir())
    return {name: (study_dir / name).read_bytes() for name in names}


def _committed_copy(study_dir: Path, to: Path) -> Path:
    """What a committed study keeps: no checkpoints, TensorBoard logs or driver files."""
    ignore = shutil.ignore_patterns("checkpoints", "tensorboard", "driver.json", ".lock")
    return Path(shutil.copytree(study_dir, to, ignore=ignore))


def test_a_study_kept_as_committed_reports_the_same_bytes_and_replays(smoke, tmp_path, capsys):
    kept = _committed_copy(smoke, tmp_path / "kept")
    assert {p.name for p in kept.rglob("*.pt")} == {"final.pt"}
    assert len(list(kept.rglob("final.pt"))) == 16
    assert not list(kept.rglob("checkpoints"))
    assert main(["report", str(kept)]) == 0
    assert _outputs(kept) == _outputs(smoke)
    plan = json.loads((kept / "plan.json").read_text())
    assert all(not Path(r["base_config"]).is_absolute() for r in plan["runs"])
    assert {r["base_config"] for r in plan["runs"]} == {
        "map_elites/open_loop", "ppo/open_loop", "random_search/open_loop"
    }  # fmt: skip
    run = next(r for r in plan["runs"] if r["phase"] == "final" and r["algorithm"] == "ppo")
    assert main(["evaluate", str(kept / run["run_dir"]), "--episodes", "1"]) == 0
    assert "final.pt" in capsys.readouterr().out


def test_a_report_refuses_to_drop_the_runs_results_csv_holds(smoke, tmp_path, capsys):
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("spec.yaml", "plan.json", "results.csv", "stats.json", "report.md"):
        shutil.copy(smoke / name, bare / name)
    before = {p.name: p.read_bytes() for p in bare.iterdir()}
    capsys.readouterr()
    assert main(["report", str(bare)]) == 2
    err = capsys.readouterr().err
    assert "results.csv holds 16 runs whose directories have no metrics.jsonl" in err
    assert "nothing was written" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in bare.iterdir()} == before
    assert main(["report", str(bare), "--force"]) == 0
    assert len((bare / "results.csv").read_text().splitlines()) == 1  # told to: the header
