"""The study's overhead: the smoke study on a local Ray against its runs one after another.

(s) The runs of the open-loop smoke study's plan (search and final phase), each built and
    trained in this process one after another on its own thread count: the work. Their sum
    over the cores is the best wall time a scheduler could reach.
(w) The same study through `hexrl.study.run_study` on a local Ray, in a fresh directory:
    Ray's start, scheduling, recording, statistics, figures and report included.

Overhead = w - s / cores. Its fixed part (Ray's start and stop, the report) is timed alone;
the rest is spread over the runs, and both are projected onto the laptop budget's plan
(the study's target: overhead <= 10% of the work at that budget). With `--laptop STUDY_DIR`,
a finished laptop study's own driver time against its runs' times is printed too. Runs at
once x threads per run is checked against the cores from the runs' recorded start and end.

    python benchmarks/study.py [--laptop /path/to/open_loop_laptop]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from hexrl.envs.mujoco_backend import available_cores
from hexrl.study import load_spec, run_study
from hexrl.study.execute import read_study_dir
from hexrl.study.plan import plan_final, plan_search

SPEC = Path(__file__).parents[1] / "configs" / "study" / "open_loop.yaml"


def sequential(spec, study_dir: Path) -> tuple[float, int]:
    """Seconds to build and train every planned run one after another in this process."""
    import torch

    from hexrl.builders import build_trainer

    torch.set_num_threads(1)
    search = plan_search(spec)
    # The final phase as the study selects it: the same selection keeps the same work.
    plan = plan_final(spec, search, json.loads((study_dir / "plan.json").read_text())["selected"])
    scratch = Path(tempfile.mkdtemp(prefix="hexrl-seq-"))
    start = time.perf_counter()
    for run in plan.runs:
        build_trainer(run.config(scratch)).train()
    seconds = time.perf_counter() - start
    shutil.rmtree(scratch)
    return seconds, len(plan.runs)


def fixed_costs(spec, study_dir: Path) -> float:
    """Seconds of Ray's start and stop and of writing the report, timed alone."""
    import ray

    from hexrl.study.report import write_all

    start = time.perf_counter()
    ray.init(num_cpus=available_cores(), include_dashboard=False, log_to_driver=False)
    ray.shutdown()
    ray_seconds = time.perf_counter() - start
    spec_, plan = read_study_dir(study_dir)
    start = time.perf_counter()
    write_all(spec_, study_dir, plan)
    return ray_seconds + time.perf_counter() - start


def concurrency(study_dir: Path) -> tuple[int, float]:
    """The most runs that overlapped, and the share of the runs' span with every core busy."""
    events = []
    for path in study_dir.glob("*/*/*/*/result.json"):
        r = json.loads(path.read_text())
        events += [(r["started"], 1), (r["ended"], -1)]
    events.sort()
    running = most = 0
    busy = 0.0
    for (t, step), (t_next, _) in zip(events, [*events[1:], events[-1]], strict=True):
        running += step
        most = max(most, running)
        if running >= available_cores():
            busy += t_next - t
    return most, busy / (events[-1][0] - events[0][0])


def laptop_work_seconds(study_dir: Path) -> tuple[float, float, int]:
    """A finished study's driver seconds, its runs' summed session seconds, and its runs."""
    sessions = json.loads((study_dir / "sessions.json").read_text())
    wall = sum(s["end"] - s["start"] for s in sessions)
    results = [json.loads(p.read_text()) for p in study_dir.glob("*/*/*/*/result.json")]
    return wall, sum(r["session_seconds"] for r in results), len(results)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laptop", type=Path, help="a finished laptop study's directory")
    args = parser.parse_args()
    cores = available_cores()
    spec = load_spec(SPEC, ["budget=smoke"])
    study_dir = Path(tempfile.mkdtemp(prefix="hexrl-study-")) / "smoke"
    spec.study_dir = str(study_dir)
    start = time.perf_counter()
    run_study(spec, progress=False)
    wall = time.perf_counter() - start
    most, busy = concurrency(study_dir)
    work, runs = sequential(spec, study_dir)
    fixed = fixed_costs(spec, study_dir)
    overhead = wall - work / cores
    per_run = max(0.0, overhead - fixed) / runs
    threads = spec.chosen.threads_per_run
    print(f"{cores} cores; smoke study: {runs} runs, {threads} thread(s) each")
    print("| what | seconds |\n|---|---:|")
    print(f"| (s) runs one after another, one process | {work:.1f} |")
    print(f"| (s) / cores, the best wall time | {work / cores:.1f} |")
    print(f"| (w) the study on a local Ray | {wall:.1f} |")
    print(
        f"| overhead, w - s / cores | {overhead:.1f} "
        f"({overhead / (work / cores):.0%} of the work) |"
    )
    print(f"| fixed part: Ray start and stop, report | {fixed:.1f} |")
    print(f"| the rest, per run | {per_run:.2f} |")
    print(
        f"runs at once: at most {most} x {threads} thread(s) = {most * threads} of {cores} "
        f"cores; every core busy {busy:.0%} of the runs' span"
    )
    laptop = load_spec(SPEC, ["budget=laptop"])
    laptop_runs = laptop.chosen.final.replications * len(laptop.algorithms)
    if args.laptop is not None:
        driver, run_seconds, n = laptop_work_seconds(args.laptop)
        print(f"laptop study: {n} finished runs")
        laptop_work = run_seconds / cores
        print(
            f"laptop study {args.laptop}: driver {driver:.0f} s, runs' own time "
            f"{run_seconds:.0f} s over {cores} cores = {laptop_work:.0f} s; overhead "
            f"{driver - laptop_work:.0f} s ({(driver - laptop_work) / laptop_work:.1%})"
        )
    else:
        # At the dry run's speeds, about an hour of work on 2 cores.
        laptop_work = 3600.0
    projected = fixed + per_run * laptop_runs
    print(
        f"projected onto the laptop budget ({laptop_runs} runs, {laptop_work:.0f} s of work "
        f"per core): overhead {projected:.0f} s, {projected / laptop_work:.1%} of the work"
    )


if __name__ == "__main__":
    main()
